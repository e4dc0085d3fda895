// The CSV readers (traces, and the payoff matrices of `stlgame meta-game`): what they
// accept, and the line they name when they refuse.
#include "stlgame/io/csv.h"

#include <gtest/gtest.h>

#include <limits>

#include "stlgame/error.h"

namespace stlgame::io {
namespace {

TEST(Csv, ReadsColumnsByHeaderName) {
  const TraceTable t = parse_trace_csv("x, y\n1, 2\n\n-3.5,4e-1\n", "mem");
  ASSERT_EQ(t.names, (std::vector<std::string>{"x", "y"}));
  ASSERT_EQ(t.length(), 2u);
  EXPECT_DOUBLE_EQ(t.columns[0][1], -3.5);
  EXPECT_DOUBLE_EQ(t.columns[1][1], 0.4);
}

// `parse(text)` must refuse text with a UserError whose message holds `fragment`.
template <typename Parse>
void expect_refusal(Parse parse, const std::string& text, const std::string& fragment) {
  try {
    parse(text);
    ADD_FAILURE() << "accepted: " << text;
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

void expect_error(const std::string& text, const std::string& fragment) {
  expect_refusal([](const std::string& t) { parse_trace_csv(t, "t.csv"); }, text, fragment);
}

TEST(Csv, RefusesBadInputNamingTheLine) {
  expect_error("", "empty");
  expect_error("x,y\n", "no sample rows");
  expect_error("x,y\n1,2\n3\n", "t.csv:3: row has 1 fields");
  expect_error("x,y\n1,2\n3,4,5\n", "row has 3 fields");
  expect_error("x,y\n1,abc\n", "t.csv:2: value 'abc' of signal 'y' is not a number");
  expect_error("x,y\n1,\n", "is not a number");
  expect_error("x,y\nnan,1\n", "not finite");
  expect_error("x,y\ninf,1\n", "not finite");
  expect_error("x,y\n1e999,1\n", "not a number");
  expect_error("x,x\n1,2\n", "appears twice");
  expect_error("x,2y\n1,2\n", "not a signal name");
  expect_error("x,\xff\n1,2\n", "\\xff");
}

TEST(Csv, MissingFileIsAUserError) {
  EXPECT_THROW(read_trace_csv("/nonexistent/trace.csv"), UserError);
}

// A float32 payoff written with 9 digits reads back as the same float; a float64 one with
// 17 digits as the same double, subnormals too. 0.1f is not 0.1, and 1/3 needs all 17
// digits.
TEST(PayoffCsv, RoundTripsBothPrecisions) {
  const std::vector<double> floats = {static_cast<double>(0.1f),
                                      -1.8,
                                      2.46480985e-08,
                                      static_cast<double>(1.0f / 3.0f),
                                      std::numeric_limits<float>::denorm_min(),
                                      -0.0883046897};
  const std::string text = format_payoff_csv(floats, 2, 3, PayoffPrecision::kFloat32);
  EXPECT_EQ(text.substr(0, text.find('\n')), "ego_slot,0,1,2");
  const PayoffTable t = parse_payoff_csv(text, "mem", PayoffPrecision::kFloat32);
  ASSERT_EQ(t.rows, 2u);
  ASSERT_EQ(t.cols, 3u);
  for (size_t i = 0; i < floats.size(); ++i) {
    EXPECT_EQ(t.values[i], static_cast<double>(static_cast<float>(floats[i]))) << i;
  }
  const std::vector<double> doubles = {1.0 / 3.0, 0.1, -2.0 / 7.0,
                                       std::numeric_limits<double>::denorm_min()};
  const PayoffTable d =
      parse_payoff_csv(format_payoff_csv(doubles, 2, 2, PayoffPrecision::kFloat64), "mem",
                       PayoffPrecision::kFloat64);
  EXPECT_EQ(d.values, doubles);
  // Read as float32, the 17-digit third is the nearest float, not the double.
  const PayoffTable f =
      parse_payoff_csv(format_payoff_csv({1.0 / 3.0}, 1, 1, PayoffPrecision::kFloat64), "mem",
                       PayoffPrecision::kFloat32);
  EXPECT_EQ(f.values[0], static_cast<double>(1.0f / 3.0f));
  EXPECT_NE(f.values[0], 1.0 / 3.0);
}

void expect_payoff_error(const std::string& text, const std::string& fragment) {
  expect_refusal(
      [](const std::string& t) { parse_payoff_csv(t, "g.csv", PayoffPrecision::kFloat32); }, text,
      fragment);
}

TEST(PayoffCsv, RefusesBadInputNamingTheLine) {
  expect_payoff_error("", "empty");
  expect_payoff_error("ego_slot,0,1\n", "no rows");
  expect_payoff_error("x,y\n1,2\n",
                      "g.csv:1: the header is not 'ego_slot,0,1,...' (a payoff matrix of stlgame "
                      "meta-game): field 1 is 'x'");
  expect_payoff_error("ego_slot,0,2\n0,1,2\n",
                      "g.csv:1: the header is not 'ego_slot,0,1,...' (a payoff matrix of stlgame "
                      "meta-game): field 3 is '2'");
  expect_payoff_error("ego_slot\n0\n",
                      "g.csv:1: the header is not 'ego_slot,0,1,...' (a payoff matrix of stlgame "
                      "meta-game): it names no column");
  expect_payoff_error("ego_slot,0,1\n0,1,2\n1,3\n", "g.csv:3: row has 2 fields, the header has 3");
  expect_payoff_error("ego_slot,0,1\n0,1,2\n2,3,4\n",
                      "g.csv:3: ego slot '2' is not the row's index 1");
  expect_payoff_error("ego_slot,0,1\n0,1,abc\n",
                      "g.csv:2: value 'abc' of column 1 is not a number");
  expect_payoff_error("ego_slot,0,1\n0,,1\n", "value '' of column 0 is not a number");
  expect_payoff_error("ego_slot,0,1\n0,nan,1\n", "not finite");
  expect_payoff_error("ego_slot,0,1\n0,1e39,1\n",
                      "value '1e39' of column 0 is out of the float32 range");
  expect_payoff_error("ego_slot,0,1\n0,1,1e309\n", "out of the float32 range");
  // Underflow rounds: below float32's range a value reads as 0 (or a subnormal).
  EXPECT_EQ(parse_payoff_csv("ego_slot,0\n0,1e-300\n", "g.csv", PayoffPrecision::kFloat32).values,
            std::vector<double>{0.0});
  EXPECT_THROW(read_payoff_csv("/nonexistent/game.csv", PayoffPrecision::kFloat32), UserError);
}

}  // namespace
}  // namespace stlgame::io
