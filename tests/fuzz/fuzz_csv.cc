// libFuzzer target: the CSV readers (stlgame/io/csv.h), traces and payoff matrices.
//
// Any input either gives a table or throws UserError. An accepted trace must be what the
// reader promises: valid, distinct signal names, one column per name, all columns of one
// non-zero length, and only finite values. An accepted payoff matrix must have rows x cols
// finite values, at least one of each, and read back the same from its own CSV text
// (format_payoff_csv), in either precision.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <set>
#include <string>

#include "stlgame/error.h"
#include "stlgame/io/csv.h"
#include "tests/fuzz/fuzz_common.h"

namespace {
[[noreturn]] void fail(const char* what) {
  std::fprintf(stderr, "invariant broken: %s\n", what);
  std::abort();
}

void payoff_input(const std::string& text, stlgame::io::PayoffPrecision precision) {
  using namespace stlgame::io;
  PayoffTable t;
  try {
    t = parse_payoff_csv(text, "fuzz.csv", precision);
  } catch (const stlgame::UserError& e) {
    stlgame::fuzz::check_message(e);
    return;
  }
  if (t.rows == 0 || t.cols == 0) fail("accepted an empty matrix");
  if (t.values.size() != t.rows * t.cols) fail("values != rows x cols");
  for (double v : t.values) {
    if (!std::isfinite(v)) fail("non-finite value");
  }
  const PayoffTable again =
      parse_payoff_csv(format_payoff_csv(t.values, t.rows, t.cols, precision), "again", precision);
  if (again.rows != t.rows || again.cols != t.cols || again.values != t.values) {
    fail("the matrix does not read back from its own CSV");
  }
}
}  // namespace

static int one_input(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  payoff_input(text, stlgame::io::PayoffPrecision::kFloat32);
  payoff_input(text, stlgame::io::PayoffPrecision::kFloat64);
  stlgame::io::TraceTable t;
  try {
    t = stlgame::io::parse_trace_csv(text, "fuzz.csv");
  } catch (const stlgame::UserError& e) {
    stlgame::fuzz::check_message(e);
    return 0;
  }
  if (t.names.empty()) fail("no names");
  if (t.columns.size() != t.names.size()) fail("columns != names");
  if (t.length() == 0) fail("accepted an empty trace");
  std::set<std::string> seen;
  for (const auto& n : t.names) {
    if (!seen.insert(n).second) fail("duplicate name");
    if (n.empty()) fail("empty name");
  }
  for (const auto& c : t.columns) {
    if (c.size() != t.length()) fail("ragged columns");
    for (double v : c) {
      if (!std::isfinite(v)) fail("non-finite value");
    }
  }
  return 0;
}

STLGAME_FUZZ_TARGET(fuzz_csv, one_input)
