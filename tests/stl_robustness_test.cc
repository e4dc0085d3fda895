// Robustness values and gradients: the oracle cases, a brute-force reference on random
// formulas (which exercises every window length of the block scan), finite-difference
// gradients, the LSE/infinity edge cases, and the CPU kernels of temporal_kernels.h
// against the tensor-op fallback they stand in for.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>

#include "stlgame/error.h"
#include "stlgame/stl/parser.h"
#include "stlgame/stl/robustness.h"
#include "stlgame/stl/temporal_kernels.h"
#include "tests/test_config.h"

namespace stlgame::stl {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

SignalMap to_signals(const std::map<std::string, std::vector<double>>& columns) {
  SignalMap signals;
  for (const auto& [name, values] : columns) {
    signals[name] = torch::tensor(values, torch::kDouble).view({1, -1});
  }
  return signals;
}

TEST(Robustness, OracleCasesAgreeUnderHardSemantics) {
  std::ifstream in(std::string(STLGAME_TEST_DATA_DIR) + "/cases.json");
  ASSERT_TRUE(in) << "missing tests/data/cases.json";
  nlohmann::json cases = nlohmann::json::parse(in);
  ASSERT_GE(cases.size(), 100u);
  for (const auto& c : cases) {
    const std::string spec = c["spec"];
    SCOPED_TRACE(spec);
    std::map<std::string, std::vector<double>> columns;
    for (const auto& [name, values] : c["trace"].items())
      columns[name] = values.get<std::vector<double>>();
    const Robustness r = robustness(parse_formula(spec), to_signals(columns));
    const auto& expected = c["rho"];
    ASSERT_EQ(r.trace.size(1), static_cast<int64_t>(expected.size()));
    for (size_t t = 0; t < expected.size(); ++t) {
      const double got = r.trace[0][t].item<double>();
      if (expected[t].is_null()) {
        // null is either infinity in the file; the sign convention (empty windows: -inf
        // for eventually/until, +inf for always) is checked exactly, for every operator
        // nesting, by RandomFormulasMatchBruteForceReference.
        EXPECT_TRUE(std::isinf(got)) << "t=" << t << " got " << got;
      } else {
        EXPECT_NEAR(got, expected[t].get<double>(), 1e-6) << "t=" << t;
      }
    }
  }
}

// ---------------------------------------------------------------------------------
// A brute-force reference: the definitions, written as loops over samples.
std::vector<double> reference(const FormulaNode& n, const std::vector<double>& x,
                              const std::vector<double>& y) {
  const int64_t T = static_cast<int64_t>(x.size());
  std::vector<double> out(T);
  auto sub = [&](const FormulaPtr& f) { return reference(*f, x, y); };
  auto end_of = [&](const Interval& iv, int64_t t) {
    return std::min<int64_t>(T - 1, iv.b ? t + *iv.b : T - 1);
  };
  switch (n.kind) {
    case FormulaKind::kPredicate: {
      // Tests only build `signal >= const` / `signal <= const`.
      const auto& l = *n.lhs_expr;
      const std::vector<double>& s = l.name == "x" ? x : y;
      const double c = n.rhs_expr->value;
      for (int64_t t = 0; t < T; ++t) out[t] = n.cmp == Comparison::kGe ? s[t] - c : c - s[t];
      return out;
    }
    case FormulaKind::kNot: {
      auto a = sub(n.left);
      for (int64_t t = 0; t < T; ++t) out[t] = -a[t];
      return out;
    }
    case FormulaKind::kAnd:
    case FormulaKind::kOr: {
      auto a = sub(n.left), b = sub(n.right);
      for (int64_t t = 0; t < T; ++t)
        out[t] = n.kind == FormulaKind::kAnd ? std::min(a[t], b[t]) : std::max(a[t], b[t]);
      return out;
    }
    case FormulaKind::kAlways:
    case FormulaKind::kEventually: {
      auto a = sub(n.left);
      const bool is_max = n.kind == FormulaKind::kEventually;
      for (int64_t t = 0; t < T; ++t) {
        double acc = is_max ? -kInf : kInf;
        for (int64_t s = t + n.interval.a; s <= end_of(n.interval, t); ++s)
          acc = is_max ? std::max(acc, a[s]) : std::min(acc, a[s]);
        out[t] = acc;
      }
      return out;
    }
    case FormulaKind::kUntil: {
      auto a = sub(n.left), b = sub(n.right);
      for (int64_t t = 0; t < T; ++t) {
        double acc = -kInf;
        for (int64_t s = t + n.interval.a; s <= end_of(n.interval, t); ++s) {
          double m = b[s];
          for (int64_t u = t; u <= s; ++u) m = std::min(m, a[u]);
          acc = std::max(acc, m);
        }
        out[t] = acc;
      }
      return out;
    }
    default:
      ADD_FAILURE() << "reference does not handle this kind";
      return out;
  }
}

struct RandomFormulas {
  std::mt19937 rng{1234};
  int64_t max_bound;
  explicit RandomFormulas(int64_t bound) : max_bound(bound) {}
  int64_t uniform(int64_t lo, int64_t hi) {
    return std::uniform_int_distribution<int64_t>(lo, hi)(rng);
  }
  Interval interval() {
    const int64_t a = uniform(0, max_bound / 2);
    if (uniform(0, 5) == 0) return Interval{a, std::nullopt};
    return Interval{a, a + uniform(0, max_bound)};
  }
  Formula make(int depth) {
    if (depth == 0 || uniform(0, 4) == 0) {
      const double c = std::uniform_real_distribution<double>(-0.5, 0.5)(rng);
      Expr s = signal(uniform(0, 1) ? "x" : "y");
      return uniform(0, 1) ? (s >= c) : (s <= c);
    }
    switch (uniform(0, 5)) {
      case 0:
        return !make(depth - 1);
      case 1:
        return make(depth - 1) && make(depth - 1);
      case 2:
        return make(depth - 1) || make(depth - 1);
      case 3:
        return always(make(depth - 1), interval());
      case 4:
        return eventually(make(depth - 1), interval());
      default:
        return until(make(depth - 1), make(depth - 1), interval());
    }
  }
};

TEST(Robustness, RandomFormulasMatchBruteForceReference) {
  RandomFormulas gen(/*bound=*/14);
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 300; ++trial) {
    const int64_t T = 1 + trial % 37;
    std::vector<double> x(T), y(T);
    for (auto& v : x) v = normal(rng);
    for (auto& v : y) v = normal(rng);
    const Formula f = gen.make(3);
    SCOPED_TRACE(to_string(f) + " T=" + std::to_string(T));
    const auto expected = reference(f.node(), x, y);
    const Robustness r = robustness(f, to_signals({{"x", x}, {"y", y}}));
    for (int64_t t = 0; t < T; ++t) {
      const double got = r.trace[0][t].item<double>();
      if (std::isinf(expected[t])) {
        EXPECT_EQ(got, expected[t]) << "t=" << t;
      } else {
        EXPECT_NEAR(got, expected[t], 1e-12) << "t=" << t;
      }
    }
  }
}

// LSE approaches hard semantics as the temperature grows.
TEST(Robustness, LseConvergesToHardAtHighTemperature) {
  RandomFormulas gen(/*bound=*/10);
  std::mt19937 rng(11);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 50; ++trial) {
    const int64_t T = 20;
    std::vector<double> x(T), y(T);
    for (auto& v : x) v = normal(rng);
    for (auto& v : y) v = normal(rng);
    const Formula f = gen.make(3);
    SCOPED_TRACE(to_string(f));
    auto signals = to_signals({{"x", x}, {"y", y}});
    const at::Tensor hard = robustness(f, signals).trace;
    const at::Tensor lse = robustness(f, signals, {Semantics::kLse, 1e5}).trace;
    const at::Tensor finite = at::isfinite(hard);
    EXPECT_TRUE(at::equal(finite, at::isfinite(lse)));
    EXPECT_TRUE(at::equal(hard.masked_select(at::isinf(hard)), lse.masked_select(at::isinf(lse))));
    // Error of a nested LSE is at most (depth * log(window)) / k.
    const at::Tensor diff = (hard - lse).masked_select(finite);
    if (diff.numel() > 0) {
      EXPECT_LT(diff.abs().max().item<double>(), 1e-3);
    }
  }
}

// LSE values by hand (docs/stl.md): max_k(x) = log(sum exp(k x)) / k, min_k = -max_k(-x),
// for the temporal operators and the boolean ones, at training-like temperatures where the
// smoothing error is large (a log-mean-exp, or a hard and/or, would be off by > 0.05).
TEST(Robustness, LseValuesByHand) {
  const at::Tensor x = torch::tensor({0.1, 0.2, 0.3}, torch::kDouble).view({1, -1});
  const at::Tensor zero = torch::zeros({1, 3}, torch::kDouble);
  const Expr s = signal("x"), z = signal("y");
  auto rho = [&](const Formula& f, double k, const at::Tensor& xv) {
    return robustness(f, {{"x", xv}, {"y", zero}}, {Semantics::kLse, k}).rho.item<double>();
  };
  // (1/2) log(e^0.2 + e^0.4 + e^0.6), and its min counterpart.
  EXPECT_NEAR(rho(eventually(s >= 0, {0, 2}), 2.0, x), 0.7559507163121002, 1e-12);
  EXPECT_NEAR(rho(always(s >= 0, {0, 2}), 2.0, x), -0.35595071631210023, 1e-12);
  // and/or of two zeros: -+ log(2) / k.
  EXPECT_NEAR(rho((s >= 0) && (z >= 0), 10.0, zero), -std::log(2.0) / 10, 1e-12);
  EXPECT_NEAR(rho((s >= 0) || (z >= 0), 10.0, zero), std::log(2.0) / 10, 1e-12);
}

// At temperature 1000 on values of size 100 LSE stays finite, and since every gap between
// the competing values is at least 200/63 = 3.17, it equals the hard value: the until
// term, x[30] - 90 = -94.7619 (below the always term, x[5] = -84.127). The gradient goes
// to x[30] alone.
TEST(Robustness, LseAtTemperature1000OnValuesOfSize100) {
  for (auto dtype : {torch::kFloat, torch::kDouble}) {
    at::Tensor x = torch::linspace(-100, 100, 64, dtype).view({1, -1}).repeat({3, 1});
    x.requires_grad_(true);
    const Formula f = always(eventually(signal("x") >= 0, {0, 5}), {0, 20}) &&
                      until(signal("x") <= 50, signal("x") >= 90, {0, 30});
    const Robustness r = robustness(f, {{"x", x}}, {Semantics::kLse, 1000.0});
    const double tol = dtype == torch::kDouble ? 1e-9 : 1e-4;
    const double expected = -100.0 + 30 * 200.0 / 63 - 90;
    for (int64_t b = 0; b < 3; ++b) EXPECT_NEAR(r.rho[b].item<double>(), expected, tol) << b;
    r.rho.sum().backward();
    const at::Tensor g = x.grad().to(torch::kDouble);
    at::Tensor one_hot = torch::zeros({3, 64}, torch::kDouble);
    one_hot.select(1, 30).fill_(1.0);
    EXPECT_LT((g - one_hot).abs().max().item<double>(), tol);
  }
}

TEST(Robustness, EmptyWindowsTrueAndFalse) {
  at::Tensor x = torch::tensor({0.1, -0.2, 0.3, 0.4}, torch::kDouble).view({1, -1});
  const Expr s = signal("x");
  struct Case {
    Formula f;
    std::vector<double> rho;
  };
  const std::vector<Case> cases = {
      {eventually(s >= 0, {2, 5}), {0.4, 0.4, -kInf, -kInf}},
      {always(s >= 0, {1, 2}), {-0.2, 0.3, 0.4, kInf}},
      {until(s >= -1, s >= 0.35, {0, 1}), {-0.25, -0.05, 0.05, 0.05}},
      {True(), {kInf, kInf, kInf, kInf}},
      {False() || (s >= 0), {0.1, -0.2, 0.3, 0.4}},
      {True() && (s >= 0), {0.1, -0.2, 0.3, 0.4}},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(to_string(c.f));
    for (auto semantics : {Semantics::kHard, Semantics::kLse}) {
      at::Tensor xg = x.clone().requires_grad_(true);
      const Robustness r = robustness(c.f, {{"x", xg}}, {semantics, 1e4});
      for (int64_t t = 0; t < 4; ++t) {
        const double got = r.trace[0][t].item<double>();
        if (std::isinf(c.rho[t])) {
          EXPECT_EQ(got, c.rho[t]) << "t=" << t;
        } else {
          EXPECT_NEAR(got, c.rho[t], semantics == Semantics::kHard ? 1e-12 : 1e-3) << "t=" << t;
        }
      }
      // Backward through infinite entries must not produce NaN.
      if (r.trace.requires_grad()) {
        r.trace.masked_select(at::isfinite(r.trace)).sum().backward();
        EXPECT_TRUE(at::isfinite(xg.grad()).all().item<bool>());
      }
    }
  }
}

TEST(Robustness, UntilIsTheNonStrictUntilOfThePaper) {
  // phi must hold at t' itself: psi holds at 1 but phi fails there.
  at::Tensor phi = torch::tensor({1.0, -1.0, 1.0}, torch::kDouble).view({1, -1});
  at::Tensor psi = torch::tensor({-1.0, 2.0, -1.0}, torch::kDouble).view({1, -1});
  const Robustness r =
      robustness(until(signal("p") >= 0, signal("q") >= 0, {0, 2}), {{"p", phi}, {"q", psi}});
  EXPECT_DOUBLE_EQ(r.rho.item<double>(), -1.0);
}

// Central finite differences on random nested formulas in float64.
void check_gradients(Semantics semantics, double temperature, uint32_t seed) {
  RandomFormulas gen(/*bound=*/6);
  gen.rng.seed(seed);
  torch::manual_seed(seed);  // the traces and weights, whatever ran before in the process
  int checked = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const int64_t B = 2, T = 12;
    at::Tensor x = torch::randn({B, T}, torch::kDouble) * 0.8;
    at::Tensor y = torch::randn({B, T}, torch::kDouble) * 0.8;
    const Formula f = gen.make(3);
    SCOPED_TRACE(to_string(f));
    at::Tensor weights = torch::rand({B, T}, torch::kDouble) + 0.5;
    auto loss = [&](const at::Tensor& xs, const at::Tensor& ys) {
      at::Tensor trace = robustness(f, {{"x", xs}, {"y", ys}}, {semantics, temperature}).trace;
      at::Tensor finite = at::isfinite(trace);
      return (at::where(finite, trace, at::zeros_like(trace)) * weights).sum();
    };
    at::Tensor xg = x.clone().requires_grad_(true), yg = y.clone().requires_grad_(true);
    loss(xg, yg).backward();
    if (!xg.grad().defined() || !yg.grad().defined()) continue;  // e.g. the formula ignores x
    const double eps = 1e-6;
    for (int which = 0; which < 2; ++which) {
      const at::Tensor& base = which == 0 ? x : y;
      const at::Tensor grad = which == 0 ? xg.grad() : yg.grad();
      for (int64_t i = 0; i < B * T; ++i) {
        at::Tensor plus = base.clone(), minus = base.clone();
        plus.view({-1})[i] += eps;
        minus.view({-1})[i] -= eps;
        const double lp = which == 0 ? loss(plus, y).item<double>() : loss(x, plus).item<double>();
        const double lm =
            which == 0 ? loss(minus, y).item<double>() : loss(x, minus).item<double>();
        const double fd = (lp - lm) / (2 * eps);
        EXPECT_NEAR(grad.view({-1})[i].item<double>(), fd, 1e-5 * std::max(1.0, std::abs(fd)))
            << "signal " << (which == 0 ? "x" : "y") << " element " << i;
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 500);
}

TEST(Robustness, GradientsMatchFiniteDifferencesUnderLse) {
  check_gradients(Semantics::kLse, 3.0, 21);
}

TEST(Robustness, GradientsMatchFiniteDifferencesUnderHard) {
  check_gradients(Semantics::kHard, 1.0, 22);
}

TEST(Robustness, Float32AgreesWithFloat64) {
  RandomFormulas gen(/*bound=*/8);
  torch::manual_seed(23);
  for (int trial = 0; trial < 30; ++trial) {
    const Formula f = gen.make(3);
    at::Tensor x = torch::randn({4, 30}, torch::kDouble), y = torch::randn({4, 30}, torch::kDouble);
    for (auto semantics : {Semantics::kHard, Semantics::kLse}) {
      const at::Tensor r64 = robustness(f, {{"x", x}, {"y", y}}, {semantics, 10.0}).trace;
      const at::Tensor r32 =
          robustness(f, {{"x", x.to(torch::kFloat)}, {"y", y.to(torch::kFloat)}}, {semantics, 10.0})
              .trace;
      ASSERT_EQ(r32.scalar_type(), torch::kFloat);
      const at::Tensor finite = at::isfinite(r64);
      EXPECT_TRUE(at::equal(finite, at::isfinite(r32)));
      const at::Tensor diff = (r64 - r32.to(torch::kDouble)).masked_select(finite);
      if (diff.numel() > 0) {
        EXPECT_LT(diff.abs().max().item<double>(), 1e-4) << to_string(f);
      }
    }
  }
}

TEST(Robustness, BadInputsAreUserErrors) {
  const Formula f = signal("x") >= 0;
  at::Tensor x = torch::zeros({2, 5}, torch::kDouble);
  EXPECT_THROW(robustness(f, {{"y", x}}), UserError);  // unknown signal
  EXPECT_THROW(robustness(f, {}), UserError);          // no signals
  EXPECT_THROW(robustness(f, {{"x", torch::zeros({2, 0}, torch::kDouble)}}), UserError);  // T = 0
  EXPECT_THROW(robustness(f, {{"x", torch::zeros({5}, torch::kDouble)}}), UserError);  // not [B, T]
  EXPECT_THROW(robustness(f, {{"x", x}, {"z", torch::zeros({2, 6}, torch::kDouble)}}), UserError);
  EXPECT_THROW(robustness(f, {{"x", x.to(torch::kLong)}}), UserError);
  EXPECT_THROW(robustness(f, {{"x", x}}, {Semantics::kLse, 0.0}), UserError);
  EXPECT_THROW(parse_semantics("soft"), UserError);
  try {
    robustness(f, {{"y", x}});
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("'x'"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------------------------
// The CPU kernels against the tensor-op fallback (forced with ScopedTensorOpFallback),
// values and gradients, on the same inputs.

struct PathResult {
  at::Tensor trace, grad_x, grad_y;
};

enum class Path { kKernels, kLogDomainKernels, kFallback };

PathResult evaluate(const Formula& f, const at::Tensor& x, const at::Tensor& y,
                    const RobustnessOptions& options, const at::Tensor& weights, Path path) {
  std::optional<kernels::ScopedTensorOpFallback> fallback;
  std::optional<kernels::ScopedLogDomainOnly> log_domain;
  if (path == Path::kFallback) fallback.emplace();
  if (path == Path::kLogDomainKernels) log_domain.emplace();
  at::Tensor xg = x.clone().requires_grad_(true), yg = y.clone().requires_grad_(true);
  const at::Tensor trace = robustness(f, {{"x", xg}, {"y", yg}}, options).trace;
  const at::Tensor finite = at::isfinite(trace);
  const at::Tensor loss = (at::where(finite, trace, at::zeros_like(trace)) * weights).sum();
  if (loss.requires_grad()) loss.backward();
  auto grad = [](const at::Tensor& v) { return v.grad().defined() ? v.grad() : at::zeros_like(v); };
  return {trace.detach(), grad(xg), grad(yg)};
}

// max |got - want| / max(1, |want|) over the entries where want is finite.
double max_relative_error(const at::Tensor& got, const at::Tensor& want) {
  const at::Tensor finite = at::isfinite(want);
  if (!finite.any().item<bool>()) return 0.0;
  const at::Tensor g = got.to(torch::kDouble).masked_select(finite);
  const at::Tensor w = want.to(torch::kDouble).masked_select(finite);
  return ((g - w).abs() / w.abs().clamp_min(1.0)).max().item<double>();
}

void expect_same(const PathResult& got, const PathResult& want, double tol) {
  ASSERT_TRUE(at::equal(at::isfinite(got.trace), at::isfinite(want.trace)))
      << "got\n"
      << got.trace << "\nwant\n"
      << want.trace;
  EXPECT_TRUE(at::equal(got.trace.masked_select(at::isinf(got.trace)),
                        want.trace.masked_select(at::isinf(want.trace))));
  EXPECT_FALSE(at::isnan(got.grad_x).any().item<bool>());
  EXPECT_FALSE(at::isnan(got.grad_y).any().item<bool>());
  EXPECT_LE(max_relative_error(got.trace, want.trace), tol) << "values";
  EXPECT_LE(max_relative_error(got.grad_x, want.grad_x), tol) << "grad x";
  EXPECT_LE(max_relative_error(got.grad_y, want.grad_y), tol) << "grad y";
}

// Both kernel paths (linear-domain fast path where it applies, and log-domain only)
// against the fallback.
void expect_kernels_match_fallback(const Formula& f, const at::Tensor& x, const at::Tensor& y,
                                   const RobustnessOptions& options, double tol) {
  SCOPED_TRACE(to_string(f) + " T=" + std::to_string(x.size(1)) + " " +
               to_string(options.semantics) + " k=" + std::to_string(options.temperature) +
               (x.scalar_type() == torch::kFloat ? " float32" : " float64"));
  const at::Tensor weights = torch::rand(x.sizes(), x.options()) + 0.5;
  const PathResult want = evaluate(f, x, y, options, weights, Path::kFallback);
  expect_same(evaluate(f, x, y, options, weights, Path::kKernels), want, tol);
  if (options.semantics == Semantics::kLse) {
    expect_same(evaluate(f, x, y, options, weights, Path::kLogDomainKernels), want, tol);
  }
}

TEST(RobustnessKernels, MatchTensorOpFallbackOnRandomFormulas) {
  // Bounds up to 14 with T up to 16: windows longer than T, a > 0, a past the end,
  // unbounded intervals and T = 1 all come up.
  RandomFormulas gen(/*bound=*/14);
  torch::manual_seed(3);
  for (int trial = 0; trial < 120; ++trial) {
    const int64_t T = 1 + trial % 16;
    const Formula f = gen.make(3);
    const at::Tensor x = torch::randn({3, T}, torch::kDouble);
    const at::Tensor y = torch::randn({3, T}, torch::kDouble);
    expect_kernels_match_fallback(f, x, y, {Semantics::kHard, 1.0}, 1e-12);
    expect_kernels_match_fallback(f, x, y, {Semantics::kLse, 3.0}, 1e-9);
  }
}

TEST(RobustnessKernels, MatchTensorOpFallbackInFloat32) {
  RandomFormulas gen(/*bound=*/12);
  torch::manual_seed(4);
  for (int trial = 0; trial < 40; ++trial) {
    const int64_t T = 1 + (trial * 7) % 40;
    const Formula f = gen.make(3);
    const at::Tensor x = torch::randn({4, T});
    const at::Tensor y = torch::randn({4, T});
    expect_kernels_match_fallback(f, x, y, {Semantics::kHard, 1.0}, 1e-6);
    expect_kernels_match_fallback(f, x, y, {Semantics::kLse, 10.0}, 1e-4);
    // Rows spanning more than a float can hold as saved exponentials (recomputed instead).
    expect_kernels_match_fallback(f, x, y, {Semantics::kLse, 40.0}, 1e-4);
  }
}

TEST(RobustnessKernels, MatchTensorOpFallbackOnEdgeCases) {
  const Expr x = signal("x"), y = signal("y");
  const std::vector<Formula> formulas = {
      always(x >= 0, {0, 100}),               // window longer than T
      eventually(x >= 0, {3, 5}),             // a > 0
      eventually(x >= 0, {3, std::nullopt}),  // a > 0, unbounded
      always(x >= 0, {9, 12}),                // a past the end for short traces
      always(x >= 0, {0, 0}),                 // one-sample window
      eventually(x >= 0.3, {2, 2}),           // a shift
      until(x >= -0.5, y >= 0.2, {0, 4}),     // bounded until
      until(x >= -0.5, y >= 0.2, {2, 6}),     // a > 0
      until(x >= -0.5, y >= 0.2),             // unbounded
      until(x >= -0.5, y >= 0.2, {3, std::nullopt}),
      until(x >= -0.5, y >= 0.2, {0, 40}),  // longer than T
      until(x >= -0.5, y >= 0.2, {7, 7}),
      until(True(), y >= 0, {0, 3}),  // the sentinel inside LSE windows
      until(x >= 0, False(), {1, 3}),
      always(False() || (x >= 0), {0, 3}),
      eventually(always(x >= 0, {2, 3}), {0, 2}) && until(y >= 0, x >= 0.1, {1, 2}),
  };
  torch::manual_seed(5);
  for (const int64_t T : {1, 2, 5, 9, 23}) {
    for (const Formula& f : formulas) {
      for (const auto dtype : {torch::kDouble, torch::kFloat}) {
        const at::Tensor xs = torch::randn({2, T}, dtype);
        const at::Tensor ys = torch::randn({2, T}, dtype);
        const double tol = dtype == torch::kDouble ? 1e-9 : 1e-4;
        expect_kernels_match_fallback(f, xs, ys, {Semantics::kHard, 1.0}, tol);
        expect_kernels_match_fallback(f, xs, ys, {Semantics::kLse, 4.0}, tol);
      }
    }
  }
}

// Temperature 1000 on values of size 100 spans far more than the linear-domain paths
// accept, so these run the log-domain kernels; the random mix of scales puts rows on both
// sides of the switch.
TEST(RobustnessKernels, MatchTensorOpFallbackAtHighTemperature) {
  RandomFormulas gen(/*bound=*/10);
  torch::manual_seed(6);
  for (int trial = 0; trial < 30; ++trial) {
    const int64_t T = 3 + trial % 20;
    const Formula f = gen.make(2);
    const at::Tensor scale = at::pow(10.0, torch::randint(-2, 3, {4, 1}, torch::kDouble));
    const at::Tensor x = torch::randn({4, T}, torch::kDouble) * scale;
    const at::Tensor y = torch::randn({4, T}, torch::kDouble) * scale;
    expect_kernels_match_fallback(f, x, y, {Semantics::kLse, 1000.0}, 1e-8);
    expect_kernels_match_fallback(f, x, y, {Semantics::kLse, 30.0}, 1e-8);
  }
}

// Longer traces: an unbounded until (the kernels keep O(T) memory per row; the LSE one
// takes O(T^2) time, the hard one O(T)), and until outputs in several tiles, the tiles
// near the end holding the +big sentinel of always[3,4] (so the LSE kernel mixes its
// linear-domain and log-domain paths within a row).
TEST(RobustnessKernels, LongTracesMatchFallback) {
  torch::manual_seed(7);
  const Expr x = signal("x"), y = signal("y");
  const at::Tensor xs = torch::randn({2, 700}, torch::kDouble);
  const at::Tensor ys = torch::randn({2, 700}, torch::kDouble) - 2.0;
  for (const Formula& f : {until(x >= -1.5, y >= 0.5), until(x >= -1.5, y >= 0.5, {4, 800}),
                           until(always(x >= -1.5, {3, 4}), y >= 0.5, {0, 10}),
                           eventually(always(x >= 0, {0, 3}) || (y >= 0), {5, std::nullopt})}) {
    expect_kernels_match_fallback(f, xs, ys, {Semantics::kHard, 1.0}, 1e-12);
    expect_kernels_match_fallback(f, xs, ys, {Semantics::kLse, 5.0}, 1e-9);
  }
}

TEST(RobustnessKernels, AreUsedOnCpuAndTheFallbackCanBeForced) {
  const at::Tensor x = torch::randn({2, 30}, torch::kDouble).requires_grad_(true);
  const Formula f = always(signal("x") >= 0, {0, 5});
  auto root_node = [&] {
    return robustness(f, {{"x", x}}, {Semantics::kHard, 1.0}).trace.grad_fn()->name();
  };
  EXPECT_NE(root_node().find("WindowFunction"), std::string::npos) << root_node();
  kernels::ScopedTensorOpFallback fallback;
  EXPECT_EQ(root_node().find("WindowFunction"), std::string::npos) << root_node();
}

TEST(RobustnessKernels, DoubleBackwardIsAnError) {
  const at::Tensor x = torch::randn({2, 30}, torch::kDouble).requires_grad_(true);
  const Robustness r =
      robustness(eventually(signal("x") >= 0, {0, 5}), {{"x", x}}, {Semantics::kLse, 10.0});
  EXPECT_THROW(torch::autograd::grad({r.rho.sum()}, {x}, {}, /*retain_graph=*/true,
                                     /*create_graph=*/true),
               c10::Error);
}

TEST(RobustnessKernels, ResultNeverAliasesAnInputSignal) {
  at::Tensor x = torch::randn({2, 6}, torch::kDouble);
  const Robustness r = robustness(signal("x") > 0, {{"x", x}});
  EXPECT_TRUE(at::equal(r.trace, x));
  EXPECT_FALSE(r.trace.is_alias_of(x));
}

}  // namespace
}  // namespace stlgame::stl
