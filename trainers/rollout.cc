#include "trainers/rollout.h"

#include <ATen/ATen.h>

#include <vector>

#include "stlgame/error.h"

namespace stlgame::trainers {

ActionSpace action_space(const envs::Scenario& scenario, at::TensorOptions options) {
  auto vec = [&](const std::vector<double>& v) {
    return at::tensor(at::ArrayRef<double>(v), at::kDouble).to(options);
  };
  const at::Tensor own_scale = vec(scenario.observation_scale);
  return {vec(scenario.action_low),
          vec(scenario.action_high),
          {at::cat({own_scale, own_scale}), scenario.observation_squash}};
}

InitialStates perturbed(const envs::Scenario& scenario, const InitialStates& start, double noise,
                        at::Generator& gen) {
  const at::TensorOptions options = start.ego.options();
  const at::Tensor scale =
      at::tensor(at::ArrayRef<double>(scenario.observation_scale), at::kDouble).to(options) * noise;
  auto add = [&](const at::Tensor& s) {
    return s + at::randn(s.sizes(), gen, options.device(at::kCPU)).to(options) * scale;
  };
  return {add(start.ego), add(start.opp)};
}

at::Tensor draw_action_noise(const envs::Scenario& scenario, int64_t rows, at::Generator& gen) {
  return at::randn({rows, scenario.horizon - 1, scenario.game->action_dim()}, gen,
                   at::TensorOptions().dtype(at::kDouble));
}

NoiseBank NoiseBank::draw(const envs::Scenario& scenario, int64_t samples, uint64_t seed,
                          at::TensorOptions options) {
  STLGAME_CHECK(samples >= 1, "a noise bank of at least one sequence");
  at::Generator gen = at::detail::createCPUGenerator(seed);
  NoiseBank bank;
  bank.ego = draw_action_noise(scenario, samples, gen).to(options);
  bank.opp = draw_action_noise(scenario, samples, gen).to(options);
  return bank;
}

RolloutResult rollout(const envs::Scenario& scenario, int64_t init, int64_t batch,
                      const PlayerBatch& ego, const PlayerBatch& opp,
                      const stl::RobustnessOptions& semantics, at::TensorOptions options) {
  return rollout(scenario, scenario.initial_states(init, batch, options), ego, opp, semantics,
                 options);
}

RolloutResult rollout(const envs::Scenario& scenario, const InitialStates& start,
                      const PlayerBatch& ego, const PlayerBatch& opp,
                      const stl::RobustnessOptions& semantics, at::TensorOptions options) {
  const int64_t batch = start.ego.size(0);
  const ActionSpace space = action_space(scenario, options);
  policies::LstmEpisode ego_policy(*ego.stack, ego.rows, ego.tiled, batch, space.low, space.high,
                                   space.input);
  policies::LstmEpisode opp_policy(*opp.stack, opp.rows, opp.tiled, batch, space.low, space.high,
                                   space.input);
  if (ego.noise.defined()) ego_policy.set_action_noise(ego.noise);
  if (opp.noise.defined()) opp_policy.set_action_noise(opp.noise);
  return rollout(scenario, start, ego_policy, opp_policy, semantics);
}

at::Tensor ego_observation(const at::Tensor& s_ego, const at::Tensor& s_opp) {
  return at::cat({s_ego, s_opp}, 1);
}
at::Tensor opp_observation(const at::Tensor& s_ego, const at::Tensor& s_opp) {
  return at::cat({s_opp, s_ego}, 1);
}

RolloutResult rollout(const envs::Scenario& scenario, int64_t init, int64_t batch,
                      policies::Actor& ego_policy, policies::Actor& opp_policy,
                      const stl::RobustnessOptions& semantics, at::TensorOptions options) {
  return rollout(scenario, scenario.initial_states(init, batch, options), ego_policy, opp_policy,
                 semantics);
}

RolloutResult rollout(const envs::Scenario& scenario, const InitialStates& start,
                      policies::Actor& ego_policy, policies::Actor& opp_policy,
                      const stl::RobustnessOptions& semantics) {
  const envs::Game& game = *scenario.game;
  const int64_t batch = start.ego.size(0);
  STLGAME_CHECK(start.opp.size(0) == batch, "both players' initial states have B rows");
  at::Tensor s_ego = start.ego, s_opp = start.opp;  // [B, n] each
  const int64_t steps = scenario.horizon - 1;
  std::vector<at::Tensor> ego_states{s_ego}, opp_states{s_opp}, ego_actions, opp_actions;
  ego_states.reserve(steps + 1);
  opp_states.reserve(steps + 1);
  for (int64_t t = 0; t < steps; ++t) {
    // Both act on the same joint state; the opponent's forward stays in the graph, so the
    // ego's gradient flows through the opponent's reaction (and vice versa).
    const at::Tensor a_ego = ego_policy.act(ego_observation(s_ego, s_opp));
    const at::Tensor a_opp = opp_policy.act(opp_observation(s_ego, s_opp));
    std::tie(s_ego, s_opp) = game.step(s_ego, s_opp, a_ego, a_opp);
    ego_states.push_back(s_ego);
    opp_states.push_back(s_opp);
    ego_actions.push_back(a_ego);
    opp_actions.push_back(a_opp);
  }
  RolloutResult r;
  r.ego_traj = at::stack(ego_states, 1);
  r.opp_traj = at::stack(opp_states, 1);
  r.ego_actions = at::stack(ego_actions, 1);
  r.opp_actions = at::stack(opp_actions, 1);
  r.simulated_steps = batch * steps;
  r.robustness = spec_robustness(scenario, r, semantics);
  return r;
}

stl::Robustness spec_robustness(const envs::Scenario& scenario, const RolloutResult& result,
                                const stl::RobustnessOptions& semantics) {
  return stl::robustness(scenario.spec, scenario.game->signals(result.ego_traj, result.opp_traj),
                         semantics);
}

}  // namespace stlgame::trainers
