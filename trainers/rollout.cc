#include "trainers/rollout.h"

#include <ATen/ATen.h>

#include <vector>

namespace stlgame::trainers {

RolloutResult rollout(const envs::Scenario& scenario, int64_t init, int64_t batch,
                      const PlayerBatch& ego, const PlayerBatch& opp,
                      const stl::RobustnessOptions& semantics, at::TensorOptions options) {
  const envs::Game& game = *scenario.game;
  auto vec = [&](const std::vector<double>& v) {
    return at::tensor(at::ArrayRef<double>(v), at::kDouble).to(options);
  };
  const at::Tensor low = vec(scenario.action_low), high = vec(scenario.action_high);
  const at::Tensor own_scale = vec(scenario.observation_scale);
  const at::Tensor obs_scale = at::cat({own_scale, own_scale});  // [2n]
  policies::LstmEpisode ego_policy(*ego.stack, ego.rows, ego.tiled, batch, low, high, obs_scale);
  policies::LstmEpisode opp_policy(*opp.stack, opp.rows, opp.tiled, batch, low, high, obs_scale);

  auto [s_ego, s_opp] = scenario.initial_states(init, batch, options);  // [B, n] each
  const int64_t steps = scenario.horizon - 1;
  std::vector<at::Tensor> ego_states{s_ego}, opp_states{s_opp}, ego_actions, opp_actions;
  ego_states.reserve(steps + 1);
  opp_states.reserve(steps + 1);
  for (int64_t t = 0; t < steps; ++t) {
    // Both act on the same joint state; the opponent's forward stays in the graph, so the
    // ego's gradient flows through the opponent's reaction (and vice versa).
    const at::Tensor a_ego = ego_policy.act(at::cat({s_ego, s_opp}, 1));
    const at::Tensor a_opp = opp_policy.act(at::cat({s_opp, s_ego}, 1));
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
