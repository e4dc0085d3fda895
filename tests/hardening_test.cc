// Regression tests for what the fuzzers found (docs/reliability.md), the error contract of
// the readers on hostile input, and the float32 / float64 agreement of a short FSP run.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "envs/scenario.h"
#include "stlgame/error.h"
#include "stlgame/io/csv.h"
#include "stlgame/io/yaml_config.h"
#include "stlgame/stl/formula.h"
#include "stlgame/stl/parser.h"
#include "tests/scenarios.h"
#include "trainers/best_response.h"
#include "trainers/fictitious_play.h"
#include "trainers/stl_fsp.h"

namespace stlgame {
namespace {

template <typename F>
std::string user_error_of(F&& f) {
  try {
    f();
  } catch (const UserError& e) {
    return e.what();
  }
  return "<no error>";
}

// ---------------------------------------------------------------------------------
// Found by fuzz_config / fuzz_scenario: a YAML key that is a list or a mapping made
// YamlMap::finish() (and the regions loop) throw YAML::TypedBadConversion, which no caller
// catches: `stlgame fsp` died with "terminate called" and a core dump.

TEST(FuzzRegression, NonScalarYamlKeyIsAUserError) {
  const YAML::Node doc = io::parse_yaml("? [a, b]\n: 1\nname: x\n", "t.yaml");
  io::YamlMap m(doc, "");
  m.string("name");
  const std::string msg = user_error_of([&] { m.finish(); });
  EXPECT_NE(msg.find("not a plain name"), std::string::npos) << msg;

  std::string text = test::scenario_text("vehicles");
  const std::string region = "  red_circle:";
  ASSERT_NE(text.find(region), std::string::npos);
  text.replace(text.find(region), region.size(), "  ? [red, circle]\n  :");
  const std::string scenario_msg = user_error_of([&] { envs::parse_scenario(text, "s.yaml"); });
  EXPECT_NE(scenario_msg.find("'regions' has a key that is not a plain name"), std::string::npos)
      << scenario_msg;
}

TEST(FuzzRegression, NullYamlKeyStillNamesTheKey) {
  io::YamlMap m(io::parse_yaml("~: 1\n", "t.yaml"), "");
  EXPECT_NE(user_error_of([&] { m.finish(); }).find("unknown key 'null'"), std::string::npos);
}

// Found by fuzz_config: yaml-cpp's message for a bad escape quotes the offending byte, a
// line break included, so "error: ..." spanned two lines. Every UserError is one line now.
TEST(FuzzRegression, ErrorMessagesAreOneLine) {
  EXPECT_EQ(UserError("a\nb\rc\x1b"
                      "d\te\x7f")
                .what(),
            std::string("a\\nb\\rc\\x1bd\te\\x7f"));
  const std::string yaml_msg = user_error_of([] { io::parse_yaml("a: \"\\\x01\"\n", "t.yaml"); });
  EXPECT_NE(yaml_msg.find("YAML syntax error"), std::string::npos) << yaml_msg;
  const std::string key_msg = user_error_of([] {
    io::YamlMap m(io::parse_yaml("\"col\\nour\": 1\n", "t.yaml"), "");
    m.finish();
  });
  EXPECT_NE(key_msg.find("unknown key 'col\\nour'"), std::string::npos) << key_msg;
  for (const std::string& msg : {yaml_msg, key_msg}) {
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
  // A spec holding line breaks still renders a two-line caret block, caret in place.
  try {
    stl::parse_formula("x >\n\t= 1");
    ADD_FAILURE() << "no error";
  } catch (const SpecSyntaxError& e) {
    const std::string caret = e.caret();
    EXPECT_EQ(std::count(caret.begin(), caret.end(), '\n'), 1) << caret;
    EXPECT_EQ(caret, "  x >  = 1\n       ^");
  }
}

// Found by fuzz_config: a config string with bytes that are not UTF-8 ("scenario: 'a\xff'")
// was read as is, but YAML::Emitter writes such bytes as U+FFFD, so the config.yaml a run
// wrote read back differently on --resume. Such strings are refused now.
TEST(FuzzRegression, ConfigStringsMustBeUtf8) {
  io::YamlMap bad(io::parse_yaml("s: 'a b: c\xff'\n", "t.yaml"), "");
  EXPECT_NE(user_error_of([&] { bad.string("s"); }).find("'s' is not valid UTF-8 text"),
            std::string::npos);
  io::YamlMap overlong(io::parse_yaml("s: \"\xc0\xaf\"\n", "t.yaml"), "");
  EXPECT_THROW(overlong.string("s"), UserError);
  // Found next: "scenario: a\rb\r" lost its last carriage return in a write and read.
  io::YamlMap cr(io::parse_yaml("s: a\rb\r\nt: \"x\\ny\"\nu: \"x\\ty\"\n", "t.yaml"), "");
  EXPECT_NE(user_error_of([&] { cr.string("s"); }).find("'s' holds a control character"),
            std::string::npos);
  EXPECT_EQ(cr.string("t"), "x\ny");
  EXPECT_EQ(cr.string("u"), "x\ty");
  io::YamlMap good(io::parse_yaml("s: 'Stra\xc3\x9f\xe2\x82\xac'\n", "t.yaml"), "");
  EXPECT_EQ(good.string("s"), "Stra\xc3\x9f\xe2\x82\xac");
}

// Found by fuzz_spec: "x >= -(-(...(0 - 0.31)))" with ~130 minus signs parsed, but its
// printed form "(-(-(..." counted each level twice (a parenthesis and a minus) and failed
// with "nesting deeper than 256 levels"; so did "not(not(..." and "always[0,1](always[..."
// for more than 128 levels. The printed form of every accepted spec parses again now.
TEST(FuzzRegression, DeepFormulasPrintToTextThatParses) {
  auto repeat = [](const std::string& s, int n) {
    std::string out;
    for (int i = 0; i < n; ++i) out += s;
    return out;
  };
  const std::vector<std::string> specs = {
      repeat("not ", 250) + "x > 0",
      repeat("always[0,1] ", 250) + "x > 0",
      repeat("F[2,inf] ", 250) + "x > 0",
      "x >= " + repeat("-", 250) + "(0 - y)",
      "x >= " + repeat("-(", 120) + "y" + std::string(120, ')'),
      repeat("!(", 250) + "x > 0" + std::string(250, ')'),
  };
  for (const auto& spec : specs) {
    const stl::Formula f = stl::parse_formula(spec);
    const std::string printed = stl::to_string(f);
    stl::Formula again = stl::True();
    ASSERT_NO_THROW(again = stl::parse_formula(printed)) << printed.substr(0, 120);
    EXPECT_TRUE(stl::equal(f, again));
    EXPECT_EQ(stl::to_string(again), printed);
  }
  // The limits themselves are unchanged: 257 of one kind is refused.
  EXPECT_THROW(stl::parse_formula(repeat("not ", 257) + "x > 0"), SpecSyntaxError);
  EXPECT_THROW(stl::parse_formula(std::string(257, '(') + "x > 0" + std::string(257, ')')),
               SpecSyntaxError);
  EXPECT_THROW(stl::parse_formula("x > " + repeat("-", 257) + "y"), SpecSyntaxError);
  // and a free level is only granted by a counted one: "-(-(" costs one level per pair,
  // so 257 pairs are refused too.
  EXPECT_THROW(stl::parse_formula("x >= " + repeat("-(", 257) + "y" + std::string(257, ')')),
               SpecSyntaxError);
}

TEST(FuzzRegression, CsvReaderRefusesHostileBytes) {
  EXPECT_THROW(io::parse_trace_csv(std::string("x\n1\0002\n", 7), "t.csv"), UserError);
  EXPECT_THROW(io::parse_trace_csv("\xef\xbb\xbfx\n1\n", "t.csv"), UserError);
  const std::string msg = user_error_of([] { io::parse_trace_csv("x,\n\n1,2\n", "t.csv"); });
  EXPECT_NE(msg.find("header field 2"), std::string::npos) << msg;
}

// ---------------------------------------------------------------------------------
// Numerics: a short FSP iteration in float32 and in float64 (same seed; initial and
// restart parameters are drawn in double and cast, so both start from the same policies)
// must agree within kTolerance on every logged quantity. Robustness values here are O(1);
// the measured gap is in docs/reliability.md.
constexpr double kTolerance = 1e-3;

struct OneIteration {
  trainers::IterationSummary summary;
  std::vector<double> ego_curve, opp_curve;  // the two BRs' best value per epoch
};

OneIteration one_iteration(const envs::Scenario& scenario, at::ScalarType dtype) {
  trainers::GradientBrOptions br;
  br.epochs = 8;
  br.lr = 1e-2;
  br.restarts = 2;
  br.hidden = 8;
  br.dtype = dtype;
  const trainers::GradientBestResponse oracle(br);
  trainers::StlFspProblem problem(scenario, oracle, {0, 5, false, br.hidden, dtype}, "");
  const trainers::FspState state = trainers::run_fictitious_play(
      problem, {1, trainers::parse_averaging_rule("uniform")}, trainers::FspState{});
  return {state.history.back(), problem.last_best_response(trainers::Role::kEgo).curve,
          problem.last_best_response(trainers::Role::kOpp).curve};
}

TEST(Numerics, Float32AndFloat64AgreeOnAShortFspIteration) {
  const envs::Scenario scenario = test::shipped_scenario("vehicles");
  const OneIteration run32 = one_iteration(scenario, at::kFloat);
  const OneIteration run64 = one_iteration(scenario, at::kDouble);
  const trainers::IterationSummary& f32 = run32.summary;
  const trainers::IterationSummary& f64 = run64.summary;
  const std::pair<const char*, std::pair<double, double>> values[] = {
      {"exploitability", {f32.exploitability, f64.exploitability}},
      {"gain_ego", {f32.gain_ego, f64.gain_ego}},
      {"gain_opp", {f32.gain_opp, f64.gain_opp}},
      {"br_ego_value", {f32.br_ego_value, f64.br_ego_value}},
      {"br_opp_value", {f32.br_opp_value, f64.br_opp_value}},
      {"average_value", {f32.average_value, f64.average_value}},
  };
  double worst = 0;
  for (const auto& [name, v] : values) {
    EXPECT_TRUE(std::isfinite(v.first) && std::isfinite(v.second)) << name;
    EXPECT_NEAR(v.first, v.second, kTolerance) << name;
    worst = std::max(worst, std::abs(v.first - v.second));
  }
  // Training moved the ego's policy (its best value after 8 epochs beats the initial one),
  // so the check compares a trained BR; and the per-epoch curves agree, not just the ends.
  // (The opponent's curve is flat: against a random ego, the ego's own missed goals
  // decide rho, whatever the opponent does.)
  for (const auto* run : {&run32, &run64}) {
    ASSERT_EQ(run->ego_curve.size(), 9u);
    ASSERT_EQ(run->opp_curve.size(), 9u);
    EXPECT_GT(run->ego_curve.back(), run->ego_curve.front() + 0.01);
  }
  for (size_t e = 0; e < 9; ++e) {
    EXPECT_NEAR(run32.ego_curve[e], run64.ego_curve[e], kTolerance) << "ego epoch " << e;
    EXPECT_NEAR(run32.opp_curve[e], run64.opp_curve[e], kTolerance) << "opp epoch " << e;
  }
  std::printf("[numerics] max |float32 - float64| over the logged values: %.3g\n", worst);
}

}  // namespace
}  // namespace stlgame
