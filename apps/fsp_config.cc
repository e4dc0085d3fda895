#include "apps/fsp_config.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "stlgame/error.h"
#include "stlgame/io/yaml_config.h"
#include "stlgame/stl/semantics.h"
#include "trainers/fictitious_play.h"

namespace stlgame::apps {
namespace {

void read_field(io::YamlMap& m, const char* key, std::string& v) { v = m.string(key, v); }
void read_field(io::YamlMap& m, const char* key, double& v) { v = m.number(key, v); }
void read_field(io::YamlMap& m, const char* key, bool& v) { v = m.boolean(key, v); }
void read_field(io::YamlMap& m, const char* key, int& v) {
  v = static_cast<int>(m.integer(key, v));
}
void read_field(io::YamlMap& m, const char* key, int64_t& v) { v = m.integer(key, v); }
// A number or a list of numbers.
void read_field(io::YamlMap& m, const char* key, std::vector<double>& v) {
  if (!m.has(key)) return;
  v = m.node(key).IsScalar() ? std::vector<double>{m.number(key)} : m.numbers(key);
}

// YAML text of a field: a list of one as its number, so files written before lists
// read back and compare the same.
template <typename T>
void emit(YAML::Emitter& e, const T& value) {
  e << value;
}
void emit(YAML::Emitter& e, const std::vector<double>& value) {
  if (value.size() == 1) {
    e << value[0];
  } else {
    e << YAML::Flow << value;
  }
}
void read_field(io::YamlMap& m, const char* key, uint64_t& v) {
  const int64_t read = m.integer(key, static_cast<int64_t>(v));
  if (read < 0) throw UserError("'" + m.key_path(key) + "' must be >= 0");
  v = static_cast<uint64_t>(read);
}

// The one list of fields: to_yaml() and from_yaml() both walk it, so the file written
// and the file read can never drift apart. Self is FspConfig or const FspConfig.
template <typename Self, typename Visitor>
void visit(Self& c, Visitor&& v) {
  v("scenario", c.scenario);
  v("init", c.init);
  v("iterations", c.iterations);
  v("br", c.br);
  v("seed", c.seed);
  v("averaging", c.averaging);
  v("epochs", c.epochs);
  v("lr", c.lr);
  v("restarts", c.restarts);
  v("warm_start", c.warm_start);
  v("warm_start_from", c.warm_start_from);
  v("warm_start_members", c.warm_start_members);
  v("keep_restarts", c.keep_restarts);
  v("nash_equilibria", c.nash_equilibria);
  v("nash_step", c.nash_step);
  v("nash_entropy_gap", c.nash_entropy_gap);
  v("train_semantics", c.train_semantics);
  v("temperature", c.temperature);
  v("opponent_samples", c.opponent_samples);
  v("init_noise", c.init_noise);
  v("action_noise", c.action_noise);
  v("noise_samples", c.noise_samples);
  v("robust_temperature", c.robust_temperature);
  v("select_every", c.select_every);
  v("hidden", c.hidden);
  v("dtype", c.dtype);
  v("parallel_brs", c.parallel_brs);
  v("plot_samples", c.plot_samples);
  v("ppo_episodes", c.ppo_episodes);
  v("ppo_episodes_per_update", c.ppo_episodes_per_update);
  v("ppo_update_epochs", c.ppo_update_epochs);
  v("ppo_minibatches", c.ppo_minibatches);
  v("ppo_lr", c.ppo_lr);
  v("ppo_anneal_lr", c.ppo_anneal_lr);
  v("ppo_gamma", c.ppo_gamma);
  v("ppo_gae_lambda", c.ppo_gae_lambda);
  v("ppo_clip", c.ppo_clip);
  v("ppo_ent_coef", c.ppo_ent_coef);
  v("ppo_vf_coef", c.ppo_vf_coef);
  v("ppo_max_grad_norm", c.ppo_max_grad_norm);
  v("ppo_target_kl", c.ppo_target_kl);
  v("ppo_init_log_std", c.ppo_init_log_std);
}

}  // namespace

std::string FspConfig::to_yaml() const {
  YAML::Emitter e;
  e << YAML::BeginMap;
  visit(*this, [&e](const char* key, const auto& value) {
    e << YAML::Key << key << YAML::Value;
    emit(e, value);
  });
  e << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

std::map<std::string, std::string> FspConfig::fields() const {
  std::map<std::string, std::string> out;
  visit(*this, [&out](const char* key, const auto& value) {
    YAML::Emitter e;
    emit(e, value);
    out[key] = e.c_str();
  });
  return out;
}

FspConfig FspConfig::from_yaml(const std::string& text, const std::string& source) {
  return io::naming_source(source, [&] {
    io::YamlMap m(io::parse_yaml(text, source), "");
    FspConfig c;
    visit(c, [&m](const char* key, auto& value) { read_field(m, key, value); });
    m.finish();
    return c;
  });
}

void FspConfig::validate() const {
  if (iterations < 1) throw UserError("--iterations must be >= 1");
  if (br != "grad" && br != "ppo") {
    throw UserError("--br must be grad or ppo, got '" + br + "'");
  }
  trainers::parse_averaging_rule(averaging);
  if (epochs < 1) throw UserError("--epochs must be >= 1");
  if (!(lr > 0) || !std::isfinite(lr)) throw UserError("--lr must be > 0");
  if (restarts < 1) throw UserError("--restarts must be >= 1");
  if (warm_start_from != "previous" && warm_start_from != "best") {
    throw UserError("--warm-start-from must be previous or best, got '" + warm_start_from + "'");
  }
  if (warm_start_from == "best" && !warm_start) {
    throw UserError("--warm-start-from best needs --warm-start");
  }
  if (warm_start_members < 1 || warm_start_members > restarts) {
    throw UserError("--warm-start-members must be in [1, --restarts] (" + std::to_string(restarts) +
                    "), got " + std::to_string(warm_start_members));
  }
  if (warm_start_members > 1 && warm_start_from != "best") {
    throw UserError("--warm-start-members " + std::to_string(warm_start_members) +
                    " needs --warm-start --warm-start-from best: there is one previous BR");
  }
  if (keep_restarts < 1 || keep_restarts > restarts) {
    throw UserError("--keep-restarts must be in [1, --restarts] (" + std::to_string(restarts) +
                    "), got " + std::to_string(keep_restarts));
  }
  if (keep_restarts > 1 && averaging != "nash" && averaging != "robust") {
    throw UserError("--keep-restarts " + std::to_string(keep_restarts) +
                    " needs --averaging nash or robust: the '" + averaging +
                    "' rule weights one BR per iteration");
  }
  if (!(robust_temperature > 0) || !std::isfinite(robust_temperature)) {
    throw UserError("--robust-temperature must be > 0 and finite");
  }
  if (averaging == "robust") {
    // The worst case is taken over every member, exactly, from the pair's own states.
    if (br != "grad") {
      throw UserError(
          "--averaging robust needs --br grad: its robust members train for a "
          "worst case by gradient");
    }
    if (opponent_samples > 0 || init_noise > 0 || action_noise > 0) {
      throw UserError(
          "--averaging robust excludes --opponent-samples, --init-noise and "
          "--action-noise: its robust members face every member of the other's "
          "population, deterministically, from the pair's own states");
    }
  }
  if (nash_equilibria < 1) throw UserError("--nash-equilibria must be >= 1");
  if (nash_equilibria > 1 && averaging != "nash") {
    throw UserError("--nash-equilibria " + std::to_string(nash_equilibria) +
                    " needs --averaging nash: the '" + averaging + "' rule solves no game");
  }
  if (!(nash_step > 0 && nash_step <= 1)) throw UserError("--nash-step must be in (0, 1]");
  if (nash_step != 1.0 && averaging != "nash") {
    throw UserError("--nash-step below 1 needs --averaging nash: the '" + averaging +
                    "' rule solves no game");
  }
  check_entropy_gap(nash_entropy_gap, "--nash-entropy-gap");
  if (nash_entropy_gap > 0 && averaging != "nash") {
    throw UserError("--nash-entropy-gap needs --averaging nash: the '" + averaging +
                    "' rule solves no game");
  }
  if (nash_entropy_gap > 0 && nash_equilibria > 1) {
    throw UserError("--nash-entropy-gap and --nash-equilibria " + std::to_string(nash_equilibria) +
                    " exclude each other: the entropy-regularized equilibrium is unique");
  }
  if (keep_restarts > 1 && br != "grad") {
    throw UserError("--keep-restarts applies to --br grad only: a PPO BR has one policy");
  }
  stl::parse_semantics(train_semantics);
  check_temperatures(temperature);
  if (temperature.size() > 1 && train_semantics != "lse") {
    throw UserError("--temperature with several values needs --train-semantics lse");
  }
  if (opponent_samples < 0) throw UserError("--opponent-samples must be >= 0");
  if (!(init_noise >= 0) || !std::isfinite(init_noise)) {
    throw UserError("--init-noise must be >= 0 and finite");
  }
  if (!(action_noise >= 0) || !std::isfinite(action_noise)) {
    throw UserError("--action-noise must be >= 0 and finite");
  }
  if (noise_samples < 1) throw UserError("--noise-samples must be >= 1");
  if (action_noise > 0 && br != "grad") {
    throw UserError(
        "--action-noise applies to --br grad only: PPO's best responses are the means of "
        "its Gaussian policies");
  }
  if (select_every < 1) throw UserError("--select-every must be >= 1");
  if (hidden < 1) throw UserError("--hidden must be >= 1");
  if (dtype != "float32" && dtype != "float64") {
    throw UserError("--dtype must be float32 or float64, got '" + dtype + "'");
  }
  if (plot_samples < 0) throw UserError("--plot-samples must be >= 0");
  auto positive = [](double x) { return x > 0 && std::isfinite(x); };
  auto unit = [](double x) { return x >= 0 && x <= 1; };
  auto non_negative = [](double x) { return x >= 0 && std::isfinite(x); };
  if (ppo_episodes < 0) throw UserError("--ppo-episodes must be >= 0");
  if (ppo_episodes_per_update < 1) throw UserError("--ppo-episodes-per-update must be >= 1");
  if (ppo_update_epochs < 1) throw UserError("--ppo-update-epochs must be >= 1");
  if (ppo_minibatches < 1 || ppo_minibatches > ppo_episodes_per_update ||
      ppo_episodes_per_update % ppo_minibatches != 0) {
    throw UserError("--ppo-minibatches must be in [1, --ppo-episodes-per-update] and divide it");
  }
  if (br == "ppo" && warm_start) {
    throw UserError(
        "--warm-start applies to --br grad only: PPO best responses start from a fresh "
        "orthogonal init (docs/ppo.md)");
  }
  if (!positive(ppo_lr)) throw UserError("--ppo-lr must be > 0");
  if (!unit(ppo_gamma)) throw UserError("--ppo-gamma must be in [0, 1]");
  if (!unit(ppo_gae_lambda)) throw UserError("--ppo-gae-lambda must be in [0, 1]");
  if (!positive(ppo_clip)) throw UserError("--ppo-clip must be > 0");
  if (!non_negative(ppo_ent_coef)) throw UserError("--ppo-ent-coef must be >= 0");
  if (!non_negative(ppo_vf_coef)) throw UserError("--ppo-vf-coef must be >= 0");
  if (!positive(ppo_max_grad_norm)) throw UserError("--ppo-max-grad-norm must be > 0");
  if (!non_negative(ppo_target_kl)) throw UserError("--ppo-target-kl must be >= 0");
  if (!std::isfinite(ppo_init_log_std)) throw UserError("--ppo-init-log-std must be finite");
}

void check_temperatures(const std::vector<double>& temperatures) {
  if (temperatures.empty()) throw UserError("--temperature needs at least one value");
  for (const double k : temperatures) {
    if (!(k > 0) || !std::isfinite(k)) throw UserError("--temperature must be > 0");
  }
}

void check_entropy_gap(double gap, const std::string& flag) {
  if ((gap == 0 || gap >= trainers::kMinEntropyGap) && std::isfinite(gap)) return;
  char least[32];
  std::snprintf(least, sizeof least, "%g", trainers::kMinEntropyGap);
  throw UserError(flag + " must be 0 (the LP's equilibrium) or at least " + least +
                  " (smaller gaps take too many updates to solve)");
}

std::string flag_name(const std::string& key) {
  std::string flag = "--" + key;
  std::replace(flag.begin(), flag.end(), '_', '-');
  return flag;
}

void FspConfig::check_given_flags_apply(const std::vector<std::string>& given) const {
  const auto flag = flag_name;
  // What each trainer reads is gradient_options() and ppo_options() (apps/run_folder.cc);
  // these lists follow them. --warm-start with --br ppo is validate()'s: it also guards a
  // hand-edited config.yaml.
  for (const std::string& key : given) {
    const bool ppo_key = key.rfind("ppo_", 0) == 0;
    const bool grad_key = key == "lr" || key == "train_semantics" || key == "temperature" ||
                          key == "warm_start_from" || key == "warm_start_members" ||
                          key == "keep_restarts" || key == "init_noise" || key == "select_every" ||
                          key == "noise_samples";
    const bool budget_key = key == "epochs" || key == "restarts" || key == "opponent_samples";
    if (key == "select_every" && opponent_samples == 0 && init_noise == 0 && action_noise == 0) {
      throw UserError(
          "--select-every applies with --opponent-samples, --init-noise or --action-noise only: "
          "with the exact expectation every epoch is judged");
    }
    if (key == "noise_samples" && action_noise == 0) {
      throw UserError("--noise-samples applies with --action-noise only");
    }
    if (key == "robust_temperature" && averaging != "robust") {
      throw UserError("--robust-temperature applies with --averaging robust only");
    }
    if (br == "grad" && ppo_key) {
      throw UserError(flag(key) + " applies to --br ppo only; this run uses --br grad");
    }
    if (br == "ppo" && grad_key) {
      throw UserError(flag(key) + " applies to --br grad only; PPO reads the --ppo-* settings" +
                      (key == "lr" ? std::string(" (--ppo-lr)") : std::string()));
    }
    if (br == "ppo" && budget_key && ppo_episodes > 0) {
      throw UserError(flag(key) +
                      " sets the PPO budget only when --ppo-episodes is 0; "
                      "--ppo-episodes " +
                      std::to_string(ppo_episodes) + " fixes it");
    }
  }
}

}  // namespace stlgame::apps
