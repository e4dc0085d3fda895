// libFuzzer target: the scenario reader (envs/scenario.h parse_scenario), which exercises
// the strict YAML reader (stlgame/io/yaml_config.h), the game registry and its parameter
// checks, and the spec parser on the 'spec' field.
//
// Any input either gives a scenario or throws UserError. An accepted scenario must be
// consistent: bounds and initial states of the game's sizes, dt > 0, a horizon in range.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "envs/scenario.h"
#include "stlgame/error.h"
#include "tests/fuzz/fuzz_common.h"

namespace {
[[noreturn]] void fail(const char* what) {
  std::fprintf(stderr, "invariant broken: %s\n", what);
  std::abort();
}
}  // namespace

#if defined(STLGAME_LIBFUZZER)
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  at::set_num_threads(1);
  return 0;
}
#endif

static int one_input(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const stlgame::envs::Scenario s = stlgame::envs::parse_scenario(text, "fuzz.yaml");
    const auto n = static_cast<size_t>(s.game->state_dim());
    const auto m = static_cast<size_t>(s.game->action_dim());
    if (!(s.dt > 0)) fail("dt");
    if (s.horizon < 2) fail("horizon");
    if (s.action_low.size() != m || s.action_high.size() != m) fail("action bounds");
    if (s.observation_scale.size() != n) fail("observation scale");
    if (s.initial_conditions.empty()) fail("no initial conditions");
    for (const auto& ic : s.initial_conditions) {
      if (ic.ego.size() != n || ic.opp.size() != n) fail("initial state size");
    }
    // The tensors a run would start from.
    const auto states = s.initial_states(0, 1, at::TensorOptions().dtype(at::kDouble));
    if (states.ego.size(1) != static_cast<int64_t>(n)) fail("initial tensor");
  } catch (const stlgame::UserError& e) {
    stlgame::fuzz::check_message(e);
  }
  return 0;
}

STLGAME_FUZZ_TARGET(fuzz_scenario, one_input)
