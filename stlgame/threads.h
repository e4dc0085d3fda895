// How many threads the numerical libraries under libtorch may use.
//
// libtorch's at::set_num_threads sets its OpenMP team size, but Debian's libtorch calls
// BLAS through OpenBLAS (libopenblas0-pthread), whose own thread pool is sized separately
// (OPENBLAS_NUM_THREADS, default: all cores) and is not touched by at::set_num_threads.
// Two best responses trained on two threads, each calling a 2-thread BLAS, put four busy
// threads on two cores; on this machine that put 27% of the CPU time in the kernel
// (spinning BLAS workers) and cost a third of the wall time (docs/benchmarks.md). These
// functions set both pools together.
#pragma once

namespace stlgame {

// Sets the OpenMP team size of the calling thread (at::set_num_threads) and the OpenBLAS
// pool size (process-wide), n >= 1. OpenBLAS is looked up at run time, so a libtorch built
// against another BLAS is left alone.
void set_compute_threads(int n);

// The default thread count: the STLGAME_THREADS environment variable when it is set
// (UserError unless it is an integer in 1..256), otherwise the number of cores.
// `stlgame --threads` and the benchmarks start from it.
int default_compute_threads();

// The value last set by set_compute_threads (process-wide), or the OpenMP default if it
// was never called.
int compute_threads();

// For work split over `ways` concurrent std::threads: while alive, BLAS and the creating
// thread's OpenMP team use max(1, compute_threads() / ways) threads; the old value is
// restored on destruction. Each worker thread calls enter_worker() first, because an
// OpenMP team size is per thread.
class ScopedThreadSplit {
 public:
  explicit ScopedThreadSplit(int ways);
  ~ScopedThreadSplit();
  ScopedThreadSplit(const ScopedThreadSplit&) = delete;
  ScopedThreadSplit& operator=(const ScopedThreadSplit&) = delete;

  void enter_worker() const;  // call at the top of every worker thread

 private:
  int saved_;
  int per_worker_;
};

}  // namespace stlgame
