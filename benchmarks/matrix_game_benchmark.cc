// The zero-sum LP solver of the 'nash' averaging rule (trainers/matrix_game.h): its solve
// time on restricted-game-like matrices as the populations grow, and how it fares on
// games with many near-duplicate strategies, where the optimal basis itself is
// ill-conditioned.
//
//   build/benchmarks/matrix_game_benchmark [--stress-only]
//
// Timing: square games of n = 100, 200, 400, 800 float32 payoffs in [-1.8, 0.6] (the hard
// robustness range of the vehicles game), a tenth of them saturated at -1.8 and an eighth
// of the rows and columns exact duplicates of others, as runs make them; one solve each,
// seconds reported. Stress: 10 games of 150-250 strategies a side where half the rows and
// columns are copies of others plus U(-1e-7, 1e-7), clamped to [-0.5, 0.5], float32;
// for each, certified or refused, and the certificate's gap.
#include <Eigen/Dense>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "trainers/matrix_game.h"

namespace {

using stlgame::trainers::solve_zero_sum;
using stlgame::trainers::ZeroSumSolution;

std::vector<double> as_float32_row_major(const Eigen::MatrixXd& a) {
  std::vector<double> v(static_cast<size_t>(a.size()));
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    for (Eigen::Index j = 0; j < a.cols(); ++j) {
      v[static_cast<size_t>(i * a.cols() + j)] = static_cast<double>(static_cast<float>(a(i, j)));
    }
  }
  return v;
}

double gap(const std::vector<double>& v, Eigen::Index m, Eigen::Index n, const ZeroSumSolution& s) {
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> a(
      v.data(), m, n);
  const Eigen::Map<const Eigen::VectorXd> x(s.row.data(), m), y(s.col.data(), n);
  return (a * y).maxCoeff() - (x.transpose() * a).minCoeff();
}

void timing() {
  std::printf("solve time, restricted-game-like n x n (float32, saturated and duplicated)\n");
  std::printf("%6s %10s %10s %8s\n", "n", "seconds", "value", "support");
  std::srand(7);
  for (const Eigen::Index n : {100, 200, 400, 800}) {
    Eigen::MatrixXd a = (Eigen::MatrixXd::Random(n, n).array() * 1.2 - 0.6).matrix();
    for (Eigen::Index k = 0; k < n * n / 10; ++k) a(std::rand() % n, std::rand() % n) = -1.8;
    for (Eigen::Index d = 0; d < n / 8; ++d) a.row(std::rand() % n) = a.row(std::rand() % n).eval();
    for (Eigen::Index d = 0; d < n / 8; ++d) a.col(std::rand() % n) = a.col(std::rand() % n).eval();
    const std::vector<double> v = as_float32_row_major(a);
    const auto start = std::chrono::steady_clock::now();
    const ZeroSumSolution s = solve_zero_sum(v, static_cast<size_t>(n), static_cast<size_t>(n));
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    long support = 0;
    for (double w : s.row) support += w > 0;
    std::printf("%6td %10.3f %10.6f %8ld\n", n, seconds, s.value, support);
  }
}

void stress() {
  std::printf("near-duplicate stress: half the strategies copies of others + U(-1e-7, 1e-7)\n");
  std::srand(1);
  int refused = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const int m = 150 + std::rand() % 100, n = 150 + std::rand() % 100;
    Eigen::MatrixXd a = Eigen::MatrixXd::Random(m, n);
    for (int d = 0; d < m / 2; ++d) {
      a.row(std::rand() % m) =
          (a.row(std::rand() % m).array() + 1e-7 * Eigen::ArrayXXd::Random(1, n)).matrix();
    }
    for (int d = 0; d < n / 2; ++d) {
      a.col(std::rand() % n) =
          (a.col(std::rand() % n).array() + 1e-7 * Eigen::ArrayXXd::Random(m, 1)).matrix();
    }
    a = a.cwiseMax(-0.5).cwiseMin(0.5);
    const std::vector<double> v = as_float32_row_major(a);
    try {
      const ZeroSumSolution s = solve_zero_sum(v, static_cast<size_t>(m), static_cast<size_t>(n));
      std::printf("game %d, %d x %d: certified, gap %.2g\n", trial, m, n, gap(v, m, n, s));
    } catch (const std::logic_error& e) {
      ++refused;
      std::printf("game %d, %d x %d: refused: %s\n", trial, m, n, e.what());
    }
  }
  std::printf("refused %d of 10\n", refused);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc > 1 && (std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0)) {
    std::printf(
        "usage: matrix_game_benchmark [--stress-only]\n"
        "  times the zero-sum LP solver on n x n restricted-game-like matrices\n"
        "  (n = 100..800) and runs the near-duplicate stress games\n");
    return 0;
  }
  const bool stress_only = argc > 1 && std::strcmp(argv[1], "--stress-only") == 0;
  if (argc > 1 && !stress_only) {
    std::fprintf(stderr, "error: unknown argument '%s' (see --help)\n", argv[1]);
    return 2;
  }
  if (!stress_only) timing();
  stress();
  return 0;
}
