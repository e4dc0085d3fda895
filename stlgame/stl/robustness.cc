// Robustness evaluation: a recursive walk over the formula tree that turns every node
// into a [B, T] robustness trace with a handful of batched tensor ops.
//
// On CPU the temporal operators (window() and until()) and the LSE clamp and sentinel
// mapping run the hand-written kernels of temporal_kernels.h, one autograd node each with
// an analytic backward (not itself differentiable: no double backward on CPU); the
// tensor-op code below stays as the device-agnostic fallback (CUDA and anything else),
// and the tests check that both paths agree.
//
// In the tensor-op path, temporal windows use the van Herk/Gil-Werman block scan: the
// trace is cut into blocks of the window length w, each block gets a prefix and a suffix
// scan, and every window is the combination of one suffix and one prefix. That is
// O(B*T) whatever w, and it works for max, min and log-sum-exp because each is
// associative. Until walks its b - a + 1 offsets in chunks, keeping a running min, so it
// costs O(B*T*(b-a)) time and O(B*T*chunk) memory.
//
// Infinities: hard max/min route gradients by index and never do arithmetic on their
// inputs, so +-inf is safe there. Log-sum-exp is not (inf - inf is NaN in its
// backward), so under LSE an infinite value is represented by a finite sentinel `big_`
// and mapped back to +-inf only on output.
#include "stlgame/stl/robustness.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "stlgame/error.h"
#include "stlgame/stl/temporal_kernels.h"

namespace stlgame::stl {

namespace {

using at::Tensor;

// Largest chunk of until offsets processed at once, in elements of [B, T, chunk].
constexpr int64_t kUntilChunkElements = int64_t{1} << 22;

enum class Agg { kMax, kMin, kLogSumExp };

Tensor cumulate(const Tensor& x, int64_t dim, Agg agg) {
  switch (agg) {
    case Agg::kMax:
      return std::get<0>(at::cummax(x, dim));
    case Agg::kMin:
      return std::get<0>(at::cummin(x, dim));
    case Agg::kLogSumExp:
      return at::logcumsumexp(x, dim);
  }
  return x;
}

// out[:, i] = agg(y[:, i .. min(i + w - 1, L - 1)]) for y [B, L]; `identity` pads the end.
Tensor sliding_window(const Tensor& y, int64_t w, Agg agg, double identity) {
  const int64_t batch = y.size(0), length = y.size(1);
  if (w == 1) return y;
  if (w >= length) {  // every window runs to the end: a suffix scan
    return cumulate(y.flip({1}), 1, agg).flip({1});
  }
  const int64_t blocks = (length + 2 * w - 2) / w;  // ceil((L + w - 1) / w)
  const int64_t padded = blocks * w;
  Tensor ypad = at::cat({y, at::full({batch, padded - length}, identity, y.options())}, 1)
                    .view({batch, blocks, w});                   // [B, nb, w]
  Tensor prefix = cumulate(ypad, 2, agg).view({batch, padded});  // [B, P]
  Tensor suffix = cumulate(ypad.flip({2}), 2, agg).flip({2}).reshape({batch, padded});
  Tensor s = suffix.narrow(1, 0, length);      // y[i .. end of i's block]
  Tensor p = prefix.narrow(1, w - 1, length);  // start of the next block .. y[i + w - 1]
  switch (agg) {
    case Agg::kMax:
      return at::maximum(s, p);
    case Agg::kMin:
      return at::minimum(s, p);
    case Agg::kLogSumExp: {
      // A block-aligned window is exactly one suffix; adding the prefix would count the
      // block twice (log-sum-exp is not idempotent).
      Tensor aligned = (at::arange(length, y.options().dtype(at::kLong)) % w == 0);
      return at::where(aligned, s, at::logaddexp(s, p));
    }
  }
  return s;
}

class Evaluator {
 public:
  Evaluator(const SignalMap& signals, const RobustnessOptions& options, int64_t batch,
            int64_t length, at::TensorOptions tensor_options)
      : signals_(signals),
        hard_(options.semantics == Semantics::kHard),
        k_(options.temperature),
        batch_(batch),
        length_(length),
        options_(tensor_options) {
    if (hard_) {
      big_ = std::numeric_limits<double>::infinity();
    } else {
      const double max_finite = tensor_options.dtype() == at::kDouble
                                    ? std::numeric_limits<double>::max()
                                    : double(std::numeric_limits<float>::max());
      big_ = max_finite / (16.0 * std::max(1.0, k_));
    }
  }

  Tensor formula(const FormulaNode& n) {
    switch (n.kind) {
      case FormulaKind::kTrue:
        return full(big_);
      case FormulaKind::kFalse:
        return full(-big_);
      case FormulaKind::kPredicate: {
        const bool ge = n.cmp == Comparison::kGe || n.cmp == Comparison::kGt;
        Tensor margin =
            ge ? difference(*n.lhs_expr, *n.rhs_expr) : difference(*n.rhs_expr, *n.lhs_expr);
        margin = margin.expand({batch_, length_});
        // Keep LSE inputs finite (log(0) in an expression would otherwise reach it).
        if (hard_) return margin;
        if (kernels::available(margin)) return kernels::clamp_to_sentinel(margin, big_);
        return at::clamp(margin, -big_, big_);
      }
      case FormulaKind::kNot:
        return -formula(*n.left);
      case FormulaKind::kAnd:
        return min2(formula(*n.left), formula(*n.right));
      case FormulaKind::kOr:
        return max2(formula(*n.left), formula(*n.right));
      case FormulaKind::kImplies:
        return max2(-formula(*n.left), formula(*n.right));
      case FormulaKind::kIff: {
        Tensor l = formula(*n.left), r = formula(*n.right);
        return min2(max2(-l, r), max2(-r, l));
      }
      case FormulaKind::kAlways:
        return window(formula(*n.left), n.interval, /*take_max=*/false);
      case FormulaKind::kEventually:
        return window(formula(*n.left), n.interval, /*take_max=*/true);
      case FormulaKind::kUntil:
        return until(formula(*n.left), formula(*n.right), n.interval);
    }
    STLGAME_CHECK(false, "unhandled formula kind");
  }

  // Maps the LSE sentinel back to +-inf.
  Tensor finish(const Tensor& trace) const {
    if (hard_) return trace;
    if (kernels::available(trace)) return kernels::sentinel_to_inf(trace, big_);
    const double inf = std::numeric_limits<double>::infinity();
    return at::where(trace >= 0.5 * big_, at::full({}, inf, options_),
                     at::where(trace <= -0.5 * big_, at::full({}, -inf, options_), trace));
  }

 private:
  Tensor full(double value) const { return at::full({batch_, length_}, value, options_); }

  Tensor expr(const ExprNode& n) {
    switch (n.kind) {
      case ExprKind::kConst:
        return at::scalar_tensor(n.value, options_);
      case ExprKind::kSignal:
        return signals_.at(n.name);
      case ExprKind::kNeg:
        return -expr(*n.lhs);
      case ExprKind::kAbs:
        return at::abs(expr(*n.lhs));
      case ExprKind::kSqrt:
        return at::sqrt(expr(*n.lhs));
      case ExprKind::kExp:
        return at::exp(expr(*n.lhs));
      case ExprKind::kLog:
        return at::log(expr(*n.lhs));
      case ExprKind::kAdd:
        return expr(*n.lhs) + expr(*n.rhs);
      case ExprKind::kSub:
        return expr(*n.lhs) - expr(*n.rhs);
      case ExprKind::kMul:
        return expr(*n.lhs) * expr(*n.rhs);
      case ExprKind::kDiv:
        return expr(*n.lhs) / expr(*n.rhs);
      case ExprKind::kMin:
        return at::minimum(expr(*n.lhs), expr(*n.rhs));
      case ExprKind::kMax:
        return at::maximum(expr(*n.lhs), expr(*n.rhs));
      case ExprKind::kPow:
        return at::pow(expr(*n.lhs), n.value);
    }
    STLGAME_CHECK(false, "unhandled expression kind");
  }

  // lhs - rhs; `x - (+0)` is x exactly (also for -0, inf and NaN), and `x > 0` is the most
  // common predicate, so that case skips a full-size subtraction.
  Tensor difference(const ExprNode& lhs, const ExprNode& rhs) {
    if (rhs.kind == ExprKind::kConst && rhs.value == 0.0 && !std::signbit(rhs.value)) {
      return expr(lhs);
    }
    return expr(lhs) - expr(rhs);
  }

  Tensor max2(const Tensor& a, const Tensor& b) const {
    if (hard_) return at::maximum(a, b);
    return at::logaddexp(a * k_, b * k_) / k_;
  }
  Tensor min2(const Tensor& a, const Tensor& b) const {
    if (hard_) return at::minimum(a, b);
    return -at::logaddexp(a * -k_, b * -k_) / k_;
  }

  kernels::TemporalSemantics temporal() const { return {hard_, k_, big_}; }

  int64_t last_offset(const Interval& iv) const {
    return iv.b ? std::min<int64_t>(*iv.b, length_ - 1) : length_ - 1;
  }

  // agg over x[t + a .. t + b] cut at T - 1: max for eventually, min for always.
  Tensor window(const Tensor& x, const Interval& iv, bool take_max) {
    const double empty = take_max ? -big_ : big_;
    const int64_t a = iv.a;
    if (a > length_ - 1) return full(empty);
    if (kernels::available(x)) {
      return kernels::window(x, a, last_offset(iv), take_max, temporal());
    }
    const int64_t valid = length_ - a;          // t with a non-empty window
    const int64_t w = last_offset(iv) - a + 1;  // window length before the cut
    Tensor y = x.narrow(1, a, valid);           // [B, T - a]
    Tensor out;
    if (hard_) {
      out = sliding_window(y, w, take_max ? Agg::kMax : Agg::kMin, empty);
    } else {
      const double sign = take_max ? 1.0 : -1.0;
      out = sliding_window(y * (sign * k_), w, Agg::kLogSumExp, -k_ * big_) * (sign / k_);
    }
    if (a > 0) out = at::cat({out, at::full({batch_, a}, empty, options_)}, 1);
    return out;
  }

  // rho(t) = max_{d in [a, b]} min(psi(t + d), min_{t'' in [t, t + d]} phi(t'')),
  // offsets past the last sample dropped.
  Tensor until(const Tensor& phi, const Tensor& psi, const Interval& iv) {
    const int64_t a = iv.a;
    if (a > length_ - 1) return full(-big_);
    const int64_t b = last_offset(iv);
    // running_min[t] = min over phi[t .. t + d] for the current offset d.
    Tensor running_min = window(phi, Interval{0, a}, /*take_max=*/false);  // [B, T]
    if (kernels::available(phi)) return kernels::until(phi, psi, running_min, a, b, temporal());
    Tensor psi_pad = at::cat({psi, at::full({batch_, b}, -big_, options_)}, 1);
    Tensor phi_pad = at::cat({phi, at::full({batch_, b}, big_, options_)}, 1);
    Tensor best = min2(psi_pad.narrow(1, a, length_), running_min);  // offset d = a
    const int64_t chunk =
        std::max<int64_t>(1, std::min<int64_t>(b - a, kUntilChunkElements / (batch_ * length_)));
    for (int64_t d0 = a + 1; d0 <= b; d0 += chunk) {
      const int64_t n = std::min(chunk, b - d0 + 1);
      // [B, T, n]: element (t, j) reads sample t + d0 + j.
      Tensor phi_u = phi_pad.narrow(1, d0, length_ + n - 1).unfold(1, n, 1);
      Tensor psi_u = psi_pad.narrow(1, d0, length_ + n - 1).unfold(1, n, 1);
      Tensor mins;  // [B, T, n]: min over phi[t .. t + d0 + j]
      Tensor terms;
      if (hard_) {
        mins = at::minimum(std::get<0>(at::cummin(phi_u, 2)), running_min.unsqueeze(2));
        terms = at::minimum(psi_u, mins).amax(2);
      } else {
        mins =
            -at::logaddexp(at::logcumsumexp(phi_u * -k_, 2), running_min.unsqueeze(2) * -k_) / k_;
        terms = -at::logaddexp(psi_u * -k_, mins * -k_) / k_;  // soft min, elementwise
        terms = at::logsumexp(terms * k_, 2) / k_;
      }
      running_min = mins.select(2, n - 1);
      best = max2(best, terms);
    }
    return best;
  }

  const SignalMap& signals_;
  bool hard_;
  double k_;
  int64_t batch_, length_;
  at::TensorOptions options_;
  double big_;
};

}  // namespace

Robustness robustness(const Formula& formula, const SignalMap& signals,
                      const RobustnessOptions& options) {
  if (!(options.temperature > 0.0) || !std::isfinite(options.temperature)) {
    throw UserError("temperature must be a positive finite number, got " +
                    std::to_string(options.temperature));
  }
  if (signals.empty()) throw UserError("no signals given");
  const Tensor& first = signals.begin()->second;
  for (const auto& [name, tensor] : signals) {
    if (!tensor.defined() || tensor.dim() != 2) {
      throw UserError("signal '" + name + "' must be a [B, T] tensor");
    }
    if (tensor.sizes() != first.sizes() || tensor.scalar_type() != first.scalar_type() ||
        tensor.device() != first.device()) {
      throw UserError("signal '" + name + "' differs in shape, dtype or device from '" +
                      signals.begin()->first + "'");
    }
  }
  if (first.scalar_type() != at::kFloat && first.scalar_type() != at::kDouble) {
    throw UserError("signals must be float32 or float64");
  }
  if (first.size(1) == 0) throw UserError("the trace is empty (T = 0)");
  if (first.size(0) == 0) throw UserError("the batch is empty (B = 0)");
  for (const std::string& name : stl::signals(formula)) {
    if (signals.find(name) == signals.end()) {
      std::string known;
      for (const auto& kv : signals) known += (known.empty() ? "" : ", ") + kv.first;
      throw UserError("the spec reads signal '" + name + "', which is not among the signals (" +
                      known + ")");
    }
  }
  Evaluator evaluator(signals, options, first.size(0), first.size(1), first.options());
  Tensor trace = evaluator.finish(evaluator.formula(formula.node()));
  // A bare `x > 0` under hard semantics evaluates to (a view of) x itself: never hand the
  // caller an alias of its own input.
  for (const auto& kv : signals) {
    if (trace.is_alias_of(kv.second)) {
      trace = trace.clone();
      break;
    }
  }
  return Robustness{trace, trace.select(1, 0)};
}

}  // namespace stlgame::stl
