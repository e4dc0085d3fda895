#include "apps/run_folder.h"

#include <ATen/ATen.h>
#include <sys/stat.h>

#include <cctype>
#include <nlohmann/json.hpp>

#include "stlgame/error.h"
#include "stlgame/io/csv.h"
#include "stlgame/io/yaml_config.h"
#include "trainers/stl_fsp.h"

namespace stlgame::apps {

using trainers::Role;

bool path_exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

RunFolder RunFolder::open(const std::string& dir) {
  if (!path_exists(dir + "/config.yaml")) {
    throw UserError("'" + dir + "' is not a run folder (no config.yaml)");
  }
  RunFolder run;
  run.dir = dir;
  // Only the settings these commands need are read, so keys that later versions of
  // `stlgame fsp` add do not make old commands refuse a run (`fsp --resume` reads the
  // file strictly).
  const std::string config_path = dir + "/config.yaml";
  io::YamlMap c(io::parse_yaml(io::read_text_file(config_path), config_path), "");
  run.init = c.integer("init", 0);
  const int64_t seed = c.integer("seed", 0);
  if (seed < 0) throw UserError("'" + config_path + "': 'seed' must be >= 0");
  run.seed = static_cast<uint64_t>(seed);
  run.averaging = trainers::parse_averaging_rule(c.string("averaging", "uniform"));
  trainers::GradientBrOptions& br = run.br;
  br.epochs = static_cast<int>(c.integer("epochs", br.epochs));
  br.lr = c.number("lr", br.lr);
  br.restarts = static_cast<int>(c.integer("restarts", br.restarts));
  br.train_semantics = {stl::parse_semantics(c.string("train_semantics", "lse")),
                        c.number("temperature", br.train_semantics.temperature)};
  br.opponent_samples = c.integer("opponent_samples", br.opponent_samples);
  br.hidden = c.integer("hidden", br.hidden);
  const std::string dtype = c.string("dtype", "float32");
  if (dtype != "float32" && dtype != "float64") {
    throw UserError("'" + config_path + "': 'dtype' must be float32 or float64");
  }
  br.dtype = dtype == "float64" ? at::kDouble : at::kFloat;

  run.scenario = envs::load_scenario(dir + "/scenario.yaml");
  const std::string state_path = dir + "/state.json";
  if (!path_exists(state_path)) {
    throw UserError("'" + dir + "' has no state.json (the run has not started)");
  }
  try {
    const nlohmann::json j = nlohmann::json::parse(io::read_text_file(state_path));
    run.ego_weights = j.at("ego_weights").get<std::vector<double>>();
    run.opp_weights = j.at("opp_weights").get<std::vector<double>>();
    run.done = static_cast<int>(j.at("history").size());
  } catch (const nlohmann::json::exception& e) {
    throw UserError("'" + state_path + "' is not a valid run state: " + e.what());
  }
  if (run.ego_weights.size() != static_cast<size_t>(run.done) + 1 ||
      run.opp_weights.size() != static_cast<size_t>(run.done) + 1) {
    throw UserError("'" + state_path + "' is inconsistent: weights do not match the history");
  }
  return run;
}

std::vector<double> RunFolder::average_weights(int k) const {
  STLGAME_CHECK(k >= 0 && k <= done, "iteration within the run");
  if (k == done) return ego_weights;  // both players share the rule, hence the weights
  std::vector<double> weights{1.0};
  for (int j = 0; j < k; ++j) weights = trainers::updated_weights(weights, j, averaging);
  return weights;
}

policies::LstmStack RunFolder::policy(Role role, int index, at::TensorOptions options) const {
  return policies::LstmStack::load(
      trainers::StlFspProblem::policy_path(dir + "/policies", role, static_cast<size_t>(index)),
      options);
}

namespace {

int parse_index(const std::string& s, const std::string& text, const std::string& what) {
  if (s.empty() || s.size() > 9) {
    throw UserError(what + " '" + text + "': expected a number after '='");
  }
  for (char ch : s) {
    if (!std::isdigit(static_cast<unsigned char>(ch))) {
      throw UserError(what + " '" + text + "': '" + s + "' is not a non-negative integer");
    }
  }
  return std::stoi(s);
}

}  // namespace

RunSelection parse_run_selection(const std::string& text, const std::string& what) {
  RunSelection sel;
  sel.text = text;
  const size_t eq = text.find('=');
  const std::string key = text.substr(0, eq);
  const std::string value = eq == std::string::npos ? "" : text.substr(eq + 1);
  if (key == "avg") {
    sel.kind = RunSelection::Kind::kAverage;
    if (eq != std::string::npos) sel.first = parse_index(value, text, what);
  } else if (key == "br" && eq != std::string::npos) {
    sel.kind = RunSelection::Kind::kBestResponse;
    sel.first = sel.last = parse_index(value, text, what);
  } else if (key == "brs" && eq != std::string::npos) {
    sel.kind = RunSelection::Kind::kBestResponses;
    const size_t dash = value.find('-');
    if (dash == std::string::npos) throw UserError(what + " '" + text + "': expected brs=I-J");
    sel.first = parse_index(value.substr(0, dash), text, what);
    sel.last = parse_index(value.substr(dash + 1), text, what);
    if (sel.first > sel.last) throw UserError(what + " '" + text + "': I must be <= J in brs=I-J");
  } else {
    throw UserError(what + " '" + text + "': expected avg, avg=K, br=K or brs=I-J");
  }
  return sel;
}

policies::MixturePolicy select_policy(const RunFolder& run, Role role, const RunSelection& sel,
                                      at::TensorOptions options, const std::string& what) {
  const std::string range = "the run '" + run.dir + "' has " + std::to_string(run.done) +
                            " finished iterations, so policies 0.." + std::to_string(run.done);
  auto check = [&](int k, const char* name) {
    if (k < 0 || k > run.done) {
      throw UserError(what + ": " + name + " " + std::to_string(k) + " is out of range: " + range);
    }
  };
  std::vector<policies::LstmStack> parts;
  std::vector<double> weights;
  switch (sel.kind) {
    case RunSelection::Kind::kAverage: {
      const int k = sel.first < 0 ? run.done : sel.first;
      check(k, "iteration");
      weights = run.average_weights(k);
      for (int i = 0; i <= k; ++i) parts.push_back(run.policy(role, i, options));
      break;
    }
    case RunSelection::Kind::kBestResponse:
    case RunSelection::Kind::kBestResponses:
      check(sel.first, "policy");
      check(sel.last, "policy");
      for (int i = sel.first; i <= sel.last; ++i) parts.push_back(run.policy(role, i, options));
      weights.assign(parts.size(), 1.0 / static_cast<double>(parts.size()));
      break;
  }
  // Components of zero weight are dropped: they cannot be played.
  std::vector<policies::LstmStack> kept;
  std::vector<double> kept_weights;
  for (size_t i = 0; i < parts.size(); ++i) {
    if (weights[i] > 0) kept.push_back(parts[i]), kept_weights.push_back(weights[i]);
  }
  return {policies::LstmStack::concat(kept), kept_weights};
}

std::string describe(const RunFolder& run, Role role, const RunSelection& sel) {
  std::string s = run.dir + ":" + sel.text + " (" + trainers::to_string(role);
  switch (sel.kind) {
    case RunSelection::Kind::kAverage:
      s += ", the average of iteration " + std::to_string(sel.first < 0 ? run.done : sel.first);
      break;
    case RunSelection::Kind::kBestResponse:
      s += sel.first == 0 ? ", the initial random policy"
                          : ", the BR of iteration " + std::to_string(sel.first - 1);
      break;
    case RunSelection::Kind::kBestResponses:
      s += ", uniform over policies " + std::to_string(sel.first) + ".." + std::to_string(sel.last);
      break;
  }
  return s + ")";
}

Role parse_role(const std::string& text, const std::string& what) {
  if (text == "ego") return Role::kEgo;
  if (text == "opp") return Role::kOpp;
  throw UserError(what + " must be ego or opp, got '" + text + "'");
}

}  // namespace stlgame::apps
