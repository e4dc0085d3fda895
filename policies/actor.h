// The one thing a rollout needs from a player: given the observation, an action. An Actor
// is the per-episode state of a batch of rows (an LSTM's (h, c), a sampler's noise), so a
// new Actor is made for every episode batch.
//
// Implementations: LstmEpisode (the deterministic LSTM policies that FSP trains),
// the PPO actor-critic's sampling episode (GaussianLstmEpisode, lstm_policy.h), TorchScript
// policies loaded from files, and wrappers such as observation noise in evaluation.
#pragma once

#include <ATen/core/Tensor.h>

namespace stlgame::policies {

class Actor {
 public:
  virtual ~Actor() = default;
  // obs [B, 2n]: the player's own state, then the other player's, unscaled.
  // Returns the action [B, m], within the scenario's action bounds.
  virtual at::Tensor act(const at::Tensor& obs) = 0;
};

}  // namespace stlgame::policies
