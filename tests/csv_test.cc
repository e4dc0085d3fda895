// The CSV trace reader: what it accepts, and the line it names when it refuses.
#include "stlgame/io/csv.h"

#include <gtest/gtest.h>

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

void expect_error(const std::string& text, const std::string& fragment) {
  try {
    parse_trace_csv(text, "t.csv");
    ADD_FAILURE() << "accepted: " << text;
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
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

}  // namespace
}  // namespace stlgame::io
