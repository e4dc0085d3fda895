// The one rollout function: both players step at once from the same joint state, batched
// over episodes, differentiable through both policies and the dynamics. Training,
// evaluation, exploitability and export checks all call it.
#pragma once

#include <ATen/core/Generator.h>
#include <ATen/core/Tensor.h>

#include "envs/scenario.h"
#include "policies/lstm_policy.h"
#include "stlgame/stl/robustness.h"

namespace stlgame::trainers {

// Which policies a player's batch rows play.
struct PlayerBatch {
  const policies::LstmStack* stack = nullptr;
  // [B] long: the component per row. Undefined: contiguous blocks of B / K rows per
  // component (K = 1: every row plays the one policy), run as dense GEMMs.
  at::Tensor rows;
  bool tiled = false;  // with rows undefined: row i plays component i % K
  // [B, T - 1, m]: added to each row's pre-squash action at every step (stochastic
  // components, LstmEpisode::set_action_noise); undefined: deterministic.
  at::Tensor noise{};
};

// Stochastic components (`fsp --action-noise s`) play mid + half_range * tanh(head(h_t) +
// s * eps_t) with eps_t ~ N(0, I) each step. Their expectations are means over a fixed bank
// of S noise sequences a player, the same for every pair of policies (common random
// numbers): sample s of every pair plays ego[s] and opp[s]. So the restricted game, each
// BR's judged value and U of the averages are all taken on one set of draws.
// [rows, T - 1, m] standard normal (double, CPU) from `gen` (a CPU generator): one
// action-noise sequence per row, for NoiseBank::draw, a BR's fresh training noise and the
// run's sampled trajectories alike.
at::Tensor draw_action_noise(const envs::Scenario& scenario, int64_t rows, at::Generator& gen);

struct NoiseBank {
  at::Tensor ego, opp;  // [S, T - 1, m] standard normal each
  int64_t samples() const { return ego.defined() ? ego.size(0) : 0; }
  // S sequences a player, drawn from a CPU generator seeded with `seed`.
  static NoiseBank draw(const envs::Scenario& scenario, int64_t samples, uint64_t seed,
                        at::TensorOptions options);
};

// Both players' action bounds [m] as tensors and how their policies read observations
// (`input`: the scale [2 n] and whether tanh squashes them).
struct ActionSpace {
  at::Tensor low, high;
  policies::ObservationInput input;
};
ActionSpace action_space(const envs::Scenario& scenario, at::TensorOptions options);

struct RolloutResult {
  at::Tensor ego_traj, opp_traj;        // [B, T, n], T = scenario horizon, s_0 included
  at::Tensor ego_actions, opp_actions;  // [B, T - 1, m]
  stl::Robustness robustness;           // of the scenario's spec under the asked semantics
  int64_t simulated_steps = 0;          // B * (T - 1) joint steps
};

using envs::InitialStates;  // (envs/scenario.h)
// `start` plus Gaussian noise of std noise * observation_scale in each state component of
// both players, every row its own draw from `gen` (a CPU generator).
InitialStates perturbed(const envs::Scenario& scenario, const InitialStates& start, double noise,
                        at::Generator& gen);

RolloutResult rollout(const envs::Scenario& scenario, int64_t init, int64_t batch,
                      const PlayerBatch& ego, const PlayerBatch& opp,
                      const stl::RobustnessOptions& semantics, at::TensorOptions options);
// The same from given initial states (B rows: start.ego's).
RolloutResult rollout(const envs::Scenario& scenario, const InitialStates& start,
                      const PlayerBatch& ego, const PlayerBatch& opp,
                      const stl::RobustnessOptions& semantics, at::TensorOptions options);

// The same rollout with any two actors (fresh for this episode batch): PPO's sampling
// actor, TorchScript policies, noisy opponents. The PlayerBatch form builds LstmEpisodes
// from the stacks and calls this.
RolloutResult rollout(const envs::Scenario& scenario, int64_t init, int64_t batch,
                      policies::Actor& ego, policies::Actor& opp,
                      const stl::RobustnessOptions& semantics, at::TensorOptions options);
RolloutResult rollout(const envs::Scenario& scenario, const InitialStates& start,
                      policies::Actor& ego, policies::Actor& opp,
                      const stl::RobustnessOptions& semantics);

// The observations rollout() feeds each player: [own state, other's state] (unscaled).
at::Tensor ego_observation(const at::Tensor& s_ego, const at::Tensor& s_opp);
at::Tensor opp_observation(const at::Tensor& s_ego, const at::Tensor& s_opp);

// Robustness of the scenario's spec on an existing rollout, under other semantics.
stl::Robustness spec_robustness(const envs::Scenario& scenario, const RolloutResult& result,
                                const stl::RobustnessOptions& semantics);

}  // namespace stlgame::trainers
