// CPU kernels for windowed max/min and until, each wrapped in a torch autograd Function
// with a hand-written backward (see temporal_kernels.h for the contract).
//
// Layout: every op works row by row on contiguous [B, T] data, rows in parallel. All LSE
// arithmetic is in double, also for float tensors, because the fast paths below trade
// exp/log calls for a wider exponent range.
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
// scan, which is exact for any finite inputs but costs an exp per step.
#include "stlgame/stl/temporal_kernels.h"

#include <ATen/ATen.h>
#include <ATen/Dispatch.h>
#include <ATen/Parallel.h>
#include <torch/csrc/autograd/custom_function.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace stlgame::stl::kernels {
namespace {

using at::Tensor;
using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

thread_local bool t_force_fallback = false;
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

// Sample indices for the hard paths' gradient routing; int32 halves their memory traffic.
// Until encodes three inputs in one index, hence the limit on T (checked on entry).
using Index = int32_t;
constexpr int64_t kMaxLength = (int64_t{1} << 29);

// Per-thread scratch, grown once and reused for every row of a task.
struct Scratch {
  std::vector<double> v[8];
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
    for (int64_t i = 1; i < s1 - s0; ++i) {
      const int64_t p = s0 + i, q = s1 - 1 - i;
      const double yp = y[p], yq = y[q];
      if (better<kMax>(yp, bp)) {
        bp = yp;
        ip = static_cast<Index>(p);
      }
      if (better<kMax>(yq, bs)) {
        bs = yq;
        is = static_cast<Index>(q);
      }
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
      if (e >= s1 && better<kMax>(pv[e], sv[t])) {
        out[t] = static_cast<scalar_t>(pv[e]);
        idx[t] = static_cast<Index>(a + pi[e]);
      } else {
        out[t] = static_cast<scalar_t>(sv[t]);
        idx[t] = static_cast<Index>(a + si[t]);
      }
    }
  }
  for (int64_t t = valid; t < length; ++t) {
    out[t] = empty;
    idx[t] = -1;
  }
}

// =====================================================================================
// LSE windows. y = sk * x[a ..] with sk = +k (max) or -k (min), so both are a
// log-sum-exp of y: L(t) = log sum_{s in window t} e^y(s), out = L / sk. The backward
// recomputes the forward scan from x rather than saving it: an exp per sample is cheaper
// than writing and re-reading [B, T] doubles, which at T = 2048 no longer fit in cache.

struct LseRow {
  const double* y = nullptr;  // [valid]
  const double* v = nullptr;  // linear path: the window sums of e; log path: L(t)
  double hi = 0.0;
  bool linear = false;
};

// Within each block [s0, s0 + w) of e[0 .. n): pre[s] = e[s0] + .. + e[s] and
// suf[s] = e[s] + .. + e[min(s0 + w, n) - 1]. A running sum is a chain of dependent adds
// (4 cycles each), so the full blocks are scanned side by side, offset by offset: their
// chains are independent and overlap.
void block_scans(const double* e, int64_t n, int64_t w, double* pre, double* suf) {
  const int64_t full = n / w;
  for (int64_t o = 0; o < full * w; o += w) {
    pre[o] = e[o];
    suf[o + w - 1] = e[o + w - 1];
  }
  for (int64_t i = 1; i < w; ++i) {
    for (int64_t o = 0; o < full * w; o += w) {
      pre[o + i] = pre[o + i - 1] + e[o + i];
      suf[o + w - 1 - i] = suf[o + w - i] + e[o + w - 1 - i];
    }
  }
  const int64_t s0 = full * w;  // the last, partial block
  if (s0 < n) {
    pre[s0] = e[s0];
    for (int64_t s = s0 + 1; s < n; ++s) pre[s] = pre[s - 1] + e[s];
    suf[n - 1] = e[n - 1];
    for (int64_t s = n - 2; s >= s0; --s) suf[s] = suf[s + 1] + e[s];
  }
}

// v[t] = sum of e over the window [t, min(t + w - 1, valid - 1)]: the suffix of t's block
// plus, unless t starts a block or the cut window ends in it, a prefix of the next one.
void block_window_sums(const double* e, int64_t valid, int64_t w, double* v, Scratch& scratch) {
  double* pre = scratch.d(3, valid);
  double* suf = scratch.d(4, valid);
  block_scans(e, valid, w, pre, suf);
  for (int64_t s0 = 0; s0 < valid; s0 += w) {
    const int64_t s1 = std::min(s0 + w, valid);
    for (int64_t t = s0; t < s1; ++t) {
      const int64_t end = std::min(t + w - 1, valid - 1);
      v[t] = end >= s1 ? suf[t] + pre[end] : suf[t];
    }
  }
}

// The forward scan of one row into scratch slots 0 and 2 (3-6 are temporaries); on the
// linear path also e[s] = exp(y(s) - hi), all in [e^-300, 1].
template <typename scalar_t>
LseRow lse_window_scan(const scalar_t* x, int64_t length, int64_t a, int64_t w, double sk,
                       bool log_domain_only, double* e, Scratch& scratch) {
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
  row.linear = !log_domain_only && hi - lo <= kLinearRange;
  if (row.linear) {
    for (int64_t s = 0; s < valid; ++s) e[s] = std::exp(y[s] - hi);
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

// Returns whether the row took the linear path, leaving e for the backward.
template <typename scalar_t>
bool lse_window_forward_row(const scalar_t* x, int64_t length, int64_t a, int64_t w, double sk,
                            double empty, bool log_domain_only, scalar_t* out, double* e,
                            Scratch& scratch) {
  const int64_t valid = length - a;
  w = std::min(w, valid);
  const LseRow row = lse_window_scan(x, length, a, w, sk, log_domain_only, e, scratch);
  const double inv_sk = 1.0 / sk;
  if (row.linear) {
    for (int64_t t = 0; t < valid; ++t) {
      out[t] = static_cast<scalar_t>((row.hi + std::log(row.v[t])) * inv_sk);
    }
  } else {
    for (int64_t t = 0; t < valid; ++t) out[t] = static_cast<scalar_t>(row.v[t] * inv_sk);
  }
  for (int64_t t = valid; t < length; ++t) out[t] = static_cast<scalar_t>(empty);
  return row.linear;
}

// gx[a + s] = sum over t in [max(0, s - w + 1), s] of g(t) exp(y(s) - L(t)): the windows
// holding s start in [s - w + 1, s], a suffix of the previous block and a prefix of this
// one, or only this block's prefix when s - w + 1 <= s0. Every exponent is <= 0 (L(t) is
// a log-sum-exp over a set holding y(s)), so no term overflows.
// `e` is what the forward left for a linear row (the sums are cheap to redo; the exps not).
template <typename scalar_t>
void lse_window_backward_row(const scalar_t* x, const double* e, bool linear, const scalar_t* g,
                             int64_t length, int64_t a, int64_t w, double sk, scalar_t* gx,
                             Scratch& scratch) {
  const int64_t valid = length - a;
  w = std::min(w, valid);
  for (int64_t u = 0; u < a; ++u) gx[u] = scalar_t(0);
  if (linear) {
    // exp(y(s) - L(t)) = e[s] / sum(t): e[s] >= e^-300 and sum(t) >= e^-300.
    double* sums = scratch.d(2, valid);
    block_window_sums(e, valid, w, sums, scratch);
    double* c = scratch.d(3, valid);
    double* pre = scratch.d(4, valid);
    double* suf = scratch.d(5, valid);
    for (int64_t t = 0; t < valid; ++t) c[t] = static_cast<double>(g[t]) / sums[t];
    block_scans(c, valid, w, pre, suf);
    for (int64_t s0 = 0; s0 < valid; s0 += w) {
      const int64_t s1 = std::min(s0 + w, valid);
      for (int64_t s = s0; s < s1; ++s) {
        const int64_t first = std::max<int64_t>(0, s - w + 1);
        const double sum = first >= s0 ? pre[s] : suf[first] + pre[s];
        gx[a + s] = static_cast<scalar_t>(e[s] * sum);
      }
    }
  } else {
    // Signed sums of g(t) exp(ref - L(t)), ref the running min of L, rescaled when it falls:
    // each term stays <= |g|, and exp(y(s) - ref) <= 1.
    const LseRow row = lse_window_scan(x, length, a, w, sk, /*log_domain_only=*/true, nullptr,
                                       scratch);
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
      // exp(y - row max) per sample, saved: the one costly part of the scan to redo.
      Tensor e = at::empty({batch, length}, x.options().dtype(at::kDouble));
      Tensor linear = at::empty({batch}, x.options().dtype(at::kBool));
      const double sk = take_max ? sem.temperature : -sem.temperature;
      const double empty = take_max ? -sem.big : sem.big;
      AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "stl_lse_window", [&] {
        const scalar_t* px = x.data_ptr<scalar_t>();
        scalar_t* po = out.data_ptr<scalar_t>();
        double* pe = e.data_ptr<double>();
        bool* pl = linear.data_ptr<bool>();
        for_each_row_range(batch, length, [&](int64_t begin, int64_t end) {
          Scratch scratch;
          for (int64_t row = begin; row < end; ++row) {
            const int64_t o = row * length;
            pl[row] = lse_window_forward_row(px + o, length, a, w, sk, empty, log_domain_only,
                                             po + o, pe + o, scratch);
          }
        });
      });
      ctx->save_for_backward({x, e, linear});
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
          for (int64_t o = begin * length; o < end * length; ++o) {
            if (pi[o] >= 0) px[(o / length) * length + pi[o]] += pg[o];
          }
        });
      });
    } else {
      const Tensor &x = saved[0], &e = saved[1], &linear = saved[2];
      const double sk = ctx->saved_data["sk"].toDouble();
      gx = at::empty_like(g);
      AT_DISPATCH_FLOATING_TYPES(g.scalar_type(), "stl_lse_window_backward", [&] {
        const scalar_t* pxv = x.data_ptr<scalar_t>();
        const double* pe = e.data_ptr<double>();
        const bool* pl = linear.data_ptr<bool>();
        const scalar_t* pg = g.data_ptr<scalar_t>();
        scalar_t* px = gx.data_ptr<scalar_t>();
        for_each_row_range(batch, length, [&](int64_t begin, int64_t end) {
          Scratch scratch;
          for (int64_t row = begin; row < end; ++row) {
            const int64_t o = row * length;
            lse_window_backward_row(pxv + o, pe + o, pl[row], pg + o, length, a, w, sk, px + o,
                                    scratch);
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
void hard_until_row(const scalar_t* phi, const scalar_t* psi, const scalar_t* head,
                    int64_t length, int64_t a, int64_t last, scalar_t empty, scalar_t* out,
                    Index* src, Scratch& scratch) {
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
// Outputs go in tiles that share one reference exponent (the tile's max) on the fast
// path; offsets run in the outer loop so that the inner loop over a tile's outputs is
// contiguous and vectorises.

struct UntilRow {
  const double* p;   // [T]
  const double* q;   // [T]
  const double* p0;  // [T - a]
  int64_t length, a, last;
};

// The tile of outputs [t0, t0 + n), with d_end = min(last, T - 1 - t0): its fast path
// applies when all exponents it reads are within kLinearRange of their max `hi`.
bool tile_is_linear(const UntilRow& row, int64_t t0, int64_t n, int64_t d_end, double& hi) {
  const int64_t base = t0 + row.a;
  const int64_t uend = std::min(t0 + n - 1 + d_end, row.length - 1);
  double h = -kInf, l = kInf;
  for (int64_t t = t0; t < t0 + n; ++t) {
    h = std::max(h, row.p0[t]);
    l = std::min(l, row.p0[t]);
  }
  for (int64_t u = base; u <= uend; ++u) {
    h = std::max(h, row.q[u]);
    l = std::min(l, row.q[u]);
  }
  for (int64_t u = base + 1; u <= uend; ++u) {
    h = std::max(h, row.p[u]);
    l = std::min(l, row.p[u]);
  }
  hi = h;
  return h - l <= kLinearRange;
}

// Fills ep, eq (indexed u - base) and e0 (indexed t - t0) relative to hi, then runs the
// forward recursion; with `a_buf` it also stores every A(t,d) at [(d - a) * n + t - t0].
void linear_tile_forward(const UntilRow& row, int64_t t0, int64_t n, int64_t nd, double hi,
                         double* __restrict ep, double* __restrict eq, double* __restrict e0,
                         double* __restrict phi_sum, double* __restrict z,
                         double* __restrict a_buf) {
  const int64_t base = t0 + row.a;
  const int64_t uend = std::min(t0 + n - 1 + row.a + nd - 1, row.length - 1);
  // ep[0] (p at t0 + a) is never read: that sample enters through p0 instead.
  eq[0] = std::exp(row.q[base] - hi);
  for (int64_t u = base + 1; u <= uend; ++u) {
    ep[u - base] = std::exp(row.p[u] - hi);
    eq[u - base] = std::exp(row.q[u] - hi);
  }
  for (int64_t j = 0; j < n; ++j) {
    e0[j] = std::exp(row.p0[t0 + j] - hi);
    phi_sum[j] = e0[j];
    const double A = eq[j] + phi_sum[j];
    if (a_buf) a_buf[j] = A;
    z[j] = 1.0 / A;
  }
  const int64_t valid = row.length - row.a;
  for (int64_t off = 1; off < nd; ++off) {
    // Outputs t0 + j with t0 + j + a + off <= T - 1 still have this offset.
    const int64_t live = std::min(n, valid - t0 - off);
    const double* __restrict epo = ep + off;
    const double* __restrict eqo = eq + off;
    double* __restrict ao = a_buf ? a_buf + off * n : nullptr;
    if (ao) {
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

template <typename scalar_t>
UntilRow load_until_row(const scalar_t* phi, const scalar_t* psi, const scalar_t* head,
                        int64_t length, int64_t a, int64_t last, double k, Scratch& scratch) {
  double* p = scratch.d(0, length);
  double* q = scratch.d(1, length);
  double* p0 = scratch.d(2, length - a);
  for (int64_t u = 0; u < length; ++u) {
    p[u] = -k * static_cast<double>(phi[u]);
    q[u] = -k * static_cast<double>(psi[u]);
  }
  for (int64_t t = 0; t < length - a; ++t) p0[t] = -k * static_cast<double>(head[t]);
  return UntilRow{p, q, p0, length, a, last};
}

template <typename scalar_t>
void lse_until_forward_row(const scalar_t* phi, const scalar_t* psi, const scalar_t* head,
                           int64_t length, int64_t a, int64_t last, double k, double empty,
                           bool log_domain_only, scalar_t* out, double* L, Scratch& scratch) {
  const UntilRow row = load_until_row(phi, psi, head, length, a, last, k, scratch);
  const int64_t valid = length - a;
  const int64_t tile = until_tile(a, last);
  const int64_t span = tile + last - a + 1;
  double* ep = scratch.d(3, span);
  double* eq = scratch.d(4, span);
  double* e0 = scratch.d(5, tile);
  double* phi_sum = scratch.d(6, tile);
  double* z = scratch.d(7, tile);
  for (int64_t t0 = 0; t0 < valid; t0 += tile) {
    const int64_t n = std::min(tile, valid - t0);
    const int64_t d_end = std::min(last, length - 1 - t0);
    double hi = 0.0;
    if (!log_domain_only && tile_is_linear(row, t0, n, d_end, hi)) {
      linear_tile_forward(row, t0, n, d_end - a + 1, hi, ep, eq, e0, phi_sum, z, nullptr);
      for (int64_t j = 0; j < n; ++j) L[t0 + j] = std::log(z[j]) - hi;
    } else {
      for (int64_t t = t0; t < t0 + n; ++t) L[t] = log_until_forward(row, t, nullptr);
    }
  }
  for (int64_t t = 0; t < valid; ++t) out[t] = static_cast<scalar_t>(L[t] / k);
  for (int64_t t = valid; t < length; ++t) {
    out[t] = static_cast<scalar_t>(empty);
    L[t] = 0.0;
  }
}

// Accumulates into gp, gq (indexed by sample, [T]) and gh (indexed by output, [T - a]).
template <typename scalar_t>
void lse_until_backward_row(const scalar_t* phi, const scalar_t* psi, const scalar_t* head,
                            const scalar_t* g, int64_t length, int64_t a, int64_t last,
                            double k, bool log_domain_only, double* __restrict gp,
                            double* __restrict gq, double* __restrict gh, Scratch& scratch) {
  const UntilRow row = load_until_row(phi, psi, head, length, a, last, k, scratch);
  const int64_t valid = length - a;
  const int64_t tile = until_tile(a, last);
  const int64_t nd_max = last - a + 1;
  const int64_t span = tile + nd_max;
  double* ep = scratch.d(3, span);
  double* eq = scratch.d(4, span);
  double* e0 = scratch.d(5, tile);
  double* phi_sum = scratch.d(6, tile);
  // Slot 7 holds, per tile: z, 1/z, h, g, then the A(t,d) buffer (fast path) or the
  // log A(t,d) buffer of one output (log-domain path).
  double* z = scratch.d(7, 4 * tile + std::max(tile * nd_max, nd_max));
  double* inv_z = z + tile;
  double* h = inv_z + tile;
  double* gt = h + tile;
  double* a_buf = gt + tile;
  for (int64_t t0 = 0; t0 < valid; t0 += tile) {
    const int64_t n = std::min(tile, valid - t0);
    const int64_t d_end = std::min(last, length - 1 - t0);
    const int64_t nd = d_end - a + 1;
    const int64_t base = t0 + a;
    double hi = 0.0;
    if (!log_domain_only && tile_is_linear(row, t0, n, d_end, hi)) {
      linear_tile_forward(row, t0, n, nd, hi, ep, eq, e0, phi_sum, z, a_buf);
      for (int64_t j = 0; j < n; ++j) {
        inv_z[j] = 1.0 / z[j];
        h[j] = 0.0;
        gt[j] = static_cast<double>(g[t0 + j]);
      }
      for (int64_t off = nd - 1; off >= 0; --off) {
        const int64_t live = std::min(n, valid - t0 - off);
        const double* __restrict ao = a_buf + off * n;
        const double* __restrict eqo = eq + off;
        const double* __restrict epo = ep + off;
        double* __restrict gqo = gq + base + off;
        double* __restrict gpo = gp + base + off;
        if (off > 0) {
          for (int64_t j = 0; j < live; ++j) {
            const double inv = 1.0 / ao[j];
            const double wd = inv * inv_z[j];
            gqo[j] += gt[j] * wd * (eqo[j] * inv);
            h[j] += wd * inv;
            gpo[j] += gt[j] * epo[j] * h[j];
          }
        } else {
          for (int64_t j = 0; j < live; ++j) {
            const double inv = 1.0 / ao[j];
            const double wd = inv * inv_z[j];
            gqo[j] += gt[j] * wd * (eqo[j] * inv);
            h[j] += wd * inv;
            gh[t0 + j] += gt[j] * e0[j] * h[j];
          }
        }
      }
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
            hard_until_row(pphi + o, ppsi + o, phead + o, length, a, last, empty, po + o,
                           ps + o, scratch);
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
            lse_until_forward_row(pphi + o, ppsi + o, phead + o, length, a, last,
                                  sem.temperature, -sem.big, log_domain_only, po + o,
                                  L.data(), scratch);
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
    Tensor gphi = at::zeros_like(g), gpsi = at::zeros_like(g), ghead = at::zeros_like(g);
    if (ctx->saved_data["hard"].toBool()) {
      const Tensor& src = saved[0];
      AT_DISPATCH_FLOATING_TYPES(g.scalar_type(), "stl_hard_until_backward", [&] {
        const scalar_t* pg = g.data_ptr<scalar_t>();
        const Index* ps = src.data_ptr<Index>();
        scalar_t* out[3] = {gphi.data_ptr<scalar_t>(), gpsi.data_ptr<scalar_t>(),
                            ghead.data_ptr<scalar_t>()};
        for_each_row_range(batch, length, [&](int64_t begin, int64_t end) {
          for (int64_t r = begin; r < end; ++r) {
            const int64_t o = r * length;
            for (int64_t t = 0; t < length; ++t) {
              const int64_t s = ps[o + t];
              if (s >= 0) out[s / length][o + s % length] += pg[o + t];
            }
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
        scalar_t* ghead_p = ghead.data_ptr<scalar_t>();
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
            for (int64_t u = 0; u < length; ++u) {
              gphi_p[o + u] = static_cast<scalar_t>(gp[u]);
              gpsi_p[o + u] = static_cast<scalar_t>(gq[u]);
            }
            for (int64_t t = 0; t < valid; ++t) ghead_p[o + t] = static_cast<scalar_t>(gh[t]);
          }
        });
      });
    }
    return {gphi, gpsi, ghead, Tensor(), Tensor(), Tensor(), Tensor()};
  }
};

// =====================================================================================
// Sentinel to infinity.

class SentinelFunction : public torch::autograd::Function<SentinelFunction> {
 public:
  static Tensor forward(AutogradContext* ctx, const Tensor& input, double big) {
    const Tensor x = input.contiguous();
    Tensor out = at::empty_like(x);
    AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "stl_sentinel_to_inf", [&] {
      const scalar_t* px = x.data_ptr<scalar_t>();
      scalar_t* po = out.data_ptr<scalar_t>();
      const auto hi = static_cast<scalar_t>(0.5 * big);
      const auto inf = std::numeric_limits<scalar_t>::infinity();
      at::parallel_for(0, x.numel(), int64_t{1} << 15, [&](int64_t begin, int64_t end) {
        for (int64_t i = begin; i < end; ++i) {
          const scalar_t v = px[i];
          po[i] = v >= hi ? inf : (v <= -hi ? -inf : v);
        }
      });
    });
    ctx->saved_data["big"] = big;
    ctx->save_for_backward({x});
    return out;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grad_outputs) {
    check_not_double_backward();
    const Tensor x = ctx->get_saved_variables()[0];
    const Tensor g = grad_outputs[0].contiguous();
    const double big = ctx->saved_data["big"].toDouble();
    Tensor gx = at::empty_like(g);
    AT_DISPATCH_FLOATING_TYPES(g.scalar_type(), "stl_sentinel_to_inf_backward", [&] {
      const scalar_t* px = x.data_ptr<scalar_t>();
      const scalar_t* pg = g.data_ptr<scalar_t>();
      scalar_t* po = gx.data_ptr<scalar_t>();
      const auto hi = static_cast<scalar_t>(0.5 * big);
      at::parallel_for(0, g.numel(), int64_t{1} << 15, [&](int64_t begin, int64_t end) {
        for (int64_t i = begin; i < end; ++i) {
          po[i] = (px[i] < hi && px[i] > -hi) ? pg[i] : scalar_t(0);
        }
      });
    });
    return {gx, Tensor()};
  }
};

}  // namespace

at::Tensor sentinel_to_inf(const at::Tensor& x, double big) {
  return SentinelFunction::apply(x, big);
}

bool available(const at::Tensor& x) {
  return !t_force_fallback && x.defined() && x.device().is_cpu() &&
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

ScopedTensorOpFallback::ScopedTensorOpFallback() : previous_(t_force_fallback) {
  t_force_fallback = true;
}
ScopedTensorOpFallback::~ScopedTensorOpFallback() { t_force_fallback = previous_; }

ScopedLogDomainOnly::ScopedLogDomainOnly() : previous_(t_log_domain_only) {
  t_log_domain_only = true;
}
ScopedLogDomainOnly::~ScopedLogDomainOnly() { t_log_domain_only = previous_; }

}  // namespace stlgame::stl::kernels
