// The FSP loop on matrix games with an exact best-response oracle, where the equilibrium
// is known: exploitability must fall and the averages must approach the Nash mixture.
#include "trainers/fictitious_play.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "stlgame/io/csv.h"
#include "tests/test_config.h"
#include "trainers/matrix_game.h"

namespace stlgame::trainers {
namespace {

// Row player (ego) maximises x^T A y; populations are pure strategies.
// With `robust`, each iteration also appends each player's robust member after its BR: the
// action with the best worst case against the other's whole population, BRs included.
class MatrixGame final : public FspProblem {
 public:
  explicit MatrixGame(Eigen::MatrixXd payoff, bool robust = false)
      : a_(std::move(payoff)), robust_(robust), ego_{0}, opp_{0} {}
  void add_best_responses(const std::vector<double>& ego_w, const std::vector<double>& opp_w,
                          int) override {
    Eigen::Index best_row = 0, best_col = 0;
    (a_ * mixed(opp_w, opp_, a_.cols())).maxCoeff(&best_row);
    (mixed(ego_w, ego_, a_.rows()).transpose() * a_).minCoeff(&best_col);
    ego_.push_back(static_cast<int>(best_row));
    opp_.push_back(static_cast<int>(best_col));
    if (!robust_) return;
    Eigen::VectorXd row_worst = Eigen::VectorXd::Constant(a_.rows(), INFINITY);
    Eigen::VectorXd col_worst = Eigen::VectorXd::Constant(a_.cols(), -INFINITY);
    for (const int j : opp_) row_worst = row_worst.cwiseMin(a_.col(j));
    for (const int i : ego_) col_worst = col_worst.cwiseMax(a_.row(i).transpose());
    row_worst.maxCoeff(&best_row);
    col_worst.minCoeff(&best_col);
    ego_.push_back(static_cast<int>(best_row));
    opp_.push_back(static_cast<int>(best_col));
  }
  size_t members_per_iteration() const override { return robust_ ? 2 : 1; }
  bool adds_robust_member() const override { return robust_; }
  std::vector<double> payoff_matrix() override {
    std::vector<double> out;
    for (int i : ego_) {
      for (int j : opp_) out.push_back(a_(i, j));
    }
    return out;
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
  bool robust_ = false;
  std::vector<int> ego_, opp_;
};

// `iterations` of the FSP loop on `game` from its initial pure strategies.
FspState play(MatrixGame& game, int iterations, AveragingRule rule = AveragingRule::kUniform) {
  FspOptions options;
  options.iterations = iterations;
  options.averaging = rule;
  return run_fictitious_play(game, options, FspState{});
}

// The same with the nash rule (the double oracle), its averages the mean of `equilibria`
// equilibria, moved a step `step` toward them (--nash-equilibria, --nash-step).
FspState play_nash(MatrixGame& game, int iterations, int equilibria, double step = 1.0,
                   double entropy_gap = 0) {
  FspOptions options;
  options.iterations = iterations;
  options.averaging = AveragingRule::kRestrictedNash;
  options.nash_equilibria = equilibria;
  options.nash_step = step;
  options.nash_entropy_gap = entropy_gap;
  return run_fictitious_play(game, options, FspState{});
}

Eigen::MatrixXd rock_paper_scissors() {
  Eigen::MatrixXd rps(3, 3);
  rps << 0, -1, 1, 1, 0, -1, -1, 1, 0;
  return rps;
}

TEST(FictitiousPlay, RockPaperScissorsConvergesToUniform) {
  MatrixGame game(rock_paper_scissors());
  const FspState state = play(game, 2000);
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

// Ego wins 2 on (H, H), 1 on (T, T), loses 1 otherwise: equilibrium x = y = (0.4, 0.6),
// value 0.2.
Eigen::MatrixXd biased_matching_pennies() {
  Eigen::MatrixXd a(2, 2);
  a << 2, -1, -1, 1;
  return a;
}

TEST(FictitiousPlay, BiasedMatchingPenniesApproachesItsMixedEquilibrium) {
  MatrixGame game(biased_matching_pennies());
  const FspState state = play(game, 3000);
  const Eigen::VectorXd x = MatrixGame::mixed(state.ego_weights, game.ego(), 2);
  const Eigen::VectorXd y = MatrixGame::mixed(state.opp_weights, game.opp(), 2);
  EXPECT_NEAR(x(0), 0.4, 0.03);
  EXPECT_NEAR(y(0), 0.4, 0.03);
  EXPECT_NEAR(state.history.back().average_value, 0.2, 0.03);
  EXPECT_LT(game.exploitability(x, y), 0.05);
}

// Row-major copy of an Eigen matrix, for solve_zero_sum.
std::vector<double> row_major(const Eigen::MatrixXd& a) {
  std::vector<double> out;
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    for (Eigen::Index j = 0; j < a.cols(); ++j) out.push_back(a(i, j));
  }
  return out;
}

void expect_near_all(const std::vector<double>& got, const std::vector<double>& want,
                     double tolerance) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < got.size(); ++i) EXPECT_NEAR(got[i], want[i], tolerance) << "entry " << i;
}

void expect_strategy(const std::vector<double>& got, const std::vector<double>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < got.size(); ++i) EXPECT_NEAR(got[i], want[i], 1e-12) << "entry " << i;
}

TEST(ZeroSumSolver, KnownEquilibria) {
  ZeroSumSolution rps = solve_zero_sum(row_major(rock_paper_scissors()), 3, 3);
  expect_strategy(rps.row, {1.0 / 3, 1.0 / 3, 1.0 / 3});
  expect_strategy(rps.col, {1.0 / 3, 1.0 / 3, 1.0 / 3});
  EXPECT_NEAR(rps.value, 0.0, 1e-12);
  ZeroSumSolution mp = solve_zero_sum(row_major(biased_matching_pennies()), 2, 2);
  expect_strategy(mp.row, {0.4, 0.6});
  expect_strategy(mp.col, {0.4, 0.6});
  EXPECT_NEAR(mp.value, 0.2, 1e-12);
  // A saddle point: row 2 dominates, column 2 answers it; value 2.
  ZeroSumSolution saddle = solve_zero_sum({3, 1, 4, 2}, 2, 2);
  expect_strategy(saddle.row, {0, 1});
  expect_strategy(saddle.col, {0, 1});
  EXPECT_NEAR(saddle.value, 2.0, 1e-12);
  // 2 x 4, by hand: the row player's lower envelope peaks where columns 2 (1 + 2p) and
  // 3 (6 - 5p) cross, p = 5/7, value 17/7; the column player mixes them (5/7, 2/7).
  ZeroSumSolution wide = solve_zero_sum({2, 3, 1, 5, 4, 1, 6, 0}, 2, 4);
  expect_strategy(wide.row, {5.0 / 7, 2.0 / 7});
  expect_strategy(wide.col, {0, 5.0 / 7, 2.0 / 7, 0});
  EXPECT_NEAR(wide.value, 17.0 / 7, 1e-12);
}

// Matching pennies plus a cautious third row (worst case -0.5): the equilibrium mixes rows
// 0 and 1 (value 0), yet the best single row is row 2, and an opponent told which row is
// played takes each of rows 0 and 1 to -1. By hand: row minima -1, -1, -0.5; column
// maxima 1, 1.
TEST(ZeroSumSolver, MixingValuesAreThePureAndInformedPayoffs) {
  const std::vector<double> a = {1, -1, -1, 1, 0.2, -0.5};
  const ZeroSumSolution s = solve_zero_sum(a, 3, 2);
  expect_strategy(s.row, {0.5, 0.5, 0});
  expect_strategy(s.col, {0.5, 0.5});
  EXPECT_NEAR(s.value, 0.0, 1e-12);
  const MixingValues m = mixing_values(a, 3, 2, s.row, s.col);
  EXPECT_DOUBLE_EQ(m.row_pure, -0.5);
  EXPECT_EQ(m.row_pure_index, 2u);
  EXPECT_DOUBLE_EQ(m.col_pure, 1.0);
  EXPECT_EQ(m.col_pure_index, 0u);  // both columns reach 1; the lower index
  EXPECT_NEAR(m.row_vs_informed, -1.0, 1e-12);
  EXPECT_NEAR(m.col_vs_informed, 1.0, 1e-12);
  // The ordering every game obeys: informed <= pure <= value, and mirrored.
  EXPECT_LE(m.row_vs_informed, m.row_pure);
  EXPECT_LE(m.row_pure, s.value);
  EXPECT_GE(m.col_vs_informed, m.col_pure);
  EXPECT_GE(m.col_pure, s.value);
  // The informed values weight the given mixtures: all on row 2 gives its minimum.
  EXPECT_DOUBLE_EQ(mixing_values(a, 3, 2, {0, 0, 1}, s.col).row_vs_informed, -0.5);
  EXPECT_THROW(mixing_values(a, 3, 2, {1, 0}, s.col), std::exception);
}

TEST(ZeroSumSolver, DegenerateAndRandomGamesGiveCertifiedEquilibria) {
  // Constant game: every profile is an equilibrium; the value is the constant.
  ZeroSumSolution flat = solve_zero_sum({0.7, 0.7, 0.7, 0.7, 0.7, 0.7}, 2, 3);
  EXPECT_NEAR(flat.value, 0.7, 1e-12);
  // RPS with rock duplicated (an FSP population repeats policies): value still 0.
  Eigen::MatrixXd dup(4, 3);
  dup << 0, -1, 1, 0, -1, 1, 1, 0, -1, -1, 1, 0;
  ZeroSumSolution d = solve_zero_sum(row_major(dup), 4, 3);
  EXPECT_NEAR(d.value, 0.0, 1e-12);
  EXPECT_NEAR(d.row[0] + d.row[1], 1.0 / 3, 1e-12);
  // Random games of FSP-population size: neither player gains by deviating.
  std::srand(7);
  for (const auto& [m, n] : std::vector<std::pair<int, int>>{{40, 40}, {51, 51}, {7, 30}}) {
    const Eigen::MatrixXd a = Eigen::MatrixXd::Random(m, n);
    const ZeroSumSolution s = solve_zero_sum(row_major(a), m, n);
    const Eigen::Map<const Eigen::VectorXd> x(s.row.data(), m), y(s.col.data(), n);
    EXPECT_NEAR(x.sum(), 1.0, 1e-12);
    EXPECT_NEAR(y.sum(), 1.0, 1e-12);
    EXPECT_GE(x.minCoeff(), 0.0);
    EXPECT_GE(y.minCoeff(), 0.0);
    EXPECT_LT((a * y).maxCoeff() - (x.transpose() * a).minCoeff(), 1e-10) << m << "x" << n;
    EXPECT_NEAR(s.value, x.dot(a * y), 1e-12);
  }
}

// Restricted games of vehicles runs under --averaging nash (hard robustness from float32
// rollouts; near-duplicate policies make them degenerate), on which earlier versions of
// the solver failed: 52 x 52 left a gap of 2.3e-9 after 332 pivots, 33 x 33 one of 9e-5
// after pivoting on an element near 1e-12, 127 x 127 stalled under Bland's rule, and
// 393 x 393 (pair 3 of a --keep-restarts 4 run, iteration 98; written by `stlgame
// --threads 1 meta-game`) pivoted on an element that was round-off in the true tableau,
// so its basis went singular (reciprocal condition 1e-17) and the optimum NaN, and
// 449 x 449 (InfeasibleEndOfThePrimalSimplexIsRepaired449, below) ended the primal
// simplex at an infeasible basis, 6.4e-6 from an equilibrium. Files:
// "m n" and the row-major entries (.txt), or a meta-game CSV (.csv, whose float32 values
// read back exactly as floats).
std::vector<double> read_game(const std::string& name, size_t& m, size_t& n) {
  const std::string path = std::string(STLGAME_TEST_DATA_DIR) + "/" + name;
  if (name.size() >= 4 && name.substr(name.size() - 4) == ".csv") {
    const io::PayoffTable t = io::read_payoff_csv(path, io::PayoffPrecision::kFloat32);
    m = t.rows;
    n = t.cols;
    return t.values;
  }
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << name;
  in >> m >> n;
  std::vector<double> a(m * n);
  for (double& v : a) in >> v;
  EXPECT_TRUE(in) << name;
  return a;
}

// A run's square restricted game from tests/data; a game of another size throws, which
// fails the test.
std::vector<double> read_square_game(const std::string& name, size_t size) {
  size_t m = 0, n = 0;
  std::vector<double> a = read_game(name, m, n);
  if (m != size || n != size) {
    throw std::runtime_error(name + " is " + std::to_string(m) + " x " + std::to_string(n) +
                             ", not " + std::to_string(size) + " x " + std::to_string(size));
  }
  return a;
}

class RestrictedGameFromARun : public ::testing::TestWithParam<std::string> {};

// How many members a mixture plays (weight above 0).
long support(const std::vector<double>& w) {
  return std::count_if(w.begin(), w.end(), [](double x) { return x > 0; });
}

// The smallest positive weight of a mixture (1 if none is positive).
double smallest_weight(const std::vector<double>& w) {
  double smallest = 1;
  for (double x : w) {
    if (x > 0) smallest = std::min(smallest, x);
  }
  return smallest;
}

TEST_P(RestrictedGameFromARun, GivesACertifiedEquilibrium) {
  size_t m = 0, n = 0;
  const std::vector<double> a = read_game(GetParam(), m, n);
  ASSERT_GT(m * n, 0u);
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>
      payoff(a.data(), static_cast<Eigen::Index>(m), static_cast<Eigen::Index>(n));
  double values[2];
  for (const LpScope scope : {LpScope::kSubgames, LpScope::kWholeGame}) {
    SCOPED_TRACE(scope == LpScope::kSubgames ? "subgames" : "whole game");
    const ZeroSumSolution s = solve_zero_sum(a, m, n, scope);
    const Eigen::Map<const Eigen::VectorXd> x(s.row.data(), static_cast<Eigen::Index>(m)),
        y(s.col.data(), static_cast<Eigen::Index>(n));
    const double gap = (payoff * y).maxCoeff() - (x.transpose() * payoff).minCoeff();
    EXPECT_GE(gap, -1e-12);
    EXPECT_LT(gap, 1e-10);
    EXPECT_NEAR(s.value, x.dot(payoff * y), 1e-12);
    // Members the equilibrium does not play have weight 0, not the LP's round-off (the
    // tableau gives their duals as 1e-17 or so; the weights of these games that are played
    // are above 1e-6).
    EXPECT_GT(smallest_weight(s.row), 1e-9);
    EXPECT_GT(smallest_weight(s.col), 1e-9);
    values[scope == LpScope::kSubgames ? 0 : 1] = s.value;
  }
  EXPECT_NEAR(values[0], values[1], 1e-10);  // the value is unique
}

INSTANTIATE_TEST_SUITE_P(ZeroSumSolver, RestrictedGameFromARun,
                         ::testing::Values("restricted_game_vehicles_52.txt",
                                           "restricted_game_vehicles_33.txt",
                                           "restricted_game_vehicles_127.txt",
                                           "restricted_game_vehicles_393.csv",
                                           "restricted_game_vehicles_449.csv"));

// Drones pair 4 of a --keep-restarts 4 run at iteration 73 (Session 15; written by
// `stlgame --threads 1 meta-game --iteration 73`): 293 x 293, many near-duplicate
// members. The whole game's LP ended 5.5e-5 from an equilibrium and missed the
// certificate, which stopped the run; the LP on subgames solved it, at the U(avg, avg) the
// resumed run logged at that iteration (0.0533160012). The whole game's miss was the
// primal simplex's infeasible end of the 449 x 449 game below; since Session 27's dual
// simplex pivots the whole game certifies too, at the same value.
TEST(ZeroSumSolver, NearDuplicateGameOfADronesRunOnSubgames) {
  const size_t m = 293, n = 293;
  const std::vector<double> a = read_square_game("restricted_game_drones_293.csv", m);
  const ZeroSumSolution s = solve_zero_sum(a, m, n, LpScope::kSubgames);
  EXPECT_NEAR(s.value, 0.0533160012, 1e-8);  // logged as a float32
  EXPECT_EQ(support(s.row), 31);
  EXPECT_EQ(support(s.col), 31);
  const ZeroSumSolution whole = solve_zero_sum(a, m, n, LpScope::kWholeGame);
  EXPECT_NEAR(whole.value, s.value, 1e-10);
}

// Vehicles pair 4 of the `nashsampled` run at its iteration 108 (Session 17; written by
// `stlgame --threads 1 meta-game` on a copy of the run whose state.json named the
// iteration's 4 new members): 437 x 437. The run stopped there: in one shuffled copy of
// its mean of 8 equilibria (seed 109) the simplex stalled, every improving column leaving
// the basis near-singular. The vertex on subgames solves it with its certificate, at the
// value `meta-game --nash-equilibria 1` printed (-0.024373); the mean of 8 now leaves a
// copy that stalls out, as it does a copy that misses the certificate, and has the same
// value. Whether a copy stalls turns on round-off that is not the same on every machine:
// on the machines of Sessions 17-32 one of these copies stalled and was left out, on the
// AMD Zen 5 machine of Session 33 none does. So the test asserts what holds either way: the
// solve returns (the run stopped here), at the vertex's value, from more than one vertex.
TEST(ZeroSumSolver, MeanOfEquilibriaOfAVehiclesGameWhoseCopyStalled437) {
  const size_t m = 437, n = 437;
  const std::vector<double> a = read_square_game("restricted_game_vehicles_437.csv", m);
  const ZeroSumSolution s = solve_zero_sum(a, m, n, LpScope::kSubgames);
  EXPECT_NEAR(s.value, -0.024373, 5e-7);
  EXPECT_EQ(support(s.row), 56);
  EXPECT_EQ(support(s.col), 56);
  const ZeroSumSolution mean = solve_zero_sum_central(a, m, n, 8, 109, LpScope::kSubgames);
  EXPECT_NEAR(mean.value, s.value, 1e-9);
  EXPECT_GT(mean.equilibria, 1);
}

// Vehicles pair 4 of the saturated-step `nashsampled` run at its iteration 112 (Session 27;
// written by `stlgame --threads 1 meta-game` on a copy of the run whose state.json named
// the iteration's 4 new members): 449 x 449. The run stopped there: the primal simplex
// ended with optimal reduced costs at a basis with a negative basic value, and the vertex
// missed the certificate by 6.4e-6, on subgames and on the whole game alike. Dual simplex
// pivots now restore feasibility at the end.
TEST(ZeroSumSolver, InfeasibleEndOfThePrimalSimplexIsRepaired449) {
  const size_t m = 449, n = 449;
  const std::vector<double> a = read_square_game("restricted_game_vehicles_449.csv", m);
  // The run's own solve: the mean of 8 equilibria, seeded with the iteration (112). (Both
  // scopes' single vertices are a case of RestrictedGameFromARun.)
  const ZeroSumSolution mean = solve_zero_sum_central(a, m, n, 8, 112);
  EXPECT_NEAR(mean.value, -0.02420503, 1e-8);
  EXPECT_GT(mean.equilibria, 1);
}

TEST(ZeroSumSolver, CentralEquilibriumMixesTiedStrategies) {
  // RPS with rock duplicated: the equilibria give the two rocks any split of 1/3. A vertex
  // gives it all to one; the mean of 8 equilibria of shuffled copies splits it.
  // With subgames, the copies start from the strategies tied against the first vertex, so
  // the rock the vertex leaves out is in every copy's subgame.
  Eigen::MatrixXd dup(4, 3);
  dup << 0, -1, 1, 0, -1, 1, 1, 0, -1, -1, 1, 0;
  for (const LpScope scope : {LpScope::kSubgames, LpScope::kWholeGame}) {
    SCOPED_TRACE(scope == LpScope::kSubgames ? "subgames" : "whole game");
    const ZeroSumSolution vertex = solve_zero_sum(row_major(dup), 4, 3, scope);
    EXPECT_NEAR(std::min(vertex.row[0], vertex.row[1]), 0.0, 1e-12);
    const ZeroSumSolution c = solve_zero_sum_central(row_major(dup), 4, 3, 8, 1, scope);
    EXPECT_NEAR(c.row[0] + c.row[1], 1.0 / 3, 1e-12);
    EXPECT_GT(std::min(c.row[0], c.row[1]), 1.0 / 30);
    expect_strategy({c.row[2], c.row[3]}, {1.0 / 3, 1.0 / 3});
    expect_strategy(c.col, {1.0 / 3, 1.0 / 3, 1.0 / 3});
    EXPECT_NEAR(c.value, 0.0, 1e-12);
    // One vertex: the LP's own.
    const ZeroSumSolution one = solve_zero_sum_central(row_major(dup), 4, 3, 1, 1, scope);
    EXPECT_EQ(one.row, vertex.row);
  }
  // A run's 393 x 393 game: the mean of 4 equilibria has the game's value and plays more
  // of the tied members than the vertex.
  const size_t m = 393, n = 393;
  const std::vector<double> a = read_square_game("restricted_game_vehicles_393.csv", m);
  const ZeroSumSolution v = solve_zero_sum(a, m, n);
  const ZeroSumSolution mean = solve_zero_sum_central(a, m, n, 4, 1);
  EXPECT_NEAR(mean.value, v.value, 1e-9);
  EXPECT_GT(support(mean.row), support(v.row));
}

TEST(ZeroSumSolver, DegenerateRandomGamesWithDuplicatesAndTies) {
  // Entries from a handful of values, rows and columns duplicated: every kind of tie.
  // The last trials are of the size of late restricted games (up to 201 x 201).
  std::srand(11);
  for (int trial = 0; trial < 206; ++trial) {
    const int m = trial < 200 ? 2 + std::rand() % 40 : 120 + std::rand() % 82;
    const int n = trial < 200 ? 2 + std::rand() % 40 : 120 + std::rand() % 82;
    Eigen::MatrixXd a = (Eigen::MatrixXd::Random(m, n) * 2).array().round() / 2;
    for (int d = 0; d < m / 3; ++d) a.row(std::rand() % m) = a.row(std::rand() % m).eval();
    for (int d = 0; d < n / 3; ++d) a.col(std::rand() % n) = a.col(std::rand() % n).eval();
    const ZeroSumSolution s = solve_zero_sum(row_major(a), m, n);
    const Eigen::Map<const Eigen::VectorXd> x(s.row.data(), m), y(s.col.data(), n);
    EXPECT_LT((a * y).maxCoeff() - (x.transpose() * a).minCoeff(), 1e-10) << "trial " << trial;
    // The whole game's LP finds the same value (it may pick another vertex).
    EXPECT_NEAR(solve_zero_sum(row_major(a), m, n, LpScope::kWholeGame).value, s.value, 1e-10)
        << "trial " << trial;
  }
}

// Rock-paper-scissors with rock held twice, the copy 1e-8 from it against paper: merged,
// the game is rock-paper-scissors, whose equilibrium (1/3 each) is padded with a zero on the
// copy and certified to RPS's tolerance (1e-9 x its range, 2) plus the copy's distance to
// rock (1e-8). A merge distance below that keeps the copy: solve_zero_sum's equilibrium,
// certified to round-off.
TEST(ZeroSumSolver, MergedNearDuplicateOfRock) {
  Eigen::MatrixXd a(4, 3);
  a << 0, -1, 1, 0, -1 + 1e-8, 1, 1, 0, -1, -1, 1, 0;
  const ZeroSumSolution s = solve_zero_sum_merged(row_major(a), 4, 3, 1e-6);
  expect_strategy(s.row, {1.0 / 3, 0, 1.0 / 3, 1.0 / 3});
  expect_strategy(s.col, {1.0 / 3, 1.0 / 3, 1.0 / 3});
  EXPECT_NEAR(s.value, 0.0, 1e-12);
  EXPECT_NEAR(s.tolerance, 2e-9 + 1e-8, 1e-15);
  const ZeroSumSolution kept = solve_zero_sum_merged(row_major(a), 4, 3, 1e-9);
  EXPECT_NEAR(kept.tolerance, 2e-9, 1e-15);
  EXPECT_NEAR(kept.value, solve_zero_sum(row_major(a), 4, 3).value, 1e-15);
}

// Random games whose first two rows, and first two columns, are near-duplicates, 1e-10 to
// 1e-7 of the payoff range apart, as kept restarts of one BR can be: their optimal bases are
// near-singular, and before the solver merged near-duplicates when its LP failed, about 1%
// of these LPs stopped (the simplex stalled, ran out of pivots, or its vertex missed the
// 1e-9 certificate by a few 1e-9; Session 33 found them by this loop, on an AMD Zen 5).
// Every one now returns an equilibrium within the tolerance it states, which is round-off
// or at most 2e-6 of the range more (one level of merging), with float64 and with float32
// payoffs (as runs log them), on both scopes and as the mean of 4. (How many merge depends
// on the machine's round-off; the solver before fails this test on the Zen 5.)
TEST(ZeroSumSolver, NearDuplicateGames) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  int merged = 0;
  for (int trial = 0; trial < 1600; ++trial) {
    const int m = 3 + trial % 5, n = m;
    const double eps = std::pow(10.0, -7 - (trial / 5) % 4);
    Eigen::MatrixXd a(m, n);
    for (Eigen::Index i = 0; i < m; ++i) {
      for (Eigen::Index j = 0; j < n; ++j) a(i, j) = u(rng);
    }
    for (Eigen::Index i = 0; i < m; ++i) a(i, 1) = a(i, 0) + eps * u(rng);
    for (Eigen::Index j = 0; j < n; ++j) a(1, j) = a(0, j) + eps * u(rng);
    if (trial % 2 == 1) a = a.cast<float>().cast<double>();
    const double range = std::max(a.maxCoeff() - a.minCoeff(), 1.0);
    for (const LpScope scope : {LpScope::kSubgames, LpScope::kWholeGame}) {
      for (const int vertices : {1, 4}) {
        ZeroSumSolution s;
        ASSERT_NO_THROW(
            s = vertices == 1 ? solve_zero_sum(row_major(a), m, n, scope)
                              : solve_zero_sum_central(row_major(a), m, n, vertices, trial, scope))
            << "trial " << trial << ", eps " << eps << ", " << vertices << " vertices";
        const Eigen::Map<const Eigen::VectorXd> x(s.row.data(), m), y(s.col.data(), n);
        EXPECT_NEAR(x.sum(), 1.0, 1e-12);
        EXPECT_NEAR(y.sum(), 1.0, 1e-12);
        EXPECT_GE(std::min(x.minCoeff(), y.minCoeff()), 0.0);
        EXPECT_LE((a * y).maxCoeff() - (x.transpose() * a).minCoeff(), s.tolerance)
            << "trial " << trial;
        EXPECT_GE(s.tolerance, 1e-9 * range * (1 - 1e-12)) << "trial " << trial;
        EXPECT_LE(s.tolerance, (2e-6 + 1e-9) * range) << "trial " << trial;
        merged += s.tolerance > 1e-9 * range * (1 + 1e-12);
      }
    }
  }
  std::printf("[ NearDuplicateGames ] %d of 6400 solves merged near-duplicates\n", merged);
}

// The entropy-regularized equilibrium of biased matching pennies, x = (p, 1 - p), y = (q,
// 1 - q), by hand: (A y)_0 - (A y)_1 = 5q - 2 and (A^T x)_0 - (A^T x)_1 = 5p - 2, so p =
// sigmoid((5q - 2) / tau) and q = sigmoid(-(5p - 2) / tau). q - sigmoid(-(5 sigmoid((5q -
// 2) / tau) - 2) / tau) rises in q from -1 to 1 on [0, 1]: one root, found by bisection.
std::pair<double, double> pennies_logit_equilibrium(double tau) {
  const auto sigmoid = [](double z) { return 1 / (1 + std::exp(-z)); };
  const auto p_of = [&](double q) { return sigmoid((5 * q - 2) / tau); };
  double lo = 0, hi = 1;
  for (int i = 0; i < 200; ++i) {
    const double q = 0.5 * (lo + hi);
    (q - sigmoid(-(5 * p_of(q) - 2) / tau) < 0 ? lo : hi) = q;
  }
  const double q = 0.5 * (lo + hi);
  return {p_of(q), q};
}

TEST(ZeroSumSolver, EntropyEquilibriumOfBiasedMatchingPenniesIsItsLogitFixedPoint) {
  const std::vector<double> a = row_major(biased_matching_pennies());
  for (const double tau : {2.0, 0.5, 0.05}) {
    const EntropyEquilibrium e = solve_zero_sum_entropy(a, 2, 2, tau);
    const auto [p, q] = pennies_logit_equilibrium(tau);
    EXPECT_NEAR(e.solution.row[0], p, 1e-9) << "tau " << tau;
    EXPECT_NEAR(e.solution.col[0], q, 1e-9) << "tau " << tau;
    // gap: max_i (A y)_i - min_j (A^T x)_j, at most tau (ln 2 + ln 2)
    const double gap = std::max(3 * q - 1, 1 - 2 * q) - std::min(3 * p - 1, 1 - 2 * p);
    EXPECT_NEAR(e.gap, gap, 1e-8);
    EXPECT_LE(e.gap, tau * 2 * std::log(2.0) + 1e-12);
    EXPECT_EQ(e.temperature, tau);
  }
  // as tau -> 0, the Nash equilibrium (0.4, 0.6), whose gap is 0
  const EntropyEquilibrium cold = solve_zero_sum_entropy(a, 2, 2, 1e-4);
  EXPECT_NEAR(cold.solution.row[0], 0.4, 1e-3);
  EXPECT_NEAR(cold.solution.col[0], 0.4, 1e-3);
  EXPECT_NEAR(cold.solution.value, 0.2, 1e-3);
}

TEST(ZeroSumSolver, EntropyEquilibriumAgainstOneColumnIsTheSoftmaxOfItsPayoffs) {
  // one column: the row player's softmax of (1, 0, -1) / 0.5, i.e. weights e^2 : 1 : e^-2
  const EntropyEquilibrium e = solve_zero_sum_entropy({1, 0, -1}, 3, 1, 0.5);
  const double z = std::exp(2.0) + 1 + std::exp(-2.0);
  expect_near_all(e.solution.row, {std::exp(2.0) / z, 1 / z, std::exp(-2.0) / z}, 1e-10);
  EXPECT_NEAR(e.gap, 1 - (std::exp(2.0) - std::exp(-2.0)) / z, 1e-10);
  // rock-paper-scissors is symmetric: uniform at every temperature, gap 0
  const EntropyEquilibrium rps =
      solve_zero_sum_entropy(row_major(rock_paper_scissors()), 3, 3, 0.05);
  expect_near_all(rps.solution.row, {1.0 / 3, 1.0 / 3, 1.0 / 3}, 1e-10);
  EXPECT_NEAR(rps.gap, 0, 1e-9);
}

TEST(ZeroSumSolver, EntropyEquilibriumWithAGivenGapSpreadsBeyondTheLpVertex) {
  std::srand(5);
  const int m = 30, n = 40;
  const Eigen::MatrixXd g = Eigen::MatrixXd::Random(m, n);
  const std::vector<double> a = row_major(g);
  const EntropyEquilibrium e = solve_zero_sum_entropy_gap(a, m, n, 0.02);
  EXPECT_LE(e.gap, 0.02);
  EXPECT_GE(e.gap, 0.99 * 0.02);
  EXPECT_LE(e.gap, e.temperature * (std::log(double(m)) + std::log(double(n))));
  // the logit fixed point: each weight the softmax of its payoff against the other's mixture
  const Eigen::Map<const Eigen::VectorXd> x(e.solution.row.data(), m), y(e.solution.col.data(), n);
  const Eigen::VectorXd rx = ((g * y).array() / e.temperature).exp();
  const Eigen::VectorXd ry = ((-(g.transpose() * x)).array() / e.temperature).exp();
  EXPECT_LT((rx / rx.sum() - x).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((ry / ry.sum() - y).cwiseAbs().maxCoeff(), 1e-9);
  // it plays more strategies than the LP's vertex; the value is close
  const ZeroSumSolution v = solve_zero_sum(a, m, n);
  EXPECT_GT(support(e.solution.row), support(v.row));
  EXPECT_GT(support(e.solution.col), support(v.col));
  EXPECT_NEAR(e.solution.value, v.value, 0.02);
  // a game where every mixture has gap 0: the search ends at (near) uniform play
  const EntropyEquilibrium flat =
      solve_zero_sum_entropy_gap(std::vector<double>(6, 0.3), 2, 3, 0.01);
  expect_near_all(flat.solution.row, {0.5, 0.5}, 1e-12);
  expect_near_all(flat.solution.col, {1.0 / 3, 1.0 / 3, 1.0 / 3}, 1e-12);
  EXPECT_NEAR(flat.gap, 0, 1e-15);
  // a constant added to the game moves no weight (the solver centres the payoffs)
  std::vector<double> shifted = a;
  for (double& v : shifted) v += 5;
  const EntropyEquilibrium moved = solve_zero_sum_entropy(shifted, m, n, e.temperature);
  expect_near_all(moved.solution.row, e.solution.row, 1e-9);
  expect_near_all(moved.solution.col, e.solution.col, 1e-9);
  EXPECT_NEAR(moved.solution.value, e.solution.value + 5, 1e-9);
  EXPECT_TRUE(moved.converged);
}

TEST(FictitiousPlay, RestrictedNashRuleSolvesRockPaperScissorsExactly) {
  // Double oracle with exact BRs: R vs R gives P, P vs P gives S (E = 2 both times);
  // with all three actions in the populations the restricted Nash is the true one.
  MatrixGame game(rock_paper_scissors());
  const FspState state = play(game, 4, AveragingRule::kRestrictedNash);
  EXPECT_DOUBLE_EQ(state.history[0].exploitability, 2.0);
  EXPECT_DOUBLE_EQ(state.history[1].exploitability, 2.0);
  EXPECT_NEAR(state.history[2].exploitability, 0.0, 1e-12);
  EXPECT_NEAR(state.history[3].exploitability, 0.0, 1e-12);
  const Eigen::VectorXd x = MatrixGame::mixed(state.ego_weights, game.ego(), 3);
  const Eigen::VectorXd y = MatrixGame::mixed(state.opp_weights, game.opp(), 3);
  EXPECT_NEAR(game.exploitability(x, y), 0.0, 1e-12);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(x(i), 1.0 / 3.0, 1e-12);
}

TEST(FictitiousPlay, RestrictedNashRuleWithSeveralEquilibriaSpreadsOverCopies) {
  // The same double oracle, the averages the mean of 4 equilibria (--nash-equilibria 4).
  // From iteration 2 on, every BR is a copy of an action already in the population, and
  // the mean of 4 equilibria still plays each action 1/3, spread over its copies.
  MatrixGame game(rock_paper_scissors());
  const FspState state = play_nash(game, 8, 4);
  for (int k = 2; k < 8; ++k) EXPECT_NEAR(state.history[k].exploitability, 0.0, 1e-12) << k;
  const Eigen::VectorXd x = MatrixGame::mixed(state.ego_weights, game.ego(), 3);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(x(i), 1.0 / 3.0, 1e-12);
  EXPECT_GT(support(state.ego_weights), 3);  // some action is played by more than one copy
  MatrixGame fresh(rock_paper_scissors());   // the LP's vertices alone play 3 members
  const FspState vertex = play(fresh, 8, AveragingRule::kRestrictedNash);
  EXPECT_EQ(support(vertex.ego_weights), 3);
}

TEST(FictitiousPlay, NashStepMovesTheAveragesPartWayToTheEquilibrium) {
  // --nash-step 0.5 on rock-paper-scissors. Iteration 0: R vs R, both BRs are P (E = 2);
  // the restricted game {R, P} has the pure equilibrium P, so the averages become
  // 0.5 R + 0.5 P. Against that the best reply is P: U(P, avg) = 0.5, U(avg, avg) = 0 and
  // U(avg, P) = -0.5, so E_1 = 1. From iteration 3 on the populations hold all three
  // actions and the equilibrium is uniform, so the averages approach it by half the
  // distance per iteration.
  MatrixGame game(rock_paper_scissors());
  const FspState state = play_nash(game, 16, 1, 0.5);
  EXPECT_DOUBLE_EQ(state.history[0].exploitability, 2.0);
  EXPECT_EQ(state.history[1].ego_average, (std::vector<double>{0.5, 0.5}));
  EXPECT_DOUBLE_EQ(state.history[1].gain_ego, 0.5);
  EXPECT_DOUBLE_EQ(state.history[1].gain_opp, 0.5);
  EXPECT_DOUBLE_EQ(state.history[1].exploitability, 1.0);
  EXPECT_GT(state.history[5].exploitability, 1e-3);  // a step, not a jump: still exploitable
  EXPECT_LT(state.history[15].exploitability, 1e-3);
  const Eigen::VectorXd x = MatrixGame::mixed(state.ego_weights, game.ego(), 3);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(x(i), 1.0 / 3.0, 1e-3);
  // The update is (1 - s) avg + s Nash, the old average padded with zeros.
  EXPECT_EQ(stepped_weights({1.0}, {0.0, 1.0}, 0.5), (std::vector<double>{0.5, 0.5}));
  EXPECT_EQ(stepped_weights({0.5, 0.5}, {0.0, 0.0, 1.0}, 1.0),
            (std::vector<double>{0.0, 0.0, 1.0}));
}

TEST(FictitiousPlay, NashEntropyGapMakesTheExploitabilityThatGap) {
  // --nash-entropy-gap 0.05 on biased matching pennies. Both actions of each player are in
  // the populations from iteration 2 on (iteration 0: H vs H, the opp's BR is T; 1: the
  // ego's BR to T is T), so the restricted game's gap is the whole game's, and the exact
  // BRs of the next iteration measure it: E_k is the gap chosen, within its 1%. Except in
  // iteration 4: the populations are then H H T T T for the ego and H T T H T for the
  // opp, so uniform weights over the members play the Nash (0.4, 0.6) itself, whose gap
  // is 0, and no temperature's gap reaches 0.05; the search ends at (near) uniform play.
  MatrixGame game(biased_matching_pennies());
  const FspState state = play_nash(game, 7, 1, 1.0, 0.05);
  for (int k : {2, 3, 5, 6}) {
    EXPECT_GE(state.history[k].exploitability, 0.99 * 0.05 - 1e-9) << k;
    EXPECT_LE(state.history[k].exploitability, 0.05 + 1e-9) << k;
  }
  EXPECT_EQ(game.ego(), (std::vector<int>{0, 0, 1, 1, 1, 1, 0, 1}));
  EXPECT_EQ(game.opp(), (std::vector<int>{0, 1, 1, 0, 1, 0, 1, 1}));
  expect_near_all(state.history[4].ego_average, std::vector<double>(5, 0.2), 1e-9);
  EXPECT_NEAR(state.history[4].exploitability, 0, 1e-9);
  // and the averages are the restricted game's entropy-regularized equilibrium, which
  // plays every member (the LP's averages play one copy of each action)
  const EntropyEquilibrium e = solve_zero_sum_entropy_gap(
      game.payoff_matrix(), state.ego_weights.size(), state.opp_weights.size(), 0.05);
  expect_near_all(state.ego_weights, e.solution.row, 1e-12);
  expect_near_all(state.opp_weights, e.solution.col, 1e-12);
  EXPECT_EQ(support(state.ego_weights), static_cast<long>(state.ego_weights.size()));
}

TEST(FictitiousPlay, RestrictedNashRuleOnBiasedMatchingPennies) {
  MatrixGame game(biased_matching_pennies());
  const FspState state = play(game, 5, AveragingRule::kRestrictedNash);
  const Eigen::VectorXd x = MatrixGame::mixed(state.ego_weights, game.ego(), 2);
  const Eigen::VectorXd y = MatrixGame::mixed(state.opp_weights, game.opp(), 2);
  EXPECT_NEAR(x(0), 0.4, 1e-12);
  EXPECT_NEAR(y(0), 0.4, 1e-12);
  EXPECT_NEAR(game.exploitability(x, y), 0.0, 1e-12);
}

// The robust rule on a game with a saddle point (row 2, column 1, value 2): the players
// play their robust members, pure, and reach the saddle point once the BRs of iteration 0
// are in the populations: (row 0, col 0) -> BRs row 2 and col 1 -> robust row 2 (min 2 over
// cols {0, 1}) and col 1 (max 2 over rows {0, 2}), exploitable by nothing.
TEST(FictitiousPlay, RobustRulePlaysTheRobustMembersPure) {
  Eigen::MatrixXd a(3, 3);
  a << 3, 1, 4, 2, 0, 1, 5, 2, 6;
  MatrixGame game(a, /*robust=*/true);
  FspOptions options;
  options.iterations = 3;
  options.averaging = AveragingRule::kRobust;
  const FspState state = run_fictitious_play(game, options, FspState{});
  ASSERT_EQ(state.history.size(), 3u);
  // Iteration 0 answers the initial pure profile (row 0, col 0): U = 3, BRs 5 and 1.
  EXPECT_DOUBLE_EQ(state.history[0].exploitability, (5.0 - 3.0) + (3.0 - 1.0));
  for (int k = 1; k < 3; ++k) {
    EXPECT_DOUBLE_EQ(state.history[k].exploitability, 0.0) << k;
    EXPECT_DOUBLE_EQ(state.history[k].average_value, 2.0) << k;
    // Pure on the last member of iteration k - 1 (population 1 + 2k): its robust one.
    std::vector<double> pure_last(1 + 2 * k, 0.0);
    pure_last.back() = 1.0;
    EXPECT_EQ(state.history[k].ego_average, pure_last) << k;
    EXPECT_EQ(state.history[k].opp_average, pure_last) << k;
  }
  EXPECT_EQ(game.ego()[2], 2);  // iteration 0: BR row 2, robust row 2
  EXPECT_EQ(game.opp()[2], 1);
  EXPECT_EQ(state.ego_weights.back(), 1.0);
  // The rule and the problem must agree on the robust members.
  MatrixGame plain(a);
  EXPECT_ANY_THROW(run_fictitious_play(plain, options, FspState{}));
  options.averaging = AveragingRule::kUniform;
  MatrixGame robust(a, true);
  EXPECT_ANY_THROW(run_fictitious_play(robust, options, FspState{}));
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
  EXPECT_EQ(parse_averaging_rule("nash"), AveragingRule::kRestrictedNash);
  EXPECT_EQ(to_string(AveragingRule::kRestrictedNash), "nash");
  EXPECT_EQ(parse_averaging_rule("robust"), AveragingRule::kRobust);
  EXPECT_EQ(to_string(AveragingRule::kRobust), "robust");
}

// A run stopped after 12 iterations and continued from its state reaches the same curve
// and the same averages, under every rule: gwfp's step alpha_k = 2/(k+2) and the nash
// rule's restricted game both depend on k, so an off-by-one on resume would show.
TEST(FictitiousPlay, ResumingFromAStateContinuesTheSameCurve) {
  const Eigen::MatrixXd rps = rock_paper_scissors();
  for (const AveragingRule rule : {AveragingRule::kUniform, AveragingRule::kGeneralizedWeakened,
                                   AveragingRule::kRestrictedNash}) {
    SCOPED_TRACE(to_string(rule));
    MatrixGame full(rps);
    FspOptions options;
    options.iterations = 30;
    options.averaging = rule;
    const FspState whole = run_fictitious_play(full, options, FspState{});
    MatrixGame split(rps);
    options.iterations = 12;
    FspState half = run_fictitious_play(split, options, FspState{});
    options.iterations = 30;
    const FspState rest = run_fictitious_play(split, options, half);
    ASSERT_EQ(rest.history.size(), 30u);
    for (size_t k = 0; k < 30; ++k) {
      EXPECT_DOUBLE_EQ(rest.history[k].exploitability, whole.history[k].exploitability) << k;
      EXPECT_EQ(rest.history[k].ego_average, whole.history[k].ego_average) << k;
    }
    EXPECT_EQ(rest.ego_weights, whole.ego_weights);
    EXPECT_EQ(rest.opp_weights, whole.opp_weights);
  }
}

// With exact BRs, the logged E_k is the true exploitability of the averages that
// iteration k measured (IterationSummary::ego_average, opp_average), computed here
// independently as max_row (A y) - min_col (x^T A), under every rule.
TEST(FictitiousPlay, LoggedExploitabilityIsThatOfTheLoggedAverages) {
  for (const AveragingRule rule : {AveragingRule::kUniform, AveragingRule::kGeneralizedWeakened,
                                   AveragingRule::kRestrictedNash}) {
    SCOPED_TRACE(to_string(rule));
    MatrixGame game(rock_paper_scissors());
    const FspState state = play(game, 25, rule);
    for (size_t k = 0; k < state.history.size(); ++k) {
      const IterationSummary& s = state.history[k];
      ASSERT_EQ(s.ego_average.size(), k + 1);
      const std::vector<int> ego(game.ego().begin(), game.ego().begin() + k + 1);
      const std::vector<int> opp(game.opp().begin(), game.opp().begin() + k + 1);
      const Eigen::VectorXd x = MatrixGame::mixed(s.ego_average, ego, 3);
      const Eigen::VectorXd y = MatrixGame::mixed(s.opp_average, opp, 3);
      EXPECT_NEAR(s.exploitability, game.exploitability(x, y), 1e-12) << k;
    }
  }
}

}  // namespace
}  // namespace stlgame::trainers
