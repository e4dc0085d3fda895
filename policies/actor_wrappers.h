// Actors built from other actors, for evaluation: an opponent with action noise, and a
// batch whose rows are split among several actors (one opponent per group of episodes).
#pragma once

#include <ATen/core/Generator.h>
#include <ATen/core/Tensor.h>

#include <memory>
#include <vector>

#include "policies/actor.h"

namespace stlgame::policies {

// The inner actor's action plus U(-amplitude, amplitude) noise per component, then
// clamped to [low, high] (so the action stays within the bounds). Draws from `gen`.
class NoisyActor final : public Actor {
 public:
  NoisyActor(std::unique_ptr<Actor> inner, double amplitude, at::Tensor low, at::Tensor high,
             at::Generator gen);
  at::Tensor act(const at::Tensor& obs) override;

 private:
  std::unique_ptr<Actor> inner_;
  double amplitude_;
  at::Tensor low_, high_;
  at::Generator gen_;
};

// Rows rows[j] (long, disjoint, together every row of the batch once) are played by
// actors[j], each a fresh episode of rows[j].size(0) rows in that order.
class SplitActor final : public Actor {
 public:
  SplitActor(std::vector<std::unique_ptr<Actor>> actors, std::vector<at::Tensor> rows,
             int64_t batch);
  at::Tensor act(const at::Tensor& obs) override;

 private:
  std::vector<std::unique_ptr<Actor>> actors_;
  std::vector<at::Tensor> rows_;
  int64_t batch_;
};

}  // namespace stlgame::policies
