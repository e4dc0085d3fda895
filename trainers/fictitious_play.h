// Fictitious self-play, generic over the game: the loop sees each player's population of
// policies only through indices and weights, and a problem object that computes best
// responses and expected utilities. The STL game (stl_fsp.h) and the matrix-game test
// oracle both plug in here.
//
// Iteration k: BR_ego against the opponent's average, BR_opp against the ego's average,
// then E_k = U(BR_ego, avg_opp) - U(avg_ego, BR_opp) and the averages are updated.
// E_k >= 0 is the paper's exploitability of (avg_ego_k, avg_opp_k); with approximate BRs
// it is a lower bound on the true exploitability.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "trainers/matrix_game.h"

namespace stlgame::trainers {

enum class Role { kEgo, kOpp };
std::string to_string(Role role);

enum class AveragingRule {
  kUniform,              // uniform over the initial policy and every BR (docs/fsp.md)
  kGeneralizedWeakened,  // pi_{k+1} = (1 - a) pi_k + a BR, a = 2 / (k + 2)
  // The Nash equilibrium of the restricted game whose strategies are the policies found
  // so far (the double-oracle / PSRO meta-solver): needs FspProblem::payoff_matrix().
  kRestrictedNash,
  // Pure profiles: each player plays its robust member, the last one add_best_responses
  // appends, trained for its worst case against every member of the other's population
  // (the cutting-plane / pure-strategy double oracle: the BRs that answer it are the cuts).
  // Needs FspProblem::adds_robust_member().
  kRobust,
};
// "uniform" | "gwfp" | "nash" | "robust"
AveragingRule parse_averaging_rule(const std::string& name);
std::string to_string(AveragingRule rule);

class FspProblem {
 public:
  virtual ~FspProblem() = default;
  // Appends BR_ego (against opp_weights) to the ego population and BR_opp (against
  // ego_weights) to the opponent population. Both see the averages of iteration k.
  virtual void add_best_responses(const std::vector<double>& ego_weights,
                                  const std::vector<double>& opp_weights, int iteration) = 0;
  // Expected ego utility (rho) when both players play these mixtures.
  virtual double utility(const std::vector<double>& ego_weights,
                         const std::vector<double>& opp_weights) = 0;
  // The ego's utility of every pure pair (ego policy i, opponent policy j) of the current
  // populations, row-major [ego x opp]; only the kRestrictedNash rule asks for it.
  virtual std::vector<double> payoff_matrix();
  // Simulated joint environment steps so far (0 for problems without a simulator).
  virtual int64_t simulated_steps() const { return 0; }
  // Policies that add_best_responses appends to each population, the BR first (the others:
  // runners-up of the same training, as more strategies for the restricted game). More than
  // one only under the kRestrictedNash and kRobust rules: the FP rules weight one BR per
  // iteration.
  virtual size_t members_per_iteration() const { return 1; }
  // Whether the last member add_best_responses appends to each population is that player's
  // robust member (trained for its worst case against the other's whole population, after
  // the BRs were added to it): the kRobust rule plays it.
  virtual bool adds_robust_member() const { return false; }
};

// Population size after k iterations with m members per iteration: the initial policy
// and m per iteration.
inline size_t population_size(int k, size_t m) { return 1 + m * static_cast<size_t>(k); }

struct IterationSummary {
  int iteration = 0;
  double br_ego_value = 0;      // U(BR_ego, avg_opp)
  double br_opp_value = 0;      // U(avg_ego, BR_opp)
  double average_value = 0;     // U(avg_ego, avg_opp)
  double gain_ego = 0;          // U(BR_ego, avg_opp) - U(avg_ego, avg_opp)
  double gain_opp = 0;          // U(avg_ego, avg_opp) - U(avg_ego, BR_opp)
  double exploitability = 0;    // gain_ego + gain_opp
  double wall_seconds = 0;      // this iteration
  int64_t simulated_steps = 0;  // this iteration, all BR training and evaluation
  // The averages the BRs responded to and E_k measured: avg_ego_k, avg_opp_k.
  std::vector<double> ego_average, opp_average;
};

struct FspState {
  // Population sizes are the weight vectors' sizes; entry 0 is the initial policy, then
  // members_per_iteration() entries per iteration, the BR first.
  std::vector<double> ego_weights{1.0};
  std::vector<double> opp_weights{1.0};
  std::vector<IterationSummary> history;
  int next_iteration() const { return static_cast<int>(history.size()); }
};

struct FspOptions {
  int iterations = 50;
  AveragingRule averaging = AveragingRule::kUniform;
  // With kRestrictedNash: the averages are the mean of this many equilibria of the
  // restricted game (solve_zero_sum_central), not the LP's vertex alone.
  int nash_equilibria = 1;
  // With kRestrictedNash: the averages move this step toward the restricted game's
  // equilibrium, avg_{k+1} = (1 - step) avg_k + step Nash_{k+1} (1: the equilibrium itself).
  // A profile's exploitability is convex in it (zero-sum), so the smoothed average is never
  // more exploitable than the equilibria it mixes are on average (docs/fsp.md).
  double nash_step = 1.0;
  // With kRestrictedNash and > 0: the equilibrium is the restricted game's
  // entropy-regularized one whose gap is this (solve_zero_sum_entropy_gap), which plays
  // every member that does nearly as well as the best, instead of an LP vertex; with
  // nash_equilibria 1 only (it is unique).
  double nash_entropy_gap = 0;
};

enum class CallbackResult { kContinue, kStop };
using IterationCallback = std::function<CallbackResult(const IterationSummary&, const FspState&)>;

// Iteration k up to, not including, the averaging update: appends BR_ego against
// opp_weights and BR_opp against ego_weights (the averages avg_ego_k, avg_opp_k, one entry
// per population member; the BR is the first new member) and measures E_k, the gains and the three
// utilities (wall_seconds and simulated_steps: this part's). A non-finite utility is an error.
// `stlgame exploit` calls this alone; run_fictitious_play calls it and then updates.
IterationSummary play_iteration(FspProblem& problem, const std::vector<double>& ego_weights,
                                const std::vector<double>& opp_weights, int k);

// Runs iterations state.next_iteration() .. options.iterations - 1 and returns the final
// state. The callback runs after every iteration (checkpointing, progress, early stop).
FspState run_fictitious_play(FspProblem& problem, const FspOptions& options, FspState state,
                             const IterationCallback& callback = {});

// The averaging rule's weights after appending one BR to a population with `weights`,
// at iteration k (uniform and gwfp: the rule depends on nothing else).
std::vector<double> updated_weights(const std::vector<double>& weights, int k, AveragingRule rule);

// (1 - step) * previous + step * target, previous padded with zeros to target's size (a
// population that has grown since): the --nash-step update.
std::vector<double> stepped_weights(const std::vector<double>& previous,
                                    const std::vector<double>& target, double step);

// Both players' restricted-game Nash weights for a payoff matrix [ego x opp], row-major:
// the averages of iteration k. With equilibria > 1 the mean of that many equilibria
// (solve_zero_sum_central, shuffled with seed k, so a resumed run and `stlgame meta-game`
// find the same ones). With entropy_gap > 0 instead the entropy-regularized equilibrium
// of that gap (equilibria must be 1).
ZeroSumSolution restricted_nash(const std::vector<double>& payoffs, size_t ego_count,
                                size_t opp_count, int equilibria = 1, int k = 0,
                                double entropy_gap = 0);
std::pair<std::vector<double>, std::vector<double>> restricted_nash_weights(
    const std::vector<double>& payoffs, size_t ego_count, size_t opp_count, int equilibria = 1,
    int k = 0, double entropy_gap = 0);

}  // namespace stlgame::trainers
