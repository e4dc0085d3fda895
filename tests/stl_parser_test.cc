// Tests for the STL formula builders, canonical printing and the spec parser: the oracle's
// specs parse, printing round-trips, builder and parser agree, precedence, horizon, and
// every syntax error names its problem at the right column.
#include <gtest/gtest.h>

#include <cfloat>
#include <fstream>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "stlgame/error.h"
#include "stlgame/stl/formula.h"
#include "stlgame/stl/parser.h"
#include "tests/test_config.h"

namespace stlgame::stl {
namespace {

// Parse, print, parse again: the reparsed tree must equal the original and the text must be
// a fixed point of printing.
void expect_round_trip(const Formula& f) {
  const std::string text = to_string(f);
  const Formula reparsed = parse_formula(text);
  EXPECT_TRUE(equal(reparsed, f)) << text << "\nreprinted: " << to_string(reparsed);
  EXPECT_EQ(to_string(reparsed), text);
}

void expect_same(const std::string& spec, const Formula& built) {
  const Formula parsed = parse_formula(spec);
  EXPECT_TRUE(equal(parsed, built))
      << spec << "\nparsed: " << to_string(parsed) << "\nbuilt:  " << to_string(built);
}

// Asserts that `spec` fails with a message containing `fragment` at `column`.
void expect_syntax_error(const std::string& spec, const std::string& fragment, int column) {
  // The deep-nesting specs are tens of kilobytes; failures show only their start.
  const std::string shown = spec.size() > 80 ? spec.substr(0, 80) + "..." : spec;
  try {
    parse_formula(spec);
    ADD_FAILURE() << "no error for: " << shown;
  } catch (const SpecSyntaxError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos)
        << "spec: " << shown << "\nmessage: " << e.what();
    EXPECT_EQ(e.column(), column) << "spec: " << shown << "\nmessage: " << e.what();
    EXPECT_EQ(e.source(), spec);
  }
}

// ---------------------------------------------------------------------------------
// Oracle specs.

TEST(StlParserOracle, EveryCaseParsesAndRoundTrips) {
  std::ifstream in(STLGAME_TEST_DATA_DIR "/cases.json");
  ASSERT_TRUE(in) << "cannot open " << STLGAME_TEST_DATA_DIR "/cases.json";
  const nlohmann::json cases = nlohmann::json::parse(in);
  ASSERT_TRUE(cases.is_array());
  ASSERT_GT(cases.size(), 0u);
  for (const auto& c : cases) {
    const std::string spec = c.at("spec").get<std::string>();
    SCOPED_TRACE(spec);
    Formula f = True();
    ASSERT_NO_THROW(f = parse_formula(spec));
    expect_round_trip(f);
    // Every signal the spec reads is in the trace.
    for (const auto& name : signals(f)) EXPECT_TRUE(c.at("trace").contains(name)) << name;
  }
}

TEST(StlParserOracle, CanonicalFormMatchesOracleStyle) {
  // The printer follows the oracle's layout, so its specs print back unchanged.
  const std::vector<std::string> specs = {
      "eventually[2,2](((abs(x - (0 - 0.63)) - (x * x)) <= (0 - 0.43)))",
      "(always[4,9](((y + (z * x)) >= (0 - 0.5)))) -> (not(always[2,8](((x + abs(z - 0.96)) "
      "<= (0 - 0.46)))))",
      "((x <= (0 - 0.77))) until[2,2] (((x - x) <= 0.8))",
  };
  for (const auto& spec : specs) EXPECT_EQ(to_string(parse_formula(spec)), spec);
}

// ---------------------------------------------------------------------------------
// Round trips of builder-made formulas.

class RandomFormulas {
 public:
  explicit RandomFormulas(uint32_t seed) : rng_(seed) {}

  // Children are drawn before the switch so the sequence of draws, and hence the formulas,
  // does not depend on the compiler's operand evaluation order.
  Formula formula(int depth) {
    const int pick = depth <= 0 ? uniform(0, 2) : uniform(0, 12);
    if (pick == 0) return True();
    if (pick == 1) return False();
    if (pick == 2) {
      const Expr a = expr(3);
      const Expr b = expr(2);
      switch (uniform(0, 3)) {
        case 0:
          return a >= b;
        case 1:
          return a > b;
        case 2:
          return a <= b;
        default:
          return a < b;
      }
    }
    const Formula l = formula(depth - 1);
    const Formula r = formula(depth - 1);
    switch (pick) {
      case 3:
        return !l;
      case 4:
        return l && r;
      case 5:
        return l || r;
      case 6:
        return implies(l, r);
      case 7:
        return iff(l, r);
      case 8:
      case 9:
        return always(l, interval());
      case 10:
        return eventually(l, interval());
      default:
        return until(l, r, interval());
    }
  }

  Expr expr(int depth) {
    const int pick = depth <= 0 ? uniform(0, 1) : uniform(0, 13);
    if (pick == 0) return constant(number());
    if (pick == 1) return signal(kNames[uniform(0, 4)]);
    const Expr l = expr(depth - 1);
    const Expr r = expr(depth - 1);
    switch (pick) {
      case 2:
        return -l;
      case 3:
        return abs(l);
      case 4:
        return sqrt(l);
      case 5:
        return exp(l);
      case 6:
        return log(l);
      case 7:
        return l + r;
      case 8:
        return l - r;
      case 9:
        return l * r;
      case 10:
        return l / r;
      case 11:
        return min(l, r);
      case 12:
        return max(l, r);
      default:
        return pow(l, number());
    }
  }

 private:
  static constexpr const char* kNames[] = {"x", "y", "speed", "car.v", "_q1"};

  int uniform(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng_); }

  double number() {
    static const double kSpecial[] = {0.0,  -0.0,    1.0,    -1.0,    0.5,   -3.0, 0.1,
                                      1e20, -1e-300, 2.5e-8, 1.0 / 3, -7.25, 1e16, 123456.789};
    if (uniform(0, 1) == 0) return kSpecial[uniform(0, static_cast<int>(std::size(kSpecial)) - 1)];
    return std::uniform_real_distribution<double>(-100.0, 100.0)(rng_);
  }

  Interval interval() {
    const int64_t a = uniform(0, 20);
    switch (uniform(0, 3)) {
      case 0:
        return Interval::all();
      case 1:
        return Interval{a, std::nullopt};
      default:
        return Interval{a, a + uniform(0, 30)};
    }
  }

  std::mt19937 rng_;
};

TEST(StlParserRoundTrip, RandomBuilderFormulas) {
  RandomFormulas gen(20250101u);
  for (int i = 0; i < 400; ++i) {
    const Formula f = gen.formula(i % 6);
    SCOPED_TRACE(to_string(f));
    expect_round_trip(f);
  }
}

TEST(StlParserRoundTrip, EdgeConstants) {
  const Expr x = signal("x");
  const double values[] = {0.0,     -0.0,
                           -3.0,    0.1 + 0.2,
                           DBL_MAX, -DBL_MAX,
                           DBL_MIN, std::numeric_limits<double>::denorm_min(),
                           1e-7,    123456789012345678.0};
  for (double v : values) {
    expect_round_trip(x >= v);
    expect_round_trip(pow(x, v) < 1);
  }
  // Negation folds into constants, so -3 has one tree however it is written.
  EXPECT_EQ(to_string(-constant(3)), "(-3)");
  EXPECT_EQ((-constant(3)).node().kind, ExprKind::kConst);
  expect_same("x >= -3", x >= -constant(3));
  expect_same("x >= -(3)", x >= -3.0);
  expect_same("x >= --3", x >= 3);
  EXPECT_EQ(to_string(x + 0.5), "(x + 0.5)");
  EXPECT_EQ(to_string(-x), "(-x)");
  EXPECT_EQ(to_string(-(x + 1)), "(-(x + 1))");
  EXPECT_EQ(to_string(pow(x, -2)), "(x ^ (-2))");
}

TEST(StlParserRoundTrip, EqualTellsTreesApart) {
  const Expr x = signal("x");
  EXPECT_TRUE(equal(x > 0, x > 0));
  EXPECT_FALSE(equal(x > 0, x >= 0));
  EXPECT_FALSE(equal(x > 0, x > 1e-300));
  EXPECT_FALSE(equal(x > 0.0, x > -0.0));
  EXPECT_FALSE(equal(x > 0, signal("y") > 0));
  EXPECT_FALSE(equal(always(x > 0, {0, 5}), always(x > 0, {0, 6})));
  EXPECT_FALSE(equal(always(x > 0, {0, 5}), eventually(x > 0, {0, 5})));
  EXPECT_FALSE(equal(always(x > 0), always(x > 0, {0, 5})));
  EXPECT_FALSE(equal(pow(x, 2) > 0, pow(x, 3) > 0));
  EXPECT_FALSE(equal(x - 1 > 0, 1 - x > 0));
}

// ---------------------------------------------------------------------------------
// Builder and parser agree.

TEST(StlParserBuilder, GivesTheSameTrees) {
  const Expr x = signal("x"), y = signal("y"), z = signal("z");
  expect_same("always[0,5](x >= 3) and F(y < -1.5)",
              always(x >= 3, {0, 5}) && eventually(y < -1.5));
  expect_same("G[2, inf] (x + 1 <= 2 * y)", always(x + 1 <= 2 * y, {2, std::nullopt}));
  expect_same("(x > 0) U[1,4] (y > 0) || !(z < 1)", until(x > 0, y > 0, {1, 4}) || !(z < 1));
  expect_same("x > 0 until y > 0", until(x > 0, y > 0));
  expect_same("abs(x - y) <= max(min(x, 2), sqrt(exp(log(z))))",
              abs(x - y) <= max(min(x, 2), sqrt(exp(log(z)))));
  expect_same("x / 2 ^ 3 > 1e-3", x / pow(2, 3) > 1e-3);
  expect_same("x^-2 > .5", pow(x, -2) > 0.5);
  expect_same("x^2^3 > 0", pow(x, 8) > 0);
  expect_same("x ^ (-(2)) > 0", pow(x, -2) > 0);
  expect_same("true -> false <-> true", iff(implies(True(), False()), True()));
  expect_same("x > 0 implies y > 0 iff z > 0", iff(implies(x > 0, y > 0), z > 0));
  expect_same("x > 0 & y > 0 && z > 0 | x < 0", ((x > 0 && y > 0) && z > 0) || x < 0);
  expect_same("eventually always x > 0", eventually(always(x > 0)));
  expect_same("speed.kmh_2 >= 0", signal("speed.kmh_2") >= 0);
  expect_same("\tx\n>=\r0 ", x >= 0);
}

// Named constants (a scenario's d_min) are numbers, wherever a number may stand; every
// other name stays a signal.
TEST(StlParserBuilder, NamedConstantsAreNumbers) {
  const Expr x = signal("x"), y = signal("y");
  const SpecConstants c{{"d_min", 0.2}, {"k", 3.0}};
  auto same = [&](const std::string& spec, const Formula& built) {
    const Formula parsed = parse_formula(spec, c);
    EXPECT_TRUE(equal(parsed, built))
        << spec << "\nparsed: " << to_string(parsed) << "\nbuilt:  " << to_string(built);
  };
  same("(x - y)^2 >= d_min^2", pow(x - y, 2) >= pow(0.2, 2));
  same("x ^ k > -d_min", pow(x, 3) > -0.2);
  same("x ^ -k > 0", pow(x, -3) > 0);
  same("x ^ k ^ 2 > 0", pow(x, 9) > 0);
  same("always[0,5](x > k * d_min) and y < k", always(x > constant(3.0) * 0.2, {0, 5}) && y < 3);
  EXPECT_EQ(signals(parse_formula("x > d_min and k_2 < k", c)),
            (std::set<std::string>{"k_2", "x"}));
  // Without the constants the same text reads signals.
  EXPECT_EQ(signals(parse_formula("x > d_min")), (std::set<std::string>{"d_min", "x"}));
  // A constant is not a function, and a caller's constant must be a valid, finite name.
  try {
    parse_formula("k(x) > 0", c);
    ADD_FAILURE() << "k(x) parsed";
  } catch (const SpecSyntaxError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown function 'k'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse_formula("x > 0", {{"not", 1.0}}), std::invalid_argument);
  EXPECT_THROW(parse_formula("x > 0", {{"2x", 1.0}}), std::invalid_argument);
  EXPECT_THROW(parse_formula("x > 0", {{"c", std::numeric_limits<double>::infinity()}}),
               std::invalid_argument);
}

// ---------------------------------------------------------------------------------
// Precedence and associativity.

TEST(StlParserPrecedence, OperatorsBindAsDocumented) {
  const Expr a = signal("a"), b = signal("b"), c = signal("c");
  const Expr x = signal("x"), y = signal("y"), z = signal("z");
  expect_same("not a > 0 and b > 0", !(a > 0) && (b > 0));
  expect_same("a > 0 -> b > 0 -> c > 0", implies(a > 0, implies(b > 0, c > 0)));
  expect_same("a > 0 <-> b > 0 <-> c > 0", iff(iff(a > 0, b > 0), c > 0));
  expect_same("a > 0 or b > 0 and c > 0", (a > 0) || ((b > 0) && (c > 0)));
  expect_same("a > 0 and b > 0 or c > 0", ((a > 0) && (b > 0)) || (c > 0));
  expect_same("a > 0 or b > 0 -> c > 0", implies((a > 0) || (b > 0), c > 0));
  expect_same("a > 0 -> b > 0 iff c > 0", iff(implies(a > 0, b > 0), c > 0));
  expect_same("a > 0 and b > 0 U c > 0", (a > 0) && until(b > 0, c > 0));
  expect_same("a > 0 U b > 0 U c > 0", until(until(a > 0, b > 0), c > 0));
  expect_same("G a > 0 U b > 0", until(always(a > 0), b > 0));
  expect_same("not G[0,2] a > 0", !always(a > 0, {0, 2}));
  expect_same("-x^2 > 0", -pow(x, 2) > 0);
  expect_same("-2^2 > 0", -pow(2, 2) > 0);
  expect_same("x - y - z > 0", (x - y) - z > 0);
  expect_same("x / y / z > 0", (x / y) / z > 0);
  expect_same("x + y * z > 0", x + y * z > 0);
  expect_same("x * y + z > 0", x * y + z > 0);
  expect_same("x * -y > 0", x * -y > 0);
  expect_same("-x * y > 0", -x * y > 0);
  expect_same("x + 1 > y - 2", x + 1 > y - 2);
  EXPECT_EQ(to_string(parse_formula("-x^2 > 0")), "((-(x ^ 2)) > 0)");
}

// ---------------------------------------------------------------------------------
// Structural queries.

TEST(StlFormulaQueries, Horizon) {
  EXPECT_EQ(horizon(parse_formula("eventually[1,10](always[2,5](x>0))")), 15);
  EXPECT_EQ(horizon(parse_formula("x > 0")), 0);
  EXPECT_EQ(horizon(parse_formula("true")), 0);
  EXPECT_EQ(horizon(parse_formula("not G[0,3] x > 0")), 3);
  EXPECT_EQ(horizon(parse_formula("G[0,3] x > 0 and F[2,7] x > 0")), 7);
  EXPECT_EQ(horizon(parse_formula("(x > 0) until[1,4] (eventually[0,3](y > 0))")), 7);
  EXPECT_EQ(horizon(parse_formula("(G[0,6] x > 0) until[1,4] (y > 0)")), 10);
  EXPECT_EQ(horizon(parse_formula("G x > 0")), std::nullopt);
  EXPECT_EQ(horizon(parse_formula("G[0,5] F[2,inf] x > 0")), std::nullopt);
  EXPECT_EQ(horizon(parse_formula("x > 0 U[0,inf] y > 0")), std::nullopt);
  EXPECT_EQ(horizon(parse_formula("x > 0 or F[0,inf] y > 0")), std::nullopt);
  EXPECT_THROW(horizon(parse_formula("G[0,9223372036854775807] F[0,1] x > 0")), UserError);
}

TEST(StlFormulaQueries, SignalsAndDepth) {
  const Formula f = parse_formula("x + speed.kmh > 0 until y_2 < abs(z) and G(x > 1)");
  EXPECT_EQ(signals(f), (std::set<std::string>{"speed.kmh", "x", "y_2", "z"}));
  EXPECT_TRUE(signals(parse_formula("true or 1 > 2")).empty());
  EXPECT_EQ(depth(parse_formula("true")), 1);
  EXPECT_EQ(depth(parse_formula("x > 0")), 2);
  EXPECT_EQ(depth(parse_formula("not (abs(x) + 1 > 0)")), 5);
  EXPECT_EQ(depth(parse_formula("F[0,2] G x > 0 and y > 0")), 5);
}

// ---------------------------------------------------------------------------------
// Syntax errors: message and column.

TEST(StlParserErrors, MissingOrWrongDelimiters) {
  expect_syntax_error("always[0,5]((x > 0) y)", "expected ')' but found 'y'", 21);
  expect_syntax_error("always[0,5]((x > 0)", "unexpected end of spec, expected ')'", 20);
  expect_syntax_error("abs(x, y) > 0", "expected ')' but found ','", 6);
  expect_syntax_error("min(x) > 0", "expected ',' but found ')'", 6);
  expect_syntax_error("always[0 5](x > 0)", "expected ',' but found '5'", 10);
  expect_syntax_error("always[0,5 and", "expected ']' but found 'and'", 12);
  expect_syntax_error("x >", "unexpected end of spec", 4);
  expect_syntax_error("x > 0 and", "unexpected end of spec", 10);
  expect_syntax_error("x > )", "expected an operand but found ')'", 5);
}

TEST(StlParserErrors, EmptyAndTrailing) {
  expect_syntax_error("", "unexpected end of spec", 1);
  expect_syntax_error("   ", "unexpected end of spec", 4);
  expect_syntax_error("x > 0 )", "unexpected ')' after the end of the formula", 7);
  expect_syntax_error("x > 0 y", "unexpected 'y' after the end of the formula", 7);
  expect_syntax_error("x > 0 > 1", "comparisons cannot be chained", 7);
}

TEST(StlParserErrors, UnknownFunctionAndReservedWords) {
  expect_syntax_error("foo(x) > 0", "unknown function 'foo'", 1);
  expect_syntax_error("x + bar(1, 2) > 0", "unknown function 'bar'", 5);
  expect_syntax_error("inf > 0", "'inf' is a reserved word", 1);
  expect_syntax_error("x + min > 0", "'min' is a reserved word", 5);
  expect_syntax_error("G > 0", "'G' is a reserved word", 1);
  expect_syntax_error("always + 1 > 0", "'always' is a reserved word", 1);
  expect_syntax_error("x > 0 and and > 0", "expected an operand but found 'and'", 11);
  expect_syntax_error("x + not y > 0", "expected an arithmetic expression but found 'not'", 5);
}

TEST(StlParserErrors, Intervals) {
  expect_syntax_error("always[5,2](x > 0)", "interval lower bound 5 exceeds upper bound 2", 8);
  expect_syntax_error("x > 0 U[9, 3] y > 0", "interval lower bound 9 exceeds upper bound 3", 9);
  expect_syntax_error("always[-1,3](x>0)", "interval bound must be a non-negative integer", 8);
  expect_syntax_error("always[-1,3](x>0)", "not '-1'", 8);
  expect_syntax_error("always[0.5,3](x>0)", "interval bound must be a non-negative integer", 8);
  expect_syntax_error("F[0,2.5](x>0)", "interval bound must be a non-negative integer", 5);
  expect_syntax_error("F[0,1e3](x>0)", "interval bound must be a non-negative integer", 5);
  expect_syntax_error("F[0,y](x>0)", "interval bound must be a non-negative integer", 5);
  expect_syntax_error("F[inf,inf](x>0)", "only the upper bound may be inf", 3);
  expect_syntax_error("F[0,99999999999999999999](x>0)", "is too large", 5);
  expect_syntax_error("F[0,", "unexpected end of spec", 5);
}

TEST(StlParserErrors, FormulaAndExpressionMixedUp) {
  expect_syntax_error("always[0,3](x + 1)", "expected a formula but found an arithmetic expression",
                      12);
  expect_syntax_error("x", "expected a formula but found an arithmetic expression", 1);
  expect_syntax_error("x > 0 and y", "expected a formula but found an arithmetic expression", 11);
  expect_syntax_error("not 3", "expected a formula but found an arithmetic expression", 5);
  expect_syntax_error("(x > 0) + 1 > 0", "expected an arithmetic expression but found a formula",
                      1);
  expect_syntax_error("abs(x > 0) > 1", "expected an arithmetic expression but found a formula", 5);
  expect_syntax_error("x > (y < 1)", "expected an arithmetic expression but found a formula", 5);
  expect_syntax_error("-(x > 0)", "expected an arithmetic expression but found a formula", 2);
  expect_syntax_error("true ^ 2", "expected an arithmetic expression but found a formula", 1);
}

TEST(StlParserErrors, Exponents) {
  expect_syntax_error(
      "x ^ y > 0", "the exponent of '^' must be a constant number or a named constant, not 'y'", 5);
  expect_syntax_error("x ^ (2 + 1) > 0", "expected ')' but found '+'", 8);
  expect_syntax_error("x ^ 0 ^ -1 > 0", "not a finite number", 7);
  expect_syntax_error("x ^", "unexpected end of spec", 4);
}

TEST(StlParserErrors, BadCharactersAndNumbers) {
  expect_syntax_error("x > 0 # comment", "unexpected character '#'", 7);
  expect_syntax_error("x == 0", "unexpected character '='", 3);
  expect_syntax_error("x > \xff", "invalid UTF-8 byte 0xff", 5);
  expect_syntax_error("x > 0 and \xc3", "invalid UTF-8 byte 0xc3", 11);
  expect_syntax_error("\xc3\xa9 > 0", "unexpected non-ASCII character '\xc3\xa9'", 1);
  expect_syntax_error(std::string("x >\x01 0"), "unexpected control character 0x01", 4);
  expect_syntax_error(std::string("x > 0\0", 6), "unexpected control character 0x00", 6);
  expect_syntax_error("x > 2x", "malformed number '2x'", 5);
  expect_syntax_error("x > 1.2.3", "malformed number '1.2.3'", 5);
  expect_syntax_error("x > 1e", "malformed number '1e'", 5);
  expect_syntax_error("x > 1e999", "out of the range", 5);
}

TEST(StlParserErrors, DeepNestingFailsCleanly) {
  const int n = 10000;
  std::string nots;
  for (int i = 0; i < n; ++i) nots += "not ";
  nots += "x > 0";
  expect_syntax_error(nots, "nesting deeper than 256 levels", 4 * kMaxSpecNesting + 1);

  const std::string parens = std::string(n, '(') + "x > 0" + std::string(n, ')');
  expect_syntax_error(parens, "nesting deeper than 256 levels", kMaxSpecNesting + 1);

  std::string minuses(n, '-');
  expect_syntax_error("x > " + minuses + "1", "nesting deeper than 256 levels",
                      4 + kMaxSpecNesting + 1);

  std::string exponent = "x";
  for (int i = 0; i < n; ++i) exponent += "^1";
  expect_syntax_error(exponent + " > 0", "nesting deeper than 256 levels", 2 * kMaxSpecNesting + 3);

  // Flat chains parse without recursion but would build a tree too deep for later passes.
  // "x > 0" has depth 2, so the error is at the 255th "and", which starts at 7 + 254 * 10.
  std::string chain = "x > 0";
  for (int i = 0; i < n; ++i) chain += " and x > 0";
  expect_syntax_error(chain, "nesting deeper than 256 levels", 7 + (kMaxSpecNesting - 2) * 10);
  std::string implications = "x > 0";
  for (int i = 0; i < n; ++i) implications += " -> x > 0";
  // Right associative, so the tree fills up from the right: 255 arrows from the end, and
  // arrow i (from 0) starts at column 7 + 9 * i.
  expect_syntax_error(implications, "nesting deeper than 256 levels",
                      7 + 9 * (n - (kMaxSpecNesting - 1)));
}

TEST(StlParserErrors, NestingWithinTheLimitParses) {
  std::string nots;
  for (int i = 0; i < 200; ++i) nots += "not ";
  EXPECT_EQ(depth(parse_formula(nots + "x > 0")), 202);
  const std::string parens = std::string(200, '(') + "x > 0" + std::string(200, ')');
  EXPECT_TRUE(equal(parse_formula(parens), signal("x") > 0));
}

// ---------------------------------------------------------------------------------
// Builder errors.

TEST(StlFormulaBuilder, RejectsWhatCannotBePrinted) {
  const Formula p = signal("x") > 0;
  EXPECT_THROW(always(p, {5, 2}), UserError);
  EXPECT_THROW(eventually(p, {-1, 3}), UserError);
  EXPECT_THROW(until(p, p, {-1, std::nullopt}), UserError);
  EXPECT_NO_THROW(always(p, {3, 3}));
  try {
    always(p, {5, 2});
    ADD_FAILURE() << "no error";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("lower bound 5 exceeds upper bound 2"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(constant(std::numeric_limits<double>::infinity()), UserError);
  EXPECT_THROW(constant(std::nan("")), UserError);
  EXPECT_THROW(pow(signal("x"), std::numeric_limits<double>::infinity()), UserError);
  EXPECT_THROW(signal("and"), UserError);
  EXPECT_THROW(signal("2x"), UserError);
  EXPECT_THROW(signal(""), UserError);
  EXPECT_THROW(signal("a b"), UserError);
  EXPECT_TRUE(is_valid_signal_name("car.v_2"));
  EXPECT_FALSE(is_valid_signal_name("inf"));
}

}  // namespace
}  // namespace stlgame::stl
