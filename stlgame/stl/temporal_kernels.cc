// CPU kernels for windowed max/min and until (plus the LSE clamp and sentinel mapping),
// each wrapped in a torch autograd Function with a hand-written backward (see
// temporal_kernels.h for the contract). Measured numbers: docs/benchmarks.md.
//
// Layout: every op works row by row on contiguous [B, T] data, rows split over threads
// with at::parallel_for. (With Debian's libtorch that is serial unless this file is
// compiled with -fopenmp: at::parallel_for is an inline template that only forks when
// _OPENMP is defined.) All LSE arithmetic is in double, also for float tensors, because
// the fast paths below trade exp/log calls for a wider exponent range.
//
// Windows (van Herk/Gil-Werman): cut the row into blocks of the window length w; every
// window is one block suffix plus one prefix of the next block, so prefix and suffix scans
// give all windows in O(T) whatever w. Hard semantics scans arg-max indices and the
// backward scatters to them. LSE scans sums. Its backward, grad x(s) = sum over the
// windows t containing s of g(t) exp(z(s) - L(t)) (z the scaled input, L the window's
// log-sum-exp), is the same kind of windowed sum, taken over t, so the same block scan.
//
// Until: rho(t) = max over offsets d of min(psi(t+d), phi(t..t+d)). Under LSE, with
// p = -k phi, q = -k psi and A(t,d) = e^q(t+d) + sum_{u<=t+d} e^p(u), it is
// rho(t) = log(sum_d 1 / A(t,d)) / k: a running sum, an add and a reciprocal per step
// instead of three exp/log pairs. Under hard semantics the running min only falls, so a
// row stops as soon as it cannot beat its best, and an unbounded until is the O(T)
// recurrence V(s) = min(phi(s), max(psi(s), V(s+1))).
//
// Fast and exact paths: the linear-domain sums above are exact up to rounding as long as
// every exponent, shifted by a common reference, stays within kLinearRange of it (no
// overflow, no underflow of a term that matters). Rows (windows) or tiles of outputs
// (until) whose inputs span more than that, e.g. at temperature 1000 or next to the
// `big` sentinel, take a log-domain path instead: a running (max, scaled sum) pair per
// scan, which is exact for any finite inputs but costs a libm exp per step. On the fast
// paths exp and log are the branch-free fast_exp/fast_log of stlgame/fast_math.h, in loops
// that vectorise (with an AVX2 clone picked at load time).
#include "stlgame/stl/temporal_kernels.h"

#include <ATen/ATen.h>
#include <ATen/Dispatch.h>
#include <ATen/Parallel.h>
#include <torch/csrc/autograd/custom_function.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "stlgame/fast_math.h"
#include "stlgame/fused.h"

namespace stlgame::stl::kernels {
namespace {

using at::Tensor;
using fast_math::fast_exp;
using fast_math::fast_log;
using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

thread_local bool t_log_domain_only = false;

constexpr double kInf = std::numeric_limits<double>::infinity();

// Largest spread of exponents the linear-domain paths accept. Terms are then in
// [e^-300, 1] relative to the reference and reciprocals at most e^300, far from the
// double limits (e^709) even after sums over a long row or a large upstream gradient.
constexpr double kLinearRange = 300.0;

// Until outputs per tile, and the cap on a tile's (outputs x offsets) backward buffer.
constexpr int64_t kUntilTile = 64;
constexpr int64_t kUntilTileBuffer = int64_t{1} << 16;

// Rows per parallel task: about 16k samples, so that small batches stay on one thread.
int64_t row_grain(int64_t length) {
  return std::max<int64_t>(1, (int64_t{1} << 14) / std::max<int64_t>(1, length));
}

template <typename F>
void for_each_row_range(int64_t batch, int64_t length, const F& f) {
  at::parallel_for(0, batch, row_grain(length), f);
}

// The backward passes are plain loops, not tensor ops: they cannot be differentiated.
void check_not_double_backward() {
  TORCH_CHECK(!at::GradMode::is_enabled(),
              "stlgame STL kernels: double backward (create_graph=true) is not supported");
}

// The hard semantics' backward: output t of a row takes its value from the input src[t]
// (negative: from none), so its gradient goes there. Neighbouring outputs mostly share
// their source; each run is summed in a register and added once, rather than chaining
// read-modify-writes through one memory slot. add(source, sum) does the adding.
template <typename scalar_t, typename Source, typename Add>
void scatter_source_runs(const Source* src, const scalar_t* g, int64_t length, const Add& add) {
  Source current = -1;
  double acc = 0.0;
  for (int64_t t = 0; t < length; ++t) {
    if (src[t] != current) {
      if (current >= 0) add(current, acc);
      current = src[t];
      acc = 0.0;
    }
    acc += static_cast<double>(g[t]);
  }
  if (current >= 0) add(current, acc);
}

// log(e^x + e^y), stable for any finite x, y.
inline double log_add(double x, double y) {
  const double hi = std::max(x, y), lo = std::min(x, y);
  return hi + std::log1p(std::exp(lo - hi));
}

// A running log-sum-exp kept as (m, s): log(sum) = m + log(s), m the largest term so far,
// s in [1, n]. One exp per add and none when reading m and s separately.
struct LogSum {
  double m = -kInf;
  double s = 0.0;
  void add(double v) {
    if (v > m) {
      s = s * std::exp(m - v) + 1.0;
      m = v;
    } else {
      s += std::exp(v - m);
    }
  }
  double value() const { return m + std::log(s); }
};

// lo and hi of y[0 .. n), n >= 1 (NaN inputs give NaN outputs on either path anyway).
// Out of line and with two accumulator pairs: inlined into a caller that keeps `hi` live
// across exp() calls (which clobber every xmm register), gcc keeps the running max in
// memory, a store-to-load chain per element.
[[gnu::noinline]] void min_max(const double* y, int64_t n, double& lo, double& hi) {
  double lo0 = y[0], hi0 = y[0], lo1 = y[0], hi1 = y[0];
  int64_t s = 1;
  for (; s + 1 < n; s += 2) {
    lo0 = std::min(lo0, y[s]);
    hi0 = std::max(hi0, y[s]);
    lo1 = std::min(lo1, y[s + 1]);
    hi1 = std::max(hi1, y[s + 1]);
  }
  if (s < n) {
    lo0 = std::min(lo0, y[s]);
    hi0 = std::max(hi0, y[s]);
  }
  lo = std::min(lo0, lo1);
  hi = std::max(hi0, hi1);
}

// out[i] = exp(in[i] - shift), every in[i] - shift in [-700, 700].
STLGAME_MULTIVERSION
void exp_shifted(const double* __restrict in, double shift, double* __restrict out, int64_t n) {
  for (int64_t i = 0; i < n; ++i) out[i] = fast_exp(in[i] - shift);
}

// out[i] = log(in[i]) + shift, every in[i] positive and normal.
STLGAME_MULTIVERSION
void log_shifted(const double* __restrict in, double shift, double* __restrict out, int64_t n) {
  for (int64_t i = 0; i < n; ++i) out[i] = fast_log(in[i]) + shift;
}

// Sample indices for the hard paths' gradient routing; int32 halves their memory traffic.
// Until encodes three inputs in one index, hence the limit on T (checked on entry).
using Index = int32_t;
constexpr int64_t kMaxLength = (int64_t{1} << 29);

// Per-thread scratch, grown once and reused for every row of a task.
struct Scratch {
  std::vector<double> v[11];
  std::vector<Index> i[2];
  double* d(int slot, int64_t n) {
    if (static_cast<int64_t>(v[slot].size()) < n) v[slot].resize(n);
    return v[slot].data();
  }
  Index* idx(int slot, int64_t n) {
    if (static_cast<int64_t>(i[slot].size()) < n) i[slot].resize(n);
    return i[slot].data();
  }
};

// =====================================================================================
// Hard windows: arg-max/arg-min by block scan.

template <bool kMax>
inline bool better(double u, double v) {
  return kMax ? u > v : u < v;
}

// out[t] = agg(x[t + a .. min(t + a + w - 1, T - 1)]); idx[t] the winning sample of x.
// Values are held as double, which is exact for float too.
template <bool kMax, typename scalar_t>
void hard_window_row(const scalar_t* x, int64_t length, int64_t a, int64_t w, scalar_t empty,
                     scalar_t* out, Index* idx, Scratch& scratch) {
  const int64_t valid = length - a;
  w = std::min(w, valid);
  const scalar_t* y = x + a;
  double* pv = scratch.d(0, valid);  // agg of y[block start .. s] and its arg
  Index* pi = scratch.idx(0, valid);
  double* sv = scratch.d(1, valid);  // agg of y[s .. block end] and its arg
  Index* si = scratch.idx(1, valid);
  for (int64_t s0 = 0; s0 < valid; s0 += w) {
    const int64_t s1 = std::min(s0 + w, valid);
    // Prefix and suffix in one loop, the running best in registers: two short
    // independent dependency chains instead of a load-compare chain through memory.
    double bp = y[s0], bs = y[s1 - 1];
    Index ip = static_cast<Index>(s0), is = static_cast<Index>(s1 - 1);
    pv[s0] = bp;
    pi[s0] = ip;
    sv[s1 - 1] = bs;
    si[s1 - 1] = is;
    // Selects, not branches: on noisy data a branch here mispredicts often.
    for (int64_t i = 1; i < s1 - s0; ++i) {
      const int64_t p = s0 + i, q = s1 - 1 - i;
      const double yp = y[p], yq = y[q];
      const bool np = better<kMax>(yp, bp), nq = better<kMax>(yq, bs);
      bp = np ? yp : bp;
      ip = np ? static_cast<Index>(p) : ip;
      bs = nq ? yq : bs;
      is = nq ? static_cast<Index>(q) : is;
      pv[p] = bp;
      pi[p] = ip;
      sv[q] = bs;
      si[q] = is;
    }
  }
  // A window starting in block [s0, s1) may end in the next block: scan all blocks first.
  for (int64_t s0 = 0; s0 < valid; s0 += w) {
    const int64_t s1 = std::min(s0 + w, valid);
    for (int64_t t = s0; t < s1; ++t) {
      const int64_t e = std::min(t + w - 1, valid - 1);
      const double vs = sv[t], vp = pv[e];
      const bool use_prefix = (e >= s1) & better<kMax>(vp, vs);
      out[t] = static_cast<scalar_t>(use_prefix ? vp : vs);
      idx[t] = static_cast<Index>(a + (use_prefix ? pi[e] : si[t]));
    }
  }
  for (int64_t t = valid; t < length; ++t) {
    out[t] = empty;
    idx[t] = -1;
  }
}

// =====================================================================================
// LSE windows. y = sk * x[a ..] with sk = +k (max) or -k (min), so both are a
// log-sum-exp of y: L(t) = log sum_{s in window t} e^y(s), out = L / sk.

struct LseRow {
  const double* y = nullptr;  // [valid]
  double range = 0.0;         // max - min of y
  const double* e = nullptr;  // linear path: exp(y(s) - hi), in [e^-300, 1]
  const double* v = nullptr;  // linear path: the window sums of e; log path: L(t)
  double hi = 0.0;
  bool linear = false;
};

// pre[i] = e[0] + .. + e[i] and suf[i] = e[i] + .. + e[n - 1] over one block. A running
// sum is a chain of dependent adds (4 cycles each): here it advances four elements per
// add, the partial sums in between computed off the chain.
void block_prefix(const double* __restrict e, int64_t n, double* __restrict pre) {
  double acc = 0.0;
  int64_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const double a0 = e[i], a1 = a0 + e[i + 1], a2 = a1 + e[i + 2], a3 = a2 + e[i + 3];
    pre[i] = acc + a0;
    pre[i + 1] = acc + a1;
    pre[i + 2] = acc + a2;
    acc += a3;
    pre[i + 3] = acc;
  }
  for (; i < n; ++i) pre[i] = acc += e[i];
}
void block_suffix(const double* __restrict e, int64_t n, double* __restrict suf) {
  double acc = 0.0;
  int64_t i = n - 1;
  for (; i >= 3; i -= 4) {
    const double a0 = e[i], a1 = a0 + e[i - 1], a2 = a1 + e[i - 2], a3 = a2 + e[i - 3];
    suf[i] = acc + a0;
    suf[i - 1] = acc + a1;
    suf[i - 2] = acc + a2;
    acc += a3;
    suf[i - 3] = acc;
  }
  for (; i >= 0; --i) suf[i] = acc += e[i];
}

// Within each block [s0, s0 + w) of e[0 .. n): pre[s] = e[s0] + .. + e[s] and
// suf[s] = e[s] + .. + e[min(s0 + w, n) - 1]. (Scanning many blocks side by side hides
// the add latency too, but its strided accesses thrash L1 once T is in the thousands.)
void block_scans(const double* e, int64_t n, int64_t w, double* pre, double* suf) {
  for (int64_t s0 = 0; s0 < n; s0 += w) {
    const int64_t len = std::min(w, n - s0);
    block_prefix(e + s0, len, pre + s0);
    block_suffix(e + s0, len, suf + s0);
  }
}

// v[t] = sum of e over the window [t, min(t + w - 1, n - 1)]: the suffix of t's block
// plus, unless t starts a block or the cut window ends in it, a prefix of the next one.
// The loops are split by case so that each is branch-free and contiguous.
void block_window_sums(const double* e, int64_t n, int64_t w, double* __restrict v,
                       Scratch& scratch) {
  double* __restrict pre = scratch.d(3, n);
  double* __restrict suf = scratch.d(4, n);
  block_scans(e, n, w, pre, suf);
  for (int64_t s0 = 0; s0 < n; s0 += w) {
    const int64_t s1 = std::min(s0 + w, n);
    v[s0] = suf[s0];
    const int64_t uncut = std::max(s0 + 1, std::min(s1, n - w + 1));  // t + w - 1 <= n - 1
    for (int64_t t = s0 + 1; t < uncut; ++t) v[t] = suf[t] + pre[t + w - 1];
    const double tail = n - 1 >= s1 ? pre[n - 1] : 0.0;  // the cut windows end at n - 1
    for (int64_t t = uncut; t < s1; ++t) v[t] = suf[t] + tail;
  }
}

// The forward scan of one row into scratch slots 0-2 (3-6 are temporaries).
template <typename scalar_t>
LseRow lse_window_scan(const scalar_t* x, int64_t length, int64_t a, int64_t w, double sk,
                       bool log_domain_only, Scratch& scratch) {
  const int64_t valid = length - a;
  double* y = scratch.d(0, valid);
  double* v = scratch.d(2, valid);
  for (int64_t s = 0; s < valid; ++s) y[s] = sk * static_cast<double>(x[a + s]);
  LseRow row;
  row.y = y;
  row.v = v;
  double lo = 0.0;
  min_max(y, valid, lo, row.hi);
  const double hi = row.hi;
  row.range = hi - lo;
  row.linear = !log_domain_only && row.range <= kLinearRange;
  if (row.linear) {
    double* e = scratch.d(1, valid);
    row.e = e;
    exp_shifted(y, hi, e, valid);
    block_window_sums(e, valid, w, v, scratch);
  } else {
    // Log domain: (max, scaled sum) pairs, rescaled whenever the max grows.
    double* pm = scratch.d(3, valid);
    double* ps = scratch.d(4, valid);
    double* sm = scratch.d(5, valid);
    double* ss = scratch.d(6, valid);
    for (int64_t s0 = 0; s0 < valid; s0 += w) {
      const int64_t s1 = std::min(s0 + w, valid);
      LogSum acc;
      for (int64_t s = s0; s < s1; ++s) {
        acc.add(y[s]);
        pm[s] = acc.m;
        ps[s] = acc.s;
      }
      acc = LogSum{};
      for (int64_t s = s1 - 1; s >= s0; --s) {
        acc.add(y[s]);
        sm[s] = acc.m;
        ss[s] = acc.s;
      }
    }
    for (int64_t s0 = 0; s0 < valid; s0 += w) {
      const int64_t s1 = std::min(s0 + w, valid);
      for (int64_t t = s0; t < s1; ++t) {
        const int64_t end = std::min(t + w - 1, valid - 1);
        if (end < s1) {
          v[t] = sm[t] + std::log(ss[t]);
        } else if (sm[t] >= pm[end]) {
          v[t] = sm[t] + std::log(ss[t] + ps[end] * std::exp(pm[end] - sm[t]));
        } else {
          v[t] = pm[end] + std::log(ps[end] + ss[t] * std::exp(sm[t] - pm[end]));
        }
      }
    }
  }
  return row;
}

// How the forward leaves an LSE window row for the backward. The exponentials e of a
// linear row are saved in the input's dtype: reading them back is cheaper than
// recomputing them, and float halves that traffic, but a float holds e >= e^-300 only for
// rows spanning at most kFloatSavedRange (e^-80 is still a normal float); wider float
// rows are recomputed instead.
enum class RowState : int8_t { kLogDomain = 0, kSaved = 1, kRecompute = 2 };
constexpr double kFloatSavedRange = 80.0;

template <typename scalar_t>
RowState lse_window_forward_row(const scalar_t* x, int64_t length, int64_t a, int64_t w, double sk,
                                double empty, bool log_domain_only, scalar_t* out,
                                scalar_t* e_saved, Scratch& scratch) {
  const int64_t valid = length - a;
  w = std::min(w, valid);
  const LseRow row = lse_window_scan(x, length, a, w, sk, log_domain_only, scratch);
  const double inv_sk = 1.0 / sk;
  for (int64_t t = valid; t < length; ++t) out[t] = static_cast<scalar_t>(empty);
  if (!row.linear) {
    for (int64_t t = 0; t < valid; ++t) out[t] = static_cast<scalar_t>(row.v[t] * inv_sk);
    return RowState::kLogDomain;
  }
  double* L = scratch.d(5, valid);  // sums are in [e^-300, w]: positive and normal
  log_shifted(row.v, row.hi, L, valid);
  for (int64_t t = 0; t < valid; ++t) out[t] = static_cast<scalar_t>(L[t] * inv_sk);
  if (std::is_same_v<scalar_t, float> && row.range > kFloatSavedRange) {
    return RowState::kRecompute;
  }
  for (int64_t s = 0; s < valid; ++s) e_saved[s] = static_cast<scalar_t>(row.e[s]);
  return RowState::kSaved;
}

// gx[a + s] = sum over t in [max(0, s - w + 1), s] of g(t) exp(y(s) - L(t)): the windows
// holding s start in [s - w + 1, s], a suffix of the previous block and a prefix of this
// one, or only this block's prefix when s - w + 1 <= s0. Every exponent is <= 0 (L(t) is
// a log-sum-exp over a set holding y(s)), so no term overflows.
// A saved row brings back its exponentials, from which the sums are cheap to redo
// (measured: faster than recomputing the exponentials, and than also saving the sums);
// other rows redo their scan.
template <typename scalar_t>
void lse_window_backward_row(const scalar_t* x, const scalar_t* e_saved, RowState state,
                             const scalar_t* g, int64_t length, int64_t a, int64_t w, double sk,
                             scalar_t* gx, Scratch& scratch) {
  const int64_t valid = length - a;
  w = std::min(w, valid);
  for (int64_t u = 0; u < a; ++u) gx[u] = scalar_t(0);
  if (state != RowState::kLogDomain) {
    // exp(y(s) - L(t)) = e[s] / sum(t): e[s] >= e^-300 and sum(t) >= e^-300.
    const double* e = nullptr;
    const double* sums = nullptr;
    if (state == RowState::kSaved) {
      double* ed = scratch.d(1, valid);
      for (int64_t s = 0; s < valid; ++s) ed[s] = static_cast<double>(e_saved[s]);
      double* v = scratch.d(2, valid);
      block_window_sums(ed, valid, w, v, scratch);
      e = ed;
      sums = v;
    } else {
      const LseRow row = lse_window_scan(x, length, a, w, sk, false, scratch);
      e = row.e;
      sums = row.v;
    }
    double* c = scratch.d(3, valid);
    double* pre = scratch.d(4, valid);
    double* suf = scratch.d(5, valid);
    for (int64_t t = 0; t < valid; ++t) c[t] = static_cast<double>(g[t]) / sums[t];
    block_scans(c, valid, w, pre, suf);
    // Block 0: the windows holding s start in [0, s], a prefix. Later blocks: a suffix of
    // the previous block plus a prefix of this one, except at a full block's last sample,
    // whose windows start exactly in this block.
    scalar_t* gxa = gx + a;
    for (int64_t s = 0; s < std::min(w, valid); ++s) {
      gxa[s] = static_cast<scalar_t>(e[s] * pre[s]);
    }
    for (int64_t s0 = w; s0 < valid; s0 += w) {
      const int64_t s1 = std::min(s0 + w, valid);
      const int64_t split = std::min(s1, s0 + w - 1);
      for (int64_t s = s0; s < split; ++s) {
        gxa[s] = static_cast<scalar_t>(e[s] * (suf[s - w + 1] + pre[s]));
      }
      for (int64_t s = split; s < s1; ++s) gxa[s] = static_cast<scalar_t>(e[s] * pre[s]);
    }
  } else {
    // Signed sums of g(t) exp(ref - L(t)), ref the running min of L, rescaled when it falls:
    // each term stays <= |g|, and exp(y(s) - ref) <= 1.
    const LseRow row = lse_window_scan(x, length, a, w, sk, /*log_domain_only=*/true, scratch);
    const double* L = row.v;
    double* pr = scratch.d(3, valid);
    double* pv = scratch.d(4, valid);
    double* sr = scratch.d(5, valid);
    double* sv = scratch.d(6, valid);
    auto scan = [&](int64_t t, double& ref, double& sum, bool first) {
      const double gt = static_cast<double>(g[t]);
      if (first) {
        ref = L[t];
        sum = gt;
      } else if (L[t] < ref) {
        sum = sum * std::exp(L[t] - ref) + gt;
        ref = L[t];
      } else {
        sum += gt * std::exp(ref - L[t]);
      }
    };
    for (int64_t s0 = 0; s0 < valid; s0 += w) {
      const int64_t s1 = std::min(s0 + w, valid);
      double ref = 0.0, sum = 0.0;
      for (int64_t t = s0; t < s1; ++t) {
        scan(t, ref, sum, t == s0);
        pr[t] = ref;
        pv[t] = sum;
      }
      for (int64_t t = s1 - 1; t >= s0; --t) {
        scan(t, ref, sum, t == s1 - 1);
        sr[t] = ref;
        sv[t] = sum;
      }
    }
    for (int64_t s0 = 0; s0 < valid; s0 += w) {
      const int64_t s1 = std::min(s0 + w, valid);
      for (int64_t s = s0; s < s1; ++s) {
        const double y = row.y[s];
        const int64_t first = std::max<int64_t>(0, s - w + 1);
        double v = std::exp(y - pr[s]) * pv[s];
        if (first < s0) v += std::exp(y - sr[first]) * sv[first];
        gx[a + s] = static_cast<scalar_t>(v);
      }
    }
  }
}

// =====================================================================================
// The window autograd node.

class WindowFunction : public torch::autograd::Function<WindowFunction> {
 public:
  static Tensor forward(AutogradContext* ctx, const Tensor& input, int64_t a, int64_t last,
                        bool take_max, TemporalSemantics sem, bool log_domain_only) {
    const Tensor x = input.contiguous();
    const int64_t batch = x.size(0), length = x.size(1);
    const int64_t w = last - a + 1;
    Tensor out = at::empty_like(x);
    ctx->saved_data["a"] = a;
    ctx->saved_data["w"] = w;
    ctx->saved_data["hard"] = sem.hard;
    ctx->saved_data["sk"] = take_max ? sem.temperature : -sem.temperature;
    if (sem.hard) {
      Tensor idx = at::empty({batch, length}, x.options().dtype(at::kInt));
      AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "stl_hard_window", [&] {
        const scalar_t* px = x.data_ptr<scalar_t>();
        scalar_t* po = out.data_ptr<scalar_t>();
        Index* pi = idx.data_ptr<Index>();
        const auto empty = static_cast<scalar_t>(take_max ? -sem.big : sem.big);
        for_each_row_range(batch, length, [&](int64_t begin, int64_t end) {
          Scratch scratch;
          for (int64_t r = begin; r < end; ++r) {
            const int64_t o = r * length;
            if (take_max) {
              hard_window_row<true>(px + o, length, a, w, empty, po + o, pi + o, scratch);
            } else {
              hard_window_row<false>(px + o, length, a, w, empty, po + o, pi + o, scratch);
            }
          }
        });
      });
      ctx->save_for_backward({idx});
    } else {
      // e^(y - row max) per sample and each row's RowState, for the backward.
      Tensor e = at::empty({batch, length}, x.options());
      Tensor state = at::empty({batch}, x.options().dtype(at::kChar));
      const double sk = take_max ? sem.temperature : -sem.temperature;
      const double empty = take_max ? -sem.big : sem.big;
      AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "stl_lse_window", [&] {
        const scalar_t* px = x.data_ptr<scalar_t>();
        scalar_t* po = out.data_ptr<scalar_t>();
        scalar_t* pe = e.data_ptr<scalar_t>();
        int8_t* ps = state.data_ptr<int8_t>();
        for_each_row_range(batch, length, [&](int64_t begin, int64_t end) {
          Scratch scratch;
          for (int64_t row = begin; row < end; ++row) {
            const int64_t o = row * length;
            ps[row] = static_cast<int8_t>(lse_window_forward_row(
                px + o, length, a, w, sk, empty, log_domain_only, po + o, pe + o, scratch));
          }
        });
      });
      ctx->save_for_backward({x, e, state});
    }
    return out;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grad_outputs) {
    check_not_double_backward();
    const variable_list saved = ctx->get_saved_variables();
    const Tensor g = grad_outputs[0].contiguous();
    const int64_t batch = g.size(0), length = g.size(1);
    const int64_t a = ctx->saved_data["a"].toInt();
    const int64_t w = ctx->saved_data["w"].toInt();
    Tensor gx;
    if (ctx->saved_data["hard"].toBool()) {
      const Tensor& idx = saved[0];
      gx = at::zeros_like(g);
      AT_DISPATCH_FLOATING_TYPES(g.scalar_type(), "stl_hard_window_backward", [&] {
        const scalar_t* pg = g.data_ptr<scalar_t>();
        const Index* pi = idx.data_ptr<Index>();
        scalar_t* px = gx.data_ptr<scalar_t>();
        for_each_row_range(batch, length, [&](int64_t begin, int64_t end) {
          for (int64_t r = begin; r < end; ++r) {
            const int64_t o = r * length;
            scatter_source_runs(pi + o, pg + o, length, [&](Index i, double sum) {
              px[o + i] += static_cast<scalar_t>(sum);
            });
          }
        });
      });
    } else {
      const Tensor &x = saved[0], &e = saved[1], &state = saved[2];
      const double sk = ctx->saved_data["sk"].toDouble();
      gx = at::empty_like(g);
      AT_DISPATCH_FLOATING_TYPES(g.scalar_type(), "stl_lse_window_backward", [&] {
        const scalar_t* pxv = x.data_ptr<scalar_t>();
        const scalar_t* pe = e.data_ptr<scalar_t>();
        const int8_t* ps = state.data_ptr<int8_t>();
        const scalar_t* pg = g.data_ptr<scalar_t>();
        scalar_t* px = gx.data_ptr<scalar_t>();
        for_each_row_range(batch, length, [&](int64_t begin, int64_t end) {
          Scratch scratch;
          for (int64_t row = begin; row < end; ++row) {
            const int64_t o = row * length;
            lse_window_backward_row(pxv + o, pe + o, static_cast<RowState>(ps[row]), pg + o, length,
                                    a, w, sk, px + o, scratch);
          }
        });
      });
    }
    return {gx, Tensor(), Tensor(), Tensor(), Tensor(), Tensor()};
  }
};

// =====================================================================================
// Hard until. Sources are encoded in one index: phi(u) -> u, psi(v) -> T + v,
// phi_head(t) -> 2T + t, none -> -1.

template <typename scalar_t>
void hard_until_row(const scalar_t* phi, const scalar_t* psi, const scalar_t* head, int64_t length,
                    int64_t a, int64_t last, scalar_t empty, scalar_t* out, Index* src,
                    Scratch& scratch) {
  const int64_t valid = length - a;
  const int64_t T = length;
  if (last >= length - 1) {
    // Every window reaches the end: tail(s) = max_{e >= s} min(psi(e), phi(s .. e))
    // obeys tail(s) = min(phi(s), max(psi(s), tail(s + 1))), and
    // rho(t) = min(head(t), max(psi(t + a), tail(t + a + 1))). Stored as doubles: exact
    // for both float and double values.
    double* tv = scratch.d(0, length + 1);
    Index* ts = scratch.idx(0, length + 1);
    tv[length] = -kInf;
    ts[length] = -1;
    for (int64_t s = length - 1; s >= 0; --s) {
      double m = tv[s + 1];
      int64_t ms = ts[s + 1];
      if (static_cast<double>(psi[s]) >= m) {
        m = psi[s];
        ms = T + s;
      }
      if (static_cast<double>(phi[s]) < m) {
        m = phi[s];
        ms = s;
      }
      tv[s] = m;
      ts[s] = static_cast<Index>(ms);
    }
    for (int64_t t = 0; t < valid; ++t) {
      const int64_t v = t + a;
      double m = tv[v + 1];
      int64_t ms = ts[v + 1];
      if (static_cast<double>(psi[v]) >= m) {
        m = psi[v];
        ms = T + v;
      }
      if (static_cast<double>(head[t]) < m) {
        m = head[t];
        ms = 2 * T + t;
      }
      out[t] = static_cast<scalar_t>(m);
      src[t] = static_cast<Index>(ms);
    }
  } else {
    for (int64_t t = 0; t < valid; ++t) {
      const int64_t dmax = std::min(last, length - 1 - t);
      scalar_t r = head[t];  // min of phi(t .. t + d) so far
      int64_t rs = 2 * T + t;
      scalar_t best;
      int64_t bs;
      if (psi[t + a] < r) {
        best = psi[t + a];
        bs = T + t + a;
      } else {
        best = r;
        bs = rs;
      }
      for (int64_t d = a + 1; d <= dmax; ++d) {
        // Every later term is <= r, which only falls: nothing left can beat `best`.
        if (!(r > best)) break;
        const int64_t u = t + d;
        if (phi[u] < r) {
          r = phi[u];
          rs = u;
        }
        if (psi[u] < r) {
          if (psi[u] > best) {
            best = psi[u];
            bs = T + u;
          }
        } else if (r > best) {
          best = r;
          bs = rs;
        }
      }
      out[t] = best;
      src[t] = static_cast<Index>(bs);
    }
  }
  for (int64_t t = valid; t < length; ++t) {
    out[t] = empty;
    src[t] = -1;
  }
}

// =====================================================================================
// LSE until. In the exponent domain p = -k phi, q = -k psi, p0 = -k head (large = close
// to the min), for output t and offset d in [a, dmax(t)]:
//   A(t,d) = e^q(t+d) + e^p0(t) + sum_{u = t+a+1}^{t+d} e^p(u)   (soft min, inverted)
//   Z(t) = sum_d 1 / A(t,d),   L(t) = log Z(t),   rho(t) = L(t) / k.
// The gradient is, with w_d = (1 / A(t,d)) / Z(t) (the outer soft-max weight) and
// H(t,d0) = sum_{d >= d0} w_d / A(t,d):
//   d rho(t) / d psi(t+d) = w_d e^q(t+d) / A(t,d)
//   d rho(t) / d phi(t+d) = e^p(t+d) H(t,d)    (d > a)
//   d rho(t) / d head(t)  = e^p0(t) H(t,a).
// On the fast path every output's terms share one reference exponent `hi`: the row's max
// when the whole row spans at most kLinearRange, else the max of a tile of outputs, and
// tiles that still span more take the log-domain path. Offsets run in the outer loop so
// that the inner loop over a tile's outputs is contiguous and vectorises.

struct UntilRow {
  const double* p;   // [T]
  const double* q;   // [T]
  const double* p0;  // [T - a]
  int64_t length, a, last;
  // Row-wide fast path: e^(p - hi), e^(q - hi) by sample and e^(p0 - hi) by output.
  bool linear = false;
  double hi = 0.0;
  const double* ep = nullptr;
  const double* eq = nullptr;
  const double* e0 = nullptr;
};

// lo and hi of the exponents the outputs [t0, t0 + n) read, d_end = min(last, T - 1 - t0):
// p0 at the outputs, q from t0 + a and p from t0 + a + 1 (p at t0 + a enters via p0).
void until_range(const UntilRow& row, int64_t t0, int64_t n, int64_t d_end, double& lo,
                 double& hi) {
  const int64_t base = t0 + row.a;
  const int64_t uend = std::min(t0 + n - 1 + d_end, row.length - 1);
  double l0 = 0.0, h0 = 0.0, l1 = 0.0, h1 = 0.0;
  min_max(row.p0 + t0, n, lo, hi);
  min_max(row.q + base, uend - base + 1, l0, h0);
  lo = std::min(lo, l0);
  hi = std::max(hi, h0);
  if (uend > base) {
    min_max(row.p + base + 1, uend - base, l1, h1);
    lo = std::min(lo, l1);
    hi = std::max(hi, h1);
  }
}

// The scaled terms of tile [t0, t0 + n) (ep, eq indexed by sample - (t0 + a), e0 by
// output - t0): views into the row's arrays, or computed into the tile buffers. False
// when the tile needs the log-domain path.
struct TileTerms {
  const double* ep;
  const double* eq;
  const double* e0;
  double hi;
};
bool until_tile_terms(const UntilRow& row, int64_t t0, int64_t n, int64_t d_end,
                      bool log_domain_only, double* ep_buf, double* eq_buf, double* e0_buf,
                      TileTerms& terms) {
  const int64_t base = t0 + row.a;
  if (row.linear) {
    terms = {row.ep + base, row.eq + base, row.e0 + t0, row.hi};
    return true;
  }
  if (log_domain_only) return false;
  double lo = 0.0, hi = 0.0;
  until_range(row, t0, n, d_end, lo, hi);
  if (!(hi - lo <= kLinearRange)) return false;
  const int64_t uend = std::min(t0 + n - 1 + d_end, row.length - 1);
  exp_shifted(row.q + base, hi, eq_buf, uend - base + 1);
  exp_shifted(row.p + base + 1, hi, ep_buf + 1, uend - base);
  exp_shifted(row.p0 + t0, hi, e0_buf, n);
  terms = {ep_buf, eq_buf, e0_buf, hi};
  return true;
}

// The forward recursion of a fast tile with `nd` offsets; outputs t0 + j with
// t0 + j + a + off <= T - 1 (j < live(off) = min(n, valid - t0 - off)) still have offset
// off. With `a_buf`, also stores every A(t,d) at [(d - a) * n + t - t0].
STLGAME_MULTIVERSION
void linear_tile_forward(const double* __restrict ep, const double* __restrict eq,
                         const double* __restrict e0, int64_t n, int64_t nd, int64_t live0,
                         double* __restrict phi_sum, double* __restrict z,
                         double* __restrict a_buf) {
  for (int64_t j = 0; j < n; ++j) {
    phi_sum[j] = e0[j];
    const double A = eq[j] + phi_sum[j];
    if (a_buf) a_buf[j] = A;
    z[j] = 1.0 / A;
  }
  for (int64_t off = 1; off < nd; ++off) {
    const int64_t live = std::min(n, live0 - off);
    const double* __restrict epo = ep + off;
    const double* __restrict eqo = eq + off;
    if (a_buf) {
      double* __restrict ao = a_buf + off * n;
      for (int64_t j = 0; j < live; ++j) {
        phi_sum[j] += epo[j];
        const double A = eqo[j] + phi_sum[j];
        ao[j] = A;
        z[j] += 1.0 / A;
      }
    } else {
      for (int64_t j = 0; j < live; ++j) {
        phi_sum[j] += epo[j];
        z[j] += 1.0 / (eqo[j] + phi_sum[j]);
      }
    }
  }
}

// The reverse pass of a fast tile, from the A(t,d) and z of linear_tile_forward:
// accumulates into gq, gp (indexed by sample - (t0 + a)) and gh (by output - t0).
STLGAME_MULTIVERSION
void linear_tile_backward(const double* __restrict ep, const double* __restrict eq,
                          const double* __restrict e0, const double* __restrict a_buf,
                          const double* __restrict inv_z, const double* __restrict g, int64_t n,
                          int64_t nd, int64_t live0, double* __restrict h, double* __restrict gp,
                          double* __restrict gq, double* __restrict gh) {
  for (int64_t j = 0; j < n; ++j) h[j] = 0.0;
  for (int64_t off = nd - 1; off >= 0; --off) {
    const int64_t live = std::min(n, live0 - off);
    const double* __restrict ao = a_buf + off * n;
    const double* __restrict eqo = eq + off;
    const double* __restrict epo = ep + off;
    double* __restrict gqo = gq + off;
    double* __restrict gpo = gp + off;
    for (int64_t j = 0; j < live; ++j) {
      const double inv = 1.0 / ao[j];
      const double wd = inv * inv_z[j];  // the outer soft-max weight, <= 1
      gqo[j] += g[j] * wd * (eqo[j] * inv);
      h[j] += wd * inv;
      if (off > 0) gpo[j] += g[j] * epo[j] * h[j];
    }
  }
  for (int64_t j = 0; j < n; ++j) gh[j] += g[j] * e0[j] * h[j];
}

// Log-domain forward for one output t; fills la[d - a] = log A(t,d) when given.
double log_until_forward(const UntilRow& row, int64_t t, double* la) {
  const int64_t a = row.a;
  const int64_t dmax = std::min(row.last, row.length - 1 - t);
  double lphi = row.p0[t];
  double lA = log_add(row.q[t + a], lphi);
  if (la) la[0] = lA;
  LogSum z;
  z.add(-lA);
  for (int64_t d = a + 1; d <= dmax; ++d) {
    const int64_t u = t + d;
    lphi = log_add(lphi, row.p[u]);
    lA = log_add(row.q[u], lphi);
    if (la) la[d - a] = lA;
    z.add(-lA);
  }
  return z.value();
}

int64_t until_tile(int64_t a, int64_t last) {
  return std::clamp<int64_t>(kUntilTileBuffer / (last - a + 1), 1, kUntilTile);
}

// Scratch slots 0-5 hold the row; the callers use 6 and up.
template <typename scalar_t>
UntilRow load_until_row(const scalar_t* phi, const scalar_t* psi, const scalar_t* head,
                        int64_t length, int64_t a, int64_t last, double k, bool log_domain_only,
                        Scratch& scratch) {
  const int64_t valid = length - a;
  double* p = scratch.d(0, length);
  double* q = scratch.d(1, length);
  double* p0 = scratch.d(2, valid);
  for (int64_t u = 0; u < length; ++u) {
    p[u] = -k * static_cast<double>(phi[u]);
    q[u] = -k * static_cast<double>(psi[u]);
  }
  for (int64_t t = 0; t < valid; ++t) p0[t] = -k * static_cast<double>(head[t]);
  UntilRow row{p, q, p0, length, a, last};
  if (log_domain_only) return row;
  double lo = 0.0, hi = 0.0;
  until_range(row, 0, valid, last, lo, hi);
  if (hi - lo <= kLinearRange) {
    // One reference for the whole row: each exponential computed once, not once per tile.
    double* ep = scratch.d(3, length);
    double* eq = scratch.d(4, length);
    double* e0 = scratch.d(5, valid);
    exp_shifted(q + a, hi, eq + a, length - a);
    exp_shifted(p + a + 1, hi, ep + a + 1, length - a - 1);
    exp_shifted(p0, hi, e0, valid);
    row.linear = true;
    row.hi = hi;
    row.ep = ep;
    row.eq = eq;
    row.e0 = e0;
  }
  return row;
}

template <typename scalar_t>
void lse_until_forward_row(const scalar_t* phi, const scalar_t* psi, const scalar_t* head,
                           int64_t length, int64_t a, int64_t last, double k, double empty,
                           bool log_domain_only, scalar_t* out, double* L, Scratch& scratch) {
  const UntilRow row = load_until_row(phi, psi, head, length, a, last, k, log_domain_only, scratch);
  const int64_t valid = length - a;
  const int64_t tile = until_tile(a, last);
  const int64_t span = tile + last - a + 1;
  double* ep_buf = scratch.d(6, span);
  double* eq_buf = scratch.d(7, span);
  double* e0_buf = scratch.d(8, tile);
  double* phi_sum = scratch.d(9, tile);
  double* z = scratch.d(10, tile);
  for (int64_t t0 = 0; t0 < valid; t0 += tile) {
    const int64_t n = std::min(tile, valid - t0);
    const int64_t d_end = std::min(last, length - 1 - t0);
    TileTerms terms{};
    if (until_tile_terms(row, t0, n, d_end, log_domain_only, ep_buf, eq_buf, e0_buf, terms)) {
      linear_tile_forward(terms.ep, terms.eq, terms.e0, n, d_end - a + 1, valid - t0, phi_sum, z,
                          nullptr);
      log_shifted(z, -terms.hi, L + t0, n);  // z >= 1 / 2: positive and normal
    } else {
      for (int64_t t = t0; t < t0 + n; ++t) L[t] = log_until_forward(row, t, nullptr);
    }
  }
  const double inv_k = 1.0 / k;
  for (int64_t t = 0; t < valid; ++t) out[t] = static_cast<scalar_t>(L[t] * inv_k);
  for (int64_t t = valid; t < length; ++t) out[t] = static_cast<scalar_t>(empty);
}

// Accumulates into gp, gq (indexed by sample, [T]) and gh (indexed by output, [T - a]).
template <typename scalar_t>
void lse_until_backward_row(const scalar_t* phi, const scalar_t* psi, const scalar_t* head,
                            const scalar_t* g, int64_t length, int64_t a, int64_t last, double k,
                            bool log_domain_only, double* gp, double* gq, double* gh,
                            Scratch& scratch) {
  const UntilRow row = load_until_row(phi, psi, head, length, a, last, k, log_domain_only, scratch);
  const int64_t valid = length - a;
  const int64_t tile = until_tile(a, last);
  const int64_t nd_max = last - a + 1;
  const int64_t span = tile + nd_max;
  double* ep_buf = scratch.d(6, span);
  double* eq_buf = scratch.d(7, span);
  double* e0_buf = scratch.d(8, tile);
  double* phi_sum = scratch.d(9, tile);
  // Slot 10 holds, per tile: z, 1/z, h, g, then the A(t,d) buffer (fast path) or the
  // log A(t,d) buffer of one output (log-domain path).
  double* z = scratch.d(10, 4 * tile + std::max(tile * nd_max, nd_max));
  double* inv_z = z + tile;
  double* h = inv_z + tile;
  double* gt = h + tile;
  double* a_buf = gt + tile;
  for (int64_t t0 = 0; t0 < valid; t0 += tile) {
    const int64_t n = std::min(tile, valid - t0);
    const int64_t d_end = std::min(last, length - 1 - t0);
    const int64_t nd = d_end - a + 1;
    TileTerms terms{};
    if (until_tile_terms(row, t0, n, d_end, log_domain_only, ep_buf, eq_buf, e0_buf, terms)) {
      linear_tile_forward(terms.ep, terms.eq, terms.e0, n, nd, valid - t0, phi_sum, z, a_buf);
      for (int64_t j = 0; j < n; ++j) {
        inv_z[j] = 1.0 / z[j];
        gt[j] = static_cast<double>(g[t0 + j]);
      }
      linear_tile_backward(terms.ep, terms.eq, terms.e0, a_buf, inv_z, gt, n, nd, valid - t0, h,
                           gp + t0 + a, gq + t0 + a, gh + t0);
    } else {
      double* la = a_buf;
      for (int64_t t = t0; t < t0 + n; ++t) {
        const double lz = log_until_forward(row, t, la);
        const double gv = static_cast<double>(g[t]);
        const int64_t dmax = std::min(last, length - 1 - t);
        LogSum hs;  // log H(t, d0) for the current d0
        for (int64_t d = dmax; d >= a; --d) {
          const int64_t u = t + d;
          const double lad = la[d - a];
          // Both exponents are <= 0: e^q <= A, and w_d <= 1, e^p(u) <= A(t,d) for d >= u - t.
          gq[u] += gv * std::exp(row.q[u] - 2.0 * lad - lz);
          hs.add(-2.0 * lad - lz);
          if (d > a) {
            gp[u] += gv * std::exp(row.p[u] + hs.m) * hs.s;
          } else {
            gh[t] += gv * std::exp(row.p0[t] + hs.m) * hs.s;
          }
        }
      }
    }
  }
}

class UntilFunction : public torch::autograd::Function<UntilFunction> {
 public:
  static Tensor forward(AutogradContext* ctx, const Tensor& phi_in, const Tensor& psi_in,
                        const Tensor& head_in, int64_t a, int64_t last, TemporalSemantics sem,
                        bool log_domain_only) {
    const Tensor phi = phi_in.contiguous(), psi = psi_in.contiguous();
    const Tensor head = head_in.contiguous();
    const int64_t batch = phi.size(0), length = phi.size(1);
    Tensor out = at::empty_like(phi);
    ctx->saved_data["a"] = a;
    ctx->saved_data["last"] = last;
    ctx->saved_data["hard"] = sem.hard;
    ctx->saved_data["k"] = sem.temperature;
    ctx->saved_data["log_only"] = log_domain_only;
    // With a = 0 the caller passes phi itself as phi_head: then the backward folds the head
    // gradient into phi's, sparing a full-size tensor and the engine's add of the two.
    ctx->saved_data["head_is_phi"] = head_in.is_same(phi_in);
    if (sem.hard) {
      Tensor src = at::empty({batch, length}, phi.options().dtype(at::kInt));
      AT_DISPATCH_FLOATING_TYPES(phi.scalar_type(), "stl_hard_until", [&] {
        const scalar_t* pphi = phi.data_ptr<scalar_t>();
        const scalar_t* ppsi = psi.data_ptr<scalar_t>();
        const scalar_t* phead = head.data_ptr<scalar_t>();
        scalar_t* po = out.data_ptr<scalar_t>();
        Index* ps = src.data_ptr<Index>();
        const auto empty = static_cast<scalar_t>(-sem.big);
        for_each_row_range(batch, length, [&](int64_t begin, int64_t end) {
          Scratch scratch;
          for (int64_t r = begin; r < end; ++r) {
            const int64_t o = r * length;
            hard_until_row(pphi + o, ppsi + o, phead + o, length, a, last, empty, po + o, ps + o,
                           scratch);
          }
        });
      });
      ctx->save_for_backward({src});
    } else {
      AT_DISPATCH_FLOATING_TYPES(phi.scalar_type(), "stl_lse_until", [&] {
        const scalar_t* pphi = phi.data_ptr<scalar_t>();
        const scalar_t* ppsi = psi.data_ptr<scalar_t>();
        const scalar_t* phead = head.data_ptr<scalar_t>();
        scalar_t* po = out.data_ptr<scalar_t>();
        for_each_row_range(batch, length, [&](int64_t begin, int64_t end) {
          Scratch scratch;
          std::vector<double> L(length);  // only the output is kept: backward recomputes
          for (int64_t r = begin; r < end; ++r) {
            const int64_t o = r * length;
            lse_until_forward_row(pphi + o, ppsi + o, phead + o, length, a, last, sem.temperature,
                                  -sem.big, log_domain_only, po + o, L.data(), scratch);
          }
        });
      });
      ctx->save_for_backward({phi, psi, head});
    }
    return out;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grad_outputs) {
    check_not_double_backward();
    const variable_list saved = ctx->get_saved_variables();
    const Tensor g = grad_outputs[0].contiguous();
    const int64_t batch = g.size(0), length = g.size(1);
    const int64_t a = ctx->saved_data["a"].toInt();
    const int64_t last = ctx->saved_data["last"].toInt();
    const bool head_is_phi = ctx->saved_data["head_is_phi"].toBool();
    const bool hard = ctx->saved_data["hard"].toBool();
    // Hard scatters into zeros; LSE writes every element.
    Tensor gphi = hard ? at::zeros_like(g) : at::empty_like(g);
    Tensor gpsi = hard ? at::zeros_like(g) : at::empty_like(g);
    Tensor ghead;
    if (!head_is_phi) ghead = at::zeros_like(g);
    if (hard) {
      const Tensor& src = saved[0];
      AT_DISPATCH_FLOATING_TYPES(g.scalar_type(), "stl_hard_until_backward", [&] {
        const scalar_t* pg = g.data_ptr<scalar_t>();
        const Index* ps = src.data_ptr<Index>();
        scalar_t* out[3] = {gphi.data_ptr<scalar_t>(), gpsi.data_ptr<scalar_t>(),
                            head_is_phi ? gphi.data_ptr<scalar_t>() : ghead.data_ptr<scalar_t>()};
        for_each_row_range(batch, length, [&](int64_t begin, int64_t end) {
          for (int64_t r = begin; r < end; ++r) {
            const int64_t o = r * length;
            // A source s names input s / length (phi, psi, head) at step s % length.
            scatter_source_runs(ps + o, pg + o, length, [&](Index s, double sum) {
              out[s / length][o + s % length] += static_cast<scalar_t>(sum);
            });
          }
        });
      });
    } else {
      const Tensor &phi = saved[0], &psi = saved[1], &head = saved[2];
      const double k = ctx->saved_data["k"].toDouble();
      const bool log_only = ctx->saved_data["log_only"].toBool();
      AT_DISPATCH_FLOATING_TYPES(g.scalar_type(), "stl_lse_until_backward", [&] {
        const scalar_t* pphi = phi.data_ptr<scalar_t>();
        const scalar_t* ppsi = psi.data_ptr<scalar_t>();
        const scalar_t* phead = head.data_ptr<scalar_t>();
        const scalar_t* pg = g.data_ptr<scalar_t>();
        scalar_t* gphi_p = gphi.data_ptr<scalar_t>();
        scalar_t* gpsi_p = gpsi.data_ptr<scalar_t>();
        scalar_t* ghead_p = head_is_phi ? nullptr : ghead.data_ptr<scalar_t>();
        const int64_t valid = length - a;
        for_each_row_range(batch, length, [&](int64_t begin, int64_t end) {
          Scratch scratch;
          std::vector<double> gp(length), gq(length), gh(valid);  // double accumulators
          for (int64_t r = begin; r < end; ++r) {
            const int64_t o = r * length;
            std::fill(gp.begin(), gp.end(), 0.0);
            std::fill(gq.begin(), gq.end(), 0.0);
            std::fill(gh.begin(), gh.end(), 0.0);
            lse_until_backward_row(pphi + o, ppsi + o, phead + o, pg + o, length, a, last, k,
                                   log_only, gp.data(), gq.data(), gh.data(), scratch);
            if (head_is_phi) {
              for (int64_t t = 0; t < valid; ++t) gp[t] += gh[t];
            } else {
              for (int64_t t = 0; t < valid; ++t) ghead_p[o + t] = static_cast<scalar_t>(gh[t]);
            }
            for (int64_t u = 0; u < length; ++u) {
              gphi_p[o + u] = static_cast<scalar_t>(gp[u]);
              gpsi_p[o + u] = static_cast<scalar_t>(gq[u]);
            }
          }
        });
      });
    }
    return {gphi, gpsi, ghead, Tensor(), Tensor(), Tensor(), Tensor()};
  }
};

// =====================================================================================
// Clamp to the sentinel, and sentinel to infinity: elementwise maps between +-inf and the
// sentinel +-big that stands in for it inside the kernels. to_inf false: clamp x to
// [-big, big]; the gradient passes where x was inside, and not at NaN, as in at::clamp.
// to_inf true: |x| >= big / 2 becomes +-inf; the gradient passes where x was mapped to
// itself, and at NaN, as in the fallback's where().
class SentinelMapFunction : public torch::autograd::Function<SentinelMapFunction> {
 public:
  static Tensor forward(AutogradContext* ctx, const Tensor& input, double big, bool to_inf) {
    const Tensor x = input.contiguous();
    Tensor out = at::empty_like(x);
    AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "stl_sentinel_map", [&] {
      const scalar_t* px = x.data_ptr<scalar_t>();
      scalar_t* po = out.data_ptr<scalar_t>();
      const auto hi = static_cast<scalar_t>(to_inf ? 0.5 * big : big);
      const auto inf = std::numeric_limits<scalar_t>::infinity();
      const scalar_t top = to_inf ? inf : hi;
      at::parallel_for(0, x.numel(), int64_t{1} << 15, [&](int64_t begin, int64_t end) {
        for (int64_t i = begin; i < end; ++i) {
          const scalar_t v = px[i];
          po[i] = v >= hi ? top : (v <= -hi ? -top : v);  // NaN stays NaN
        }
      });
    });
    ctx->saved_data["big"] = big;
    ctx->saved_data["to_inf"] = to_inf;
    ctx->save_for_backward({x});
    return out;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grad_outputs) {
    check_not_double_backward();
    const Tensor x = ctx->get_saved_variables()[0];
    const Tensor g = grad_outputs[0].contiguous();
    const double big = ctx->saved_data["big"].toDouble();
    const bool to_inf = ctx->saved_data["to_inf"].toBool();
    Tensor gx = at::empty_like(g);
    AT_DISPATCH_FLOATING_TYPES(g.scalar_type(), "stl_sentinel_map_backward", [&] {
      const scalar_t* px = x.data_ptr<scalar_t>();
      const scalar_t* pg = g.data_ptr<scalar_t>();
      scalar_t* po = gx.data_ptr<scalar_t>();
      const auto hi = static_cast<scalar_t>(to_inf ? 0.5 * big : big);
      at::parallel_for(0, g.numel(), int64_t{1} << 15, [&](int64_t begin, int64_t end) {
        for (int64_t i = begin; i < end; ++i) {
          const scalar_t v = px[i];
          const bool passes = to_inf ? !(v >= hi || v <= -hi) : (v >= -hi && v <= hi);
          po[i] = passes ? pg[i] : scalar_t(0);
        }
      });
    });
    return {gx, Tensor(), Tensor()};
  }
};

// Whether every element v of x has -bound < v < bound (inclusive: <=); false on NaN.
bool all_within(const at::Tensor& x, double bound, bool inclusive) {
  bool ok = true;
  AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "stl_all_within", [&] {
    const scalar_t* p = x.data_ptr<scalar_t>();
    const auto b = static_cast<scalar_t>(bound);
    const int64_t n = x.numel();
    constexpr int64_t kChunk = 4096;  // exit early, but keep the inner loop branch-free
    for (int64_t i0 = 0; i0 < n && ok; i0 += kChunk) {
      const int64_t i1 = std::min(n, i0 + kChunk);
      bool chunk_ok = true;
      for (int64_t i = i0; i < i1; ++i) {
        chunk_ok &= inclusive ? (p[i] >= -b && p[i] <= b) : (p[i] > -b && p[i] < b);
      }
      ok = chunk_ok;
    }
  });
  return ok;
}

}  // namespace

// Both are the identity on the common inputs (finite margins, traces without infinities):
// one read-only pass to find out spares the op's output and its backward pass.
at::Tensor clamp_to_sentinel(const at::Tensor& x, double big) {
  if (x.is_contiguous() && all_within(x, big, /*inclusive=*/true)) return x;
  return SentinelMapFunction::apply(x, big, /*to_inf=*/false);
}

at::Tensor sentinel_to_inf(const at::Tensor& x, double big) {
  if (x.is_contiguous() && all_within(x, 0.5 * big, /*inclusive=*/false)) return x;
  return SentinelMapFunction::apply(x, big, /*to_inf=*/true);
}

bool available(const at::Tensor& x) {
  return !tensor_op_fallback_forced() && x.defined() && x.device().is_cpu() &&
         x.layout() == at::kStrided && x.dim() == 2 &&
         (x.scalar_type() == at::kFloat || x.scalar_type() == at::kDouble);
}

at::Tensor window(const at::Tensor& x, int64_t a, int64_t last, bool take_max,
                  const TemporalSemantics& semantics) {
  TORCH_CHECK(a >= 0 && last >= a, "stl window: need 0 <= a <= last, got ", a, ", ", last);
  const int64_t length = x.size(1);
  TORCH_CHECK(length <= kMaxLength, "stl window: traces longer than ", kMaxLength,
              " samples are not supported");
  if (a > length - 1) {
    return at::full_like(x, take_max ? -semantics.big : semantics.big,
                         at::MemoryFormat::Contiguous);
  }
  last = std::min(last, length - 1);
  if (a == 0 && last == 0) return x;  // a window of one sample is the identity
  return WindowFunction::apply(x, a, last, take_max, semantics, t_log_domain_only);
}

at::Tensor until(const at::Tensor& phi, const at::Tensor& psi, const at::Tensor& phi_head,
                 int64_t a, int64_t last, const TemporalSemantics& semantics) {
  TORCH_CHECK(a >= 0 && last >= a, "stl until: need 0 <= a <= last, got ", a, ", ", last);
  TORCH_CHECK(phi.sizes() == psi.sizes() && phi.sizes() == phi_head.sizes(),
              "stl until: phi, psi and phi_head must have one shape");
  const int64_t length = phi.size(1);
  TORCH_CHECK(length <= kMaxLength, "stl until: traces longer than ", kMaxLength,
              " samples are not supported");
  if (a > length - 1) {
    return at::full_like(phi, -semantics.big, at::MemoryFormat::Contiguous);
  }
  last = std::min(last, length - 1);
  return UntilFunction::apply(phi, psi, phi_head, a, last, semantics, t_log_domain_only);
}

ScopedLogDomainOnly::ScopedLogDomainOnly() : previous_(t_log_domain_only) {
  t_log_domain_only = true;
}
ScopedLogDomainOnly::~ScopedLogDomainOnly() { t_log_domain_only = previous_; }

}  // namespace stlgame::stl::kernels
