// Equilibria of finite two-player zero-sum games, exact to round-off (or to a stated
// tolerance where near-duplicate strategies are merged), for the restricted-game ("nash")
// averaging rule of the FSP loop: the meta-game whose strategies are the BRs found so far
// (the double-oracle / PSRO meta-solver), and for tests.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace stlgame::trainers {

struct ZeroSumSolution {
  std::vector<double> row;  // the maximiser's mixed strategy (rows), sums to 1
  std::vector<double> col;  // the minimiser's mixed strategy (columns), sums to 1
  double value = 0;         // row^T A col: the game's value
  int equilibria = 1;       // how many equilibria were averaged (solve_zero_sum_central)
  // The certificate's: no pure deviation gains more than this against the other's
  // strategy. 1e-9 x max(1, payoff range), unless near-duplicate strategies were merged.
  double tolerance = 0;
};

// Where the LP is solved: on growing subgames of the game (the double oracle within the
// matrix: the LP of some rows and columns, grown by the outside strategies that beat its
// solution until none does), or on the whole game at once. Both solve the same LP; restricted
// games of FSP runs play few of their members, where subgames are much faster
// (docs/benchmarks.md). On a degenerate game the two may return different vertices.
enum class LpScope { kSubgames, kWholeGame };

// A Nash equilibrium of the zero-sum game where the row player maximises row^T A col,
// A row-major with `rows` x `cols` finite entries. Solved exactly as a linear program
// (dense simplex with the most-negative reduced cost entering and the lexicographic
// ratio test, so it cannot cycle on degenerate games, reinversion from the basis, so
// round-off does not build up, and dual simplex pivots should its end be infeasible by
// round-off); the result is
// checked to be an equilibrium to 1e-9 of A's range. Among several equilibria it returns
// a vertex of the polytope. Should near-duplicate strategies make the LP stall or miss
// that certificate, as their near-singular bases can, it returns solve_zero_sum_merged's
// equilibrium with merge = 1e-6 (or the LP's vertex, if that is no further from an
// equilibrium), whose `tolerance` says how exact it is: at most 2e-6 x the range more per
// level of merging (one level has sufficed on every game measured).
ZeroSumSolution solve_zero_sum(const std::vector<double>& a, size_t rows, size_t cols,
                               LpScope scope = LpScope::kSubgames);

// An equilibrium of the game with its near-duplicate strategies merged: each row (column)
// whose payoffs all lie within merge x max(1, payoff range) of an earlier kept one's is left
// out, the smaller game is solved as solve_zero_sum solves it, and its equilibrium, padded
// with zeros, is certified on the whole game to that game's tolerance plus the largest
// distance of a left-out row to its kept one plus that of a left-out column (against any
// mixture of the kept strategies a left-out one pays within its distance of its kept one).
// With nothing within that distance it is solve_zero_sum's.
ZeroSumSolution solve_zero_sum_merged(const std::vector<double>& a, size_t rows, size_t cols,
                                      double merge, LpScope scope = LpScope::kSubgames);

// A central equilibrium: the mean of up to `vertices` equilibria, solve_zero_sum's own and
// those of copies of the game with rows and columns in random orders
// (std::mt19937_64(seed)), which reach other vertices of a degenerate game's equilibrium
// set; a copy whose vertex misses the 1e-9 certificate, or whose simplex stalls, is left
// out (`equilibria` counts the ones averaged). The equilibria of a
// zero-sum game form a convex product set, so the mean is one too (checked as
// solve_zero_sum checks). Restricted games of FSP runs have many tied strategies, and a
// vertex plays as few of them as it can; outside the restricted game the mean is never
// more exploitable than the vertices are on average (exploitability is convex in the
// mixture).
ZeroSumSolution solve_zero_sum_central(const std::vector<double>& a, size_t rows, size_t cols,
                                       int vertices, uint64_t seed,
                                       LpScope scope = LpScope::kSubgames);

// The entropy-regularized equilibrium (the logit quantal response equilibrium) at
// temperature tau > 0: the unique saddle point of row^T A col + tau H(row) - tau H(col),
// H the Shannon entropy, where row = softmax(A col / tau) and col = softmax(-A^T row /
// tau). Every strategy gets a positive weight, the more the better it does against the
// other's mixture; as tau -> 0 it tends to a Nash equilibrium, and its gap (what the best
// pure deviations gain, together) is at most tau (ln rows + ln cols). Solved by the
// predictive multiplicative-weights update of Cen, Wei and Chi (2021), which converges
// linearly, to a fixed-point residual of 1e-10 in each strategy's weight. Weights below
// 1e-12 are then set to 0, as in the LP's solutions, and the gap is that mixture's. Not
// invariant to duplicates: a strategy held twice gets twice the weight in total.
struct EntropyEquilibrium {
  ZeroSumSolution solution;  // value: row^T A col, without the entropy terms
  double temperature = 0;    // tau
  double gap = 0;            // max_i (A col)_i - min_j (A^T row)_j: >= 0, 0 at a Nash
  int64_t updates = 0;       // predictive updates it took
  // false if the update stopped at its cap (a million updates, or the count after which
  // theory says it has converged) with the fixed-point residual above 1e-10: the mixture
  // is then the last iterate, and `gap` is still its exact gap
  bool converged = true;
  double residual = 0;  // the fixed-point residual at the end (largest weight difference)
};
// The smallest gap solve_zero_sum_entropy_gap and the commands that use it accept: the
// updates needed grow as (payoff range) / gap, and below this a solve of a restricted game
// of a few hundred members takes minutes.
constexpr double kMinEntropyGap = 1e-3;
EntropyEquilibrium solve_zero_sum_entropy(const std::vector<double>& a, size_t rows, size_t cols,
                                          double temperature);
// The entropy-regularized equilibrium whose gap is `gap` (>= kMinEntropyGap) within 1%: the
// temperature found by bisection on its logarithm, between gap / (ln rows + ln cols), where the gap
// is at most `gap`, and the first temperature up from there whose gap exceeds it. The most
// spread mixture that gives up at most `gap` against the game's own strategies. The gap need
// not grow with the temperature: if no temperature up to 1e6 payoff ranges gives up as
// much (e.g. when uniform weights over the strategies are an equilibrium), the
// equilibrium at that temperature, (near) uniform play.
EntropyEquilibrium solve_zero_sum_entropy_gap(const std::vector<double>& a, size_t rows,
                                              size_t cols, double gap);

// What mixing is worth in a game A (row-major, rows x cols) with mixtures (row, col):
// the pure security values, and each mixture against an informed opponent, one told
// which strategy it plays. A closed-loop opponent that observes the ego's state can learn
// this during an episode, so the gap between the value and `row_vs_informed` bounds how
// much of the ego's mixture rests on concealment (within A's strategies).
struct MixingValues {
  double row_pure = 0;        // max_i min_j A_ij: the best single row, against any column
  size_t row_pure_index = 0;  // that row (the lowest among ties)
  double col_pure = 0;        // min_j max_i A_ij: the best single column, against any row
  size_t col_pure_index = 0;  // that column
  double row_vs_informed =
      0;  // sum_i row_i min_j A_ij: row's mixture, each row met by its best column
  double col_vs_informed =
      0;  // sum_j col_j max_i A_ij: col's mixture, each column met by its best row
};
MixingValues mixing_values(const std::vector<double>& a, size_t rows, size_t cols,
                           const std::vector<double>& row, const std::vector<double>& col);

}  // namespace stlgame::trainers
