// Hand-written CPU kernels, with exact hand-written backward passes, for the temporal
// operators of robustness.cc: the windowed max/min behind eventually/always and the core
// of until, under hard and log-sum-exp (LSE) semantics, on [B, T] float or double tensors;
// plus the two elementwise steps around them under LSE (clamp to, and map back from, the
// `big` sentinel).
//
// robustness.cc calls these for CPU tensors and keeps its batched tensor-op code as the
// fallback for every other device, so results do not depend on which path ran (the tests
// compare the two). Each op is one torch::autograd::Function node; its backward is not
// itself differentiable, so double backward (create_graph) through it is an error.
//
// Value conventions are those of robustness.cc: under LSE an infinity is the finite
// sentinel `big` (so no NaN can appear) and an empty window yields -big for max and +big
// for min; under hard semantics `big` is +inf.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>

#include "stlgame/fused.h"

namespace stlgame::stl::kernels {

struct TemporalSemantics {
  bool hard = true;
  double temperature = 1.0;  // k of the LSE: max_k(x) = log(sum exp(k x)) / k
  double big = 0.0;          // +inf (hard) or the LSE sentinel standing for +inf
};

// True when these kernels handle `x`: a dense CPU float/double tensor, and the fallback
// is not forced on this thread (ScopedTensorOpFallback).
bool available(const at::Tensor& x);

// out[:, t] = max (take_max) or min of x[:, t + a .. min(t + last, T - 1)], the empty
// window (t + a > T - 1) giving -big resp. +big. Requires 0 <= a <= last. O(B*T) whatever
// the window length. Hard: the gradient goes to the arg-max/arg-min.
at::Tensor window(const at::Tensor& x, int64_t a, int64_t last, bool take_max,
                  const TemporalSemantics& semantics);

// The non-strict until of robustness.cc with interval [a, last], given
// phi_head[:, t] = min of phi[:, t .. t + a] (the window() above, computed by the caller
// so that its gradient flows through that node):
//   rho(t) = max_{d in [a, last], t + d <= T - 1}
//              min(psi(t + d), phi_head(t), phi(t + a + 1 .. t + d)),
// -big where no offset fits. Time O(B*T*(last - a + 1)), memory O(B*T); hard semantics
// with last >= T - 1 (an unbounded until) takes O(B*T).
at::Tensor until(const at::Tensor& phi, const at::Tensor& psi, const at::Tensor& phi_head,
                 int64_t a, int64_t last, const TemporalSemantics& semantics);

// An LSE predicate's margin clamped to [-big, big] (so no infinity reaches a log-sum-exp),
// the gradient passing where -big <= x <= big, as at::clamp's does. One pass each way
// (at::clamp's backward builds its mask from three more full-size temporaries), and x
// itself, no node at all, when every element is already within range.
at::Tensor clamp_to_sentinel(const at::Tensor& x, double big);

// The last step of an LSE evaluation: +inf where x >= big / 2, -inf where x <= -big / 2,
// x elsewhere, the gradient passing only there. One pass each way instead of the
// compare/where chain of the tensor-op version, and x itself when nothing is mapped.
at::Tensor sentinel_to_inf(const at::Tensor& x, double big);

// Test hooks. Each sets a thread-local switch for its lifetime; ops read it when they
// run forward, so a graph built under the guard keeps its behaviour in backward.
//   ScopedTensorOpFallback (stlgame/fused.h, shared by every fused kernel): available()
//     returns false, so robustness.cc takes the tensor-op path (to compare the two paths
//     on one machine).
//   ScopedLogDomainOnly: the LSE kernels skip their fast linear-domain path and always
//     run the log-domain one they otherwise keep for inputs of large dynamic range.
using ScopedTensorOpFallback = stlgame::ScopedTensorOpFallback;

class ScopedLogDomainOnly {
 public:
  ScopedLogDomainOnly();
  ~ScopedLogDomainOnly();
  ScopedLogDomainOnly(const ScopedLogDomainOnly&) = delete;
  ScopedLogDomainOnly& operator=(const ScopedLogDomainOnly&) = delete;

 private:
  bool previous_;
};

}  // namespace stlgame::stl::kernels
