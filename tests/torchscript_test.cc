// TorchScript export and loading (policies/torchscript_policy.h) and the evaluation actors
// (policies/actor_wrappers.h). The exported module, reloaded with torch::jit::load,
// must reproduce the in-framework policy's actions over a whole rollout.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/script.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "envs/scenario.h"
#include "policies/actor_wrappers.h"
#include "policies/lstm_policy.h"
#include "policies/torchscript_policy.h"
#include "stlgame/error.h"
#include "tests/test_config.h"
#include "trainers/rollout.h"

namespace stlgame {
namespace {

const auto kDouble = at::TensorOptions().dtype(at::kDouble);

std::string temp_path(const std::string& name) {
  return "/tmp/stlgame_torchscript_test_" + std::to_string(::getpid()) + "_" + name;
}

envs::Scenario scenario(const std::string& game) {
  return envs::load_scenario(std::string(STLGAME_SOURCE_DIR) + "/configs/" + game + ".yaml");
}

at::Tensor long_tensor(const std::vector<int64_t>& v) {
  return at::tensor(at::ArrayRef<int64_t>(v), at::kLong);
}

// The in-framework rollout of `ego` (rows play `ego_rows`) against a random opponent
// mixture; the exported file must give the same ego actions, both when its step() is fed
// the recorded observations directly and when it plays the rollout itself.
void expect_export_reproduces(const std::string& game, const std::vector<double>& weights,
                              bool squash = false) {
  envs::Scenario sc = scenario(game);
  sc.observation_squash = squash;
  const int64_t k = static_cast<int64_t>(weights.size());
  const policies::LstmShape shape{2 * sc.game->state_dim(), sc.game->action_dim(), 16};
  at::Generator gen = at::detail::createCPUGenerator(7);
  const policies::LstmStack ego = policies::LstmStack::random(k, shape, gen, kDouble);
  const policies::LstmStack opp = policies::LstmStack::random(2, shape, gen, kDouble);
  std::vector<int64_t> rows_v, opp_rows_v;
  for (int64_t b = 0; b < 2 * k + 1; ++b) rows_v.push_back(b % k), opp_rows_v.push_back(b % 2);
  const int64_t batch = static_cast<int64_t>(rows_v.size());
  const at::Tensor rows = long_tensor(rows_v), opp_rows = long_tensor(opp_rows_v);
  at::NoGradGuard no_grad;
  const trainers::RolloutResult ref = trainers::rollout(
      sc, 0, batch, {&ego, rows}, {&opp, opp_rows}, {stl::Semantics::kHard, 1.0}, kDouble);

  const std::string path =
      temp_path(game + "_" + std::to_string(k) + (squash ? "_tanh" : "") + ".pt");
  policies::export_torchscript(ego, weights, sc.observation_scale, sc.observation_squash,
                               policies::scenario_metadata(sc, "ego", "test"), path);

  // (a) Plain torch::jit::load, no stlgame code: step over the recorded observations.
  torch::jit::Module m = torch::jit::load(path);
  EXPECT_EQ(m.attr("num_policies").toInt(), k);
  EXPECT_EQ(m.attr("obs_dim").toInt(), 2 * sc.game->state_dim());
  EXPECT_EQ(m.attr("action_dim").toInt(), sc.game->action_dim());
  EXPECT_EQ(m.attr("scenario").toStringRef(), sc.name);
  EXPECT_EQ(m.attr("role").toStringRef(), "ego");
  EXPECT_DOUBLE_EQ(m.attr("dt").toDouble(), sc.dt);
  EXPECT_EQ(m.attr("obs_squash").toBool(), squash);
  const at::Tensor w = m.attr("weights").toTensor();
  for (int64_t i = 0; i < k; ++i) EXPECT_DOUBLE_EQ(w[i].item<double>(), weights[i]);
  double max_diff = 0;
  const int64_t steps = ref.ego_actions.size(1);
  for (int64_t b = 0; b < batch; ++b) {
    auto state = m.get_method("initial_state")({int64_t{1}}).toTuple();
    at::Tensor h = state->elements()[0].toTensor(), c = state->elements()[1].toTensor();
    for (int64_t t = 0; t < steps; ++t) {
      const at::Tensor obs = trainers::ego_observation(ref.ego_traj.select(1, t).narrow(0, b, 1),
                                                       ref.opp_traj.select(1, t).narrow(0, b, 1));
      auto out = m.get_method("step")({rows_v[static_cast<size_t>(b)], obs, h, c}).toTuple();
      const at::Tensor a = out->elements()[0].toTensor();
      h = out->elements()[1].toTensor();
      c = out->elements()[2].toTensor();
      max_diff = std::max(max_diff, (a[0] - ref.ego_actions[b][t]).abs().max().item<double>());
    }
  }
  EXPECT_LT(max_diff, 1e-6) << "jit::load'ed step() vs LstmEpisode, " << batch << " x " << steps;

  // (b) The file plays the rollout through the Actor interface: the same trajectory.
  const auto policy = policies::TorchScriptPolicy::load(path);
  policy->check_compatible(sc, "ego", "test");
  EXPECT_EQ(policy->num_policies(), k);
  const trainers::ActionSpace space = trainers::action_space(sc, kDouble);
  auto ego_actor = policy->episode(rows, kDouble);
  policies::LstmEpisode opp_actor(opp, opp_rows, false, batch, space.low, space.high, space.input);
  const trainers::RolloutResult got =
      trainers::rollout(sc, 0, batch, *ego_actor, opp_actor, {stl::Semantics::kHard, 1.0}, kDouble);
  EXPECT_LT((got.ego_actions - ref.ego_actions).abs().max().item<double>(), 1e-6);
  EXPECT_LT((got.opp_actions - ref.opp_actions).abs().max().item<double>(), 1e-6);
  EXPECT_LT((got.ego_traj - ref.ego_traj).abs().max().item<double>(), 1e-6);
  EXPECT_LT((got.robustness.rho - ref.robustness.rho).abs().max().item<double>(), 1e-6);
  std::remove(path.c_str());
}

TEST(TorchScript, ExportedSingleBrReproducesRollout) {
  expect_export_reproduces("vehicles", {1.0});
}

TEST(TorchScript, ExportedMixtureReproducesRollout) {
  expect_export_reproduces("vehicles", {0.2, 0.3, 0.5});
  expect_export_reproduces("drones", {0.25, 0.75});
  expect_export_reproduces("drones", {0.25, 0.75}, /*squash=*/true);  // tanh(obs / scale)
}

template <typename F>
std::string user_error(F&& f) {
  try {
    f();
  } catch (const UserError& e) {
    return e.what();
  }
  return "(no UserError)";
}

TEST(TorchScript, RefusesFilesOfAnotherInterface) {
  const std::string other = temp_path("other.pt");
  torch::jit::Module m("__torch__.Other");
  m.define("def forward(self, x: Tensor) -> Tensor:\n    return x\n");
  m.save(other);
  EXPECT_NE(user_error([&] { policies::TorchScriptPolicy::load(other); })
                .find("does not implement the stlgame policy interface: no method "
                      "'initial_state'"),
            std::string::npos);
  // The methods, but a wrong signature.
  const std::string sig = temp_path("signature.pt");
  torch::jit::Module s("__torch__.Sig");
  s.define(
      "def initial_state(self, batch: int) -> Tuple[Tensor, Tensor]:\n"
      "    return torch.zeros([batch, 1]), torch.zeros([batch, 1])\n"
      "def step(self, obs: Tensor, h: Tensor, c: Tensor) -> Tuple[Tensor, Tensor, Tensor]:\n"
      "    return obs, h, c\n");
  s.save(sig);
  EXPECT_NE(user_error([&] { policies::TorchScriptPolicy::load(sig); }).find("method 'step'"),
            std::string::npos);
  const std::string text = temp_path("text.pt");
  std::ofstream(text) << "not a zip archive\n";
  EXPECT_NE(user_error([&] {
              policies::TorchScriptPolicy::load(text);
            }).find("is not a TorchScript file"),
            std::string::npos);
  EXPECT_NE(user_error([&] {
              policies::TorchScriptPolicy::load(temp_path("none.pt"));
            }).find("cannot open policy file"),
            std::string::npos);
  for (const auto& p : {other, sig, text}) std::remove(p.c_str());
}

TEST(TorchScript, RefusesAnotherScenarioOrRole) {
  const envs::Scenario vehicles = scenario("vehicles"), drones = scenario("drones");
  at::Generator gen = at::detail::createCPUGenerator(1);
  const policies::LstmStack stack = policies::LstmStack::random(
      1, {2 * vehicles.game->state_dim(), vehicles.game->action_dim(), 8}, gen, kDouble);
  const std::string path = temp_path("vehicles.pt");
  policies::export_torchscript(stack, {1.0}, vehicles.observation_scale,
                               vehicles.observation_squash,
                               policies::scenario_metadata(vehicles, "opp", "test"), path);
  const auto policy = policies::TorchScriptPolicy::load(path);
  policy->check_compatible(vehicles, "opp", "--opp");
  EXPECT_NE(user_error([&] {
              policy->check_compatible(drones, "opp", "--opp");
            }).find("is a policy for scenario 'vehicles', not for 'drones'"),
            std::string::npos);
  EXPECT_NE(user_error([&] {
              policy->check_compatible(vehicles, "ego", "--ego");
            }).find("is a policy for the opp, used as the ego"),
            std::string::npos);
  // Same name, other bounds.
  envs::Scenario narrow = vehicles;
  narrow.action_high[0] = 1.0;
  EXPECT_NE(
      user_error([&] { policy->check_compatible(narrow, "opp", "--opp"); }).find("action bounds"),
      std::string::npos);
  std::remove(path.c_str());
}

TEST(TorchScript, SamplesComponentsByWeight) {
  const envs::Scenario sc = scenario("vehicles");
  at::Generator gen = at::detail::createCPUGenerator(3);
  const policies::LstmStack stack = policies::LstmStack::random(
      2, {2 * sc.game->state_dim(), sc.game->action_dim(), 8}, gen, kDouble);
  const std::string path = temp_path("mix.pt");
  policies::export_torchscript(stack, {0.2, 0.8}, sc.observation_scale, sc.observation_squash,
                               policies::scenario_metadata(sc, "ego", "test"), path);
  const auto policy = policies::TorchScriptPolicy::load(path);
  const at::Tensor rows = policy->sample_rows(20000, gen);
  EXPECT_NEAR(rows.to(at::kDouble).mean().item<double>(), 0.8, 0.02);
  std::remove(path.c_str());
}

// A fixed action, for the wrappers.
class ConstantActor final : public policies::Actor {
 public:
  explicit ConstantActor(at::Tensor a) : a_(std::move(a)) {}
  at::Tensor act(const at::Tensor& obs) override {
    return a_.unsqueeze(0).expand({obs.size(0), a_.size(0)}).clone();
  }

 private:
  at::Tensor a_;
};

TEST(Actors, NoiseStaysWithinTheBounds) {
  const at::Tensor low = at::tensor({-1.0, -2.0}, kDouble), high = at::tensor({1.0, 2.0}, kDouble);
  auto make = [&](uint64_t seed) {
    return policies::NoisyActor(std::make_unique<ConstantActor>(high.clone()), 0.25, low, high,
                                at::detail::createCPUGenerator(seed));
  };
  policies::NoisyActor noisy = make(5);
  const at::Tensor obs = at::zeros({1000, 4}, kDouble);
  const at::Tensor a = noisy.act(obs);
  EXPECT_TRUE((a <= high).all().item<bool>());
  EXPECT_TRUE((a >= high - 0.25).all().item<bool>());
  EXPECT_GT((a < high).to(at::kDouble).mean().item<double>(), 0.4);  // half the draws are < 0
  policies::NoisyActor again = make(5);
  EXPECT_TRUE(at::equal(again.act(obs), a));  // the seed fixes the noise
}

TEST(Actors, SplitRoutesRowsToTheirActor) {
  std::vector<std::unique_ptr<policies::Actor>> actors;
  actors.push_back(std::make_unique<ConstantActor>(at::tensor({1.0}, kDouble)));
  actors.push_back(std::make_unique<ConstantActor>(at::tensor({2.0}, kDouble)));
  policies::SplitActor split(std::move(actors), {long_tensor({0, 2, 4}), long_tensor({1, 3})}, 5);
  const at::Tensor a = split.act(at::zeros({5, 3}, kDouble));
  EXPECT_TRUE(at::equal(a.view({-1}), at::tensor({1.0, 2.0, 1.0, 2.0, 1.0}, kDouble)));
}

}  // namespace
}  // namespace stlgame
