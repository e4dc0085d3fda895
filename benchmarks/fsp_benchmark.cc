// Speed of the best responses: one gradient BR epoch against B opponent rows (B = 1, 15,
// 50), and one whole FSP iteration (both BRs against full mixtures of 51 components for
// vehicles and 101 for drones, i.e. the last iteration of a 50- or 100-iteration run):
// gradient BRs with 200 epochs each, and PPO BRs with the same simulation budget (what
// `stlgame fsp --br ppo` gives them by default). Run: build/benchmarks/fsp_benchmark
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include "envs/scenario.h"
#include "stlgame/threads.h"
#include "tests/test_config.h"
#include "trainers/best_response.h"
#include "trainers/ppo.h"
#include "trainers/stl_fsp.h"

namespace {

using namespace stlgame;

const envs::Scenario& scenario(const std::string& name) {
  static std::map<std::string, envs::Scenario> cache;
  auto it = cache.find(name);
  if (it == cache.end()) {
    it = cache
             .emplace(name, envs::load_scenario(std::string(STLGAME_SOURCE_DIR) + "/configs/" +
                                                name + ".yaml"))
             .first;
  }
  return it->second;
}

policies::MixturePolicy random_mixture(const envs::Scenario& s, int64_t components) {
  at::Generator gen = at::detail::createCPUGenerator(1);
  const policies::LstmShape shape{2 * s.game->state_dim(), s.game->action_dim(), 32};
  return {policies::LstmStack::random(components, shape, gen, torch::kFloat),
          std::vector<double>(components, 1.0 / components)};
}

void BM_BrEpoch(benchmark::State& state, const std::string& game) {
  const auto& s = scenario(game);
  const auto opp = random_mixture(s, state.range(0));
  trainers::GradientBrOptions options;
  options.epochs = 20;
  options.restarts = 1;
  const trainers::GradientBestResponse oracle(options);
  trainers::BrRequest req;
  req.scenario = &s;
  req.init = 1;
  req.opponent = &opp;
  for (auto _ : state) {
    benchmark::DoNotOptimize(oracle.train(req).value);
  }
  // One train() is 20 epochs (rollout, hard evaluation, backward, Adam step) plus a final
  // evaluation: per epoch is about Time / 20.
}
BENCHMARK_CAPTURE(BM_BrEpoch, vehicles, std::string("vehicles"))
    ->Arg(1)
    ->Arg(15)
    ->Arg(50)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_BrEpoch, drones, std::string("drones"))
    ->Arg(1)
    ->Arg(15)
    ->Arg(50)
    ->Unit(benchmark::kMillisecond);

void BM_FspIteration(benchmark::State& state, const std::string& game, int components, int restarts,
                     const std::string& method) {
  const auto& s = scenario(game);
  trainers::GradientBrOptions options;  // defaults: 200 epochs, LSE 10
  options.restarts = restarts;
  std::unique_ptr<trainers::BestResponseOracle> oracle;
  if (method == "ppo") {
    trainers::PpoOptions ppo;  // defaults, with the gradient BR's budget, as `fsp --br ppo`
    trainers::match_gradient_budget(ppo, options);
    oracle = std::make_unique<trainers::PpoBestResponse>(ppo);
  } else {
    oracle = std::make_unique<trainers::GradientBestResponse>(options);
  }
  const auto ego = random_mixture(s, components), opp = random_mixture(s, components);
  for (auto _ : state) {
    // One iteration = both BRs against full mixtures, trained concurrently.
    trainers::BrRequest e{&s, 1, trainers::Role::kEgo, &opp, 1, std::nullopt, {}};
    trainers::BrRequest o{&s, 1, trainers::Role::kOpp, &ego, 2, std::nullopt, {}};
    const auto [a, b] = trainers::train_best_responses(*oracle, e, o, /*parallel=*/true);
    benchmark::DoNotOptimize(a.value + b.value);
  }
}

// The FSP iteration cases: name, game, components, restarts, BR method.
struct IterationCase {
  const char* name;
  const char* game;
  int components, restarts;
  const char* method;
};
constexpr IterationCase kIterationCases[] = {
    {"vehicles_51_restarts1", "vehicles", 51, 1, "grad"},
    {"vehicles_51_restarts4", "vehicles", 51, 4, "grad"},
    {"drones_101_restarts1", "drones", 101, 1, "grad"},
    {"drones_101_restarts4", "drones", 101, 4, "grad"},
    {"vehicles_51_ppo", "vehicles", 51, 4, "ppo"},
    {"drones_101_ppo", "drones", 101, 4, "ppo"},
};

}  // namespace

int main(int argc, char** argv) {
  // The same thread setting as `stlgame` by default: all cores, or STLGAME_THREADS.
  stlgame::set_compute_threads(stlgame::default_compute_threads());
  for (const IterationCase& c : kIterationCases) {
    benchmark::RegisterBenchmark((std::string("BM_FspIteration/") + c.name).c_str(),
                                 [c](benchmark::State& state) {
                                   BM_FspIteration(state, c.game, c.components, c.restarts,
                                                   c.method);
                                 })
        ->Iterations(1)
        ->Unit(benchmark::kSecond)
        ->UseRealTime();
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
