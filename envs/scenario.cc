#include "envs/scenario.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <optional>

#include "stlgame/error.h"
#include "stlgame/io/files.h"
#include "stlgame/io/yaml_config.h"
#include "stlgame/stl/formula.h"
#include "stlgame/stl/parser.h"

namespace stlgame::envs {
namespace {

void check_size(const std::vector<double>& v, size_t n, const std::string& what) {
  if (v.size() != n) {
    throw UserError("'" + what + "' has " + std::to_string(v.size()) + " values, expected " +
                    std::to_string(n));
  }
}

Region read_region(const std::string& name, const YAML::Node& node) {
  io::YamlMap m(node, "regions." + name);
  Region r;
  r.name = name;
  r.type = m.string("type");
  if (r.type == "box") {
    r.low = m.numbers("low");
    r.high = m.numbers("high");
    check_size(r.high, r.low.size(), m.key_path("high"));
    for (size_t i = 0; i < r.low.size(); ++i) {
      if (!(r.low[i] < r.high[i]))
        throw UserError("'" + m.key_path("low") + "' must be below high");
    }
  } else if (r.type == "circle") {
    r.center = m.numbers("center");
    r.radius = m.number("radius");
    if (!(r.radius > 0)) throw UserError("'" + m.key_path("radius") + "' must be > 0");
  } else {
    throw UserError("'" + m.key_path("type") + "' must be 'box' or 'circle', got '" + r.type + "'");
  }
  m.finish();
  return r;
}

// The optional `constants` mapping, name: number, which the spec may use like d_min. A name
// must be one a spec can spell and must not hide a signal of the game or d_min.
stl::SpecConstants read_constants(const YAML::Node& node, const Game& game) {
  stl::SpecConstants constants;
  if (!node || node.IsNull()) return constants;  // absent or empty
  if (!node.IsMap()) throw UserError("'constants' must be a mapping of name: number");
  io::YamlMap m(node, "constants");
  const auto signals = game.signal_names();
  for (const auto& kv : node) {
    const std::string name = io::scalar_key(kv.first, "constants");
    const std::string where = m.key_path(name);
    if (!stl::is_valid_signal_name(name)) {
      throw UserError("'" + where + "' is not a name a spec can use (" + stl::kSignalNameRule +
                      ")");
    }
    if (name == "d_min") {
      throw UserError("'" + where + "' would hide the scenario's own 'd_min'; set 'd_min' instead");
    }
    if (std::find(signals.begin(), signals.end(), name) != signals.end()) {
      throw UserError("'" + where + "' would hide the signal '" + name + "' of game '" +
                      game.name() + "'");
    }
    const double value = m.number(name);
    if (!std::isfinite(value)) throw UserError("'" + where + "' must be a finite number");
    constants.emplace(name, value);
  }
  m.finish();
  return constants;
}

}  // namespace

namespace {
Scenario parse_scenario_fields(const std::string& yaml_text, const std::string& source) {
  const YAML::Node root = io::parse_yaml(yaml_text, source);
  if (!root || root.IsNull()) throw UserError("the scenario file is empty");
  io::YamlMap m(root, "");
  Scenario s;
  s.source_text = yaml_text;
  s.name = m.string("name");
  s.game_name = m.string("game");
  s.dt = m.number("dt");
  if (!(s.dt > 0)) throw UserError("'dt' must be > 0, got " + std::to_string(s.dt));
  s.horizon = m.integer("horizon");
  if (s.horizon < 2 || s.horizon > 100000) {
    throw UserError("'horizon' must be between 2 and 100000 samples");
  }
  s.game = make_game(s.game_name, m.node("params"), s.dt);
  const auto n = static_cast<size_t>(s.game->state_dim());
  const auto act = static_cast<size_t>(s.game->action_dim());

  io::YamlMap bounds(m.node("action_bounds"), "action_bounds");
  s.action_low = bounds.numbers("low");
  s.action_high = bounds.numbers("high");
  bounds.finish();
  check_size(s.action_low, act, "action_bounds.low");
  check_size(s.action_high, act, "action_bounds.high");
  for (size_t i = 0; i < act; ++i) {
    if (!(s.action_low[i] < s.action_high[i])) {
      throw UserError("'action_bounds.low[" + std::to_string(i) + "]' must be below high");
    }
  }
  if (m.has("observation_scale")) {
    s.observation_scale = m.numbers("observation_scale");
    check_size(s.observation_scale, n, "observation_scale");
    for (double v : s.observation_scale) {
      if (!(v > 0)) throw UserError("'observation_scale' values must be > 0");
    }
  } else {
    m.node("observation_scale");
    s.observation_scale.assign(n, 1.0);
  }
  s.observation_squash = m.boolean("observation_squash", false);
  s.d_min = m.number("d_min");
  if (!(s.d_min >= 0 && std::isfinite(s.d_min))) throw UserError("'d_min' must be >= 0");
  s.spec_constants = read_constants(m.node("constants"), *s.game);
  s.spec_constants.emplace("d_min", s.d_min);

  const YAML::Node regions = m.node("regions");
  if (regions && !regions.IsMap()) throw UserError("'regions' must be a mapping of name: region");
  if (regions) {
    for (const auto& kv : regions)
      s.regions.push_back(read_region(io::scalar_key(kv.first, "regions"), kv.second));
  }

  const YAML::Node inits = m.node("initial_conditions");
  if (!inits || !inits.IsSequence() || inits.size() == 0) {
    throw UserError("'initial_conditions' must be a non-empty list of {ego: [...], opp: [...]}");
  }
  for (size_t i = 0; i < inits.size(); ++i) {
    const std::string where = "initial_conditions[" + std::to_string(i) + "]";
    io::YamlMap pair(inits[i], where);
    InitialCondition ic{pair.numbers("ego"), pair.numbers("opp")};
    pair.finish();
    check_size(ic.ego, n, where + ".ego");
    check_size(ic.opp, n, where + ".opp");
    s.initial_conditions.push_back(ic);
  }

  s.spec_text = m.string("spec");
  try {
    s.spec = stl::parse_formula(s.spec_text, s.spec_constants);
  } catch (const SpecSyntaxError& e) {
    throw UserError("'spec': " + std::string(e.what()));  // naming_source adds the file
  }
  const auto known = s.game->signal_names();
  for (const auto& name : stl::signals(s.spec)) {
    if (std::find(known.begin(), known.end(), name) == known.end()) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      throw UserError("'spec' reads unknown signal '" + name + "' (game '" + s.game_name +
                      "' has: " + list + ")");
    }
  }
  // rho at t = 0 reads samples 0..T_phi, which the trajectory must hold: a window past its
  // end would be cut there, and one wholly past it has no samples (+-inf robustness).
  // horizon() throws past int64; an unbounded interval (nullopt) runs to the end.
  const std::optional<int64_t> needed = stl::horizon(s.spec);
  if (needed && *needed >= s.horizon) {
    throw UserError("'spec' reads samples up to t = " + std::to_string(*needed) +
                    " (its horizon) but 'horizon' is " + std::to_string(s.horizon) +
                    " samples (t = 0.." + std::to_string(s.horizon - 1) + "): raise 'horizon' to " +
                    std::to_string(*needed + 1) + " or shorten the spec's windows");
  }
  m.finish();
  return s;
}
}  // namespace

Scenario parse_scenario(const std::string& yaml_text, const std::string& source) {
  return io::naming_source(source, [&] { return parse_scenario_fields(yaml_text, source); });
}

Scenario load_scenario(const std::string& path) {
  return parse_scenario(io::read_text_file(path), path);
}

InitialStates Scenario::initial_states(int64_t index, int64_t batch,
                                       at::TensorOptions options) const {
  if (index < 0 || index >= static_cast<int64_t>(initial_conditions.size())) {
    throw UserError("initial condition " + std::to_string(index) + " is out of range: scenario '" +
                    name + "' has " + std::to_string(initial_conditions.size()) + " (0.." +
                    std::to_string(initial_conditions.size() - 1) + ")");
  }
  const auto& ic = initial_conditions[static_cast<size_t>(index)];
  auto make = [&](const std::vector<double>& v) {
    return at::tensor(at::ArrayRef<double>(v), at::kDouble)
        .to(options)
        .unsqueeze(0)
        .repeat({batch, 1});
  };
  return {make(ic.ego), make(ic.opp)};
}

}  // namespace stlgame::envs
