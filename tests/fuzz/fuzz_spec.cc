// libFuzzer target: the STL spec parser (stlgame/stl/parser.h).
//
// Any input either parses or throws SpecSyntaxError; anything else (another exception, a
// crash, a sanitizer report, a stack overflow) is a bug. A spec that parses must print to
// a text that parses back to an equal tree with the same printed form, and the recursive
// passes over the tree (horizon, signals, depth) must not crash on it.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "stlgame/error.h"
#include "stlgame/stl/formula.h"
#include "stlgame/stl/parser.h"
#include "tests/fuzz/fuzz_common.h"

static int one_input(const uint8_t* data, size_t size) {
  const std::string spec(reinterpret_cast<const char*>(data), size);
  stlgame::stl::Formula f = stlgame::stl::True();
  try {
    f = stlgame::stl::parse_formula(spec);
  } catch (const stlgame::SpecSyntaxError& e) {
    stlgame::fuzz::check_message(e);
    // The caret block is two lines whatever the spec holds.
    const std::string caret = e.caret();
    if (std::count(caret.begin(), caret.end(), '\n') != 1) {
      std::fprintf(stderr, "caret block is not two lines:\n%s\n", caret.c_str());
      std::abort();
    }
    return 0;
  }
  const std::string text = stlgame::stl::to_string(f);
  stlgame::stl::Formula again = stlgame::stl::True();
  try {
    again = stlgame::stl::parse_formula(text);
  } catch (const stlgame::SpecSyntaxError& e) {
    std::fprintf(stderr, "printed form does not parse: %s\n%s\n", text.c_str(), e.what());
    std::abort();
  }
  if (!stlgame::stl::equal(f, again) || stlgame::stl::to_string(again) != text) {
    std::fprintf(stderr, "round trip changed the formula: %s -> %s\n", text.c_str(),
                 stlgame::stl::to_string(again).c_str());
    std::abort();
  }
  try {
    (void)stlgame::stl::horizon(f);
  } catch (const stlgame::UserError& e) {
    stlgame::fuzz::check_message(e);
    // A horizon beyond int64 is refused with a message; that is a clean outcome.
  }
  (void)stlgame::stl::signals(f);
  if (stlgame::stl::depth(f) > stlgame::stl::kMaxSpecNesting) {
    std::fprintf(stderr, "depth %d above kMaxSpecNesting\n", stlgame::stl::depth(f));
    std::abort();
  }
  return 0;
}

STLGAME_FUZZ_TARGET(fuzz_spec, one_input)
