// Robustness forward + backward at B = 256, T in {128, 512, 2048}, for the four formulas
// of docs/benchmarks.md, under hard and LSE semantics. Run: build/benchmarks/stl_benchmark
// (threads: all cores, or STLGAME_THREADS=n).
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <algorithm>
#include <cstdlib>
#include <thread>

#include "stlgame/stl/parser.h"
#include "stlgame/stl/robustness.h"
#include "stlgame/threads.h"

namespace {

using stlgame::stl::Semantics;

const char* const kSpecs[] = {
    "always[0,50](x > 0)",
    "always[0,500](x > 0)",
    "eventually[0,10](always[0,10](x > 0))",
    "(x > 0) until[0,20] (x < 0.5)",
};

void BM_Robustness(benchmark::State& state) {
  const auto spec = kSpecs[state.range(0)];
  const int64_t T = state.range(1);
  const Semantics semantics = state.range(2) == 0 ? Semantics::kHard : Semantics::kLse;
  const auto formula = stlgame::stl::parse_formula(spec);
  torch::manual_seed(0);
  torch::Tensor x = torch::randn({256, T}).requires_grad_(true);
  for (auto _ : state) {
    auto r = stlgame::stl::robustness(formula, {{"x", x}}, {semantics, 10.0});
    r.rho.sum().backward();
    x.mutable_grad().reset();
  }
  state.SetLabel(std::string(spec) + (semantics == Semantics::kHard ? " hard" : " lse"));
}

BENCHMARK(BM_Robustness)
    ->ArgsProduct({{0, 1, 2, 3}, {128, 512, 2048}, {0, 1}})
    ->ArgNames({"spec", "T", "lse"})
    ->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  // Threads as `stlgame --threads` sets them; default all cores, or STLGAME_THREADS.
  const char* env = std::getenv("STLGAME_THREADS");
  stlgame::set_compute_threads(
      env ? std::max(1, std::atoi(env))
          : static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
