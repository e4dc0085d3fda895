// Quantitative STL semantics on batches of traces, as torch tensor ops.
//
// Signals are a name -> [B, T] map. The result is the robustness at every sample
// ([B, T]) and at t = 0 ([B]). Everything is differentiable end to end and runs on
// whatever device and floating dtype the signals live on.
//
// Conventions (docs/stl.md): a window running past the last sample is cut there; an
// empty window gives -inf for eventually/until and +inf for always. Until is the
// paper's non-strict until.
#pragma once

#include <ATen/core/Tensor.h>

#include <map>
#include <string>

#include "stlgame/stl/formula.h"
#include "stlgame/stl/semantics.h"

namespace stlgame::stl {

using SignalMap = std::map<std::string, at::Tensor>;  // each [B, T]

struct Robustness {
  at::Tensor trace;  // [B, T]: rho(phi, s, t) for t = 0..T-1 (may hold +-inf)
  at::Tensor rho;    // [B]: trace[:, 0]
};

// Throws UserError when a signal the formula reads is missing, when shapes, dtypes or
// devices differ, when T = 0, or when the options are invalid.
Robustness robustness(const Formula& formula, const SignalMap& signals,
                      const RobustnessOptions& options = {});

}  // namespace stlgame::stl
