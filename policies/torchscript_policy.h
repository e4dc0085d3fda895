// Policies as TorchScript files: the way Nash policies leave the framework, and the way
// policies written elsewhere (a hand-written pursuer in Python, say) come back in for
// evaluation. docs/torchscript.md describes the interface; in short, a file is a
// torch.jit module with
//
//   attributes  interface_version: int, num_policies: int, weights: Tensor [K] (float64),
//               obs_dim: int (2 n), action_dim: int (m), action_low / action_high: Tensor [m],
//               dt: float, scenario: str, role: str ("ego" | "opp")
//   methods     initial_state(batch: int) -> Tuple[Tensor, Tensor]
//               step(k: int, obs: Tensor, h: Tensor, c: Tensor) -> Tuple[Tensor, Tensor, Tensor]
//
// where obs [B, 2 n] is the raw (unscaled) [own state, other player's state] and step
// returns (action [B, m], h, c) for mixture component k. A single policy has K = 1.
//
// The jit headers stay in the .cc file: this header only needs ATen's Tensor.
#pragma once

#include <ATen/core/Generator.h>
#include <ATen/core/Tensor.h>

#include <memory>
#include <string>
#include <vector>

#include "envs/scenario.h"
#include "policies/actor.h"
#include "policies/lstm_policy.h"

namespace stlgame::policies {

inline constexpr int64_t kTorchScriptInterfaceVersion = 1;

// What a policy file says about itself, beside its size attributes.
struct PolicyMetadata {
  std::string scenario;                         // the scenario's name, e.g. "vehicles"
  std::string role;                             // "ego" or "opp"
  double dt = 0;                                // seconds per step
  std::vector<double> action_low, action_high;  // m each
  std::string source;                           // free text: where the policy came from
};

// The metadata of `scenario` for `role`.
PolicyMetadata scenario_metadata(const envs::Scenario& scenario, const std::string& role,
                                 const std::string& source);

// Writes the K policies of `stack` with mixture weights (K values, summing to 1) as a
// self-contained TorchScript module, atomically (temp file + rename). The module holds
// the observation scale [2 n] (`obs_scale`, applied inside step) and `obs_squash`, and
// reproduces LstmEpisode::act: gates (i, f, g, o) of [x, h] with x = obs / scale (tanh of
// it with observation_squash), action
// mid + half * tanh(head(h)). Parameters keep the stack's dtype. UserError if the file
// cannot be written.
void export_torchscript(const LstmStack& stack, const std::vector<double>& weights,
                        const std::vector<double>& observation_scale, bool observation_squash,
                        const PolicyMetadata& metadata, const std::string& path);

// A loaded policy file, validated against the interface. Immutable once loaded; each
// episode batch gets its own Actor.
class TorchScriptPolicy {
 public:
  // UserError if the file is missing, not TorchScript, or lacks part of the interface
  // (a method, an attribute, a signature, consistent sizes), naming what is wrong.
  static std::shared_ptr<const TorchScriptPolicy> load(const std::string& path);

  const std::string& path() const { return path_; }
  int64_t num_policies() const { return num_policies_; }
  const std::vector<double>& weights() const { return weights_; }
  int64_t obs_dim() const { return obs_dim_; }
  int64_t action_dim() const { return action_dim_; }
  const PolicyMetadata& metadata() const { return metadata_; }

  // UserError unless the file fits `scenario` for `role`: obs_dim = 2 n, action_dim = m,
  // the scenario name, the action bounds, dt and the role. `what` names the file's use in
  // messages (e.g. "--opp").
  void check_compatible(const envs::Scenario& scenario, const std::string& role,
                        const std::string& what) const;

  // A fresh episode of `batch` rows. Each row plays the component `rows[i]` (long [B]);
  // sample_rows draws them from `weights`. Actions are returned in `options`' dtype and
  // clamped to the file's bounds (a no-op for exported policies).
  std::unique_ptr<Actor> episode(const at::Tensor& rows, at::TensorOptions options) const;
  at::Tensor sample_rows(int64_t batch, at::Generator& gen) const;

  struct Module;  // the torch::jit::Module, opaque here to keep the jit headers out

 private:
  std::shared_ptr<Module> module_;
  std::string path_;
  int64_t num_policies_ = 0, obs_dim_ = 0, action_dim_ = 0;
  std::vector<double> weights_;
  PolicyMetadata metadata_;
};

}  // namespace stlgame::policies
