#include "trainers/matrix_game.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

#include "stlgame/error.h"

namespace stlgame::trainers {

ZeroSumSolution solve_zero_sum(const std::vector<double>& a, size_t rows, size_t cols) {
  STLGAME_CHECK(rows > 0 && cols > 0 && a.size() == rows * cols, "payoff matrix shape");
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>
      payoff(a.data(), static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
  STLGAME_CHECK(payoff.allFinite(), "payoff matrix entries must be finite");
  const double lo = payoff.minCoeff(), hi = payoff.maxCoeff();
  const double range = std::max(hi - lo, 1.0);
  // Shift and scale to entries in [1, 2]: the column player's LP
  //   max 1^T v  s.t.  B v <= 1, v >= 0,   B = 1 + (A - lo) / range
  // has the feasible slack basis at v = 0; its optimum z gives the value 1 / z of B,
  // col = v / z, and the dual prices (the slacks' reduced costs) give row = u / z.
  const Eigen::MatrixXd b = ((payoff.array() - lo) / range + 1.0).matrix();
  const Eigen::Index m = b.rows(), n = b.cols();
  // Tableau: m constraint rows [B | I | 1] and the objective row [-1 | 0 | 0].
  Eigen::MatrixXd t = Eigen::MatrixXd::Zero(m + 1, n + m + 1);
  t.topLeftCorner(m, n) = b;
  t.block(0, n, m, m).setIdentity();
  t.col(n + m).head(m).setOnes();
  t.row(m).head(n).setConstant(-1.0);
  std::vector<Eigen::Index> basis(static_cast<size_t>(m));
  for (Eigen::Index i = 0; i < m; ++i) basis[static_cast<size_t>(i)] = n + i;
  constexpr double kEps = 1e-12;
  const Eigen::Index max_pivots = 50 * (m + n) + 1000;
  for (Eigen::Index pivots = 0;; ++pivots) {
    STLGAME_CHECK(pivots < max_pivots, "simplex did not terminate");
    // Bland's rule: the lowest-index improving column, and among the rows of minimum
    // ratio the one whose basic variable has the lowest index.
    Eigen::Index enter = -1;
    for (Eigen::Index j = 0; j < n + m; ++j) {
      if (t(m, j) < -kEps) {
        enter = j;
        break;
      }
    }
    if (enter < 0) break;
    Eigen::Index leave = -1;
    double best_ratio = std::numeric_limits<double>::infinity();
    for (Eigen::Index i = 0; i < m; ++i) {
      if (t(i, enter) <= kEps) continue;
      const double ratio = t(i, n + m) / t(i, enter);
      if (leave < 0 || ratio < best_ratio - kEps ||
          (ratio <= best_ratio + kEps &&
           basis[static_cast<size_t>(i)] < basis[static_cast<size_t>(leave)])) {
        leave = i;
        best_ratio = std::min(best_ratio, ratio);
      }
    }
    STLGAME_CHECK(leave >= 0, "the LP is bounded (B > 0), so a pivot row exists");
    t.row(leave) /= t(leave, enter);
    for (Eigen::Index i = 0; i <= m; ++i) {
      if (i != leave && t(i, enter) != 0.0) t.row(i) -= t(i, enter) * t.row(leave);
    }
    basis[static_cast<size_t>(leave)] = enter;
  }
  const double z = t(m, n + m);
  STLGAME_CHECK(z > 0, "the LP optimum is positive");
  Eigen::VectorXd col = Eigen::VectorXd::Zero(n), row(m);
  for (Eigen::Index i = 0; i < m; ++i) {
    if (basis[static_cast<size_t>(i)] < n) col(basis[static_cast<size_t>(i)]) = t(i, n + m);
  }
  for (Eigen::Index i = 0; i < m; ++i) row(i) = std::max(t(m, n + i), 0.0);
  col = col.cwiseMax(0.0) / col.sum();
  row /= row.sum();
  // The certificate: no pure deviation gains more than round-off. Hundreds of pivots on a
  // degenerate 52 x 52 game of float32 robustness values (a restricted FSP game) left
  // 2.3e-9; 1e-7 of the range is still far below float32 resolution of the payoffs.
  const double best_row = (payoff * col).maxCoeff();
  const double best_col = (row.transpose() * payoff).minCoeff();
  STLGAME_CHECK(best_row - best_col <= 1e-7 * range, "the LP solution is an equilibrium");
  ZeroSumSolution s;
  s.row.assign(row.data(), row.data() + m);
  s.col.assign(col.data(), col.data() + n);
  s.value = row.dot(payoff * col);
  return s;
}

}  // namespace stlgame::trainers
