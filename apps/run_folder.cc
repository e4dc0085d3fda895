#include "apps/run_folder.h"

#include <ATen/ATen.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>

#include "stlgame/error.h"
#include "stlgame/io/files.h"
#include "trainers/ppo.h"
#include "trainers/stl_fsp.h"

namespace stlgame::apps {

using trainers::Role;

at::ScalarType scalar_type(const FspConfig& c) {
  return c.dtype == "float64" ? at::kDouble : at::kFloat;
}

std::vector<stl::RobustnessOptions> training_semantics(const std::string& semantics,
                                                       const std::vector<double>& temperatures) {
  const stl::Semantics kind = stl::parse_semantics(semantics);
  std::vector<stl::RobustnessOptions> out;
  for (const double k : temperatures) out.push_back({kind, k});
  return out;
}

// The gradient-BR options a run was trained with.
trainers::GradientBrOptions gradient_options(const FspConfig& c) {
  trainers::GradientBrOptions br;
  br.epochs = c.epochs;
  br.lr = c.lr;
  br.restarts = c.restarts;
  br.warm_start = c.warm_start;
  br.train_semantics = training_semantics(c.train_semantics, c.temperature);
  br.opponent_samples = c.opponent_samples;
  br.init_noise = c.init_noise;
  br.select_every = c.select_every;
  br.hidden = c.hidden;
  br.dtype = scalar_type(c);
  return br;
}

// The PPO options a run was trained with; its budget matches the gradient BR's.
trainers::PpoOptions ppo_options(const FspConfig& c) {
  trainers::PpoOptions p;
  trainers::match_gradient_budget(p, gradient_options(c));
  if (c.ppo_episodes > 0) p.total_episodes = c.ppo_episodes;
  p.episodes_per_update = c.ppo_episodes_per_update;
  p.update_epochs = c.ppo_update_epochs;
  p.minibatches = c.ppo_minibatches;
  p.lr = c.ppo_lr;
  p.anneal_lr = c.ppo_anneal_lr;
  p.gamma = c.ppo_gamma;
  p.gae_lambda = c.ppo_gae_lambda;
  p.clip = c.ppo_clip;
  p.ent_coef = c.ppo_ent_coef;
  p.vf_coef = c.ppo_vf_coef;
  p.max_grad_norm = c.ppo_max_grad_norm;
  p.target_kl = c.ppo_target_kl;
  p.init_log_std = c.ppo_init_log_std;
  p.hidden = c.hidden;
  p.dtype = scalar_type(c);
  return p;
}

trainers::StlFspOptions fsp_options(const FspConfig& c) {
  trainers::StlFspOptions o;
  o.init = c.init;
  o.seed = c.seed;
  o.parallel_best_responses = c.parallel_brs;
  o.hidden = c.hidden;
  o.dtype = scalar_type(c);
  o.warm_from_best_member = c.warm_start && c.warm_start_from == "best";
  o.warm_members = static_cast<size_t>(c.warm_start_members);
  o.keep_restarts = static_cast<size_t>(c.keep_restarts);
  o.action_noise = c.action_noise;
  o.noise_samples = c.noise_samples;
  o.robust_members = c.averaging == "robust";
  o.robust_temperature = c.robust_temperature;
  return o;
}

size_t members_per_iteration(const FspConfig& c) { return fsp_options(c).members_per_iteration(); }

std::unique_ptr<trainers::BestResponseOracle> make_oracle(const FspConfig& c) {
  if (c.br == "ppo") return std::make_unique<trainers::PpoBestResponse>(ppo_options(c));
  return std::make_unique<trainers::GradientBestResponse>(gradient_options(c));
}

nlohmann::json summary_json(const trainers::IterationSummary& s) {
  return {{"iteration", s.iteration},
          {"exploitability", s.exploitability},
          {"gain_ego", s.gain_ego},
          {"gain_opp", s.gain_opp},
          {"br_ego_value", s.br_ego_value},
          {"br_opp_value", s.br_opp_value},
          {"average_value", s.average_value},
          {"wall_seconds", s.wall_seconds},
          {"simulated_steps", s.simulated_steps}};
}

void write_state(const std::string& dir, const trainers::FspState& state) {
  nlohmann::json j;
  j["ego_weights"] = state.ego_weights;
  j["opp_weights"] = state.opp_weights;
  j["history"] = nlohmann::json::array();
  for (const auto& s : state.history) {
    nlohmann::json h = summary_json(s);
    // The averages iteration k measured, so `exploit --iteration k` checks the very same
    // profile under every averaging rule (state files before this field lack it).
    if (!s.ego_average.empty()) {
      h["ego_average"] = s.ego_average;
      h["opp_average"] = s.opp_average;
    }
    j["history"].push_back(std::move(h));
  }
  io::write_file_atomic(dir + "/state.json", j.dump(1) + "\n");
}

trainers::FspState read_state(const std::string& dir, size_t members_per_iteration) {
  const std::string path = dir + "/state.json";
  trainers::FspState state;
  try {
    const nlohmann::json j = nlohmann::json::parse(io::read_text_file(path));
    state.ego_weights = j.at("ego_weights").get<std::vector<double>>();
    state.opp_weights = j.at("opp_weights").get<std::vector<double>>();
    for (const auto& h : j.at("history")) {
      trainers::IterationSummary s;
      s.iteration = h.at("iteration").get<int>();
      s.exploitability = h.at("exploitability").get<double>();
      s.gain_ego = h.at("gain_ego").get<double>();
      s.gain_opp = h.at("gain_opp").get<double>();
      s.br_ego_value = h.at("br_ego_value").get<double>();
      s.br_opp_value = h.at("br_opp_value").get<double>();
      s.average_value = h.at("average_value").get<double>();
      s.wall_seconds = h.at("wall_seconds").get<double>();
      s.simulated_steps = h.at("simulated_steps").get<int64_t>();
      if (h.contains("ego_average")) {
        s.ego_average = h.at("ego_average").get<std::vector<double>>();
        s.opp_average = h.at("opp_average").get<std::vector<double>>();
        // the populations before iteration k
        const size_t n = trainers::population_size(static_cast<int>(state.history.size()),
                                                   members_per_iteration);
        if (s.ego_average.size() != n || s.opp_average.size() != n) {
          throw UserError("'" + path + "' is inconsistent: the averages of iteration " +
                          std::to_string(state.history.size()) + " do not have " +
                          std::to_string(n) + " weights");
        }
      }
      state.history.push_back(s);
    }
  } catch (const nlohmann::json::exception& e) {
    throw UserError("'" + path + "' is not a valid run state: " + e.what());
  }
  const size_t n =
      trainers::population_size(static_cast<int>(state.history.size()), members_per_iteration);
  if (state.ego_weights.size() != n || state.opp_weights.size() != n) {
    throw UserError("'" + path + "' is inconsistent: weights do not match the history (" +
                    std::to_string(state.history.size()) + " iterations x " +
                    std::to_string(members_per_iteration) +
                    " members per iteration + 1 = " + std::to_string(n) + " weights expected)");
  }
  return state;
}

void RunFolder::refuse_stochastic(const std::string& command) const {
  if (config.action_noise == 0) return;
  char noise[32];
  std::snprintf(noise, sizeof noise, "%g", config.action_noise);
  throw UserError("stlgame " + command +
                  " does not play stochastic components yet: the members of " + dir +
                  " add action noise of std " + noise +
                  " (--action-noise); fsp, exploit and meta-game play them with it");
}

RunFolder RunFolder::open(const std::string& dir) {
  if (!io::path_exists(dir + "/config.yaml")) {
    throw UserError("'" + dir + "' is not a run folder (no config.yaml)");
  }
  RunFolder run;
  run.dir = dir;
  const std::string config_path = dir + "/config.yaml";
  run.config = FspConfig::from_yaml(io::read_text_file(config_path), config_path);
  run.config.validate();
  run.init = run.config.init;
  run.averaging = trainers::parse_averaging_rule(run.config.averaging);
  run.br = gradient_options(run.config);
  run.scenario = envs::load_scenario(dir + "/scenario.yaml");
  if (!io::path_exists(dir + "/state.json")) {
    throw UserError("'" + dir + "' has no state.json (the run has not started)");
  }
  run.state = read_state(dir, members_per_iteration(run.config));
  return run;
}

int RunFolder::iteration(int requested) const {
  const int k = requested < 0 ? done() : requested;
  if (k > done()) {
    throw UserError("--iteration " + std::to_string(requested) + " is out of range: the run has " +
                    std::to_string(done()) + " finished iterations (0.." + std::to_string(done()) +
                    ")");
  }
  return k;
}

std::string BestIterate::describe() const {
  char text[160];
  std::snprintf(text, sizeof text,
                "iteration %d has the lowest logged exploitability (%.4f) of iterations %d..%d",
                iteration, logged, first, last);
  return text;
}

BestIterate best_logged_iterate(const std::vector<trainers::IterationSummary>& history, int last,
                                int window, const std::string& flag, const std::string& dir) {
  const int done = static_cast<int>(history.size());
  if (done == 0) throw UserError(flag + ": the run '" + dir + "' has logged no iteration yet");
  const int end = last < 0 ? done - 1 : last;
  if (end >= done) {
    throw UserError(flag + ": iteration " + std::to_string(end) +
                    " has no logged exploitability (" +
                    (end == done ? "its averages are the run's final ones, which no BR of the run "
                                   "answered"
                                 : "the run has " + std::to_string(done) + " finished iterations") +
                    "); the last logged is " + std::to_string(done - 1));
  }
  if (window < 1 || window > end + 1) {
    throw UserError(flag + " " + std::to_string(window) + " must be in 1.." +
                    std::to_string(end + 1) + " (the logged iterations 0.." + std::to_string(end) +
                    ")");
  }
  int best = end;
  for (int k = end; k > end - window; --k) {
    const trainers::IterationSummary& s = history[static_cast<size_t>(k)];
    STLGAME_CHECK(s.iteration == k, "the log holds one entry per iteration, in order");
    if (s.exploitability <= history[static_cast<size_t>(best)].exploitability) best = k;
  }
  return {best, end - window + 1, end, history[static_cast<size_t>(best)].exploitability};
}

BestIterate RunFolder::best_logged_iteration(int last, int window, const std::string& flag) const {
  return best_logged_iterate(state.history, last, window, flag, dir);
}

size_t RunFolder::population_size(int k) const {
  return trainers::population_size(k, members_per_iteration(config));
}

int RunFolder::best_response_slot(int k) const {
  return k == 0 ? 0 : static_cast<int>(population_size(k - 1));
}

std::vector<double> RunFolder::average_weights(int k, Role role) const {
  STLGAME_CHECK(k >= 0 && k <= done(), "iteration within the run");
  if (k == done()) return role == Role::kEgo ? state.ego_weights : state.opp_weights;
  const trainers::IterationSummary& logged = state.history[static_cast<size_t>(k)];
  if (!logged.ego_average.empty()) {
    return role == Role::kEgo ? logged.ego_average : logged.opp_average;
  }
  // A state file written before the averages were logged: rebuild them.
  if (averaging == trainers::AveragingRule::kRestrictedNash) {
    // The restricted game of iteration k: policies 0..k of each player, solved as the
    // loop solved it (the same rollouts and thread count give the same weights; the
    // restricted games are degenerate, so other round-off may pick another vertex).
    // Such files predate --keep-restarts: one member per iteration.
    STLGAME_CHECK(config.keep_restarts == 1, "averages logged since --keep-restarts exists");
    const auto options = at::TensorOptions().dtype(scalar_type(config));
    std::vector<policies::LstmStack> ego, opp;
    for (int i = 0; i <= k; ++i) {
      ego.push_back(policy(Role::kEgo, i, options));
      opp.push_back(policy(Role::kOpp, i, options));
    }
    const size_t n = static_cast<size_t>(k) + 1;
    // (runs that old have no stochastic members: population_payoffs plays none)
    STLGAME_CHECK(config.action_noise == 0, "stochastic runs log their averages");
    auto [x, y] = trainers::restricted_nash_weights(
        trainers::population_payoffs(scenario, init, ego, opp, options), n, n);
    return role == Role::kEgo ? x : y;
  }
  if (averaging == trainers::AveragingRule::kRobust) {
    // (robust runs always log them; a hand-edited file may not) pure on the robust member
    // of iteration k - 1, the last of its members
    std::vector<double> weights(population_size(k), 0.0);
    weights.back() = 1.0;
    return weights;
  }
  // uniform and gwfp give both players the same weights
  std::vector<double> weights{1.0};
  for (int j = 0; j < k; ++j) weights = trainers::updated_weights(weights, j, averaging);
  return weights;
}

std::vector<double> RunFolder::mean_average_weights(int first, int last, Role role) const {
  STLGAME_CHECK(0 <= first && first <= last && last <= done(), "iterations within the run");
  if (first == last) return average_weights(last, role);
  const double window = static_cast<double>(last - first + 1);
  std::vector<double> mean(population_size(last), 0.0);
  for (int i = first; i <= last; ++i) {
    const std::vector<double> w = average_weights(i, role);
    STLGAME_CHECK(w.size() <= mean.size(), "populations that only grow");
    for (size_t j = 0; j < w.size(); ++j) mean[j] += w[j] / window;
  }
  return mean;
}

int tail_first_iteration(int k, int window, const std::string& flag) {
  if (window < 1 || window > k + 1) {
    throw UserError(flag + " " + std::to_string(window) + " must be in 1.." +
                    std::to_string(k + 1) + ": the averages of iterations 0.." + std::to_string(k) +
                    " end at iteration " + std::to_string(k));
  }
  return k - window + 1;
}

policies::LstmStack RunFolder::policy(Role role, int index, at::TensorOptions options) const {
  return policies::LstmStack::load(
      trainers::StlFspProblem::policy_path(dir + "/policies", role, static_cast<size_t>(index)),
      options);
}

std::string RefinedFolder::component_path(Role role, size_t c) const {
  return trainers::StlFspProblem::policy_path(dir + "/policies", role, c);
}

PopulationChecksum population_checksum(const std::vector<policies::LstmStack>& ego,
                                       const std::vector<policies::LstmStack>& opp) {
  PopulationChecksum c;
  for (const auto* population : {&ego, &opp}) {
    for (const policies::LstmStack& member : *population) {
      for (const at::Tensor& t : member.parameters()) {
        const at::Tensor d = t.detach().to(at::kDouble);
        c.sum += d.sum().item<double>();
        c.magnitude += d.abs().sum().item<double>();
      }
    }
  }
  return c;
}

bool PopulationChecksum::matches(double recorded) const {
  return std::abs(recorded - sum) <= 1e-6 * (1 + magnitude);
}

RefinedFolder RefinedFolder::open(const RunFolder& run, const std::string& dir,
                                  const std::string& what) {
  const std::string path = dir + "/" + kFile;
  if (!io::path_exists(path)) {
    throw UserError(what + " " + dir + ": no " + kFile + " (not a refine folder)");
  }
  RefinedFolder f;
  f.dir = dir;
  std::optional<double> checksum;
  try {
    const nlohmann::json j = nlohmann::json::parse(io::read_text_file(path));
    f.iteration = j.at("iteration").get<int>();
    f.population = j.at("population").get<size_t>();
    f.components = j.at("components").get<size_t>();
    if (j.contains("population_checksum")) checksum = j["population_checksum"].get<double>();
  } catch (const nlohmann::json::exception& e) {
    throw UserError(path + ": " + e.what());
  }
  if (f.components == 0) throw UserError(path + ": no components");
  if (f.iteration < 0 || f.iteration > run.done()) {
    throw UserError(dir + " refines iteration " + std::to_string(f.iteration) + ", but " + run.dir +
                    " has " + std::to_string(run.done()) + " finished iterations: another run?");
  }
  if (f.population != run.population_size(f.iteration)) {
    throw UserError(dir + " refines populations of " + std::to_string(f.population) +
                    " members, but " + run.dir + " has " +
                    std::to_string(run.population_size(f.iteration)) + " at iteration " +
                    std::to_string(f.iteration) + ": another run?");
  }
  if (checksum) {
    const auto options = at::TensorOptions().dtype(run.br.dtype);
    std::vector<policies::LstmStack> ego, opp;
    for (size_t i = 0; i < f.population; ++i) {
      ego.push_back(run.policy(Role::kEgo, static_cast<int>(i), options));
      opp.push_back(run.policy(Role::kOpp, static_cast<int>(i), options));
    }
    if (!population_checksum(ego, opp).matches(*checksum)) {
      throw UserError(dir + " refines other populations than " + run.dir + "'s of iteration " +
                      std::to_string(f.iteration) +
                      " (their population_checksum differs): another run?");
    }
  }
  return f;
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
  // K or I-J (I <= J) after "key="
  const auto parse_range = [&]() {
    const size_t dash = value.find('-');
    if (dash == std::string::npos) {
      sel.first = sel.last = parse_index(value, text, what);
      return;
    }
    if (dash == 0 || dash + 1 == value.size()) {
      throw UserError(what + " '" + text + "': expected " + key +
                      "=I-J with two non-negative integers");
    }
    sel.first = parse_index(value.substr(0, dash), text, what);
    sel.last = parse_index(value.substr(dash + 1), text, what);
    if (sel.first > sel.last) {
      throw UserError(what + " '" + text + "': I must be <= J in " + key + "=I-J");
    }
  };
  if (key == "avg") {
    sel.kind = RunSelection::Kind::kAverage;
    if (eq != std::string::npos) parse_range();
  } else if (key == "br" && eq != std::string::npos) {
    sel.kind = RunSelection::Kind::kBestResponse;
    sel.first = sel.last = parse_index(value, text, what);
  } else if (key == "brs" && eq != std::string::npos) {
    sel.kind = RunSelection::Kind::kBestResponses;
    if (value.find('-') == std::string::npos) {
      throw UserError(what + " '" + text + "': expected brs=I-J");
    }
    parse_range();
  } else if (key == "weights" && !value.empty()) {
    sel.kind = RunSelection::Kind::kWeights;
    sel.path = value;
  } else if (key == "refined" && !value.empty()) {
    sel.kind = RunSelection::Kind::kRefined;
    sel.path = value;
  } else {
    throw UserError(what + " '" + text +
                    "': expected avg, avg=K, avg=I-J, br=K, brs=I-J, weights=FILE or refined=DIR");
  }
  return sel;
}

bool is_run_selection(const std::string& text) {
  const std::string key = text.substr(0, text.find('='));
  return key == "avg" || key == "br" || key == "brs" || key == "weights" || key == "refined";
}

RunSelection tail_selection(const RunFolder& run, int k, int window, const std::string& flag) {
  if (window == 1) return parse_run_selection(k < 0 ? "avg" : "avg=" + std::to_string(k), flag);
  const int last = run.iteration(k);
  const int first = tail_first_iteration(last, window, flag);  // < last: window >= 2
  return parse_run_selection("avg=" + std::to_string(first) + "-" + std::to_string(last), flag);
}

policies::MixturePolicy select_policy(const RunFolder& run, Role role, const RunSelection& sel,
                                      at::TensorOptions options, const std::string& what) {
  const std::string range = "the run '" + run.dir + "' has " + std::to_string(run.done()) +
                            " finished iterations, so BRs (br=) and averages (avg=) 0.." +
                            std::to_string(run.done());
  auto check = [&](int k, const char* name) {
    if (k < 0 || k > run.done()) {
      throw UserError(what + ": " + name + " " + std::to_string(k) + " is out of range: " + range);
    }
  };
  std::vector<policies::LstmStack> parts;
  std::vector<double> weights;
  switch (sel.kind) {
    case RunSelection::Kind::kAverage: {
      const int first = sel.first < 0 ? run.done() : sel.first;
      const int last = sel.last < 0 ? run.done() : sel.last;
      check(first, "iteration");
      check(last, "iteration");
      weights = run.mean_average_weights(first, last, role);
      for (size_t i = 0; i < weights.size(); ++i) {
        parts.push_back(run.policy(role, static_cast<int>(i), options));
      }
      break;
    }
    case RunSelection::Kind::kBestResponse:
    case RunSelection::Kind::kBestResponses:
      check(sel.first, "BR");
      check(sel.last, "BR");
      for (int i = sel.first; i <= sel.last; ++i) {
        parts.push_back(run.policy(role, run.best_response_slot(i), options));
      }
      weights.assign(parts.size(), 1.0 / static_cast<double>(parts.size()));
      break;
    case RunSelection::Kind::kWeights: {
      const auto [ego, opp] = read_weights_csv(sel.path);
      weights = role == Role::kEgo ? ego : opp;
      const size_t have = run.population_size(run.done());
      if (weights.size() > have) {
        throw UserError(what + ": " + sel.path + " weights " + std::to_string(weights.size()) +
                        " members, but the run '" + run.dir + "' has " + std::to_string(have));
      }
      for (size_t i = 0; i < weights.size(); ++i) {
        parts.push_back(run.policy(role, static_cast<int>(i), options));
      }
      break;
    }
    case RunSelection::Kind::kRefined: {
      const RefinedFolder refined = RefinedFolder::open(run, sel.path, what);
      const auto [ego, opp] = read_weights_csv(refined.weights_path());
      weights = role == Role::kEgo ? ego : opp;
      if (weights.size() != refined.slots()) {
        throw UserError(
            what + ": " + refined.weights_path() + ": " + std::to_string(weights.size()) +
            " slots, but the populations of iteration " + std::to_string(refined.iteration) +
            " and the refined components have " + std::to_string(refined.slots()));
      }
      for (size_t i = 0; i < refined.population; ++i) {
        parts.push_back(run.policy(role, static_cast<int>(i), options));
      }
      for (size_t c = 0; c < refined.components; ++c) {
        policies::LstmStack component =
            policies::LstmStack::load(refined.component_path(role, c), options);
        const policies::LstmStack& member = parts.front();
        if (component.w.sizes() != member.w.sizes() || component.b.sizes() != member.b.sizes() ||
            component.head_w.sizes() != member.head_w.sizes() ||
            component.head_b.sizes() != member.head_b.sizes()) {
          throw UserError(refined.component_path(role, c) + " is not one policy of the shape of " +
                          run.dir + "'s");
        }
        parts.push_back(std::move(component));
      }
      break;
    }
  }
  return trainers::played_mixture(parts, weights);
}

std::string describe(const RunFolder& run, Role role, const RunSelection& sel) {
  std::string s = run.dir + ":" + sel.text + " (" + trainers::to_string(role);
  switch (sel.kind) {
    case RunSelection::Kind::kAverage:
      if (sel.first == sel.last) {
        s += ", the average of iteration " + std::to_string(sel.first < 0 ? run.done() : sel.first);
      } else {
        s += ", the mean of the averages of iterations " + std::to_string(sel.first) + ".." +
             std::to_string(sel.last);
      }
      break;
    case RunSelection::Kind::kBestResponse:
      s += sel.first == 0 ? ", the initial random policy"
                          : ", the BR of iteration " + std::to_string(sel.first - 1);
      break;
    case RunSelection::Kind::kBestResponses:
      s += ", uniform over BRs " + std::to_string(sel.first) + ".." + std::to_string(sel.last);
      break;
    case RunSelection::Kind::kWeights:
      s += ", the mixture of " + sel.path;
      break;
    case RunSelection::Kind::kRefined:
      s += ", the refined profile of " + sel.path;
      break;
  }
  return s + ")";
}

void write_weights_csv(const std::string& path, const std::vector<double>& ego,
                       const std::vector<double>& opp) {
  std::string w = "slot,ego,opp\n";
  char line[96];
  for (size_t i = 0; i < ego.size(); ++i) {
    std::snprintf(line, sizeof line, "%zu,%.17g,%.17g\n", i, ego[i], opp[i]);
    w += line;
  }
  io::write_file_atomic(path, w);
}

std::pair<std::vector<double>, std::vector<double>> read_weights_csv(const std::string& path) {
  std::istringstream in(io::read_text_file(path));
  std::string line;
  const auto where = [&](size_t row) { return path + " line " + std::to_string(row + 1) + ": "; };
  if (!std::getline(in, line) || line != "slot,ego,opp") {
    throw UserError(where(0) + "expected the header 'slot,ego,opp'");
  }
  std::vector<double> ego, opp;
  for (size_t row = 1; std::getline(in, line); ++row) {
    if (line.empty()) continue;
    std::istringstream fields(line);
    std::string slot, e, o, rest;
    if (!std::getline(fields, slot, ',') || !std::getline(fields, e, ',') ||
        !std::getline(fields, o, ',') || std::getline(fields, rest, ',')) {
      throw UserError(where(row) + "expected three fields 'slot,ego,opp'");
    }
    if (slot != std::to_string(ego.size())) {
      throw UserError(where(row) + "expected slot " + std::to_string(ego.size()));
    }
    for (const std::string* f : {&e, &o}) {
      size_t used = 0;
      double w = -1;
      try {
        w = std::stod(*f, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != f->size() || !(w >= 0) || !std::isfinite(w)) {
        throw UserError(where(row) + "'" + *f + "' is not a weight >= 0");
      }
      (f == &e ? ego : opp).push_back(w);
    }
  }
  if (ego.empty()) throw UserError(path + ": no slots");
  for (const auto* w : {&ego, &opp}) {
    const double sum = std::accumulate(w->begin(), w->end(), 0.0);
    if (std::abs(sum - 1.0) > 1e-6) {
      throw UserError(path + ": the " + (w == &ego ? "ego" : "opp") + " weights sum to " +
                      std::to_string(sum) + ", not 1");
    }
  }
  return {ego, opp};
}

Role parse_role(const std::string& text, const std::string& what) {
  if (text == "ego") return Role::kEgo;
  if (text == "opp") return Role::kOpp;
  throw UserError(what + " must be ego or opp, got '" + text + "'");
}

}  // namespace stlgame::apps
