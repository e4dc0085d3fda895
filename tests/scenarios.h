// Scenarios that several test files build from the shipped configs.
#pragma once

#include <string>

#include "envs/scenario.h"
#include "stlgame/io/files.h"
#include "tests/test_config.h"

namespace stlgame::test {

inline std::string scenario_path(const std::string& name) {
  return std::string(STLGAME_SOURCE_DIR) + "/configs/" + name + ".yaml";
}

inline std::string scenario_text(const std::string& name) {
  return io::read_text_file(scenario_path(name));
}

// A shipped game as the loader gives it: "vehicles" or "drones".
inline envs::Scenario shipped_scenario(const std::string& name) {
  return envs::load_scenario(scenario_path(name));
}

// The vehicles game with only the spec's distance term, so that both players decide rho
// (in the full spec a random ego misses its goals by more than any opponent can change).
inline envs::Scenario pursuit_scenario() {
  std::string text = scenario_text("vehicles");
  text = text.substr(0, text.find("spec: >")) +
         "spec: always[0,49]((ego_x - opp_x)^2 + (ego_y - opp_y)^2 >= d_min^2)\n";
  return envs::parse_scenario(text, "pursuit.yaml");
}

}  // namespace stlgame::test
