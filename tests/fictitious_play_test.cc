// The FSP loop on matrix games with an exact best-response oracle, where the equilibrium
// is known: exploitability must fall and the averages must approach the Nash mixture.
#include "trainers/fictitious_play.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>

namespace stlgame::trainers {
namespace {

// Row player (ego) maximises x^T A y; populations are pure strategies.
class MatrixGame final : public FspProblem {
 public:
  explicit MatrixGame(Eigen::MatrixXd payoff) : a_(std::move(payoff)), ego_{0}, opp_{0} {}
  void add_best_responses(const std::vector<double>& ego_w, const std::vector<double>& opp_w,
                          int) override {
    Eigen::Index best_row = 0, best_col = 0;
    (a_ * mixed(opp_w, opp_, a_.cols())).maxCoeff(&best_row);
    (mixed(ego_w, ego_, a_.rows()).transpose() * a_).minCoeff(&best_col);
    ego_.push_back(static_cast<int>(best_row));
    opp_.push_back(static_cast<int>(best_col));
  }
  double utility(const std::vector<double>& ego_w, const std::vector<double>& opp_w) override {
    return mixed(ego_w, ego_, a_.rows()).dot(a_ * mixed(opp_w, opp_, a_.cols()));
  }
  // The mixed strategy over actions that population weights `w` induce.
  static Eigen::VectorXd mixed(const std::vector<double>& w, const std::vector<int>& pop,
                               Eigen::Index n) {
    Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
    for (size_t i = 0; i < w.size(); ++i) x(pop[i]) += w[i];
    return x;
  }
  // True exploitability of a profile: max_row (A y) - min_col (x^T A).
  double exploitability(const Eigen::VectorXd& x, const Eigen::VectorXd& y) const {
    return (a_ * y).maxCoeff() - (x.transpose() * a_).minCoeff();
  }
  const std::vector<int>& ego() const { return ego_; }
  const std::vector<int>& opp() const { return opp_; }

 private:
  Eigen::MatrixXd a_;
  std::vector<int> ego_, opp_;
};

Eigen::MatrixXd rock_paper_scissors() {
  Eigen::MatrixXd rps(3, 3);
  rps << 0, -1, 1, 1, 0, -1, -1, 1, 0;
  return rps;
}

TEST(FictitiousPlay, RockPaperScissorsConvergesToUniform) {
  MatrixGame game(rock_paper_scissors());
  FspOptions options;
  options.iterations = 2000;
  const FspState state = run_fictitious_play(game, options, FspState{});
  ASSERT_EQ(state.history.size(), 2000u);
  // Iteration 0 from pure "rock" vs "rock": BR paper vs paper, exploitability 2.
  EXPECT_DOUBLE_EQ(state.history[0].exploitability, 2.0);
  for (const auto& s : state.history) {
    EXPECT_GE(s.exploitability, -1e-12);  // exact BRs: E_k is the true exploitability
  }
  const Eigen::VectorXd x = MatrixGame::mixed(state.ego_weights, game.ego(), 3);
  const Eigen::VectorXd y = MatrixGame::mixed(state.opp_weights, game.opp(), 3);
  // Brown-Robinson FP converges at about O(1/sqrt(k)) (Karlin's conjecture holds for
  // RPS-like games in practice): 0.065 after 400 iterations, below 0.05 by 2000.
  EXPECT_LT(game.exploitability(x, y), 0.05);
  EXPECT_LT(state.history.back().exploitability, 0.05);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(x(i), 1.0 / 3.0, 0.03);
    EXPECT_NEAR(y(i), 1.0 / 3.0, 0.03);
  }
}

TEST(FictitiousPlay, BiasedMatchingPenniesApproachesItsMixedEquilibrium) {
  // Ego wins 2 on (H, H), 1 on (T, T), loses 1 otherwise: equilibrium x = y = (0.4, 0.6),
  // value 0.2.
  Eigen::MatrixXd a(2, 2);
  a << 2, -1, -1, 1;
  MatrixGame game(a);
  FspOptions options;
  options.iterations = 3000;
  const FspState state = run_fictitious_play(game, options, FspState{});
  const Eigen::VectorXd x = MatrixGame::mixed(state.ego_weights, game.ego(), 2);
  const Eigen::VectorXd y = MatrixGame::mixed(state.opp_weights, game.opp(), 2);
  EXPECT_NEAR(x(0), 0.4, 0.03);
  EXPECT_NEAR(y(0), 0.4, 0.03);
  EXPECT_NEAR(state.history.back().average_value, 0.2, 0.03);
  EXPECT_LT(game.exploitability(x, y), 0.05);
}

TEST(FictitiousPlay, AveragingRules) {
  EXPECT_EQ(updated_weights({1.0}, 0, AveragingRule::kUniform), (std::vector<double>{0.5, 0.5}));
  const auto w = updated_weights({0.5, 0.5}, 1, AveragingRule::kUniform);
  for (double v : w) EXPECT_DOUBLE_EQ(v, 1.0 / 3.0);
  // GWFP, alpha_k = 2 / (k + 2): k = 0 replaces the initial policy entirely.
  EXPECT_EQ(updated_weights({1.0}, 0, AveragingRule::kGeneralizedWeakened),
            (std::vector<double>{0.0, 1.0}));
  const auto g = updated_weights({0.0, 1.0}, 1, AveragingRule::kGeneralizedWeakened);
  EXPECT_DOUBLE_EQ(g[1], 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(g[2], 2.0 / 3.0);
  EXPECT_THROW(parse_averaging_rule("mean"), std::runtime_error);
}

TEST(FictitiousPlay, ResumingFromAStateContinuesTheSameCurve) {
  const Eigen::MatrixXd rps = rock_paper_scissors();
  MatrixGame full(rps);
  FspOptions options;
  options.iterations = 30;
  const FspState whole = run_fictitious_play(full, options, FspState{});
  MatrixGame split(rps);
  options.iterations = 12;
  FspState half = run_fictitious_play(split, options, FspState{});
  options.iterations = 30;
  const FspState rest = run_fictitious_play(split, options, half);
  ASSERT_EQ(rest.history.size(), 30u);
  for (size_t k = 0; k < 30; ++k) {
    EXPECT_DOUBLE_EQ(rest.history[k].exploitability, whole.history[k].exploitability) << k;
  }
}

}  // namespace
}  // namespace stlgame::trainers
