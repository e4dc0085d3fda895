// The two quantitative semantics of the STL library and their options. Torch-free, so
// that config readers (and their fuzz targets) can validate a semantics name without
// linking libtorch; stlgame/stl/robustness.h evaluates them.
#pragma once

#include <string>

namespace stlgame::stl {

enum class Semantics {
  kHard,  // exact max/min; the gradient goes to the arg-max/arg-min
  kLse,   // max_k(x) = log(sum exp(k x)) / k; min_k(x) = -max_k(-x)
};

// "hard" or "lse"; anything else is a UserError naming the value.
Semantics parse_semantics(const std::string& name);
std::string to_string(Semantics semantics);

struct RobustnessOptions {
  Semantics semantics = Semantics::kHard;
  // LSE temperature k (> 0). Larger is closer to hard max/min.
  double temperature = 10.0;
};

}  // namespace stlgame::stl
