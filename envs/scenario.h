// A scenario: one game instance, read from a YAML file (configs/vehicles.yaml,
// configs/drones.yaml). It holds the dynamics parameters, action bounds, regions, d_min,
// horizon, the initial-condition pairs and the spec as STL text, compiled by the parser.
// The spec may name d_min and the file's own `constants` in place of numbers. Changing
// the task means editing the file, not recompiling.
#pragma once

#include <ATen/core/Tensor.h>

#include <memory>
#include <string>
#include <vector>

#include "envs/game.h"
#include "stlgame/stl/formula.h"
#include "stlgame/stl/parser.h"

namespace stlgame::envs {

// A region, kept for plots; the spec is the source of truth for the task.
struct Region {
  std::string name;
  std::string type;               // "box" or "circle"
  std::vector<double> low, high;  // box: per axis (x, y[, z])
  std::vector<double> center;     // circle (in the x-y plane)
  double radius = 0.0;
};

struct InitialCondition {
  std::vector<double> ego;  // full state, n values
  std::vector<double> opp;
};

// Both players' initial states [B, n]: a pair's (Scenario::initial_states), or those
// perturbed (trainers::perturbed, for --init-noise).
struct InitialStates {
  at::Tensor ego, opp;
};

struct Scenario {
  std::string name;
  std::string game_name;
  std::shared_ptr<const Game> game;
  double dt = 0.1;
  int64_t horizon = 50;                         // samples s_0 .. s_{horizon-1}
  std::vector<double> action_low, action_high;  // policy action bounds, m each
  std::vector<double> observation_scale;        // n; observations are state / scale
  bool observation_squash = false;              // policies read tanh(state / scale)
  double d_min = 0.2;
  // The named numbers the spec may use: d_min and the optional `constants` mapping.
  stl::SpecConstants spec_constants;
  std::vector<Region> regions;
  std::vector<InitialCondition> initial_conditions;
  std::string spec_text;
  stl::Formula spec = stl::True();
  std::string source_text;  // the YAML as read, for the run folder

  // [B, n] ego and opponent initial states of pair `index` (UserError if out of range).
  InitialStates initial_states(int64_t index, int64_t batch, at::TensorOptions options) const;
};

// Reads and validates a scenario. Every problem is a UserError that names the field:
// unknown keys, wrong types, dt <= 0, bounds of the wrong length, a spec that does not
// parse or reads a signal the game does not have, and so on.
Scenario load_scenario(const std::string& path);
Scenario parse_scenario(const std::string& yaml_text, const std::string& source);

}  // namespace stlgame::envs
