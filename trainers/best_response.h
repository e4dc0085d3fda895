// Best-response oracles: train one player's policy against a fixed mixture of the other's.
// The FSP loop for the STL game (stl_fsp.h) calls an oracle through this interface, so
// the gradient method and PPO plug into the same loop.
#pragma once

#include <ATen/core/Tensor.h>

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "envs/scenario.h"
#include "policies/lstm_policy.h"
#include "stlgame/stl/robustness.h"
#include "trainers/fictitious_play.h"
#include "trainers/rollout.h"

namespace stlgame::trainers {

struct BrProgress {
  Role role = Role::kEgo;
  int epoch = 0;
  int epochs = 0;
  double best_value = 0;    // best expected hard utility for `role` so far
  bool worst_case = false;  // a worst-case trainee (the robust rule's robust member)
};
using BrProgressCallback = std::function<void(const BrProgress&)>;

struct BrRequest {
  const envs::Scenario* scenario = nullptr;
  int64_t init = 0;
  Role role = Role::kEgo;
  const policies::MixturePolicy* opponent = nullptr;  // fixed: frozen parameters
  uint64_t seed = 0;
  // Policies of this role to start restarts 0, 1, ... from (one each, at most the
  // trainer's restarts), if any: the previous BR or the best population members.
  std::optional<policies::LstmStack> warm_start;
  BrProgressCallback progress;
  // Stochastic components (NoiseBank): the std of the trainee's own per-step action noise
  // (0: it plays deterministically), and the bank on which the restarts are judged, which
  // must be given when the trainee or the opponent's mixture is stochastic. Training draws
  // fresh noise every epoch.
  double trainee_noise = 0;
  const NoiseBank* noise_bank = nullptr;
  // > 0: maximise the role's worst case over the opponent's components instead of its
  // expectation over the mixture (the weights only say which components count): train on
  // the soft-min over components at this temperature, -(1/t) log sum_j exp(-t u_j) of the
  // role's utilities u_j, and judge on the hard min. Deterministic players from the pair's
  // own initial states, every component each epoch (no sampling): FSP's 'robust' rule.
  double worst_case_temperature = 0;
};

struct BestResponse {
  policies::LstmStack policy;  // one component
  double value = 0;            // expected hard utility for the role (rho, or -rho)
  int best_epoch = 0;
  int best_restart = 0;         // the initialisation it came from
  int best_semantics = 0;       // the training semantics it came from (GradientBrOptions)
  int64_t simulated_steps = 0;  // joint env steps spent training
  std::vector<double> curve;    // per epoch (or update): best expected hard utility so far
  // Every restart's best parameters with its value, best first (ranked[0] is `policy`),
  // for FSP's --keep-restarts; trainers without restarts leave it empty.
  struct Ranked {
    policies::LstmStack policy;
    double value = 0;
    int restart = 0;    // initialisation
    int semantics = 0;  // training semantics
  };
  std::vector<Ranked> ranked;
  // Per-epoch or per-update training diagnostics (name -> one value each), for logs.
  std::map<std::string, std::vector<double>> diagnostics;
};

class BestResponseOracle {
 public:
  virtual ~BestResponseOracle() = default;
  virtual std::string name() const = 0;
  virtual BestResponse train(const BrRequest& request) const = 0;
};

struct GradientBrOptions {
  int epochs = 200;
  double lr = 1e-3;
  int restarts = 4;         // best of N initialisations, chosen on hard robustness
  bool warm_start = false;  // the first restarts start from BrRequest::warm_start
  // Training semantics; reporting and selection always use hard robustness. With several,
  // every initialisation (seeded or random) trains once under each, restarts x size
  // trainees in all: no one LSE temperature suits both roles of every game (docs/fsp.md).
  std::vector<stl::RobustnessOptions> train_semantics{{stl::Semantics::kLse, 10.0}};
  // 0: every mixture component once (exact expectation). N > 0: N draws per epoch and
  // restart once the mixture has more than N components (a smaller one is taken exactly).
  int64_t opponent_samples = 0;
  // > 0: every training row starts from the scenario pair's initial states plus Gaussian
  // noise of std init_noise * observation_scale in each state component, drawn afresh each
  // epoch, so the BR also trains on states next to the pair's (docs/fsp.md).
  double init_noise = 0;
  // When sampling, with init_noise or with stochastic players: the restarts are judged on
  // the exact expectation (from the pair's own initial states; with stochastic players, the
  // mean over BrRequest::noise_bank) every N epochs and the last; the best epoch is the best
  // judged one.
  int select_every = 10;
  int64_t hidden = 32;
  at::ScalarType dtype = at::kFloat;
};

// The soft-min of each row of u [R, K] at temperature t > 0, -(1/t) log sum_j exp(-t u_ij)
// [R]: within log(K) / t below the row's min, its gradient the softmax of -t u (weights
// that sum to 1, the most on the smallest entry). A worst-case BR trains on it.
at::Tensor soft_min(const at::Tensor& u, double temperature);

// Maximises E[rho] (ego) or E[-rho] (opponent) by backpropagating through the whole
// rollout: both dynamics, the opponent's (frozen but in-graph) reaction, and the spec.
// Keeps the best epoch's parameters, judged on hard robustness. A non-finite loss or
// gradient stops training with a UserError that names the epoch.
class GradientBestResponse final : public BestResponseOracle {
 public:
  explicit GradientBestResponse(GradientBrOptions options) : options_(std::move(options)) {}
  std::string name() const override { return "grad"; }
  BestResponse train(const BrRequest& request) const override;
  const GradientBrOptions& options() const { return options_; }

 private:
  GradientBrOptions options_;
};

// Pairs of components (ego_rows[p], opp_rows[p]), one batch row each, with weights.
struct PairBatch {
  std::vector<int64_t> ego_rows, opp_rows;
  std::vector<double> weights;
};
// Every pair (i, j) with ego_weights[i] * opp_weights[j] != 0, weighted by that product.
PairBatch weighted_pairs(const std::vector<double>& ego_weights,
                         const std::vector<double>& opp_weights);

// Stochastic components in pair_robustness: the std of each component of the ego and
// the opponent stack (empty: all deterministic), and the bank the expectation is taken on.
struct PairNoise {
  const NoiseBank* bank = nullptr;
  std::vector<double> ego, opp;
};

// Ego hard robustness of each pair of components of `ego` and `opp` in `pairs`. With
// stochastic components (`noise`), its mean over the bank's S sequences: S rows a pair.
std::vector<double> pair_robustness(const envs::Scenario& scenario, int64_t init,
                                    const policies::LstmStack& ego, const policies::LstmStack& opp,
                                    const PairBatch& pairs, at::TensorOptions options,
                                    int64_t* simulated_steps = nullptr,
                                    const PairNoise& noise = {});

// Expected ego hard robustness of (ego mixture, opponent mixture), exact over both
// mixtures: every pair of components with non-zero weight is one batch row (S rows, the
// mean over `bank`, when a mixture is stochastic; `bank` must then be given).
double expected_robustness(const envs::Scenario& scenario, int64_t init,
                           const policies::MixturePolicy& ego, const policies::MixturePolicy& opp,
                           at::TensorOptions options, int64_t* simulated_steps = nullptr,
                           const NoiseBank* bank = nullptr);

}  // namespace stlgame::trainers
