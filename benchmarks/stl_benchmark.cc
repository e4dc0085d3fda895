// Robustness forward + backward at B = 256, T in {128, 512, 2048}, for the four formulas
// of docs/benchmarks.md, under hard and LSE semantics. Run: build/benchmarks/stl_benchmark
// (threads: all cores, or STLGAME_THREADS=n); `--scaling [rounds]` measures the T = 2048 /
// T = 512 ratios in interleaved pairs instead (run_scaling below).
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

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

// One timed unit: robustness forward plus rho.sum().backward() at B = 256.
struct Pass {
  stlgame::stl::Formula formula;
  Semantics semantics;
  torch::Tensor x;

  Pass(const char* spec, int64_t T, Semantics semantics_)
      : formula(stlgame::stl::parse_formula(spec)), semantics(semantics_) {
    torch::manual_seed(0);
    x = torch::randn({256, T}).requires_grad_(true);
  }
  void run() {
    auto r = stlgame::stl::robustness(formula, {{"x", x}}, {semantics, 10.0});
    r.rho.sum().backward();
    x.mutable_grad().reset();
  }
};

void BM_Robustness(benchmark::State& state) {
  const auto spec = kSpecs[state.range(0)];
  const Semantics semantics = state.range(2) == 0 ? Semantics::kHard : Semantics::kLse;
  Pass pass(spec, state.range(1), semantics);
  for (auto _ : state) pass.run();
  state.SetLabel(std::string(spec) + (semantics == Semantics::kHard ? " hard" : " lse"));
}

// `stl_benchmark --scaling [rounds]`: the T = 2048 / T = 512 cost ratio of each formula and
// semantics, measured in interleaved pairs (T = 512 then T = 2048, each the fastest of 5
// passes) so that both sides of a ratio see the same machine load; prints the median and
// the range over the rounds. Single Google Benchmark runs on this shared machine drift by
// up to 2x between minutes, which is more than the effect being measured.
double fastest_ms(Pass& pass) {
  double best = 1e300;
  for (int i = 0; i < 5; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    pass.run();
    best = std::min(
        best,
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}

int run_scaling(int rounds) {
  std::printf("T=2048 / T=512 cost, %d interleaved rounds, %d threads\n", rounds,
              stlgame::compute_threads());
  std::printf("%-42s %-5s %8s %8s %8s %10s %10s\n", "formula", "sem", "median", "min", "max",
              "ms@512", "ms@2048");
  for (const char* spec : kSpecs) {
    for (const Semantics semantics : {Semantics::kHard, Semantics::kLse}) {
      Pass small(spec, 512, semantics), large(spec, 2048, semantics);
      small.run(), large.run();  // warm-up
      std::vector<double> ratios, small_ms, large_ms;
      for (int r = 0; r < rounds; ++r) {
        small_ms.push_back(fastest_ms(small));
        large_ms.push_back(fastest_ms(large));
        ratios.push_back(large_ms.back() / small_ms.back());
      }
      const auto median = [](std::vector<double> v) {
        std::sort(v.begin(), v.end());
        return v[v.size() / 2];
      };
      std::printf("%-42s %-5s %8.2f %8.2f %8.2f %10.3f %10.3f\n", spec,
                  semantics == Semantics::kHard ? "hard" : "lse", median(ratios),
                  *std::min_element(ratios.begin(), ratios.end()),
                  *std::max_element(ratios.begin(), ratios.end()), median(small_ms),
                  median(large_ms));
    }
  }
  return 0;
}

BENCHMARK(BM_Robustness)
    ->ArgsProduct({{0, 1, 2, 3}, {128, 512, 2048}, {0, 1}})
    ->ArgNames({"spec", "T", "lse"})
    ->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  // Threads as `stlgame --threads` sets them by default: all cores, or STLGAME_THREADS.
  stlgame::set_compute_threads(stlgame::default_compute_threads());
  if (argc >= 2 && std::string(argv[1]) == "--scaling") {
    return run_scaling(argc >= 3 ? std::max(1, std::atoi(argv[2])) : 21);
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
