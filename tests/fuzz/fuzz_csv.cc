// libFuzzer target: the CSV trace reader (stlgame/io/csv.h).
//
// Any input either gives a table or throws UserError. An accepted table must be what the
// reader promises: valid, distinct signal names, one column per name, all columns of one
// non-zero length, and only finite values.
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
}  // namespace

static int one_input(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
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
