// The STL game as a fictitious-play problem: two populations of LSTM policies (entry 0 a
// random initial policy, then per iteration the BR, and with keep_restarts > 1 the BR's
// best runner-up restarts), best responses from any BestResponseOracle, and exact
// expected hard robustness over both mixtures.
//
// Every policy is a checkpoint file in `policy_dir` (ego_003.pt, opp_003.pt, ...), written
// atomically as soon as it is trained. All randomness is derived from (seed, iteration,
// role), so a resumed run retrains an interrupted iteration exactly as it was.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "trainers/best_response.h"
#include "trainers/fictitious_play.h"

namespace stlgame::trainers {

// BR_ego and BR_opp of one FSP iteration, on two threads that split the cores when
// `parallel` (an exception in either is rethrown after both finish), else one after the
// other.
std::pair<BestResponse, BestResponse> train_best_responses(const BestResponseOracle& oracle,
                                                           const BrRequest& ego_req,
                                                           const BrRequest& opp_req, bool parallel);

// The ego's hard robustness of every pair (ego[i], opp[j]), row-major [ego x opp]: the
// restricted game that the 'nash' averaging rule solves. One batch row per pair.
std::vector<double> population_payoffs(const envs::Scenario& scenario, int64_t init,
                                       const std::vector<policies::LstmStack>& ego,
                                       const std::vector<policies::LstmStack>& opp,
                                       at::TensorOptions options,
                                       int64_t* simulated_steps = nullptr);

// The mixture of `parts` with `weights` (one each), components of zero weight left out:
// they cannot be played, and a BR against the mixture would simulate their rows for
// nothing (the 'nash' rule's averages have small supports). Component c of the result is
// parts[played_members(weights)[c]].
policies::MixturePolicy played_mixture(const std::vector<policies::LstmStack>& parts,
                                       const std::vector<double>& weights);
std::vector<int64_t> played_members(const std::vector<double>& weights);

struct StlFspOptions {
  int64_t init = 0;  // initial-condition pair
  uint64_t seed = 0;
  bool parallel_best_responses = true;  // train BR_ego and BR_opp on two threads
  int64_t hidden = 32;
  at::ScalarType dtype = at::kFloat;
  // The warm start offered to the oracle (used when its options ask for one): false, the
  // role's previous BR; true, the role's population members that do best against the
  // other's average (a BR seeded there never does worse than the population already does),
  // the `warm_members` best of them, one restart each.
  bool warm_from_best_member = false;
  size_t warm_members = 1;
  // Members each BR adds to its population: the BR and its keep_restarts - 1 best
  // runner-up restarts (BestResponse::ranked), more strategies for the restricted game at
  // no extra BR training (robust members train against them all). The oracle must rank at
  // least this many.
  size_t keep_restarts = 1;
  // Stochastic components (NoiseBank): > 0, every member plays with per-step Gaussian noise
  // of this std on its pre-squash action, and every expectation is the mean over
  // `noise_samples` sequences a player drawn from the seed. Members that
  // add_best_responses adds play deterministically instead when
  // `deterministic_best_responses` (the independent check: a best response need not
  // randomize, so its trainee is deterministic).
  double action_noise = 0;
  int64_t noise_samples = 8;
  bool deterministic_best_responses = false;
  // The 'robust' averaging rule: after the BRs, add_best_responses trains one more member
  // per player, for its worst case against every member of the other's population (the new
  // BRs included; BrRequest::worst_case_temperature), and appends it last. Its warm start
  // (when the oracle warm-starts) is the previous robust member, or with
  // warm_from_best_member the warm_members members with the best worst cases in the
  // restricted game.
  bool robust_members = false;
  double robust_temperature = 50;
  // The members add_best_responses appends to each population per iteration: the BR, its
  // keep_restarts - 1 runners-up and the robust member.
  size_t members_per_iteration() const { return keep_restarts + (robust_members ? 1 : 0); }
};

class StlFspProblem final : public FspProblem {
 public:
  StlFspProblem(const envs::Scenario& scenario, const BestResponseOracle& oracle,
                StlFspOptions options, std::string policy_dir, BrProgressCallback progress = {});

  void add_best_responses(const std::vector<double>& ego_weights,
                          const std::vector<double>& opp_weights, int iteration) override;
  double utility(const std::vector<double>& ego_weights,
                 const std::vector<double>& opp_weights) override;
  std::vector<double> payoff_matrix() override;
  int64_t simulated_steps() const override { return simulated_steps_; }
  size_t members_per_iteration() const override { return options_.members_per_iteration(); }
  bool adds_robust_member() const override { return options_.robust_members; }

  // Reloads the first `count` policies of each population from policy_dir (resume).
  void load_populations(size_t count) { load_populations_from(policy_dir_, count); }
  void load_populations_from(const std::string& dir, size_t count);
  // Appends policies from elsewhere to the populations, as many to each (`stlgame
  // refine`'s refined components, which `exploit --refined` checks), each checked as a
  // loaded policy is (`paths` name them in errors). The restricted game is not grown over
  // them: payoff_matrix() serves only populations grown by whole iterations.
  void append_members(const std::vector<policies::LstmStack>& ego,
                      const std::vector<policies::LstmStack>& opp,
                      const std::vector<std::string>& paths);
  void set_progress(BrProgressCallback progress) { progress_ = std::move(progress); }
  // The mixture of `role`'s first weights.size() policies, zero-weight ones left out.
  policies::MixturePolicy mixture(Role role, const std::vector<double>& weights) const;
  const std::vector<policies::LstmStack>& population(Role role) const {
    return role == Role::kEgo ? ego_ : opp_;
  }
  // The role's BR of the last iteration, the first of the members it added (its kept
  // runners-up follow it); none before the first iteration.
  std::optional<policies::LstmStack> previous_best_response(Role role) const;
  // The two BRs of the last iteration (training curve, diagnostics, budget), for logs.
  const BestResponse& last_best_response(Role role) const {
    return role == Role::kEgo ? last_ego_ : last_opp_;
  }
  // The robust members' training of the last iteration (options.robust_members), for logs.
  const BestResponse& last_robust_member(Role role) const {
    return role == Role::kEgo ? last_robust_ego_ : last_robust_opp_;
  }

  // UserError unless `stack` is one policy of this run's shape with finite weights.
  void check_loaded_policy(const policies::LstmStack& stack, const std::string& path) const;

  static std::string policy_path(const std::string& dir, Role role, size_t index);
  // The seed of the policy at `index` of `role`'s population (0 = the initial policy).
  static uint64_t derived_seed(uint64_t seed, size_t index, Role role);

  // The indices of `role`'s `count` population members (all, if fewer) with the highest
  // expected utility for `role` against the other player's average `other_weights`, best
  // first (ties: the lower index first).
  std::vector<size_t> best_members(Role role, const std::vector<double>& other_weights,
                                   size_t count);

 private:
  const envs::Scenario& scenario_;
  const BestResponseOracle& oracle_;
  StlFspOptions options_;
  std::string policy_dir_;
  BrProgressCallback progress_;
  // Grows the cached restricted game to the current populations, in the steps the
  // populations grew by (the initial policies, then members_per_iteration() at a time), so
  // a resumed run evaluates the same batches as one that was never stopped.
  void extend_payoffs();

  std::vector<policies::LstmStack> ego_, opp_;
  // Per member, the std of its action noise (StlFspOptions::action_noise), and the bank the
  // expectations are taken on (drawn only when the members are stochastic).
  std::vector<double> ego_noise_, opp_noise_;
  NoiseBank bank_;
  PairNoise pair_noise() const { return {&bank_, ego_noise_, opp_noise_}; }
  double best_response_noise() const {
    return options_.deterministic_best_responses ? 0.0 : options_.action_noise;
  }
  // A request for `role`'s member at population slot `slot` (its seed) against `against`.
  BrRequest request(Role role, const policies::MixturePolicy& against, size_t slot,
                    std::optional<policies::LstmStack> warm_start) const;
  // `role`'s members at `indices`, in that order, as one stack (warm starts).
  policies::LstmStack members(Role role, const std::vector<size_t>& indices) const;
  // The indices of `role`'s `count` members (all, if fewer) with the best worst case
  // against the other's whole population in the restricted game, best first.
  std::vector<size_t> best_guaranteed_members(Role role, size_t count);
  BestResponse last_ego_, last_opp_, last_robust_ego_, last_robust_opp_;
  // payoff_matrix() of the first payoff_size_ members of each population, row-major.
  std::vector<double> payoffs_;
  size_t payoff_size_ = 0;
  // The members of the populations load_populations restored whose games were paid.
  size_t loaded_size_ = 0;
  int64_t simulated_steps_ = 0;
};

}  // namespace stlgame::trainers
