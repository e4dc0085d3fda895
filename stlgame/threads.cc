#include "stlgame/threads.h"

#include <ATen/Parallel.h>
#include <dlfcn.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <string>
#include <thread>

#include "stlgame/error.h"

namespace stlgame {
namespace {

using SetThreads = void (*)(int);

// openblas_set_num_threads from whichever OpenBLAS libtorch loaded (libblas.so.3 of
// openblas-pthread pulls in libopenblas.so.0), or nullptr.
SetThreads openblas_setter() {
  static const SetThreads setter =
      reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
  return setter;
}

std::atomic<int> g_threads{0};  // 0: never set

}  // namespace

void set_compute_threads(int n) {
  STLGAME_CHECK(n >= 1, "thread count must be >= 1");
  at::set_num_threads(n);
  if (const SetThreads set_blas = openblas_setter()) set_blas(n);
  g_threads.store(n);
}

int default_compute_threads() {
  if (const char* env = std::getenv("STLGAME_THREADS")) {
    char* end = nullptr;
    const long n = std::strtol(env, &end, 10);
    if (end == env || *end != '\0' || n < 1 || n > 256) {
      throw UserError("STLGAME_THREADS='" + std::string(env) +
                      "' is not a thread count (an integer in 1..256)");
    }
    return static_cast<int>(n);
  }
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

int compute_threads() {
  const int n = g_threads.load();
  return n > 0 ? n : std::max(1, at::get_num_threads());
}

ScopedThreadSplit::ScopedThreadSplit(int ways)
    : saved_(compute_threads()), per_worker_(std::max(1, saved_ / std::max(1, ways))) {
  set_compute_threads(per_worker_);
}

ScopedThreadSplit::~ScopedThreadSplit() { set_compute_threads(saved_); }

void ScopedThreadSplit::enter_worker() const { at::set_num_threads(per_worker_); }

}  // namespace stlgame
