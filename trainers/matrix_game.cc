#include "trainers/matrix_game.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <random>
#include <string>
#include <utility>

#include "stlgame/error.h"

namespace stlgame::trainers {
namespace {

using RowMajorMap =
    Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

// Tolerances for a constraint matrix with entries in [1, 2]. A pivot element below
// kPivotTol is never used: dividing by a near-zero element is what lost accuracy on the
// degenerate restricted games of FSP runs (many near-duplicate policies).
constexpr double kPivotTol = 1e-9;
constexpr double kCostTol = 1e-11;  // reduced costs above -kCostTol count as optimal
constexpr double kTieTol = 1e-12;   // ratio-test entries this close (relative) are tied
constexpr int kRefreshEvery = 32;   // pivots between reinversions
// A basis whose reciprocal condition number (LU estimate) is below this is numerically
// singular. Games with strategies 1e-7 apart have legitimately ill-conditioned optimal
// bases, far above it; a pivot whose element was above kPivotTol in the running tableau
// but is round-off in the true one made a singular one (a 393 x 393 vehicles game,
// tests/data/restricted_game_vehicles_393.csv).
constexpr double kMinRcond = 1e-14;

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
bool is_equilibrium(const RowMajorMap& payoff, const Eigen::VectorXd& row,
                    const Eigen::VectorXd& col) {
  return certificate_gap(payoff, row, col) <= 1e-9 * payoff_range(payoff);
}

// The certificate of an equilibrium (row, col) of `payoff`: no pure deviation gains more
// than round-off, 1e-9 of the payoff range.
ZeroSumSolution certified(const RowMajorMap& payoff, const Eigen::VectorXd& row,
                          const Eigen::VectorXd& col) {
  char gap[64];
  std::snprintf(gap, sizeof gap, " (certificate gap %.2g, payoff range %.3g)",
                certificate_gap(payoff, row, col), payoff_range(payoff));
  STLGAME_CHECK(is_equilibrium(payoff, row, col),
                std::string("the LP solution is an equilibrium") + gap);
  ZeroSumSolution s;
  s.row.assign(row.data(), row.data() + row.size());
  s.col.assign(col.data(), col.data() + col.size());
  s.value = row.dot(payoff * col);
  return s;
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
    STLGAME_CHECK(pivots < max_pivots, "simplex did not terminate");
    const bool fresh = (careful > 0 || pivots % kRefreshEvery == kRefreshEvery - 1) && reinvert();
    Eigen::Index enter = t.entering(banned);
    if (enter < 0 && !fresh) {
      // optimal on the running tableau: confirm on a recomputed one
      if (!reinvert()) continue;
      enter = t.entering(banned);
    }
    if (enter < 0) {
      STLGAME_CHECK(t.entering() < 0, "an improving column that keeps the basis regular");
      break;
    }
    const Eigen::Index leave = t.leaving(enter);
    STLGAME_CHECK(leave >= 0, "the LP is bounded (B > 0), so a pivot row exists");
    t.pivot(leave, enter);
    last_enter = enter;
  }
  STLGAME_CHECK(t.objective() > 0, "the LP optimum is positive");
  Eigen::VectorXd col = t.primal(), row = t.dual();
  return {row / row.sum(), col / col.sum()};
}

RowMajorMap checked_payoff(const std::vector<double>& a, size_t rows, size_t cols) {
  STLGAME_CHECK(rows > 0 && cols > 0 && a.size() == rows * cols, "payoff matrix shape");
  const RowMajorMap payoff(a.data(), static_cast<Eigen::Index>(rows),
                           static_cast<Eigen::Index>(cols));
  STLGAME_CHECK(payoff.allFinite(), "payoff matrix entries must be finite");
  return payoff;
}

}  // namespace

ZeroSumSolution solve_zero_sum(const std::vector<double>& a, size_t rows, size_t cols) {
  const RowMajorMap payoff = checked_payoff(a, rows, cols);
  const auto [row, col] = lp_vertex(payoff);
  return certified(payoff, row, col);
}

ZeroSumSolution solve_zero_sum_central(const std::vector<double>& a, size_t rows, size_t cols,
                                       int vertices, uint64_t seed) {
  STLGAME_CHECK(vertices >= 1, "at least one vertex");
  const RowMajorMap payoff = checked_payoff(a, rows, cols);
  auto [row, col] = lp_vertex(payoff);
  certified(payoff, row, col);  // the game's own vertex must pass, as in solve_zero_sum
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
    const auto [r, c] = lp_vertex(copy);
    for (size_t i = 0; i < rows; ++i) x(pr[i]) = r(static_cast<Eigen::Index>(i));
    for (size_t j = 0; j < cols; ++j) y(pc[j]) = c(static_cast<Eigen::Index>(j));
    // A copy whose vertex misses the certificate (games of near-duplicate strategies can,
    // docs/fsp.md) is left out; the game's own vertex is always in.
    if (!is_equilibrium(payoff, x, y)) continue;
    row += x;
    col += y;
    ++found;
  }
  ZeroSumSolution s = certified(payoff, row / found, col / found);
  s.equilibria = found;
  return s;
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
