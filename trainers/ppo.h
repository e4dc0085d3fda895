// Recurrent PPO best responses (the paper's baseline), done the way CleanRL's
// ppo_continuous_action and its LSTM variant do it, with an LSTM actor-critic
// (policies::GaussianLstmPolicy) and the sparse reward of the paper: 0 at every step and
// the hard robustness rho (ego) or -rho (opponent) at the last one.
//
// One BR: repeat { play `episodes_per_update` x (mixture size) episodes against opponents drawn
// from the fixed mixture (one component per episode, the same rollout() as the gradient method);
// GAE; `update_epochs` passes of clipped-surrogate updates over minibatches of whole
// episodes, the LSTM re-run from each episode's initial state; judge the deterministic
// policy (u = mu) on exact hard robustness against the mixture, keep the best } until the
// simulation budget is spent. The budget counts simulated joint steps exactly as the
// gradient BR does, evaluation included. docs/ppo.md explains every option.
#pragma once

#include <ATen/core/Tensor.h>

#include "trainers/best_response.h"

namespace stlgame::trainers {

struct PpoOptions {
  // Budget, in episodes of (horizon - 1) joint steps each: `episodes_per_component` times
  // the opponent mixture's size, or `total_episodes` if > 0. The default 804 is what the
  // default gradient BR simulates per component: (200 epochs + 1) x 4 restarts.
  int64_t episodes_per_component = 804;
  int64_t total_episodes = 0;
  // Rollout size per update, per opponent component: an update plays
  // episodes_per_update x components episodes, so every update sees each component about
  // as often however large the mixture grows, and a BR makes the same number of updates.
  int64_t episodes_per_update = 32;
  int update_epochs = 10;
  int minibatches = 4;  // of whole episodes
  double lr = 3e-4;
  bool anneal_lr = true;
  double adam_eps = 1e-5;
  double gamma = 0.99;
  double gae_lambda = 0.95;
  double clip = 0.2;
  bool clip_value_loss = true;
  double ent_coef = 0.0;
  double vf_coef = 0.5;
  double max_grad_norm = 0.5;
  double target_kl = 0.0;  // > 0: stop an update's epochs early once approx_kl exceeds it
  bool normalize_advantages = true;
  double init_log_std = 0.0;
  double lstm_gain = 1.0;    // orthogonal gain of the LSTM matrices (CleanRL's LSTM agent)
  double actor_gain = 0.01;  // of the mean head
  double critic_gain = 1.0;  // of the value head
  int64_t hidden = 32;
  at::ScalarType dtype = at::kFloat;
};

// Episode budget of one BR against a mixture of `components` policies.
int64_t ppo_budget_episodes(const PpoOptions& options, int64_t components);
// Sets the budget to what a gradient BR with `grad` simulates: (epochs + 1) x restarts x
// training semantics episodes per opponent component, or per opponent sample if it
// samples the opponent.
void match_gradient_budget(PpoOptions& options, const GradientBrOptions& grad);

// Generalised advantage estimation over whole episodes. rewards, values: [B, T].
// next_value [B] is the critic's value after the last step for truncated episodes;
// undefined means every episode terminates after step T - 1 (the STL game: the horizon is
// the end of the task and the terminal reward is all there is), so nothing is bootstrapped.
struct GaeResult {
  at::Tensor advantages, returns;  // [B, T]; returns = advantages + values
};
GaeResult compute_gae(const at::Tensor& rewards, const at::Tensor& values,
                      const at::Tensor& next_value, double gamma, double lambda);

// The PPO loss of one minibatch (all tensors of the same shape, e.g. [b, T]).
struct PpoLoss {
  at::Tensor total;  // policy - ent_coef * entropy + vf_coef * value
  at::Tensor policy, value, entropy;
  double approx_kl = 0;  // E[(r - 1) - log r], r = new / old probability ratio
  double clip_fraction = 0;
};
PpoLoss ppo_loss(const at::Tensor& new_log_prob, const at::Tensor& old_log_prob,
                 const at::Tensor& advantages, const at::Tensor& new_value,
                 const at::Tensor& old_value, const at::Tensor& returns, const at::Tensor& entropy,
                 const PpoOptions& options);

class PpoBestResponse final : public BestResponseOracle {
 public:
  explicit PpoBestResponse(PpoOptions options) : options_(std::move(options)) {}
  std::string name() const override { return "ppo"; }
  // BestResponse::curve: per update, the best deterministic value so far; diagnostics:
  // per update, mean_return, eval_value, policy_loss, value_loss, entropy, approx_kl,
  // clip_fraction, explained_variance, lr, episodes.
  BestResponse train(const BrRequest& request) const override;
  const PpoOptions& options() const { return options_; }

 private:
  PpoOptions options_;
};

}  // namespace stlgame::trainers
