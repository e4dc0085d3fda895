// Refining a mixed profile by simultaneous gradient play on its components (particles).
//
// A restricted-game equilibrium mixes members that were each trained against an earlier
// average, and an exploitability check finds most of what it gains by fine-tuning
// population members against the final mixtures (docs/fsp.md, "Refining a profile").
// Here every component of both mixtures moves at once, the mixture weights held, one Adam
// optimiser per player, under one of two objectives:
//   kValue           each ego component ascends its expected robustness against the
//                    opponent's mixture, each opponent component descends it against the
//                    ego's: the Wasserstein part of the particle dynamics for mixed
//                    equilibria of continuous games (Domingo-Enrich et al., 2020);
//   kExploitability  the same, and two exploiters train beside the components: an ego
//                    policy that ascends U(exploiter, q) and an opponent policy that
//                    descends U(p, exploiter). The opponent's components also descend
//                    U(ego exploiter, q), so they move to counter the best answer to their
//                    mixture, and the ego's also ascend U(p, opp exploiter). The
//                    exploiters' gains are the profile's exploitability against them.
// Each pair of policies is one batch row, weighted by the product of their weights, so
// every expectation is exact, and each player's gradient flows through the other's
// (trained, in-graph) reaction.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <functional>
#include <vector>

#include "envs/scenario.h"
#include "policies/lstm_policy.h"
#include "stlgame/stl/robustness.h"

namespace stlgame::trainers {

enum class RefineObjective { kValue, kExploitability };

struct RefineOptions {
  RefineObjective objective = RefineObjective::kValue;
  int epochs = 200;
  double lr = 1e-3;  // Adam, one optimiser per player's components (and one per exploiter)
  // kExploitability: the exploiters' own Adam steps before each joint step, so that they
  // keep up with the components they exploit (two time scales).
  int exploiter_steps = 0;
  // Training semantics: the objective is the mean of the spec's robustness under each.
  // The curves report hard robustness.
  std::vector<stl::RobustnessOptions> train_semantics{{stl::Semantics::kLse, 10.0}};
  at::ScalarType dtype = at::kFloat;
};

struct RefineProgress {
  int epoch = 0;
  int epochs = 0;
  double value = 0;       // the profile's expected hard robustness before this epoch's step
  double gap = 0;         // its gap among the components (RefinedProfile::gap)
  double exploiters = 0;  // kExploitability: the exploiters' gains together
};

struct RefinedProfile {
  // The components after the last step, in the order of the mixtures given (weights as
  // given).
  policies::LstmStack ego, opp;
  // Per epoch 0..epochs (the last after the last step), for the components of that epoch:
  // the expected hard robustness of the profile, and its gap among the components, what
  // the best single component of each side gains against the other's mixture, together:
  // max_i (A q)_i - min_j (p^T A)_j >= 0, with A the components' hard payoff matrix.
  std::vector<double> value, gap;
  // Per epoch, the training objective J that epoch's joint step follows (the last epoch
  // takes none): under kValue sum_ij p_i q_j rho(i, j), under kExploitability that plus
  // U(ego exploiter, q) + U(p, opp exploiter), each the mean over the training semantics.
  std::vector<double> objective;
  // kExploitability: the exploiters after the last step, and per epoch their gains
  // together, U(ego exploiter, q) - U(p, opp exploiter) (hard robustness), measured after
  // the exploiters' own steps of the epoch, before its joint step; the last epoch takes no
  // steps, so its gains are those against the components' last joint step.
  policies::LstmStack ego_exploiter, opp_exploiter;
  std::vector<double> exploiters;
  int64_t simulated_steps = 0;
};

// Refines (ego, opp), every weight > 0, for options.epochs simultaneous Adam steps. Under
// kExploitability the exploiters start from `ego_exploiter` and `opp_exploiter` (one
// policy each; e.g. the population members that do best against the other's mixture).
// A non-finite objective or gradient stops with a UserError that names the epoch.
RefinedProfile refine_profile(const envs::Scenario& scenario, int64_t init,
                              const policies::MixturePolicy& ego,
                              const policies::MixturePolicy& opp, const RefineOptions& options,
                              const std::function<void(const RefineProgress&)>& progress = {},
                              const policies::LstmStack* ego_exploiter = nullptr,
                              const policies::LstmStack* opp_exploiter = nullptr);

}  // namespace stlgame::trainers
