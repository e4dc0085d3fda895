// LSTM policies, stacked: K independent LSTM policies whose parameters live in [K, ...]
// tensors, so a batch whose rows play different components costs the same number of ops
// as a batch that plays one. A single policy is a stack of one; a fictitious-play average
// is a stack of all its components plus weights (MixturePolicy); N restarts of a best
// response train as one stack of N.
//
// Each step takes the observation [own state, other's state] / scale (optionally squashed
// by tanh, ObservationInput), carries (h, c), and outputs mid + half_range * tanh(head(h)):
// actions stay within the bounds and the gradient never vanishes at a clamp. Stepping is
// incremental, so a rollout is O(T).
#pragma once

#include <ATen/core/Generator.h>
#include <ATen/core/Tensor.h>

#include <string>
#include <utility>
#include <vector>

#include "policies/actor.h"

namespace stlgame::policies {

// How a policy reads its observation [own state, other's state] ([B, 2 n]): the input is
// obs / scale, and with `tanh` tanh(obs / scale), which keeps every input in (-1, 1)
// however far the players fly (the scenario's `observation_scale` and
// `observation_squash`). Not to be confused with the squash of the actions into their
// bounds (LstmEpisode::squash), which every policy has.
struct ObservationInput {
  at::Tensor scale;  // [2 n]
  bool tanh = false;
};

struct LstmShape {
  int64_t obs_dim = 0;     // 2 n: own state then the other player's
  int64_t action_dim = 0;  // m
  int64_t hidden = 32;
};

// The parameters of K policies. Layout (documented for export and checkpoints):
//   w      [K, 4H, obs + H]  gates (input, forget, cell, output) of [obs / scale, h]
//   b      [K, 4H]
//   head_w [K, m, H]
//   head_b [K, m]
struct LstmStack {
  at::Tensor w, b, head_w, head_b;

  int64_t count() const { return w.size(0); }
  LstmShape shape() const;
  std::vector<at::Tensor> parameters() const { return {w, b, head_w, head_b}; }

  // K freshly initialised policies (PyTorch's LSTM init, U(-1/sqrt(H), 1/sqrt(H))).
  static LstmStack random(int64_t count, const LstmShape& shape, at::Generator& gen,
                          at::TensorOptions options);
  // Components [first, first + n) as a new stack sharing storage.
  LstmStack slice(int64_t first, int64_t n) const;
  // Deep copy, detached from any graph.
  LstmStack clone() const;
  // Stacks of the same shape, concatenated.
  static LstmStack concat(const std::vector<LstmStack>& parts);
  LstmStack to(at::TensorOptions options) const;
  void set_requires_grad(bool on);

  // Atomic checkpoint files (temp file + rename); load checks the shape.
  void save(const std::string& path) const;
  static LstmStack load(const std::string& path, at::TensorOptions options);
};

// One LSTM step from pre-activation gates [B, 4H] (input, forget, cell, output) and the
// cell state c [B, H]: c' = sigmoid(f) c + sigmoid(i) tanh(g), h' = sigmoid(o) tanh(c').
// Returns (h', c'), as tensor ops: the reference definition. On CPU, LstmEpisode runs the
// whole step (this cell included) as one fused node instead (lstm_policy.cc).
std::pair<at::Tensor, at::Tensor> lstm_cell(const at::Tensor& gates, const at::Tensor& c);

// How the rows of an episode batch map to the components of a stack (LstmEpisode).
// kGroups: any rows -> components map; the rows are kept sorted by component, so each
// component plays its rows as one GEMM (no per-row copies of the weights).
enum class RowLayout { kShared, kBlocks, kTiles, kGroups };

// The per-episode state of a batch of rows, each row playing one component of a stack.
class LstmEpisode final : public Actor {
 public:
  // rows [B] (long): the component each row plays (any order; kGroups). Undefined means a
  // regular layout: contiguous blocks (rows [c * B/K, (c + 1) * B/K) play component c;
  // with K = 1 every row plays the one policy) or, with `tiled`, row i plays component
  // i % K. Every layout runs as at most K dense GEMMs per step.
  LstmEpisode(const LstmStack& stack, const at::Tensor& rows, bool tiled, int64_t batch,
              const at::Tensor& action_low, const at::Tensor& action_high,
              const ObservationInput& input);
  // obs [B, obs_dim] -> action [B, m]; advances (h, c).
  // squash(pre_squash(obs)), one fused node on CPU.
  at::Tensor act(const at::Tensor& obs) override;
  // The head's output before the bounds, [B, m]; advances (h, c).
  at::Tensor pre_squash(const at::Tensor& obs);
  // mid + half_range * tanh(u): the action for a pre-squash value u.
  at::Tensor squash(const at::Tensor& u) const;
  at::Tensor hidden() const;  // [B, H], after the last step, in the caller's row order
  const at::Tensor& half_range() const { return half_; }
  // A stochastic policy: from now on, step t acts squash(pre_squash(obs) + noise[:, t]),
  // noise [B, steps, m] in the caller's row order (already scaled by the std), so the
  // gradient reaches the parameters through the noisy action (reparameterization).
  // Undefined: deterministic again.
  void set_action_noise(at::Tensor noise);

 private:
  at::Tensor fused_step(const at::Tensor& obs, bool squash);  // the CPU path of both
  // The gates read observation_input(obs) * inv_scale_: obs * (1 / scale) without the
  // ObservationInput's tanh; with it tanh(obs * tanh_inv_scale_), and inv_scale_ is ones,
  // so that the fused kernel (which always multiplies by inv_scale_) serves both.
  at::Tensor observation_input(const at::Tensor& obs) const;
  at::Tensor pre_squash_input(const at::Tensor& x);  // pre_squash of observation_input(obs)
  // [B, ...] from the caller's row order to the order of h_ and c_, and back (kGroups
  // sorts the rows by component; the other layouts keep them as they are).
  at::Tensor to_state_order(const at::Tensor& x) const;
  at::Tensor to_row_order(const at::Tensor& x) const;
  RowLayout layout_ = RowLayout::kShared;
  int64_t count_ = 1;  // components of the stack
  // kShared: [in, 4H], [4H], [H, m], [m]; the others: [K, in, 4H], [K, 1, 4H], [K, H, m],
  // [K, 1, m].
  at::Tensor w_, b_, hw_, hb_;
  // kGroups: component c plays sorted rows [offsets_[c], offsets_[c + 1]); order_ [B]
  // (sorted position -> row) and inverse_ (row -> sorted position).
  std::vector<int64_t> offsets_;
  at::Tensor order_, inverse_;
  at::Tensor h_, c_;  // [B, H]; kGroups: in sorted order
  at::Tensor mid_, half_, inv_scale_, tanh_inv_scale_;
  at::Tensor noise_;     // set_action_noise's [B, steps, m], or undefined
  int64_t noise_t_ = 0;  // the next step's slice of noise_
};

// The Gaussian variant, PPO's actor-critic. The same LSTM and head as the deterministic
// policy give the mean mu of a pre-squash Gaussian u ~ N(mu, exp(log_std)) with a
// state-independent log_std; the action is mid + half_range * tanh(u), so it stays within
// the bounds, and a critic head reads the same hidden state. Setting u = mu gives `lstm`,
// an ordinary deterministic LstmStack: that is what a PPO best response hands to FSP.
struct GaussianLstmPolicy {
  LstmStack lstm;      // one component: the shared LSTM and the actor (mean) head
  at::Tensor log_std;  // [m]
  at::Tensor value_w;  // [1, H]
  at::Tensor value_b;  // [1]

  std::vector<at::Tensor> parameters() const {
    return {lstm.w, lstm.b, lstm.head_w, lstm.head_b, log_std, value_w, value_b};
  }
  void set_requires_grad(bool on);

  // Orthogonal init (CleanRL): the LSTM's input and recurrent matrices with `lstm_gain`,
  // the actor head with `actor_gain`, the critic head with `critic_gain`, biases 0.
  static GaussianLstmPolicy orthogonal(const LstmShape& shape, at::Generator& gen,
                                       at::TensorOptions options, double lstm_gain,
                                       double actor_gain, double critic_gain, double init_log_std);
};

// log N(u; mu, std) summed over the action, minus the log-Jacobian of the squash
// a = mid + half * tanh(u), so that it is the log-density of the action a itself.
// u, mu: [..., m]; log_std, half: [m]. Returns [...].
at::Tensor squashed_gaussian_log_prob(const at::Tensor& u, const at::Tensor& mu,
                                      const at::Tensor& log_std, const at::Tensor& half);

// Samples u ~ N(mu, std) each step and records what PPO needs; no autograd graph.
class GaussianLstmEpisode final : public Actor {
 public:
  GaussianLstmEpisode(const GaussianLstmPolicy& policy, int64_t batch, const at::Tensor& action_low,
                      const at::Tensor& action_high, const ObservationInput& input,
                      at::Generator gen);
  at::Tensor act(const at::Tensor& obs) override;

  // Per step, stacked to [B, T, ...]: observations [B, T, obs_dim], pre-squash samples
  // [B, T, m], their log-probabilities [B, T] and the critic's values [B, T].
  at::Tensor observations() const;
  at::Tensor samples() const;
  at::Tensor log_probs() const;
  at::Tensor values() const;

 private:
  const GaussianLstmPolicy& policy_;
  LstmEpisode mean_;
  at::Generator gen_;
  std::vector<at::Tensor> obs_, u_, log_prob_, value_;
};

// Re-runs the actor-critic over whole episodes from the zero state (differentiably):
// the recorded raw observations obs [B, T, obs_dim] (GaussianLstmEpisode::observations,
// unscaled; `input` is applied here, as in the episode) and pre-squash actions u [B, T, m]
// give log-probabilities [B, T], values [B, T] and the Gaussian's entropy
// (state-independent, a scalar).
struct GaussianEvaluation {
  at::Tensor log_prob, value, entropy;
};
GaussianEvaluation evaluate_episodes(const GaussianLstmPolicy& policy, const at::Tensor& obs,
                                     const at::Tensor& u, const at::Tensor& action_low,
                                     const at::Tensor& action_high, const ObservationInput& input);

// `batch` component indices [batch] (kLong) drawn by `weights` with replacement: the
// component each episode row of a mixture plays. One component draws nothing from `gen`.
// (The BR trainers draw their sampled opponents from a weights tensor of their own.)
at::Tensor sample_components(const std::vector<double>& weights, int64_t batch, at::Generator& gen);

// A fictitious-play average policy: components and their FP weights. At the start of an
// episode each batch row plays one component.
struct MixturePolicy {
  LstmStack stack;
  std::vector<double> weights;  // sums to 1, one per component
  // Per component, the std of the Gaussian noise it adds to its pre-squash action every
  // step (stochastic components, trainers::NoiseBank); empty: every component deterministic.
  std::vector<double> noise{};

  double component_noise(size_t c) const { return noise.empty() ? 0.0 : noise[c]; }
  bool stochastic() const;

  at::Tensor sample_rows(int64_t batch, at::Generator& gen) const {
    return sample_components(weights, batch, gen);
  }
};

}  // namespace stlgame::policies
