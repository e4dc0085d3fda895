// The zero-sum LP solver of the 'nash' averaging rule (trainers/matrix_game.h): its solve
// time on restricted-game-like matrices as the populations grow, on the whole game and on
// growing subgames (LpScope), and how it fares on games with many near-duplicate
// strategies, where the optimal basis itself is ill-conditioned.
//
//   build/benchmarks/matrix_game_benchmark [--stress-only | --games CSV...]
//
// Timing: square games of n = 100, 200, 400, 800 float32 payoffs in [-1.8, 0.6] (the hard
// robustness range of the vehicles game), a tenth of them saturated at -1.8 and an eighth
// of the rows and columns exact duplicates of others, as runs make them; one solve each
// with each scope, seconds reported. Such random games play about half their strategies,
// far more than the restricted games of runs do. Stress: 10 games of 150-250 strategies a
// side where half the rows and columns are copies of others plus U(-1e-7, 1e-7), clamped
// to [-0.5, 0.5], float32; for each, certified or refused, the certificate's gap and its
// tolerance (above 1e-9 where near-duplicates were merged).
// --games: restricted games of runs (`stlgame meta-game` CSVs), each solved for one
// equilibrium and for the mean of 8 (`--nash-equilibria 8`) with each scope, and for the
// entropy-regularized equilibrium of gap 0.02 (`--nash-entropy-gap 0.02`).
#include <Eigen/Dense>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "stlgame/io/csv.h"
#include "trainers/matrix_game.h"

namespace {

using stlgame::trainers::LpScope;
using stlgame::trainers::solve_zero_sum;
using stlgame::trainers::solve_zero_sum_central;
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

long support(const std::vector<double>& w) {
  long count = 0;
  for (double x : w) count += x > 0;
  return count;
}

// Times one solve of the game (`vertices` equilibria averaged) with each scope and prints
// a row: seconds with the whole game and with subgames, both values, both supports. A
// scope whose solution misses the certificate (near-duplicate games, docs/fsp.md) shows
// "refused" in its cells, and the refusal follows the row.
void time_both(const char* label, const std::vector<double>& v, size_t m, size_t n, int vertices) {
  const LpScope scopes[2] = {LpScope::kWholeGame, LpScope::kSubgames};
  char seconds[2][48], value[2][48], supports[2][48];
  std::string refusals;
  for (int i = 0; i < 2; ++i) {
    const auto start = std::chrono::steady_clock::now();
    try {
      const ZeroSumSolution s = vertices == 1
                                    ? solve_zero_sum(v, m, n, scopes[i])
                                    : solve_zero_sum_central(v, m, n, vertices, 1, scopes[i]);
      std::snprintf(
          seconds[i], sizeof seconds[i], "%.3f",
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
      std::snprintf(value[i], sizeof value[i], "%.6f", s.value);
      std::snprintf(supports[i], sizeof supports[i], "%ld/%ld", support(s.row), support(s.col));
    } catch (const std::logic_error& e) {
      for (char* cell : {seconds[i], value[i], supports[i]}) std::snprintf(cell, 48, "refused");
      refusals += std::string("  ") + (i == 0 ? "whole game" : "subgames") + ": " + e.what() + "\n";
    }
  }
  std::printf("%-28s %9zux%-5zu %3d %9s %9s %10s %10s %13s %13s\n", label, m, n, vertices,
              seconds[0], seconds[1], value[0], value[1], supports[0], supports[1]);
  std::printf("%s", refusals.c_str());
  std::fflush(stdout);
}

void print_header() {
  std::printf("%-28s %15s %3s %9s %9s %10s %10s %13s %13s\n", "game", "size", "eq", "whole s",
              "sub s", "value", "value sub", "support", "support sub");
}

void timing() {
  std::printf("restricted-game-like n x n (float32, saturated and duplicated)\n");
  print_header();
  std::srand(7);
  for (const Eigen::Index n : {100, 200, 400, 800}) {
    Eigen::MatrixXd a = (Eigen::MatrixXd::Random(n, n).array() * 1.2 - 0.6).matrix();
    for (Eigen::Index k = 0; k < n * n / 10; ++k) a(std::rand() % n, std::rand() % n) = -1.8;
    for (Eigen::Index d = 0; d < n / 8; ++d) a.row(std::rand() % n) = a.row(std::rand() % n).eval();
    for (Eigen::Index d = 0; d < n / 8; ++d) a.col(std::rand() % n) = a.col(std::rand() % n).eval();
    const std::string label = "random " + std::to_string(n);
    time_both(label.c_str(), as_float32_row_major(a), static_cast<size_t>(n),
              static_cast<size_t>(n), 1);
  }
}

void games(int count, char** paths) {
  std::printf("restricted games of runs\n");
  print_header();
  std::vector<stlgame::io::PayoffTable> tables;
  std::vector<std::string> labels;
  for (int i = 0; i < count; ++i) {
    tables.push_back(
        stlgame::io::read_payoff_csv(paths[i], stlgame::io::PayoffPrecision::kFloat32));
    std::string label = paths[i];
    if (label.size() > 28) label = "..." + label.substr(label.size() - 25);
    labels.push_back(label);
    const stlgame::io::PayoffTable& game = tables.back();
    for (const int vertices : {1, 8}) {
      time_both(label.c_str(), game.values, game.rows, game.cols, vertices);
    }
  }
  std::printf(
      "\nentropy-regularized equilibria of gap 0.02 (solve_zero_sum_entropy_gap; updates: "
      "those of the solve the temperature search returned)\n");
  std::printf("%-28s %10s %12s %9s %8s %10s\n", "game", "seconds", "temperature", "gap", "updates",
              "support");
  for (size_t i = 0; i < tables.size(); ++i) {
    const stlgame::io::PayoffTable& game = tables[i];
    const auto start = std::chrono::steady_clock::now();
    const stlgame::trainers::EntropyEquilibrium e =
        stlgame::trainers::solve_zero_sum_entropy_gap(game.values, game.rows, game.cols, 0.02);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("%-28s %10.3f %12.6g %9.6f %8lld %4ld / %ld\n", labels[i].c_str(), seconds,
                e.temperature, e.gap, static_cast<long long>(e.updates), support(e.solution.row),
                support(e.solution.col));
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
    for (const LpScope scope : {LpScope::kWholeGame, LpScope::kSubgames}) {
      const char* name = scope == LpScope::kWholeGame ? "whole game" : "subgames";
      try {
        const ZeroSumSolution s =
            solve_zero_sum(v, static_cast<size_t>(m), static_cast<size_t>(n), scope);
        std::printf("game %d, %d x %d, %s: certified, gap %.2g (tolerance %.2g%s)\n", trial, m, n,
                    name, gap(v, m, n, s), s.tolerance,
                    s.tolerance > 1e-9 * (1 + 1e-12) ? ", near-duplicates merged" : "");
      } catch (const std::logic_error& e) {
        ++refused;
        std::printf("game %d, %d x %d, %s: refused: %s\n", trial, m, n, name, e.what());
      }
    }
  }
  std::printf("refused %d of 20 solves\n", refused);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc > 1 && (std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0)) {
    std::printf(
        "usage: matrix_game_benchmark [--stress-only | --games CSV...]\n"
        "  times the zero-sum LP solver, on the whole game and on growing subgames, on\n"
        "  n x n restricted-game-like matrices (n = 100..800) and runs the near-duplicate\n"
        "  stress games; --games times it on restricted games of runs instead\n"
        "  (`stlgame meta-game` CSVs), for 1 and 8 equilibria and the entropy-regularized\n"
        "  equilibrium of gap 0.02\n");
    return 0;
  }
  try {
    if (argc > 1 && std::strcmp(argv[1], "--games") == 0) {
      if (argc < 3) throw std::runtime_error("--games needs at least one CSV file");
      games(argc - 2, argv + 2);
      return 0;
    }
    const bool stress_only = argc > 1 && std::strcmp(argv[1], "--stress-only") == 0;
    if (argc > 1 && !stress_only) {
      std::fprintf(stderr, "error: unknown argument '%s' (see --help)\n", argv[1]);
      return 2;
    }
    if (!stress_only) timing();
    stress();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
