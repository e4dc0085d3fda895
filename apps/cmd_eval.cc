// `stlgame eval`: plays an ego policy against one or more opponents for N episodes and
// reports the hard robustness (mean +- std) and the satisfaction rate P(rho >= 0).
//
//   stlgame eval --scenario S --init i --ego POLICY --opp POLICY [--opp POLICY ...]
//                --episodes 150 [--opp-noise 0.25] [--init-noise 0.05] [--seed s]
//                [--out FILE.json]
//                [--trajectories FILE.csv] [--plot FILE.png]
//
// POLICY is a run folder's selection, DIR:avg, DIR:avg=k, DIR:avg=i-j, DIR:br=k,
// DIR:brs=i-j, DIR:weights=F or DIR:refined=D (apps/run_folder.h), or any TorchScript file
// implementing the policy interface (docs/torchscript.md). Each episode row plays one mixture
// component, drawn by weight at the start. With several --opp, the episodes are split among them:
// episode e plays opponent e mod n. --opp-noise a adds U(-a, a) to every opponent action, then
// clamps it to the action bounds. --init-noise s starts every episode from the pair's initial
// states plus N(0, (s * observation_scale)^2) in each state component. Evaluation runs in
// float64 through trainers::rollout.
#include <ATen/ATen.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "apps/commands.h"
#include "apps/run_folder.h"
#include "policies/actor_wrappers.h"
#include "policies/torchscript_policy.h"
#include "stlgame/error.h"
#include "stlgame/io/files.h"
#include "trainers/rollout.h"

namespace stlgame::apps {
namespace {

using trainers::Role;

// One player's policy as given on the command line: a run's mixture or a policy file.
struct PolicySource {
  std::string text, description;
  std::optional<policies::MixturePolicy> mixture;  // in the evaluation dtype
  std::shared_ptr<const policies::TorchScriptPolicy> file;
  std::optional<int64_t> run_init;  // DIR:... forms: the initial pair the run trained on

  int64_t components() const { return mixture ? mixture->stack.count() : file->num_policies(); }

  at::Tensor sample_rows(int64_t batch, at::Generator& gen) const {
    return file ? file->sample_rows(batch, gen) : mixture->sample_rows(batch, gen);
  }

  std::unique_ptr<policies::Actor> episode(const at::Tensor& rows,
                                           const trainers::ActionSpace& space,
                                           at::TensorOptions options) const {
    if (file) return file->episode(rows, options);
    return std::make_unique<policies::LstmEpisode>(mixture->stack, rows, false, rows.size(0),
                                                   space.low, space.high, space.input);
  }
};

bool same_values(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (std::abs(a[i] - b[i]) > 1e-9 * (1 + std::abs(b[i]))) return false;
  }
  return true;
}

// DIR:SELECTION when the text ends in a selection and DIR is a run folder; a file
// otherwise.
PolicySource load_source(const std::string& text, Role role, const envs::Scenario& scenario,
                         at::TensorOptions options, const std::string& flag) {
  PolicySource src;
  src.text = text;
  const std::string role_name = trainers::to_string(role);
  const size_t colon = text.rfind(':');
  if (colon != std::string::npos && colon > 0) {
    const std::string dir = text.substr(0, colon), tail = text.substr(colon + 1);
    if (is_run_selection(tail)) {
      if (!io::path_exists(dir + "/config.yaml")) {
        throw UserError(flag + " '" + text + "': '" + dir +
                        "' is not a run folder (no config.yaml)");
      }
      const RunFolder run = RunFolder::open(dir);
      run.refuse_stochastic("eval");
      const envs::Scenario& theirs = run.scenario;
      if (theirs.name != scenario.name || theirs.game->state_dim() != scenario.game->state_dim() ||
          theirs.game->action_dim() != scenario.game->action_dim()) {
        throw UserError(flag + " '" + text + "': the run plays scenario '" + theirs.name +
                        "' (state " + std::to_string(theirs.game->state_dim()) + ", action " +
                        std::to_string(theirs.game->action_dim()) + "), not '" + scenario.name +
                        "' (state " + std::to_string(scenario.game->state_dim()) + ", action " +
                        std::to_string(scenario.game->action_dim()) + ")");
      }
      if (!same_values(theirs.action_low, scenario.action_low) ||
          !same_values(theirs.action_high, scenario.action_high) ||
          !same_values(theirs.observation_scale, scenario.observation_scale) ||
          theirs.observation_squash != scenario.observation_squash) {
        throw UserError(flag + " '" + text +
                        "': the run's scenario has other action bounds, observation_scale or "
                        "observation_squash than '" +
                        scenario.name + "'");
      }
      const RunSelection sel = parse_run_selection(tail, flag);
      src.mixture = select_policy(run, role, sel, options, flag);
      src.description = describe(run, role, sel);
      src.run_init = run.init;
      return src;
    }
  }
  src.file = policies::TorchScriptPolicy::load(text);
  src.file->check_compatible(scenario, role_name, flag);
  src.description =
      text + " (TorchScript, " + std::to_string(src.file->num_policies()) + " component" +
      (src.file->num_policies() == 1 ? "" : "s") +
      (src.file->metadata().source.empty() ? "" : ": " + src.file->metadata().source) + ")";
  return src;
}

struct Stats {
  int64_t episodes = 0;
  double mean = 0, std = 0, rate = 0, min = 0, max = 0;
};

Stats stats_of(const std::vector<double>& rho) {
  Stats s;
  s.episodes = static_cast<int64_t>(rho.size());
  if (rho.empty()) return s;
  s.min = s.max = rho[0];
  int64_t satisfied = 0;
  for (double r : rho) {
    s.mean += r;
    s.min = std::min(s.min, r);
    s.max = std::max(s.max, r);
    satisfied += r >= 0 ? 1 : 0;
  }
  s.mean /= static_cast<double>(rho.size());
  for (double r : rho) s.std += (r - s.mean) * (r - s.mean);
  s.std = std::sqrt(s.std / static_cast<double>(rho.size()));  // population std
  s.rate = static_cast<double>(satisfied) / static_cast<double>(rho.size());
  return s;
}

nlohmann::json to_json(const Stats& s) {
  return {{"episodes", s.episodes},      {"rho_mean", s.mean}, {"rho_std", s.std},
          {"satisfaction_rate", s.rate}, {"rho_min", s.min},   {"rho_max", s.max}};
}

struct EvalArgs {
  std::string scenario;
  int64_t init = 0;
  bool init_given = false;  // otherwise the ego's run's initial pair, if it is a run
  std::string ego;
  std::vector<std::string> opp;
  int64_t episodes = 150;
  double opp_noise = 0.0;
  double init_noise = 0.0;
  uint64_t seed = 0;
  std::string out, plot, trajectories;
  int64_t plot_samples = 12;
};

void write_trajectories(const std::string& path, const envs::Scenario& scenario,
                        const trainers::RolloutResult& r, int64_t samples,
                        const std::vector<int64_t>& opponent, const at::Tensor& ego_rows,
                        const at::Tensor& opp_rows) {
  const int64_t n = std::min<int64_t>(samples, r.ego_traj.size(0));
  const auto names = scenario.game->state_names();
  const int64_t m = scenario.game->action_dim();
  std::ostringstream out;
  out.precision(17);
  out << "sample,opponent,ego_component,opp_component,rho,t,player";
  for (const auto& s : names) out << "," << s;
  for (int64_t i = 0; i < m; ++i) out << ",a" << i;
  out << "\n";
  const at::Tensor ego = r.ego_traj.to(at::kDouble).contiguous();
  const at::Tensor opp = r.opp_traj.to(at::kDouble).contiguous();
  const at::Tensor ea = r.ego_actions.to(at::kDouble).contiguous();
  const at::Tensor oa = r.opp_actions.to(at::kDouble).contiguous();
  const at::Tensor rho = r.robustness.rho.to(at::kDouble).contiguous();
  const auto ego_acc = ego.accessor<double, 3>(), opp_acc = opp.accessor<double, 3>();
  const auto ea_acc = ea.accessor<double, 3>(), oa_acc = oa.accessor<double, 3>();
  const auto rho_acc = rho.accessor<double, 1>();
  const at::Tensor er = ego_rows.contiguous(), orows = opp_rows.contiguous();
  const auto er_acc = er.accessor<int64_t, 1>(), or_acc = orows.accessor<int64_t, 1>();
  const int64_t steps = ea.size(1);
  for (int64_t b = 0; b < n; ++b) {
    for (int64_t t = 0; t < ego.size(1); ++t) {
      for (int p = 0; p < 2; ++p) {
        const auto& traj = p == 0 ? ego_acc : opp_acc;
        const auto& act = p == 0 ? ea_acc : oa_acc;
        out << b << "," << opponent[static_cast<size_t>(b)] << "," << er_acc[b] << "," << or_acc[b]
            << "," << rho_acc[b] << "," << t << "," << (p == 0 ? "ego" : "opp");
        for (size_t i = 0; i < names.size(); ++i) out << "," << traj[b][t][static_cast<int64_t>(i)];
        for (int64_t i = 0; i < m; ++i) {
          out << ",";
          if (t < steps) out << act[b][t][i];
        }
        out << "\n";
      }
    }
  }
  io::write_file_atomic(path, out.str());
}

void run_eval(EvalArgs args) {
  if (args.episodes < 1) throw UserError("--episodes must be >= 1");
  if (!(args.opp_noise >= 0) || !std::isfinite(args.opp_noise)) {
    throw UserError("--opp-noise must be >= 0");
  }
  if (!(args.init_noise >= 0) || !std::isfinite(args.init_noise)) {
    throw UserError("--init-noise must be >= 0");
  }
  if (args.plot_samples < 0) throw UserError("--plot-samples must be >= 0");
  if (args.opp.empty()) throw UserError("--opp is required");
  if (args.episodes < static_cast<int64_t>(args.opp.size())) {
    throw UserError("--episodes " + std::to_string(args.episodes) + " is fewer than the " +
                    std::to_string(args.opp.size()) +
                    " opponents: each --opp needs at least one episode");
  }
  if ((!args.plot.empty() || !args.trajectories.empty()) && args.plot_samples == 0) {
    throw UserError("--plot-samples 0 leaves nothing for --plot or --trajectories");
  }
  if (!args.out.empty()) io::check_writable(args.out, "--out");
  if (!args.trajectories.empty()) io::check_writable(args.trajectories, "--trajectories");
  if (!args.plot.empty()) io::check_writable(args.plot, "--plot");
  const envs::Scenario scenario = envs::load_scenario(args.scenario);
  const auto options = at::TensorOptions().dtype(at::kDouble);
  const PolicySource ego = load_source(args.ego, Role::kEgo, scenario, options, "--ego");
  std::vector<PolicySource> opps;
  for (const auto& text : args.opp) {
    opps.push_back(load_source(text, Role::kOpp, scenario, options, "--opp"));
  }
  // Without --init a run's policies play from the initial pair they were trained on; with
  // it, a pair other than that one is allowed (a generalisation test) but said.
  if (!args.init_given && ego.run_init) args.init = *ego.run_init;
  scenario.initial_states(args.init, 1, options);  // range check
  std::vector<const PolicySource*> sources{&ego};
  for (const PolicySource& o : opps) sources.push_back(&o);
  for (const PolicySource* src : sources) {
    if (src->run_init && *src->run_init != args.init) {
      std::fprintf(stderr, "note: %s was trained on initial pair %lld; evaluating on pair %lld\n",
                   src->text.c_str(), static_cast<long long>(*src->run_init),
                   static_cast<long long>(args.init));
    }
  }

  const auto start = std::chrono::steady_clock::now();
  at::NoGradGuard no_grad;
  const int64_t batch = args.episodes;
  const trainers::ActionSpace space = trainers::action_space(scenario, options);
  at::Generator gen = at::detail::createCPUGenerator(args.seed);
  const at::Tensor ego_rows = ego.sample_rows(batch, gen);
  std::unique_ptr<policies::Actor> ego_actor = ego.episode(ego_rows, space, options);

  // Episode e plays opponent e mod n.
  const int64_t n = static_cast<int64_t>(opps.size());
  std::vector<int64_t> opponent(static_cast<size_t>(batch));
  std::vector<std::vector<int64_t>> members(opps.size());
  for (int64_t e = 0; e < batch; ++e) {
    opponent[static_cast<size_t>(e)] = e % n;
    members[static_cast<size_t>(e % n)].push_back(e);
  }
  std::vector<std::unique_ptr<policies::Actor>> opp_actors;
  std::vector<at::Tensor> opp_members;
  at::Tensor opp_rows = at::zeros({batch}, at::kLong);
  for (size_t j = 0; j < opps.size(); ++j) {  // every opponent has an episode (checked above)
    const at::Tensor idx = at::tensor(at::ArrayRef<int64_t>(members[j]), at::kLong);
    const at::Tensor rows = opps[j].sample_rows(idx.size(0), gen);
    opp_rows.index_copy_(0, idx, rows);
    opp_actors.push_back(opps[j].episode(rows, space, options));
    opp_members.push_back(idx);
  }
  auto split = std::make_unique<policies::SplitActor>(std::move(opp_actors), opp_members, batch);
  policies::NoisyActor opp_actor(std::move(split), args.opp_noise, space.low, space.high,
                                 at::detail::createCPUGenerator(args.seed + 1));
  envs::InitialStates initial = scenario.initial_states(args.init, batch, options);
  if (args.init_noise > 0) {
    at::Generator init_gen = at::detail::createCPUGenerator(args.seed + 2);
    initial = trainers::perturbed(scenario, initial, args.init_noise, init_gen);
  }
  const trainers::RolloutResult r =
      trainers::rollout(scenario, initial, *ego_actor, opp_actor, {stl::Semantics::kHard, 1.0});
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  const at::Tensor rho_t = r.robustness.rho.to(at::kDouble).contiguous();
  const std::vector<double> rho(rho_t.data_ptr<double>(), rho_t.data_ptr<double>() + batch);
  const Stats all = stats_of(rho);
  nlohmann::json j;
  j["scenario"] = args.scenario;
  j["scenario_name"] = scenario.name;
  j["init"] = args.init;
  j["seed"] = args.seed;
  j["opp_noise"] = args.opp_noise;
  j["init_noise"] = args.init_noise;
  j["ego"] = {{"policy", ego.text}, {"description", ego.description}};
  j["opp"] = nlohmann::json::array();
  std::printf("ego: %s\n", ego.description.c_str());
  for (size_t k = 0; k < opps.size(); ++k) {
    std::vector<double> part;
    for (int64_t e : members[k]) part.push_back(rho[static_cast<size_t>(e)]);
    const Stats s = stats_of(part);
    nlohmann::json o = to_json(s);
    o["policy"] = opps[k].text;
    o["description"] = opps[k].description;
    j["opp"].push_back(o);
    std::printf("opp %zu: %s: rho %.4f +- %.4f, P(rho >= 0) %.1f%% (%lld episodes)\n", k,
                opps[k].description.c_str(), s.mean, s.std, 100 * s.rate,
                static_cast<long long>(s.episodes));
  }
  j.update(to_json(all));
  j["wall_seconds"] = seconds;
  char noise_text[96] = "no opponent noise";
  if (args.opp_noise > 0) {
    std::snprintf(noise_text, sizeof noise_text, "opponent noise U(-%g, %g)", args.opp_noise,
                  args.opp_noise);
  }
  std::string noise = noise_text;
  if (args.init_noise > 0) {
    std::snprintf(noise_text, sizeof noise_text, ", initial-state noise %g x observation_scale",
                  args.init_noise);
    noise += noise_text;
  }
  std::printf(
      "all: rho %.4f +- %.4f, satisfaction rate P(rho >= 0) %.1f%%, %lld episodes, %s, seed "
      "%llu\n",
      all.mean, all.std, 100 * all.rate, static_cast<long long>(all.episodes), noise.c_str(),
      static_cast<unsigned long long>(args.seed));
  if (!args.out.empty()) {
    io::write_file_atomic(args.out, j.dump(1) + "\n");
    std::printf("written: %s\n", args.out.c_str());
  }
  std::string traj = args.trajectories;
  if (traj.empty() && !args.plot.empty()) {
    const size_t dot = args.plot.rfind('.');
    traj = (dot == std::string::npos ? args.plot : args.plot.substr(0, dot)) + ".csv";
  }
  if (!traj.empty()) {
    write_trajectories(traj, scenario, r, args.plot_samples, opponent, ego_rows, opp_rows);
    std::printf("written: %s\n", traj.c_str());
  }
  if (!args.plot.empty()) {
    const std::string script = std::string(STLGAME_SOURCE_DIR) + "/scripts/plot_eval.py";
    char title[160];
    char init_text[48] = "";
    if (args.init_noise > 0) {
      std::snprintf(init_text, sizeof init_text, ", init noise %g", args.init_noise);
    }
    std::snprintf(title, sizeof title, "mean rho %.3f, P(rho>=0) %.0f%%, noise %g%s", all.mean,
                  100 * all.rate, args.opp_noise, init_text);
    const std::string cmd = "/usr/bin/python3 '" + script + "' --scenario '" + args.scenario +
                            "' --out '" + args.plot + "' '" + traj + "' --title '" + title +
                            "' >/dev/null 2>&1";
    if (std::system(cmd.c_str()) != 0) {
      std::cerr << "warning: plotting failed (" << script << "); " << traj << " is complete\n";
    } else {
      std::printf("plot: %s\n", args.plot.c_str());
    }
  }
}

}  // namespace

void register_eval_command(CLI::App& app) {
  auto args = std::make_shared<EvalArgs>();
  CLI::App* cmd = app.add_subcommand(
      "eval", "play an ego policy against opponents: robustness and satisfaction rate");
  cmd->add_option("--scenario", args->scenario, "scenario file, e.g. configs/vehicles.yaml")
      ->required();
  CLI::Option* init = cmd->add_option(
      "--init", args->init,
      "initial-condition pair (0-based; default: the pair the --ego run trained on, else 0)");
  cmd->add_option("--ego", args->ego,
                  "DIR:avg | DIR:avg=K | DIR:avg=I-J (the mean of those averages) | DIR:br=K | "
                  "DIR:brs=I-J | DIR:weights=FILE.csv (meta-game "
                  "--weights-out) | DIR:refined=R (a stlgame refine folder of the run) | a "
                  "TorchScript policy file")
      ->required();
  cmd->add_option("--opp", args->opp,
                  "the same forms; repeat for several opponents (episode e plays opponent "
                  "e mod n)")
      ->required();
  cmd->add_option("--episodes", args->episodes, "episodes (batch rows)")->capture_default_str();
  cmd->add_option("--opp-noise", args->opp_noise,
                  "U(-a, a) added to the opponent's actions, then clamped to the bounds")
      ->capture_default_str();
  cmd->add_option("--init-noise", args->init_noise,
                  "start every episode from the pair's initial states plus Gaussian noise of "
                  "this std times observation_scale, per state component (both players)")
      ->capture_default_str();
  cmd->add_option("--seed", args->seed, "seed of the component draws and the noise")
      ->capture_default_str();
  cmd->add_option("--out", args->out, "JSON result file");
  cmd->add_option("--trajectories", args->trajectories,
                  "CSV of the first --plot-samples episodes: states and actions per step");
  cmd->add_option("--plot", args->plot,
                  "PNG of sampled trajectories over the regions (writes the CSV beside it "
                  "unless --trajectories is given)");
  cmd->add_option("--plot-samples", args->plot_samples, "episodes in the CSV and the plot")
      ->capture_default_str();
  cmd->callback([args, init]() {
    args->init_given = init->count() > 0;
    run_eval(*args);
  });
}

}  // namespace stlgame::apps
