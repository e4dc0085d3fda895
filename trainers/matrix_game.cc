#include "trainers/matrix_game.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <optional>
#include <random>
#include <string>
#include <utility>

#include "stlgame/error.h"

namespace stlgame::trainers {
namespace {

// The simplex has improving columns, but from a fresh tableau each one's pivot leaves the
// basis near-singular, or it ran out of pivots going back to the last well-conditioned
// basis: a numerical dead end on a degenerate game, not a wrong answer. The game's own
// vertex then merges its near-duplicate strategies (robust_vertex); a shuffled copy that
// meets it is left out.
struct SimplexStalled : std::logic_error {
  using std::logic_error::logic_error;
};

using RowMajorMap =
    Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

// Tolerances for a constraint matrix with entries in [1, 2]. A pivot element below
// kPivotTol is never used: dividing by a near-zero element is what lost accuracy on the
// degenerate restricted games of FSP runs (many near-duplicate policies).
constexpr double kPivotTol = 1e-9;
constexpr double kCostTol = 1e-11;  // reduced costs above -kCostTol count as optimal
constexpr double kTieTol = 1e-12;   // ratio-test entries this close (relative) are tied
// A basic value below -kFeasTol makes the basis infeasible (the right-hand side is 1).
constexpr double kFeasTol = 1e-12;
constexpr int kRefreshEvery = 32;  // pivots between reinversions
// A basis whose reciprocal condition number (LU estimate) is below this is numerically
// singular. Games with strategies 1e-7 apart have legitimately ill-conditioned optimal
// bases, far above it; a pivot whose element was above kPivotTol in the running tableau
// but is round-off in the true one made a singular one (a 393 x 393 vehicles game,
// tests/data/restricted_game_vehicles_393.csv).
constexpr double kMinRcond = 1e-14;
// Weights of an LP solution below this are round-off (mixture()); the smallest real weight
// of a run's restricted-game equilibrium seen so far is 1e-5.
constexpr double kRoundOffWeight = 1e-12;
// Strategies whose payoffs all lie within this fraction of the payoff range of another's
// are merged into it when the LP fails on the game (robust_vertex). On random games with
// two near-duplicate rows and columns 1e-10 to 1e-7 of the range apart, about 1% of the LPs
// stalled or missed the certificate by a few 1e-9 (their optimal bases are near-singular);
// at 1e-6 apart and more, none did (tests/fictitious_play_test.cc, NearDuplicateGames).
constexpr double kMergeTol = 1e-6;
// The fewest outside strategies a side that one step of subgame_vertex may add (when that
// many improve); a step adds up to the subgame's size, so a side at most doubles.
constexpr size_t kSubgameBatch = 4;

// The simplex tableau of  max 1^T v  s.t.  B v + s = 1,  v, s >= 0,  with the basis kept
// beside it so the tableau can be recomputed from the original data (reinversion).
class Tableau {
 public:
  explicit Tableau(const Eigen::MatrixXd& b)
      : m_(b.rows()), n_(b.cols()), full_(m_, n_ + m_), basis_(static_cast<size_t>(m_)) {
    full_ << b, Eigen::MatrixXd::Identity(m_, m_);
    for (Eigen::Index i = 0; i < m_; ++i) basis_[static_cast<size_t>(i)] = n_ + i;
    refresh();
  }

  // Recomputes every entry from the basis: T = B_basis^-1 [B | I | 1] and the objective
  // row c_B^T T - c, c = [1 (n), 0 (m)], so round-off from earlier pivots does not build up.
  // False (the tableau is then garbage) if the basis matrix is near-singular.
  bool refresh() {
    Eigen::MatrixXd basic(m_, m_);
    Eigen::VectorXd cost_basic(m_);
    for (Eigen::Index i = 0; i < m_; ++i) {
      const Eigen::Index j = basis_[static_cast<size_t>(i)];
      basic.col(i) = full_.col(j);
      cost_basic(i) = j < n_ ? 1.0 : 0.0;
    }
    Eigen::MatrixXd rhs(m_, n_ + m_ + 1);
    rhs << full_, Eigen::VectorXd::Ones(m_);
    const Eigen::PartialPivLU<Eigen::MatrixXd> lu(basic);
    t_.resize(m_ + 1, n_ + m_ + 1);
    t_.topRows(m_) = lu.solve(rhs);
    t_.row(m_) = cost_basic.transpose() * t_.topRows(m_);
    t_.row(m_).head(n_).array() -= 1.0;
    return lu.rcond() >= kMinRcond && t_.allFinite();
  }

  const std::vector<Eigen::Index>& basis() const { return basis_; }
  void set_basis(std::vector<Eigen::Index> basis) { basis_ = std::move(basis); }

  // Dantzig's rule: the column with the most negative reduced cost, among those not
  // `banned` (empty: none is); -1 when there is none.
  // (Bland's lowest-index rule also never cycles, but on the restricted games of FSP runs,
  // with many tied payoffs, it stalled at one degenerate vertex until the pivot limit.)
  Eigen::Index entering(const std::vector<bool>& banned = {}) const {
    Eigen::Index enter = -1;
    double most = -kCostTol;
    for (Eigen::Index j = 0; j < n_ + m_; ++j) {
      if (!banned.empty() && banned[static_cast<size_t>(j)]) continue;
      if (t_(m_, j) < most) {
        most = t_(m_, j);
        enter = j;
      }
    }
    return enter;
  }

  // The lexicographic ratio test: among the rows with pivot element above kPivotTol, the
  // one whose row [rhs, B^-1] / pivot is lexicographically smallest. The first entry is the
  // usual minimum ratio; the rest break its ties as an infinitesimal perturbation of the
  // right-hand side would, so every pivot gains, lexicographically, and the simplex cannot
  // cycle whatever column enters. Rows of B^-1 are never proportional, so a strict order
  // always exists; entries within round-off of each other count as tied. -1: unbounded.
  Eigen::Index leaving(Eigen::Index enter) const {
    Eigen::Index leave = -1;
    for (Eigen::Index i = 0; i < m_; ++i) {
      if (t_(i, enter) <= kPivotTol) continue;
      if (leave < 0 || lexicographically_less(i, leave, enter)) leave = i;
    }
    return leave;
  }

  // The row of the basic variable furthest below zero (by more than kFeasTol), or -1 when
  // the basis is feasible. Round-off can leave one: the primal ratio test skips pivot
  // elements up to kPivotTol, and a skipped row at a degenerate 0 goes below zero by its
  // element times the step (a 449 x 449 vehicles game ended the primal simplex at an
  // infeasible basis: tests/data/restricted_game_vehicles_449.csv).
  Eigen::Index infeasible_row() const {
    Eigen::Index row = -1;
    double most = -kFeasTol;
    for (Eigen::Index i = 0; i < m_; ++i) {
      if (t_(i, n_ + m_) < most) {
        most = t_(i, n_ + m_);
        row = i;
      }
    }
    return row;
  }

  // The dual simplex's ratio test for the infeasible row `leave`: among the columns whose
  // entry in it is below -kPivotTol, the one with the smallest reduced cost / -entry (ties:
  // the lowest index), so every reduced cost stays >= 0 and the basic value rises to >= 0.
  // -1 if there is none (the LP would be infeasible, which B > 0 rules out).
  Eigen::Index dual_entering(Eigen::Index leave) const {
    Eigen::Index enter = -1;
    double best = 0;
    for (Eigen::Index j = 0; j < n_ + m_; ++j) {
      const double e = t_(leave, j);
      if (e >= -kPivotTol) continue;
      const double ratio = std::max(t_(m_, j), 0.0) / -e;
      if (enter < 0 || ratio < best - kTieTol * std::max(1.0, best)) {
        best = ratio;
        enter = j;
      }
    }
    return enter;
  }

  void pivot(Eigen::Index leave, Eigen::Index enter) {
    t_.row(leave) /= t_(leave, enter);
    for (Eigen::Index i = 0; i <= m_; ++i) {
      if (i != leave && t_(i, enter) != 0.0) t_.row(i) -= t_(i, enter) * t_.row(leave);
    }
    basis_[static_cast<size_t>(leave)] = enter;
  }

  double objective() const { return t_(m_, n_ + m_); }
  // v (the primal solution) and u (the duals: the slacks' entries of the objective row).
  Eigen::VectorXd primal() const {
    Eigen::VectorXd v = Eigen::VectorXd::Zero(n_);
    for (Eigen::Index i = 0; i < m_; ++i) {
      const Eigen::Index j = basis_[static_cast<size_t>(i)];
      if (j < n_) v(j) = std::max(t_(i, n_ + m_), 0.0);
    }
    return v;
  }
  Eigen::VectorXd dual() const { return t_.row(m_).segment(n_, m_).transpose().cwiseMax(0.0); }

 private:
  // Row a's [rhs, B^-1] / pivot against row b's, the rhs first (clamped at 0, as
  // round-off can leave a degenerate basic value at -1e-17).
  bool lexicographically_less(Eigen::Index a, Eigen::Index b, Eigen::Index enter) const {
    const double pa = t_(a, enter), pb = t_(b, enter);
    auto entry = [&](Eigen::Index row, double pivot, Eigen::Index k) {
      return (k < 0 ? std::max(t_(row, n_ + m_), 0.0) : t_(row, n_ + k)) / pivot;
    };
    for (Eigen::Index k = -1; k < m_; ++k) {
      const double x = entry(a, pa, k), y = entry(b, pb, k);
      const double tol = kTieTol * std::max({1.0, std::abs(x), std::abs(y)});
      if (x < y - tol) return true;
      if (x > y + tol) return false;
    }
    return basis_[static_cast<size_t>(a)] < basis_[static_cast<size_t>(b)];
  }

  Eigen::Index m_, n_;
  Eigen::MatrixXd full_;  // [B | I]
  std::vector<Eigen::Index> basis_;
  Eigen::MatrixXd t_;
};

double payoff_range(const RowMajorMap& payoff) {
  return std::max(payoff.maxCoeff() - payoff.minCoeff(), 1.0);
}

// What the best pure deviations gain against (row, col), together: 0 at an equilibrium.
double certificate_gap(const RowMajorMap& payoff, const Eigen::VectorXd& row,
                       const Eigen::VectorXd& col) {
  return (payoff * col).maxCoeff() - (row.transpose() * payoff).minCoeff();
}
// The certificate's tolerance: 1e-9 of the payoff range (at least 1).
double certificate_tolerance(const RowMajorMap& payoff) { return 1e-9 * payoff_range(payoff); }
bool is_equilibrium(const RowMajorMap& payoff, const Eigen::VectorXd& row,
                    const Eigen::VectorXd& col) {
  return certificate_gap(payoff, row, col) <= certificate_tolerance(payoff);
}

// The certificate of an equilibrium (row, col) of `payoff`: no pure deviation gains more
// than `tolerance`, by default round-off, 1e-9 of the payoff range.
ZeroSumSolution certified(const RowMajorMap& payoff, const Eigen::VectorXd& row,
                          const Eigen::VectorXd& col, double tolerance = -1) {
  if (tolerance < 0) tolerance = certificate_tolerance(payoff);
  char gap[96];
  std::snprintf(gap, sizeof gap, " (certificate gap %.2g, tolerance %.2g, payoff range %.3g)",
                certificate_gap(payoff, row, col), tolerance, payoff_range(payoff));
  STLGAME_CHECK(certificate_gap(payoff, row, col) <= tolerance,
                std::string("the LP solution is an equilibrium") + gap);
  ZeroSumSolution s;
  s.row.assign(row.data(), row.data() + row.size());
  s.col.assign(col.data(), col.data() + col.size());
  s.value = row.dot(payoff * col);
  s.tolerance = tolerance;
  return s;
}

// A mixed strategy from an LP solution (>= 0, not all 0): normalised, with the entries
// below kRoundOffWeight set to 0 (and normalised again). The duals of strategies that are
// not played come out of the tableau as round-off, 1e-17 or so, rather than 0, and a
// mixture that kept them would make its users play (roll out) members of no weight.
Eigen::VectorXd mixture(Eigen::VectorXd w) {
  w /= w.sum();
  w = (w.array() < kRoundOffWeight).select(0.0, w);
  return w / w.sum();
}

// The LP's optimal vertex (row, col), normalised, not yet certified.
std::pair<Eigen::VectorXd, Eigen::VectorXd> lp_vertex(const RowMajorMap& payoff) {
  const double lo = payoff.minCoeff();
  const double range = payoff_range(payoff);
  // Shift and scale to entries in [1, 2]: the column player's LP
  //   max 1^T v  s.t.  B v <= 1, v >= 0,   B = 1 + (A - lo) / range
  // has the feasible slack basis at v = 0; its optimum z gives the value 1 / z of B,
  // col = v / z, and the dual prices (the slacks' reduced costs) give row = u / z.
  const Eigen::MatrixXd b = ((payoff.array() - lo) / range + 1.0).matrix();
  const Eigen::Index m = b.rows(), n = b.cols();
  Tableau t(b);
  STLGAME_CHECK(t.refresh(), "the slack basis is the identity");
  // Recovery from a near-singular basis: back to the last basis that reinverted well, and
  // for the next kRefreshEvery pivots a reinversion after each, so every pivot element is
  // the true one, not the running tableau's. A column whose pivot from a fresh tableau
  // still breaks the basis is banned until a pivot succeeds. Bans only narrow the choice of
  // the entering column; the lexicographic ratio test still makes every pivot gain, so the
  // simplex still cannot cycle.
  std::vector<Eigen::Index> good = t.basis();
  std::vector<bool> banned(static_cast<size_t>(m + n), false);
  int careful = 0;  // pivots left that are each followed by a reinversion
  Eigen::Index last_enter = -1;
  // Reinverts; false if the basis was near-singular and the last good one was restored.
  const auto reinvert = [&]() {
    if (t.refresh()) {
      if (t.basis() != good) {  // the pivots since the last good basis kept it regular
        good = t.basis();
        std::fill(banned.begin(), banned.end(), false);
        if (careful > 0) --careful;
      }
      return true;
    }
    if (careful > 0 && last_enter >= 0) banned[static_cast<size_t>(last_enter)] = true;
    t.set_basis(good);
    STLGAME_CHECK(t.refresh(), "the last well-conditioned basis reinverts");
    careful = kRefreshEvery;
    return false;
  };
  const Eigen::Index max_pivots = 50 * (m + n) + 1000;
  for (Eigen::Index pivots = 0;; ++pivots) {
    if (pivots >= max_pivots) {
      throw SimplexStalled("the simplex did not terminate in " + std::to_string(max_pivots) +
                           " pivots");
    }
    const bool fresh = (careful > 0 || pivots % kRefreshEvery == kRefreshEvery - 1) && reinvert();
    Eigen::Index enter = t.entering(banned);
    if (enter < 0 && !fresh) {
      // optimal on the running tableau: confirm on a recomputed one
      if (!reinvert()) continue;
      enter = t.entering(banned);
    }
    if (enter < 0) {
      if (t.entering() >= 0) {
        throw SimplexStalled(
            "the simplex stalled: every improving column leaves the basis near-singular (a "
            "degenerate game)");
      }
      // Optimal reduced costs on a fresh tableau. Should round-off in the ratio tests have
      // left a basic value below zero, dual simplex pivots restore feasibility; they keep
      // the reduced costs >= 0, and any that round-off breaks send the primal simplex on.
      const Eigen::Index row = t.infeasible_row();
      if (row < 0) break;
      const Eigen::Index col = t.dual_entering(row);
      STLGAME_CHECK(col >= 0, "the LP is feasible (B > 0), so a dual pivot column exists");
      t.pivot(row, col);
      last_enter = col;
      continue;
    }
    const Eigen::Index leave = t.leaving(enter);
    STLGAME_CHECK(leave >= 0, "the LP is bounded (B > 0), so a pivot row exists");
    t.pivot(leave, enter);
    last_enter = enter;
  }
  STLGAME_CHECK(t.objective() > 0, "the LP optimum is positive");
  return {mixture(t.dual()), mixture(t.primal())};
}

// Rows and columns of a game, ascending.
struct Strategies {
  std::vector<Eigen::Index> rows, cols;
};

// The LP's vertex found on a growing subgame (the double oracle, within the matrix): the LP
// of the rows and columns taken so far, then the outside rows that beat its column mixture
// and the outside columns that beat its row mixture, the most improving first, up to the
// subgame's size (at least kSubgameBatch) a side, until no outside strategy gains. The
// subgame starts from `start`, or when that is empty from the best pure row and column. An
// equilibrium of a subgame that no outside strategy beats is one of the whole game, and a
// vertex of the subgame's polytope, padded with zeros, is one of the whole game's.
// Restricted games of FSP runs play a small fraction of their members, so the subgames stay
// far smaller than the game. The whole game is solved instead once a side of the subgame
// would pass half of the game's (random games play about half their strategies, and
// there the many steps of large subgames cost more than one LP of the whole game), and
// should round-off in a subgame leave a gap that no outside strategy explains.
std::pair<Eigen::VectorXd, Eigen::VectorXd> subgame_vertex(const RowMajorMap& payoff,
                                                           Strategies start = {}) {
  const Eigen::Index m = payoff.rows(), n = payoff.cols();
  const double tol = certificate_tolerance(payoff);
  Strategies taken = std::move(start);
  if (taken.rows.empty() || taken.cols.empty()) {
    taken = {{0}, {0}};
    payoff.rowwise().minCoeff().maxCoeff(&taken.rows[0]);
    payoff.colwise().maxCoeff().minCoeff(&taken.cols[0]);
  }
  std::vector<bool> row_in(static_cast<size_t>(m), false), col_in(static_cast<size_t>(n), false);
  for (const Eigen::Index i : taken.rows) row_in[static_cast<size_t>(i)] = true;
  for (const Eigen::Index j : taken.cols) col_in[static_cast<size_t>(j)] = true;
  // The outside strategies whose payoff against the other's mixture beats the subgame's
  // value by more than a quarter of the tolerance (sign: +1 rows, -1 columns), best first.
  const auto improving = [&](const Eigen::VectorXd& payoffs, const std::vector<bool>& in,
                             double value, double sign, size_t batch) {
    std::vector<Eigen::Index> out;
    for (Eigen::Index i = 0; i < payoffs.size(); ++i) {
      if (!in[static_cast<size_t>(i)] && sign * (payoffs(i) - value) > 0.25 * tol) out.push_back(i);
    }
    std::stable_sort(out.begin(), out.end(), [&](Eigen::Index a, Eigen::Index b) {
      return sign * payoffs(a) > sign * payoffs(b);
    });
    if (out.size() > batch) out.resize(batch);
    return out;
  };
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> sub;
  Eigen::VectorXd x(m), y(n);
  for (;;) {
    sub = payoff(taken.rows, taken.cols);
    const RowMajorMap subgame(sub.data(), sub.rows(), sub.cols());
    const auto [r, c] = lp_vertex(subgame);
    x.setZero();
    y.setZero();
    for (size_t i = 0; i < taken.rows.size(); ++i)
      x(taken.rows[i]) = r(static_cast<Eigen::Index>(i));
    for (size_t j = 0; j < taken.cols.size(); ++j)
      y(taken.cols[j]) = c(static_cast<Eigen::Index>(j));
    const Eigen::VectorXd row_payoffs = payoff * y;              // each row against y
    const Eigen::VectorXd col_payoffs = payoff.transpose() * x;  // each column against x
    if (row_payoffs.maxCoeff() - col_payoffs.minCoeff() <= 0.5 * tol) return {x, y};
    const double value = r.dot(subgame * c);
    const size_t batch = std::max(kSubgameBatch, std::max(taken.rows.size(), taken.cols.size()));
    const auto more_rows = improving(row_payoffs, row_in, value, 1.0, batch);
    const auto more_cols = improving(col_payoffs, col_in, value, -1.0, batch);
    if (more_rows.empty() && more_cols.empty()) return lp_vertex(payoff);
    // A game whose equilibrium plays much of it gains nothing from subgames: each step
    // solves a subgame from scratch, and near the end steps add few strategies each.
    if (2 * (taken.rows.size() + more_rows.size()) > static_cast<size_t>(m) ||
        2 * (taken.cols.size() + more_cols.size()) > static_cast<size_t>(n)) {
      return lp_vertex(payoff);
    }
    for (const Eigen::Index i : more_rows) row_in[static_cast<size_t>(i)] = true;
    for (const Eigen::Index j : more_cols) col_in[static_cast<size_t>(j)] = true;
    taken.rows.insert(taken.rows.end(), more_rows.begin(), more_rows.end());
    taken.cols.insert(taken.cols.end(), more_cols.begin(), more_cols.end());
    // The subgame keeps the game's order, so its LP breaks ties as the whole game's would
    // (a shuffled copy's order reaches another vertex).
    std::sort(taken.rows.begin(), taken.rows.end());
    std::sort(taken.cols.begin(), taken.cols.end());
  }
}

// The strategies that tie with the value against an equilibrium (row, col), within the
// certificate's tolerance: every equilibrium of the game plays only these (in a zero-sum
// game each equilibrium strategy is a best response to every equilibrium of the other).
Strategies tied(const RowMajorMap& payoff, const Eigen::VectorXd& row, const Eigen::VectorXd& col) {
  const double tol = certificate_tolerance(payoff);
  const double value = row.dot(payoff * col);
  const Eigen::VectorXd row_payoffs = payoff * col, col_payoffs = payoff.transpose() * row;
  Strategies s;
  for (Eigen::Index i = 0; i < row_payoffs.size(); ++i) {
    if (row_payoffs(i) >= value - tol) s.rows.push_back(i);
  }
  for (Eigen::Index j = 0; j < col_payoffs.size(); ++j) {
    if (col_payoffs(j) <= value + tol) s.cols.push_back(j);
  }
  return s;
}

// The LP's vertex of `payoff`, found where `scope` says.
std::pair<Eigen::VectorXd, Eigen::VectorXd> vertex(const RowMajorMap& payoff, LpScope scope) {
  return scope == LpScope::kSubgames ? subgame_vertex(payoff) : lp_vertex(payoff);
}

// Near-duplicate strategies of one side: each row's representative, the first earlier
// kept row whose payoffs are all within `delta` of its own (itself if there is none), and
// the largest such distance of a row to its representative (`rows` true; else columns).
struct Representatives {
  std::vector<Eigen::Index> kept;  // ascending
  double apart = 0;
};
Representatives representatives(const RowMajorMap& payoff, double delta, bool rows) {
  const Eigen::Index count = rows ? payoff.rows() : payoff.cols();
  Representatives r;
  for (Eigen::Index i = 0; i < count; ++i) {
    bool merged = false;
    for (const Eigen::Index k : r.kept) {
      const double apart = rows ? (payoff.row(i) - payoff.row(k)).cwiseAbs().maxCoeff()
                                : (payoff.col(i) - payoff.col(k)).cwiseAbs().maxCoeff();
      if (apart <= delta) {
        r.apart = std::max(r.apart, apart);
        merged = true;
        break;
      }
    }
    if (!merged) r.kept.push_back(i);
  }
  return r;
}

// An equilibrium and the tolerance of its certificate: no pure deviation gains more.
struct Vertex {
  Eigen::VectorXd row, col;
  double tolerance = 0;
};

Vertex robust_vertex(const RowMajorMap& payoff, LpScope scope);

// The game with near-duplicate strategies merged (those within merge x the payoff range
// of an earlier kept one, everywhere) solved by robust_vertex, its equilibrium padded with
// zeros: one of the game to within the merged game's tolerance plus the largest distance
// of a merged row to its kept one plus that of a merged column (against any mixture of the
// kept strategies a merged one pays within that distance of its kept one). nullopt when
// nothing merges.
std::optional<Vertex> merged_vertex(const RowMajorMap& payoff, double merge, LpScope scope) {
  const double delta = merge * payoff_range(payoff);
  const Representatives rows = representatives(payoff, delta, true);
  const Representatives cols = representatives(payoff, delta, false);
  if (rows.kept.size() == static_cast<size_t>(payoff.rows()) &&
      cols.kept.size() == static_cast<size_t>(payoff.cols())) {
    return std::nullopt;
  }
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> merged =
      payoff(rows.kept, cols.kept);
  const RowMajorMap game(merged.data(), merged.rows(), merged.cols());
  const Vertex v = robust_vertex(game, scope);
  Vertex out{Eigen::VectorXd::Zero(payoff.rows()), Eigen::VectorXd::Zero(payoff.cols()),
             v.tolerance + rows.apart + cols.apart};
  for (size_t i = 0; i < rows.kept.size(); ++i) {
    out.row(rows.kept[i]) = v.row(static_cast<Eigen::Index>(i));
  }
  for (size_t j = 0; j < cols.kept.size(); ++j) {
    out.col(cols.kept[j]) = v.col(static_cast<Eigen::Index>(j));
  }
  return out;
}

// The LP's vertex, certified to round-off (certificate_tolerance), unless near-duplicate
// strategies make the LP stall or miss that certificate: then merged_vertex with merge =
// kMergeTol (or the LP's own vertex, if that is no further from an equilibrium and within
// the merged one's tolerance). Each level of merging adds its distances to the tolerance;
// one level has sufficed on every game measured.
Vertex robust_vertex(const RowMajorMap& payoff, LpScope scope) {
  std::optional<Vertex> lp;
  std::string failure;
  try {
    auto [row, col] = vertex(payoff, scope);
    if (is_equilibrium(payoff, row, col)) return {row, col, certificate_tolerance(payoff)};
    char gap[64];
    std::snprintf(gap, sizeof gap, "its vertex's certificate gap is %.2g",
                  certificate_gap(payoff, row, col));
    failure = gap;
    lp = Vertex{row, col, 0};
  } catch (const SimplexStalled& e) {
    failure = e.what();
  }
  std::optional<Vertex> merged = merged_vertex(payoff, kMergeTol, scope);
  const auto what = [&]() {
    char game[192];
    std::snprintf(game, sizeof game,
                  "the LP of a %lld x %lld game (payoff range %.3g) fails only on near-duplicate "
                  "strategies, which merge: ",
                  static_cast<long long>(payoff.rows()), static_cast<long long>(payoff.cols()),
                  payoff_range(payoff));
    return game + failure + ", and none are within " + std::to_string(kMergeTol) + " of the range";
  };
  STLGAME_CHECK(merged.has_value(), what());
  if (lp) {
    const double gap = certificate_gap(payoff, lp->row, lp->col);
    if (gap <= merged->tolerance && gap <= certificate_gap(payoff, merged->row, merged->col)) {
      lp->tolerance = merged->tolerance;
      return *lp;
    }
  }
  return *merged;
}

RowMajorMap checked_payoff(const std::vector<double>& a, size_t rows, size_t cols) {
  STLGAME_CHECK(rows > 0 && cols > 0 && a.size() == rows * cols, "payoff matrix shape");
  const RowMajorMap payoff(a.data(), static_cast<Eigen::Index>(rows),
                           static_cast<Eigen::Index>(cols));
  STLGAME_CHECK(payoff.allFinite(), "payoff matrix entries must be finite");
  return payoff;
}

}  // namespace

ZeroSumSolution solve_zero_sum(const std::vector<double>& a, size_t rows, size_t cols,
                               LpScope scope) {
  const RowMajorMap payoff = checked_payoff(a, rows, cols);
  const Vertex v = robust_vertex(payoff, scope);
  return certified(payoff, v.row, v.col, v.tolerance);
}

ZeroSumSolution solve_zero_sum_merged(const std::vector<double>& a, size_t rows, size_t cols,
                                      double merge, LpScope scope) {
  const RowMajorMap payoff = checked_payoff(a, rows, cols);
  STLGAME_CHECK(merge >= 0 && std::isfinite(merge), "a merge distance >= 0");
  const std::optional<Vertex> merged = merged_vertex(payoff, merge, scope);
  const Vertex v = merged ? *merged : robust_vertex(payoff, scope);
  return certified(payoff, v.row, v.col, v.tolerance);
}

ZeroSumSolution solve_zero_sum_central(const std::vector<double>& a, size_t rows, size_t cols,
                                       int vertices, uint64_t seed, LpScope scope) {
  STLGAME_CHECK(vertices >= 1, "at least one vertex");
  const RowMajorMap payoff = checked_payoff(a, rows, cols);
  Vertex own = robust_vertex(payoff, scope);
  certified(payoff, own.row, own.col, own.tolerance);  // as in solve_zero_sum
  Eigen::VectorXd& row = own.row;
  Eigen::VectorXd& col = own.col;
  // With subgames, each shuffled copy starts from the strategies that tie against this
  // vertex: every equilibrium plays within them (when the vertex is exact to round-off; a
  // merged one's ties are only a start, which the subgames grow), and the copy's LP then
  // picks among them in its own order, as the whole game's LP would.
  const Strategies ties = tied(payoff, row, col);
  std::vector<Eigen::Index> row_at(rows), col_at(cols);  // a strategy's place in the copy
  int found = 1;
  std::mt19937_64 rng(seed);
  std::vector<Eigen::Index> pr(rows), pc(cols);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> shuffled(payoff.rows(),
                                                                                  payoff.cols());
  Eigen::VectorXd x(payoff.rows()), y(payoff.cols());
  for (int v = 1; v < vertices; ++v) {
    std::iota(pr.begin(), pr.end(), Eigen::Index{0});
    std::iota(pc.begin(), pc.end(), Eigen::Index{0});
    std::shuffle(pr.begin(), pr.end(), rng);
    std::shuffle(pc.begin(), pc.end(), rng);
    for (size_t i = 0; i < rows; ++i) {
      for (size_t j = 0; j < cols; ++j) shuffled(i, j) = payoff(pr[i], pc[j]);
    }
    const RowMajorMap copy(shuffled.data(), shuffled.rows(), shuffled.cols());
    Strategies start;  // with subgames: the ties, at their places in the copy
    if (scope == LpScope::kSubgames) {
      for (size_t i = 0; i < rows; ++i)
        row_at[static_cast<size_t>(pr[i])] = static_cast<Eigen::Index>(i);
      for (size_t j = 0; j < cols; ++j)
        col_at[static_cast<size_t>(pc[j])] = static_cast<Eigen::Index>(j);
      for (const Eigen::Index i : ties.rows) start.rows.push_back(row_at[static_cast<size_t>(i)]);
      for (const Eigen::Index j : ties.cols) start.cols.push_back(col_at[static_cast<size_t>(j)]);
      std::sort(start.rows.begin(), start.rows.end());
      std::sort(start.cols.begin(), start.cols.end());
    }
    std::pair<Eigen::VectorXd, Eigen::VectorXd> copy_vertex;
    try {
      copy_vertex =
          scope == LpScope::kSubgames ? subgame_vertex(copy, std::move(start)) : lp_vertex(copy);
    } catch (const SimplexStalled&) {
      continue;  // left out, like a copy that misses the certificate
    }
    const auto& [r, c] = copy_vertex;
    for (size_t i = 0; i < rows; ++i) x(pr[i]) = r(static_cast<Eigen::Index>(i));
    for (size_t j = 0; j < cols; ++j) y(pc[j]) = c(static_cast<Eigen::Index>(j));
    // A copy whose vertex misses the certificate, or whose simplex stalled (games of
    // near-duplicate strategies can, docs/fsp.md), is left out; the game's own vertex is
    // always in.
    if (!is_equilibrium(payoff, x, y)) continue;
    row += x;
    col += y;
    ++found;
  }
  // (the copies pass the round-off certificate; the game's own vertex, at most own.tolerance)
  ZeroSumSolution s = certified(payoff, row / found, col / found, own.tolerance);
  s.equilibria = found;
  return s;
}

namespace {

// log-softmax of a vector, in place: v - log sum exp v
void log_normalize(Eigen::VectorXd& v) {
  const double top = v.maxCoeff();
  v.array() -= top + std::log((v.array() - top).exp().sum());
}

}  // namespace

EntropyEquilibrium solve_zero_sum_entropy(const std::vector<double>& a, size_t rows, size_t cols,
                                          double temperature) {
  const RowMajorMap payoff = checked_payoff(a, rows, cols);
  STLGAME_CHECK(temperature > 0 && std::isfinite(temperature), "a temperature > 0");
  // A constant added to A moves neither player's softmax, so centre it: the step bound
  // below then depends on its range only.
  const double mid = 0.5 * (payoff.maxCoeff() + payoff.minCoeff());
  const Eigen::MatrixXd centred = payoff.array() - mid;
  const double norm = std::max(centred.cwiseAbs().maxCoeff(), 1e-300);
  // Cen, Wei and Chi (2021), predictive update: linear convergence for eta <= 1 / (tau +
  // 2 max |A_ij|), at rate 1 - eta tau per update.
  const double eta = 1.0 / (temperature + 2 * norm);
  const double keep = 1 - eta * temperature;
  Eigen::VectorXd u = Eigen::VectorXd::Constant(payoff.rows(), -std::log(double(rows)));
  Eigen::VectorXd v = Eigen::VectorXd::Constant(payoff.cols(), -std::log(double(cols)));
  Eigen::VectorXd x = u.array().exp(), y = v.array().exp();
  constexpr double kResidual = 1e-10;
  constexpr int kCheckEvery = 16;
  // (1 - eta tau)^updates < 1e-16 of the start, and then some; at most a million
  const double theory = 64 + std::ceil(40.0 / (eta * temperature));
  const int64_t most = static_cast<int64_t>(std::min(theory, 1e6));
  EntropyEquilibrium e;
  e.temperature = temperature;
  for (e.updates = 0;; ++e.updates) {
    if (e.updates % kCheckEvery == 0) {
      // the fixed point: each mixture the softmax answer to the other's
      Eigen::VectorXd bx = centred * y / temperature, by = -(centred.transpose() * x) / temperature;
      log_normalize(bx);
      log_normalize(by);
      e.residual = std::max((bx.array().exp() - x.array()).abs().maxCoeff(),
                            (by.array().exp() - y.array()).abs().maxCoeff());
      if (e.residual < kResidual) break;
      if (e.updates >= most) {
        e.converged = false;
        break;
      }
    }
    Eigen::VectorXd u_bar = keep * u + eta * (centred * y);
    Eigen::VectorXd v_bar = keep * v - eta * (centred.transpose() * x);
    log_normalize(u_bar);
    log_normalize(v_bar);
    const Eigen::VectorXd x_bar = u_bar.array().exp(), y_bar = v_bar.array().exp();
    u = keep * u + eta * (centred * y_bar);
    v = keep * v - eta * (centred.transpose() * x_bar);
    log_normalize(u);
    log_normalize(v);
    x = u.array().exp();
    y = v.array().exp();
  }
  // weights below kRoundOffWeight set to 0, as for the LP's: no member of no weight to play
  x = mixture(x);
  y = mixture(y);
  e.gap = std::max(certificate_gap(payoff, x, y), 0.0);
  e.solution.row.assign(x.data(), x.data() + x.size());
  e.solution.col.assign(y.data(), y.data() + y.size());
  e.solution.value = x.dot(payoff * y);
  return e;
}

EntropyEquilibrium solve_zero_sum_entropy_gap(const std::vector<double>& a, size_t rows,
                                              size_t cols, double gap) {
  const RowMajorMap payoff = checked_payoff(a, rows, cols);
  STLGAME_CHECK(gap >= kMinEntropyGap && std::isfinite(gap), "a gap >= kMinEntropyGap");
  const auto within = [gap](const EntropyEquilibrium& e) {
    return e.gap <= gap && e.gap >= 0.99 * gap;
  };
  // the bound gap <= tau (ln rows + ln cols) makes this temperature's gap at most `gap`
  double lo = gap / std::max(std::log(double(rows)) + std::log(double(cols)), 1e-12);
  EntropyEquilibrium below = solve_zero_sum_entropy(a, rows, cols, lo);
  if (within(below)) return below;
  const double top = 1e6 * payoff_range(payoff);
  double hi = lo;
  EntropyEquilibrium above = below;
  while (above.gap <= gap) {
    if (hi >= top) return above;  // even (near) uniform play gives up less than `gap`
    below = above;
    lo = hi;
    hi = std::min(4 * hi, top);
    above = solve_zero_sum_entropy(a, rows, cols, hi);
  }
  if (within(below)) return below;
  for (int step = 0; step < 60; ++step) {
    const double mid = std::sqrt(lo * hi);
    const EntropyEquilibrium e = solve_zero_sum_entropy(a, rows, cols, mid);
    if (within(e)) return e;
    (e.gap <= gap ? lo : hi) = mid;
    if (e.gap <= gap) below = e;
  }
  return below;  // the gap is not continuous enough here: the best below it
}

MixingValues mixing_values(const std::vector<double>& a, size_t rows, size_t cols,
                           const std::vector<double>& row, const std::vector<double>& col) {
  const RowMajorMap payoff = checked_payoff(a, rows, cols);
  STLGAME_CHECK(row.size() == rows && col.size() == cols, "one weight per strategy");
  const Eigen::VectorXd row_worst = payoff.rowwise().minCoeff();              // [rows]
  const Eigen::VectorXd col_worst = payoff.colwise().maxCoeff().transpose();  // [cols]
  MixingValues m;
  Eigen::Index best = 0;
  m.row_pure = row_worst.maxCoeff(&best);
  m.row_pure_index = static_cast<size_t>(best);
  m.col_pure = col_worst.minCoeff(&best);
  m.col_pure_index = static_cast<size_t>(best);
  m.row_vs_informed =
      Eigen::Map<const Eigen::VectorXd>(row.data(), row_worst.size()).dot(row_worst);
  m.col_vs_informed =
      Eigen::Map<const Eigen::VectorXd>(col.data(), col_worst.size()).dot(col_worst);
  return m;
}

}  // namespace stlgame::trainers
