// The one rollout function: both players step at once from the same joint state, batched
// over episodes, differentiable through both policies and the dynamics. Training,
// evaluation, exploitability and export checks all call it.
#pragma once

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
};

struct RolloutResult {
  at::Tensor ego_traj, opp_traj;        // [B, T, n], T = scenario horizon, s_0 included
  at::Tensor ego_actions, opp_actions;  // [B, T - 1, m]
  stl::Robustness robustness;           // of the scenario's spec under the asked semantics
  int64_t simulated_steps = 0;          // B * (T - 1) joint steps
};

RolloutResult rollout(const envs::Scenario& scenario, int64_t init, int64_t batch,
                      const PlayerBatch& ego, const PlayerBatch& opp,
                      const stl::RobustnessOptions& semantics, at::TensorOptions options);

// Robustness of the scenario's spec on an existing rollout, under other semantics.
stl::Robustness spec_robustness(const envs::Scenario& scenario, const RolloutResult& result,
                                const stl::RobustnessOptions& semantics);

}  // namespace stlgame::trainers
