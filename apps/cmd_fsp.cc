// `stlgame fsp`: fictitious self-play on a scenario, writing a self-contained run folder.
//
//   RUN/config.yaml        the resolved options (every setting, including defaults)
//   RUN/scenario.yaml      the scenario as read
//   RUN/policies/*.pt      every policy: ego_000 / opp_000 initial, then per iteration the BR
//                          (and with --keep-restarts N its N-1 runners-up, the slots after it;
//                          under --averaging robust the robust member last)
//   RUN/state.json         mixture weights and the per-iteration log (what --resume reads)
//   RUN/exploitability.csv one row per iteration
//   RUN/summary.json       final numbers, and the best iterate of the last 10 logged
//   RUN/trajectories.csv   sampled trajectories of the current average profile (the
//                          components are population indices: policies/ROLE_NNN.pt)
//   RUN/training/ROLE_NNN.csv  the training log of each BR (per epoch, or per PPO update) and
//                          robust member
//   RUN/exploit_K.json     `stlgame exploit` results (its default --out)
//   RUN/meta_game_K.csv    `stlgame meta-game`: the restricted game of iteration K
//   RUN/sessions.csv       per session that ran iterations: its first iteration, git
//                          describe of the binary, libtorch, thread count
//   RUN/exploitability.png, RUN/trajectories.png
// Every file but the PNGs is written atomically (temp file + rename), so a kill at any
// moment leaves each file complete or absent, and --resume continues from the last
// finished iteration. The PNGs are redrawn from the CSVs at the end of a session.
#include <ATen/ATen.h>
#include <torch/version.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <utility>

#include "apps/commands.h"
#include "apps/fsp_config.h"
#include "apps/progress.h"
#include "apps/run_folder.h"
#include "envs/scenario.h"
#include "stlgame/error.h"
#include "stlgame/io/csv.h"
#include "stlgame/io/files.h"
#include "stlgame/threads.h"
#include "trainers/best_response.h"
#include "trainers/matrix_game.h"
#include "trainers/rollout.h"
#include "trainers/stl_fsp.h"

namespace stlgame::apps {
namespace {

using trainers::Role;

struct FspArgs {
  FspConfig config;
  std::string out;
  std::string resume;
  bool plots = true;
  bool iterations_given = false;   // on --resume, only an explicit --iterations extends a run
  std::vector<std::string> given;  // the config keys set on the command line
};

// With --resume the run's config.yaml decides every setting; a flag given again must
// agree with it (a changed one would be ignored, or make the run's folder lie about how it
// was made). --iterations is the exception: it extends the run.
void check_resume_flags(const FspArgs& args, const FspConfig& saved, const std::string& dir) {
  if (!args.out.empty()) throw UserError("give --out for a new run or --resume, not both");
  const auto want = saved.fields();
  const auto got = args.config.fields();
  for (const std::string& key : args.given) {
    if (key == "iterations") continue;
    if (got.at(key) != want.at(key)) {
      throw UserError(flag_name(key) + " " + got.at(key) + " differs from the run's " +
                      want.at(key) + " (" + dir +
                      "/config.yaml): a resumed run keeps its settings; start a " +
                      "new run with --out to change them");
    }
  }
}

void write_exploitability_csv(const std::string& dir, const trainers::FspState& state) {
  std::ostringstream out;
  out << "iteration,exploitability,gain_ego,gain_opp,br_ego_value,br_opp_value,average_value,"
         "wall_seconds,simulated_steps,cumulative_simulated_steps\n";
  int64_t total = 0;
  char line[512];
  for (const auto& s : state.history) {
    total += s.simulated_steps;
    std::snprintf(line, sizeof line, "%d,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.3f,%lld,%lld\n",
                  s.iteration, s.exploitability, s.gain_ego, s.gain_opp, s.br_ego_value,
                  s.br_opp_value, s.average_value, s.wall_seconds,
                  static_cast<long long>(s.simulated_steps), static_cast<long long>(total));
    out << line;
  }
  io::write_file_atomic(dir + "/exploitability.csv", out.str());
}

// Sampled trajectories of the average profile: pairs drawn by weight, rolled out once.
void write_trajectories(const std::string& dir, const envs::Scenario& scenario,
                        const trainers::StlFspProblem& problem, const trainers::FspState& state,
                        const FspConfig& config, at::TensorOptions options) {
  if (config.plot_samples == 0) return;
  at::NoGradGuard no_grad;
  at::Generator gen = at::detail::createCPUGenerator(config.seed + 7);
  const auto ego = problem.mixture(Role::kEgo, state.ego_weights);
  const auto opp = problem.mixture(Role::kOpp, state.opp_weights);
  const int64_t n = config.plot_samples;
  const at::Tensor ego_rows = ego.sample_rows(n, gen);
  const at::Tensor opp_rows = opp.sample_rows(n, gen);
  const auto ego_stack = ego.stack.to(options), opp_stack = opp.stack.to(options);
  trainers::PlayerBatch ego_batch{&ego_stack, ego_rows}, opp_batch{&opp_stack, opp_rows};
  if (config.action_noise > 0) {  // stochastic components: each sample draws its own noise
    ego_batch.noise =
        (trainers::draw_action_noise(scenario, n, gen) * config.action_noise).to(options);
    opp_batch.noise =
        (trainers::draw_action_noise(scenario, n, gen) * config.action_noise).to(options);
  }
  const trainers::RolloutResult r = trainers::rollout(
      scenario, config.init, n, ego_batch, opp_batch, {stl::Semantics::kHard, 1.0}, options);
  const auto pos = scenario.game->position_indices();
  std::ostringstream out;
  out << "sample,ego_component,opp_component,rho,t,player";
  const char* axes[] = {"x", "y", "z"};
  for (size_t i = 0; i < pos.size(); ++i) out << "," << axes[i];
  out << "\n";
  // One copy to host; the loops below read plain accessors, not a tensor op per value.
  const at::Tensor ego_traj = r.ego_traj.to(at::kDouble).contiguous();
  const at::Tensor opp_traj = r.opp_traj.to(at::kDouble).contiguous();
  const at::Tensor rho = r.robustness.rho.to(at::kDouble).contiguous();
  const auto ego_acc = ego_traj.accessor<double, 3>(), opp_acc = opp_traj.accessor<double, 3>();
  const auto rho_acc = rho.accessor<double, 1>();
  const auto ego_comp = ego_rows.accessor<int64_t, 1>(), opp_comp = opp_rows.accessor<int64_t, 1>();
  // The mixtures hold only the components of non-zero weight; the CSV names the population
  // index (policies/ROLE_NNN.pt) of the component a sample played.
  const std::vector<int64_t> ego_index = trainers::played_members(state.ego_weights);
  const std::vector<int64_t> opp_index = trainers::played_members(state.opp_weights);
  for (int64_t b = 0; b < n; ++b) {
    for (int64_t t = 0; t < scenario.horizon; ++t) {
      for (int p = 0; p < 2; ++p) {
        const auto& traj = p == 0 ? ego_acc : opp_acc;
        out << b << "," << ego_index[static_cast<size_t>(ego_comp[b])] << ","
            << opp_index[static_cast<size_t>(opp_comp[b])] << "," << rho_acc[b] << "," << t << ","
            << (p == 0 ? "ego" : "opp");
        for (int64_t i : pos) out << "," << traj[b][t][i];
        out << "\n";
      }
    }
  }
  io::write_file_atomic(dir + "/trajectories.csv", out.str());
}

// The candidate to deploy (docs/fsp.md, "The run's best iterate"): the best logged of the
// last kDeployWindow iterations (all of them in a shorter run). Needs a logged iteration.
BestIterate deploy_iterate(const std::string& dir, const trainers::FspState& state) {
  const int window = std::min(kDeployWindow, static_cast<int>(state.history.size()));
  return best_logged_iterate(state.history, -1, window, "summary", dir);
}

void write_summary(const std::string& dir, const FspConfig& config, const trainers::FspState& state,
                   double seconds) {
  nlohmann::json j;
  j["scenario"] = config.scenario;
  j["init"] = config.init;
  j["br"] = config.br;
  j["seed"] = config.seed;
  j["iterations_done"] = state.history.size();
  j["iterations"] = config.iterations;
  j["wall_seconds_this_session"] = seconds;
  if (!state.history.empty()) {
    j["final"] = summary_json(state.history.back());
    int64_t total = 0;
    double wall = 0;
    for (const auto& s : state.history) total += s.simulated_steps, wall += s.wall_seconds;
    j["total_simulated_steps"] = total;
    j["total_wall_seconds"] = wall;
    const BestIterate best = deploy_iterate(dir, state);
    j["best_logged_iterate"] = {{"iteration", best.iteration},
                                {"logged_exploitability", best.logged},
                                {"first", best.first},
                                {"last", best.last},
                                {"best_of", best.window()}};
  }
  j["ego_weights"] = state.ego_weights;
  j["opp_weights"] = state.opp_weights;
  io::write_file_atomic(dir + "/summary.json", j.dump(1) + "\n");
}

// RUN/sessions.csv: one row per session that ran iterations, written before its first
// iteration: the iteration it started at, the binary (git describe), libtorch and the
// thread count, which is what else decides the numbers. The thread count changes the
// floating-point reduction order, so a resumed run matches an unbroken one only with the
// thread count it ran with (docs/fsp.md): a resume with another one is warned about.
void record_session(const std::string& dir, int first_iteration) {
  const std::string path = dir + "/sessions.csv";
  std::string text = io::path_exists(path) ? io::read_text_file(path)
                                           : std::string("first_iteration,git,libtorch,threads\n");
  const size_t last = text.find_last_of('\n', text.size() - 2);
  const std::string row = last == std::string::npos ? "" : text.substr(last + 1);
  const size_t comma = row.find_last_of(',');
  if (first_iteration > 0 && comma != std::string::npos) {
    const int threads = std::atoi(row.c_str() + comma + 1);
    if (threads > 0 && threads != compute_threads()) {
      std::fprintf(stderr,
                   "[fsp] warning: the run's last session used %d threads, this one %d; the "
                   "curve may differ in the last digits from an unbroken run (--threads %d)\n",
                   threads, compute_threads(), threads);
    }
  }
  text += std::to_string(first_iteration) + "," + build_git_describe() + "," +
          std::to_string(TORCH_VERSION_MAJOR) + "." + std::to_string(TORCH_VERSION_MINOR) + "." +
          std::to_string(TORCH_VERSION_PATCH) + "," + std::to_string(compute_threads()) + "\n";
  io::write_file_atomic(path, text);
}

void make_plots(const std::string& dir) {
  const std::string script = std::string(STLGAME_SOURCE_DIR) + "/scripts/plot_run.py";
  const std::string cmd = "/usr/bin/python3 '" + script + "' '" + dir + "' >/dev/null 2>&1";
  if (std::system(cmd.c_str()) != 0) {
    std::cerr << "warning: plotting failed (" << script << "); the CSV files are complete\n";
  }
}

// RUN/training/<role>_<k>.csv: the training log of the BR added at population slot k
// (per epoch for grad, per update for PPO): the best value so far and any diagnostics,
// beside the BR's whole training cost (the same on every row).
void write_training_log(const std::string& dir, const trainers::BestResponse& br, Role role,
                        size_t index) {
  std::ostringstream out;
  out << "step,best_value,br_total_simulated_steps";
  for (const auto& [name, values] : br.diagnostics) out << "," << name;
  out << "\n";
  char cell[64];
  for (size_t i = 0; i < br.curve.size(); ++i) {
    std::snprintf(cell, sizeof cell, "%zu,%.9g,%lld", i, br.curve[i],
                  static_cast<long long>(br.simulated_steps));
    out << cell;
    for (const auto& [name, values] : br.diagnostics) {
      std::snprintf(cell, sizeof cell, ",%.9g", i < values.size() ? values[i] : NAN);
      out << cell;
    }
    out << "\n";
  }
  const std::string path = trainers::StlFspProblem::policy_path(dir + "/training", role, index);
  io::write_file_atomic(path.substr(0, path.size() - 3) + ".csv", out.str());
}

void run_fsp(FspArgs args) {
  const bool resuming = !args.resume.empty();
  std::string dir = resuming ? args.resume : args.out;
  if (dir.empty()) throw UserError("give --out DIR for a new run or --resume DIR");
  FspConfig config = args.config;
  if (resuming) {
    if (!io::path_exists(dir + "/config.yaml")) {
      throw UserError("'" + dir + "' is not a run folder (no config.yaml)");
    }
    const int requested_iterations = args.config.iterations;  // --iterations, if given
    config = FspConfig::from_yaml(io::read_text_file(dir + "/config.yaml"), dir + "/config.yaml");
    check_resume_flags(args, config, dir);
    if (args.iterations_given && requested_iterations < config.iterations) {
      throw UserError("--iterations " + std::to_string(requested_iterations) +
                      " is below the run's " + std::to_string(config.iterations) + " (" + dir +
                      "/config.yaml): --iterations with --resume only extends a run");
    }
    if (args.iterations_given) config.iterations = requested_iterations;
  } else {
    config.check_given_flags_apply(args.given);
  }
  config.validate();
  const envs::Scenario scenario =
      resuming ? envs::load_scenario(dir + "/scenario.yaml") : envs::load_scenario(config.scenario);
  const auto dtype = scalar_type(config);
  scenario.initial_states(config.init, 1, at::TensorOptions().dtype(dtype));  // range check
  if (!resuming && io::path_exists(dir + "/config.yaml")) {
    throw UserError("'" + dir + "' already holds a run; use --resume " + dir + " or a new --out");
  }

  io::make_dirs(dir);
  io::make_dirs(dir + "/policies");
  io::make_dirs(dir + "/training");
  trainers::FspState state;
  // A run killed before its first state.json has done no iteration yet.
  if (resuming && io::path_exists(dir + "/state.json"))
    state = read_state(dir, members_per_iteration(config));

  if (!resuming) io::write_file_atomic(dir + "/scenario.yaml", scenario.source_text);
  write_state(dir, state);
  // The log follows state.json, the commit point: a kill between the two in the last
  // iteration leaves nothing to run that would rewrite it.
  write_exploitability_csv(dir, state);
  // config.yaml last: its presence marks a folder that --resume can continue.
  io::write_file_atomic(dir + "/config.yaml", config.to_yaml());

  const std::unique_ptr<trainers::BestResponseOracle> oracle = make_oracle(config);

  Progress progress(config.iterations, "fsp");
  const trainers::StlFspOptions problem_options = fsp_options(config);
  trainers::StlFspProblem problem(
      scenario, *oracle, problem_options, dir + "/policies",
      [&progress](const trainers::BrProgress& p) { progress.on_epoch(p); });
  if (resuming) {
    problem.load_populations(state.ego_weights.size());
    if (state.next_iteration() == config.iterations) {
      std::fprintf(stderr,
                   "[fsp] %s has all %d iterations; only the summary and plots are rewritten\n",
                   dir.c_str(), config.iterations);
    } else {
      std::fprintf(stderr, "[fsp] resuming %s at iteration %d/%d\n", dir.c_str(),
                   state.next_iteration() + 1, config.iterations);
    }
  }
  if (state.next_iteration() < config.iterations) record_session(dir, state.next_iteration());
  const auto start = std::chrono::steady_clock::now();
  int done = 0;
  trainers::FspOptions options{config.iterations, trainers::parse_averaging_rule(config.averaging),
                               config.nash_equilibria, config.nash_step, config.nash_entropy_gap};
  progress.begin_iteration(state.next_iteration());
  state = trainers::run_fictitious_play(
      problem, options, state,
      [&](const trainers::IterationSummary& s, const trainers::FspState& st) {
        const size_t m = problem.members_per_iteration();
        for (Role role : {Role::kEgo, Role::kOpp}) {
          // Named after the BR's population slot, like its checkpoint; the robust member's
          // after its own, the iteration's last.
          const size_t slot = trainers::population_size(s.iteration, m);
          write_training_log(dir, problem.last_best_response(role), role, slot);
          if (problem.adds_robust_member()) {
            write_training_log(dir, problem.last_robust_member(role), role, slot + m - 1);
          }
        }
        write_state(dir, st);
        write_exploitability_csv(dir, st);
        ++done;
        progress.end_iteration(s, done);
        progress.begin_iteration(s.iteration + 1);
        return trainers::CallbackResult::kContinue;
      });
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  write_trajectories(dir, scenario, problem, state, config, at::TensorOptions().dtype(dtype));
  write_summary(dir, config, state, seconds);
  if (args.plots) make_plots(dir);
  std::printf("run folder: %s\n", dir.c_str());
  if (!state.history.empty()) {
    std::printf("final exploitability: %.4f after %zu iterations\n",
                state.history.back().exploitability, state.history.size());
    const BestIterate best = deploy_iterate(dir, state);  // as summary.json has it
    // A low logged value can also mean that iteration's BRs fell short, so the check
    // decides between the best iterate and the final averages (docs/fsp.md). The flags
    // are the three-temperature check the docs' results use, at the run's epochs.
    const std::string check = "--epochs " + std::to_string(config.epochs) +
                              " --restarts 4 --from-population --population-members 4"
                              " --temperature 10,30,100";
    std::printf(
        "best iterate: %s\n"
        "  check it beside the final averages (either can check lower):\n"
        "    stlgame exploit --run %s --best-of %d %s\n"
        "    stlgame exploit --run %s %s\n"
        "  export it: stlgame export --run %s --role ego --best-of %d --out ego.pt (and --role "
        "opp)\n",
        best.describe().c_str(), dir.c_str(), best.window(), check.c_str(), dir.c_str(),
        check.c_str(), dir.c_str(), best.window());
  }
  if (args.plots) {
    std::printf("plots: %s/exploitability.png", dir.c_str());
    if (config.plot_samples > 0) std::printf(" %s/trajectories.png", dir.c_str());
    std::printf("\n");
  }
}

}  // namespace

void register_fsp_command(CLI::App& app) {
  auto args = std::make_shared<FspArgs>();
  FspConfig& c = args->config;
  CLI::App* cmd = app.add_subcommand(
      "fsp", "fictitious self-play: approximate Nash policies of an STL game, in a run folder");
  cmd->add_option("--scenario", c.scenario, "scenario file, e.g. configs/vehicles.yaml");
  cmd->add_option("--init", c.init, "initial-condition pair (0-based)")->capture_default_str();
  CLI::Option* iterations =
      cmd->add_option("--iterations", c.iterations, "FSP iterations (with --resume: extend to)")
          ->capture_default_str();
  cmd->add_option("--br", c.br, "best-response trainer: grad | ppo (docs/ppo.md)")
      ->capture_default_str();
  cmd->add_option("--seed", c.seed, "random seed")->capture_default_str();
  cmd->add_option("--out", args->out, "new run folder");
  cmd->add_option("--resume", args->resume,
                  "continue the run in this folder with the settings of its config.yaml "
                  "(--iterations extends it; other flags must agree)");
  cmd->add_option("--averaging", c.averaging,
                  "uniform (pi_0 and every BR, equal weights) | gwfp (alpha = 2/(k+2)) | "
                  "nash (Nash of the restricted game of all policies so far: double oracle / "
                  "PSRO) | robust (pure: each player plays one robust member a iteration, "
                  "trained for its worst case against the other's whole population, which the "
                  "BRs answer; docs/fsp.md)")
      ->capture_default_str();
  cmd->add_option("--robust-temperature", c.robust_temperature,
                  "with --averaging robust: the robust members train on the soft-min of their "
                  "robustness over the other's members at this temperature (judged on the "
                  "hard min)")
      ->capture_default_str();
  cmd->add_option("--epochs", c.epochs, "BR training epochs")->capture_default_str();
  cmd->add_option("--lr", c.lr, "Adam learning rate")->capture_default_str();
  cmd->add_option("--restarts", c.restarts, "BR initialisations, best on hard robustness kept")
      ->capture_default_str();
  cmd->add_flag("--warm-start", c.warm_start,
                "start restart 0 (or the first --warm-start-members) from policies of the "
                "role's population");
  cmd->add_option("--warm-start-members", c.warm_start_members,
                  "with --warm-start-from best: restarts 0..N-1 start from the N members that "
                  "do best against the other's average")
      ->capture_default_str();
  cmd->add_option("--keep-restarts", c.keep_restarts,
                  "with --averaging nash or robust: each BR adds its N best restarts to the "
                  "population (the BR and N-1 runners-up), more strategies for the restricted "
                  "game at no extra BR training (under robust, more members for the robust "
                  "members to train against)")
      ->capture_default_str();
  cmd->add_option("--nash-equilibria", c.nash_equilibria,
                  "with --averaging nash: the averages are the mean of N equilibria of the "
                  "restricted game (its LP vertex and N-1 from shuffled copies), not one "
                  "vertex (docs/fsp.md)")
      ->capture_default_str();
  cmd->add_option("--nash-step", c.nash_step,
                  "with --averaging nash: the averages move this step toward the restricted "
                  "game's equilibrium, avg = (1 - s) avg + s Nash (1: the equilibrium itself; "
                  "docs/fsp.md)")
      ->capture_default_str();
  cmd->add_option("--nash-entropy-gap", c.nash_entropy_gap,
                  "with --averaging nash: the averages are the restricted game's "
                  "entropy-regularized (logit) equilibrium that gives up this much against its "
                  "members (e.g. 0.02), which spreads over the near-equilibrium ones, instead "
                  "of an LP vertex (0; docs/fsp.md)")
      ->capture_default_str();
  cmd->add_option("--warm-start-from", c.warm_start_from,
                  "with --warm-start: previous (the previous BR) | best (the member that does "
                  "best against the other's average)")
      ->capture_default_str();
  cmd->add_option("--train-semantics", c.train_semantics, "hard | lse (training only)")
      ->capture_default_str();
  cmd->add_option("--temperature", c.temperature,
                  "LSE temperature for training; several (10,30,100): every BR "
                  "initialisation trains once at each, the best on hard robustness kept")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--opponent-samples", c.opponent_samples,
                  "sample N opponent components per epoch once the mixture has more than N "
                  "(0: all, exact)")
      ->capture_default_str();
  cmd->add_option("--init-noise", c.init_noise,
                  "train the gradient BRs from the pair's initial states plus Gaussian noise "
                  "of this std times observation_scale, per state component and row, drawn "
                  "each epoch (0: the pair's exact states); judged on the exact states")
      ->capture_default_str();
  cmd->add_option("--action-noise", c.action_noise,
                  "stochastic components: every policy of both populations adds Gaussian "
                  "noise of this std to its pre-squash action each step, and BRs train "
                  "through it (0: deterministic; docs/fsp.md)")
      ->capture_default_str();
  cmd->add_option("--noise-samples", c.noise_samples,
                  "with --action-noise: noise sequences a player over which every expectation "
                  "is taken, the same for every pair of policies")
      ->capture_default_str();
  cmd->add_option("--select-every", c.select_every,
                  "with --opponent-samples, --init-noise or --action-noise: judge the restarts "
                  "on the exact expectation (with --action-noise, over the noise bank) every N "
                  "epochs (and the last)")
      ->capture_default_str();
  cmd->add_option("--hidden", c.hidden, "LSTM hidden size")->capture_default_str();
  cmd->add_option("--dtype", c.dtype, "float32 | float64")->capture_default_str();
  cmd->add_option("--parallel-brs", c.parallel_brs, "train the two BRs on two threads (true|false)")
      ->capture_default_str();
  cmd->add_option("--plot-samples", c.plot_samples, "trajectories sampled for the plot")
      ->capture_default_str();
  cmd->add_flag("!--no-plots", args->plots, "skip the PNG plots");
  // --br ppo. Its simulation budget per BR matches --br grad with the same flags.
  const char* ppo = "PPO (--br ppo)";
  cmd->add_option("--ppo-episodes", c.ppo_episodes,
                  "episodes per PPO BR; 0: the gradient BR's budget, (epochs+1) x restarts per "
                  "opponent component")
      ->capture_default_str()
      ->group(ppo);
  cmd->add_option("--ppo-episodes-per-update", c.ppo_episodes_per_update,
                  "rollout size, per opponent component")
      ->capture_default_str()
      ->group(ppo);
  cmd->add_option("--ppo-update-epochs", c.ppo_update_epochs, "passes over each rollout")
      ->capture_default_str()
      ->group(ppo);
  cmd->add_option("--ppo-minibatches", c.ppo_minibatches, "minibatches of whole episodes")
      ->capture_default_str()
      ->group(ppo);
  cmd->add_option("--ppo-lr", c.ppo_lr, "Adam learning rate (eps 1e-5)")
      ->capture_default_str()
      ->group(ppo);
  cmd->add_option("--ppo-anneal-lr", c.ppo_anneal_lr, "linear lr annealing (true|false)")
      ->capture_default_str()
      ->group(ppo);
  cmd->add_option("--ppo-gamma", c.ppo_gamma, "discount")->capture_default_str()->group(ppo);
  cmd->add_option("--ppo-gae-lambda", c.ppo_gae_lambda, "GAE lambda")
      ->capture_default_str()
      ->group(ppo);
  cmd->add_option("--ppo-clip", c.ppo_clip, "surrogate and value clipping")
      ->capture_default_str()
      ->group(ppo);
  cmd->add_option("--ppo-ent-coef", c.ppo_ent_coef, "entropy coefficient")
      ->capture_default_str()
      ->group(ppo);
  cmd->add_option("--ppo-vf-coef", c.ppo_vf_coef, "value-loss coefficient")
      ->capture_default_str()
      ->group(ppo);
  cmd->add_option("--ppo-max-grad-norm", c.ppo_max_grad_norm, "gradient-norm clipping")
      ->capture_default_str()
      ->group(ppo);
  cmd->add_option("--ppo-target-kl", c.ppo_target_kl, "early stop of an update (0: off)")
      ->capture_default_str()
      ->group(ppo);
  cmd->add_option("--ppo-init-log-std", c.ppo_init_log_std, "initial log-std of the Gaussian")
      ->capture_default_str()
      ->group(ppo);
  cmd->callback([args, iterations, cmd]() {
    args->iterations_given = iterations->count() > 0;
    const auto keys = args->config.fields();
    for (const CLI::Option* opt : cmd->get_options()) {
      if (opt->count() == 0) continue;
      for (std::string name : opt->get_lnames()) {
        std::replace(name.begin(), name.end(), '-', '_');
        if (keys.count(name)) args->given.push_back(name);
      }
    }
    if (args->resume.empty() && args->config.scenario.empty()) {
      throw UserError("--scenario is required for a new run");
    }
    run_fsp(*args);
  });
}

}  // namespace stlgame::apps
