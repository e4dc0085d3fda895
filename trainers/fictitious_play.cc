#include "trainers/fictitious_play.h"

#include <chrono>
#include <cmath>
#include <stdexcept>
#include <tuple>

#include "stlgame/error.h"
#include "trainers/matrix_game.h"

namespace stlgame::trainers {

std::string to_string(Role role) { return role == Role::kEgo ? "ego" : "opp"; }

AveragingRule parse_averaging_rule(const std::string& name) {
  if (name == "uniform") return AveragingRule::kUniform;
  if (name == "gwfp") return AveragingRule::kGeneralizedWeakened;
  if (name == "nash") return AveragingRule::kRestrictedNash;
  if (name == "robust") return AveragingRule::kRobust;
  throw UserError("unknown averaging rule '" + name +
                  "' (expected 'uniform', 'gwfp', 'nash' or 'robust')");
}

std::string to_string(AveragingRule rule) {
  switch (rule) {
    case AveragingRule::kUniform:
      return "uniform";
    case AveragingRule::kGeneralizedWeakened:
      return "gwfp";
    case AveragingRule::kRestrictedNash:
      return "nash";
    case AveragingRule::kRobust:
      return "robust";
  }
  return "?";
}

std::vector<double> FspProblem::payoff_matrix() {
  throw UserError("the 'nash' averaging rule needs a problem that has a payoff matrix");
}

ZeroSumSolution restricted_nash(const std::vector<double>& payoffs, size_t ego_count,
                                size_t opp_count, int equilibria, int k, double entropy_gap) {
  STLGAME_CHECK(equilibria >= 1, "at least one equilibrium");
  if (entropy_gap > 0) {
    STLGAME_CHECK(equilibria == 1, "the entropy-regularized equilibrium is unique");
    return solve_zero_sum_entropy_gap(payoffs, ego_count, opp_count, entropy_gap).solution;
  }
  return equilibria == 1 ? solve_zero_sum(payoffs, ego_count, opp_count)
                         : solve_zero_sum_central(payoffs, ego_count, opp_count, equilibria,
                                                  static_cast<uint64_t>(k));
}

std::pair<std::vector<double>, std::vector<double>> restricted_nash_weights(
    const std::vector<double>& payoffs, size_t ego_count, size_t opp_count, int equilibria, int k,
    double entropy_gap) {
  ZeroSumSolution s = restricted_nash(payoffs, ego_count, opp_count, equilibria, k, entropy_gap);
  return {std::move(s.row), std::move(s.col)};
}

std::vector<double> updated_weights(const std::vector<double>& weights, int k, AveragingRule rule) {
  STLGAME_CHECK(rule == AveragingRule::kUniform || rule == AveragingRule::kGeneralizedWeakened,
                "the nash and robust rules do not weight BRs by their iteration");
  std::vector<double> out(weights.size() + 1);
  if (rule == AveragingRule::kUniform) {
    for (double& w : out) w = 1.0 / static_cast<double>(out.size());
  } else {
    const double alpha = 2.0 / (k + 2.0);
    for (size_t i = 0; i < weights.size(); ++i) out[i] = (1.0 - alpha) * weights[i];
    out.back() = alpha;
  }
  return out;
}

namespace {
// The mixture of n entries that puts all weight on entry i.
std::vector<double> pure(size_t i, size_t n) {
  std::vector<double> w(n, 0.0);
  w[i] = 1.0;
  return w;
}
std::vector<double> padded(std::vector<double> w, size_t extra) {
  w.resize(w.size() + extra, 0.0);
  return w;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}
}  // namespace

// With step 1 this is target exactly: 0 * previous + 1 * target, the weights being finite.
std::vector<double> stepped_weights(const std::vector<double>& previous,
                                    const std::vector<double>& target, double step) {
  STLGAME_CHECK(step > 0 && step <= 1, "a step in (0, 1]");
  STLGAME_CHECK(previous.size() <= target.size(), "populations only grow");
  std::vector<double> out = padded(previous, target.size() - previous.size());
  for (size_t i = 0; i < out.size(); ++i) out[i] = (1.0 - step) * out[i] + step * target[i];
  return out;
}

IterationSummary play_iteration(FspProblem& problem, const std::vector<double>& ego_weights,
                                const std::vector<double>& opp_weights, int k) {
  const auto start = std::chrono::steady_clock::now();
  const int64_t steps_before = problem.simulated_steps();
  problem.add_best_responses(ego_weights, opp_weights, k);
  const size_t m = problem.members_per_iteration();
  const size_t n_ego = ego_weights.size(), n_opp = opp_weights.size();
  IterationSummary s;
  s.iteration = k;
  s.ego_average = ego_weights;
  s.opp_average = opp_weights;
  // The BRs are the first new members: entries n_ego and n_opp.
  s.br_ego_value = problem.utility(pure(n_ego, n_ego + m), padded(opp_weights, m));
  s.br_opp_value = problem.utility(padded(ego_weights, m), pure(n_opp, n_opp + m));
  s.average_value = problem.utility(padded(ego_weights, m), padded(opp_weights, m));
  if (!std::isfinite(s.br_ego_value) || !std::isfinite(s.br_opp_value) ||
      !std::isfinite(s.average_value)) {
    throw std::runtime_error("FSP iteration " + std::to_string(k) +
                             ": an expected robustness is not finite (U(BR_ego, avg_opp) " +
                             std::to_string(s.br_ego_value) + ", U(avg_ego, BR_opp) " +
                             std::to_string(s.br_opp_value) + ", U(avg, avg) " +
                             std::to_string(s.average_value) + ")");
  }
  s.gain_ego = s.br_ego_value - s.average_value;
  s.gain_opp = s.average_value - s.br_opp_value;
  s.exploitability = s.gain_ego + s.gain_opp;
  s.simulated_steps = problem.simulated_steps() - steps_before;
  s.wall_seconds = seconds_since(start);
  return s;
}

FspState run_fictitious_play(FspProblem& problem, const FspOptions& options, FspState state,
                             const IterationCallback& callback) {
  const size_t m = problem.members_per_iteration();
  const size_t n = population_size(state.next_iteration(), m);
  STLGAME_CHECK(state.ego_weights.size() == n && state.opp_weights.size() == n,
                "population sizes must match the history");
  const bool robust = options.averaging == AveragingRule::kRobust;
  STLGAME_CHECK(m == 1 || options.averaging == AveragingRule::kRestrictedNash || robust,
                "several members per iteration need the nash or the robust rule");
  STLGAME_CHECK(robust == problem.adds_robust_member(),
                "the robust rule plays, and only it plays, robust members");
  STLGAME_CHECK(options.nash_step == 1.0 || options.averaging == AveragingRule::kRestrictedNash,
                "a Nash step needs the nash rule");
  STLGAME_CHECK(
      options.nash_entropy_gap == 0 || options.averaging == AveragingRule::kRestrictedNash,
      "an entropy gap needs the nash rule");
  for (int k = state.next_iteration(); k < options.iterations; ++k) {
    const auto start = std::chrono::steady_clock::now();
    const int64_t steps_before = problem.simulated_steps();
    IterationSummary s = play_iteration(problem, state.ego_weights, state.opp_weights, k);
    if (options.averaging == AveragingRule::kRestrictedNash) {
      auto [ego, opp] = restricted_nash_weights(
          problem.payoff_matrix(), state.ego_weights.size() + m, state.opp_weights.size() + m,
          options.nash_equilibria, k + 1, options.nash_entropy_gap);
      state.ego_weights = stepped_weights(state.ego_weights, ego, options.nash_step);
      state.opp_weights = stepped_weights(state.opp_weights, opp, options.nash_step);
    } else if (robust) {
      state.ego_weights = pure(state.ego_weights.size() + m - 1, state.ego_weights.size() + m);
      state.opp_weights = pure(state.opp_weights.size() + m - 1, state.opp_weights.size() + m);
    } else {
      state.ego_weights = updated_weights(state.ego_weights, k, options.averaging);
      state.opp_weights = updated_weights(state.opp_weights, k, options.averaging);
    }
    // The whole iteration, the averaging update included.
    s.simulated_steps = problem.simulated_steps() - steps_before;
    s.wall_seconds = seconds_since(start);
    state.history.push_back(s);
    if (callback && callback(s, state) == CallbackResult::kStop) break;
  }
  return state;
}

}  // namespace stlgame::trainers
