// The commands that analyse a finished (or stopped) FSP run folder, which `stlgame fsp`
// writes (apps/cmd_fsp.cc has its layout):
//   `stlgame exploit`    an independent exploitability check: fresh BRs against saved averages
//   `stlgame meta-game`  the restricted game of the run's populations, its Nash, what mixing buys
//   `stlgame refine`     the profile refined by simultaneous gradient play on its components
#include <ATen/ATen.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <tuple>
#include <utility>

#include "apps/commands.h"
#include "apps/fsp_config.h"
#include "apps/progress.h"
#include "apps/run_folder.h"
#include "envs/scenario.h"
#include "stlgame/error.h"
#include "stlgame/io/csv.h"
#include "stlgame/io/files.h"
#include "trainers/best_response.h"
#include "trainers/matrix_game.h"
#include "trainers/profile_refinement.h"
#include "trainers/stl_fsp.h"

namespace stlgame::apps {
namespace {

using trainers::Role;

// The training semantics of a command's BRs or refinement, as its JSON records them.
nlohmann::json semantics_json(const std::vector<stl::RobustnessOptions>& list) {
  nlohmann::json semantics = nlohmann::json::array();
  for (const auto& sem : list) {
    semantics.push_back(
        {{"semantics", stl::to_string(sem.semantics)}, {"temperature", sem.temperature}});
  }
  return semantics;
}

// The shortest form of a payoff matrix that round-trips a run's dtype: the payoffs of a
// float32 run are floats, and read back as floats they are its exact payoffs.
io::PayoffPrecision payoff_precision(at::ScalarType dtype) {
  return dtype == at::kFloat ? io::PayoffPrecision::kFloat32 : io::PayoffPrecision::kFloat64;
}

// ---------------------------------------------------------------------------------
// `stlgame exploit`: an independent exploitability check of a run's saved averages.

struct ExploitArgs {
  std::string run;
  int iteration = -1;  // -1: the final averages
  int restarts = 4;
  int epochs = 400;
  uint64_t seed = 12345;
  bool from_population = false;
  int population_members = 1;       // with --from-population: seeded restarts, best members first
  int64_t opponent_samples = 0;     // 0: the exact expectation, whatever the run trained with
  std::vector<double> temperature;  // LSE temperatures of the fresh BRs; empty: the run's
  std::string weights;              // a mixture file (meta-game --weights-out) instead of the run's
  int tail = 1;                     // the mean of the last `tail` averages up to the iteration
  int best_of = 0;                  // > 0: the best logged of the last `best_of` iterations
  std::string refined;              // a `stlgame refine` folder: its profile instead
  int64_t noise_samples = 0;        // stochastic runs: the check's noise sequences (0: the run's)
  std::string out;
};

// The two mixtures of a weights file over `slots` population slots (those of iteration k
// and, for a refined profile, its components); UserError naming the file otherwise.
std::pair<std::vector<double>, std::vector<double>> read_slot_weights(const std::string& path,
                                                                      size_t slots, int k,
                                                                      bool refined) {
  auto weights = read_weights_csv(path);
  if (weights.first.size() != slots) {
    throw UserError(path + ": " + std::to_string(weights.first.size()) +
                    " slots, but the populations of iteration " + std::to_string(k) +
                    (refined ? " and the refined components" : "") + " have " +
                    std::to_string(slots));
  }
  return weights;
}

void run_exploit(const ExploitArgs& args) {
  const std::string& dir = args.run;
  const RunFolder run = RunFolder::open(dir);
  const FspConfig& config = run.config;
  const envs::Scenario& scenario = run.scenario;
  const trainers::FspState& state = run.state;
  const int done = run.done();
  const bool refined = !args.refined.empty();
  if (refined && args.tail > 1) throw UserError("--tail and --refined exclude each other");
  if (args.restarts < 1 || args.epochs < 1) throw UserError("--restarts and --epochs must be >= 1");
  if (args.population_members < 1) throw UserError("--population-members must be >= 1");
  if (args.population_members > 1 && !args.from_population) {
    throw UserError("--population-members needs --from-population");
  }
  if (args.opponent_samples < 0) throw UserError("--opponent-samples must be >= 0");
  if (args.noise_samples < 0) throw UserError("--noise-samples must be >= 0");
  if (args.noise_samples > 0 && config.action_noise == 0) {
    throw UserError("--noise-samples applies to runs with --action-noise only: " + dir +
                    "'s members are deterministic");
  }
  if (!args.temperature.empty()) check_temperatures(args.temperature);
  // (after the cheap checks: it reads both populations for their checksum)
  const std::optional<RefinedFolder> source =
      refined ? std::optional(RefinedFolder::open(run, args.refined, "--refined")) : std::nullopt;
  if (refined && args.iteration >= 0 && args.iteration != source->iteration) {
    throw UserError("--iteration " + std::to_string(args.iteration) + ", but " + args.refined +
                    " refines iteration " + std::to_string(source->iteration));
  }
  int k = 0;
  if (refined) {
    k = run.iteration(source->iteration);
  } else if (args.best_of != 0) {
    const BestIterate best = run.best_logged_iteration(args.iteration, args.best_of, "--best-of");
    std::fprintf(stderr, "[exploit] %s (--best-of %d)\n", best.describe().c_str(), args.best_of);
    k = best.iteration;
  } else {
    k = run.iteration(args.iteration);
  }
  const size_t slots = refined ? source->slots() : run.population_size(k);
  const std::string out = !args.out.empty() ? args.out
                          : refined         ? args.refined + "/exploit.json"
                          : args.tail > 1   ? dir + "/exploit_" + std::to_string(k) + "_tail" +
                                                std::to_string(args.tail) + ".json"
                                          : dir + "/exploit_" + std::to_string(k) + ".json";
  io::check_writable(out, "--out");  // before the BRs train, not after
  // the averages of iteration k, their mean over iterations k - tail + 1..k, or the
  // mixtures of --weights over its populations
  std::vector<double> ego_weights, opp_weights;
  const int first = tail_first_iteration(k, args.tail, "--tail");
  const std::string weights_file = !args.weights.empty() ? args.weights
                                   : refined             ? source->weights_path()
                                                         : "";
  if (weights_file.empty()) {
    ego_weights = run.mean_average_weights(first, k, Role::kEgo);
    opp_weights = run.mean_average_weights(first, k, Role::kOpp);
  } else {
    std::tie(ego_weights, opp_weights) = read_slot_weights(weights_file, slots, k, refined);
  }

  trainers::GradientBrOptions br = gradient_options(config);
  br.restarts = args.restarts;
  br.epochs = args.epochs;
  br.opponent_samples = args.opponent_samples;
  br.init_noise = 0;  // the check trains from the pair's own initial states, whatever the run did
  if (!args.temperature.empty()) br.train_semantics = training_semantics("lse", args.temperature);
  // Fresh BRs from scratch; --from-population adds --population-members restarts (the
  // first ones) that start from the best population members against the other's average.
  const int seeded = args.from_population ? args.population_members : 0;
  br.warm_start = args.from_population;
  br.restarts += seeded;
  const trainers::GradientBestResponse oracle(br);
  trainers::StlFspOptions options = fsp_options(config);
  options.seed = args.seed;
  options.warm_from_best_member = args.from_population;
  options.warm_members = static_cast<size_t>(args.population_members);
  options.keep_restarts = 1;  // the check measures its BRs; it grows no population
  options.robust_members = false;
  // Stochastic members play with their noise, on a bank drawn from the check's --seed as
  // fsp draws the run's from its seed (so a fresh one unless --seed is the run's; the
  // averages were solved on the run's); the fresh BRs play deterministically, as a best
  // response may. Their restarts are chosen on this bank and their values reported on it,
  // which can only overstate the gains. A restart seeded from a member starts from its
  // parameters without its noise, so the gains are not bounded below by 0 here.
  options.deterministic_best_responses = true;
  if (args.noise_samples > 0) options.noise_samples = args.noise_samples;
  trainers::StlFspProblem problem(scenario, oracle, options, "");
  problem.load_populations_from(dir + "/policies", run.population_size(k));
  if (refined) {  // RefinedFolder::open checked that they refine these populations
    std::vector<policies::LstmStack> ego, opp;
    std::vector<std::string> paths;
    const auto topt = at::TensorOptions().dtype(br.dtype);
    for (size_t c = 0; c < source->components; ++c) {
      for (const Role role : {Role::kEgo, Role::kOpp}) {
        paths.push_back(source->component_path(role, c));
        (role == Role::kEgo ? ego : opp).push_back(policies::LstmStack::load(paths.back(), topt));
      }
    }
    problem.append_members(ego, opp, paths);
  }
  Progress progress(1, "exploit");
  problem.set_progress([&progress](const trainers::BrProgress& bp) { progress.on_epoch(bp); });
  const std::string against = !weights_file.empty()
                                  ? "the mixtures of " + weights_file +
                                        " over the populations of iteration " + std::to_string(k) +
                                        (refined ? " and the refined components" : "")
                              : first < k ? "the mean of the averages of iterations " +
                                                std::to_string(first) + ".." + std::to_string(k)
                                          : "the averages of iteration " + std::to_string(k);
  std::fprintf(stderr,
               "[exploit] training fresh BRs (%d restarts from scratch + %d from the best "
               "population members x %d epochs, each under %zu training semantics) against %s\n",
               args.restarts, seeded, br.epochs, br.train_semantics.size(), against.c_str());
  if (config.action_noise > 0) {
    std::fprintf(stderr,
                 "[exploit] the members play with action noise of std %g, expectations over "
                 "%lld fresh noise sequences (seed %llu); the fresh BRs play deterministically\n",
                 config.action_noise, static_cast<long long>(options.noise_samples),
                 static_cast<unsigned long long>(args.seed));
  }
  // Iteration k of the same loop, from the averages it started with, computes exactly the
  // quantities the run logged; the averaging update that would follow is not needed.
  const trainers::IterationSummary s =
      trainers::play_iteration(problem, ego_weights, opp_weights, k);
  nlohmann::json j = summary_json(s);
  j["run"] = dir;
  j["restarts"] = args.restarts;  // from scratch
  j["from_population"] = args.from_population;
  j["population_members"] = seeded;
  j["weights"] = weights_file.empty() ? nlohmann::json(nullptr) : nlohmann::json(weights_file);
  j["refined"] = refined ? nlohmann::json(args.refined) : nlohmann::json(nullptr);
  j["tail"] = args.tail;
  j["best_of"] = args.best_of;     // > 0: k was the best logged of that many iterations
  j["ego_weights"] = ego_weights;  // the mixtures the BRs answered, one weight per slot
  j["opp_weights"] = opp_weights;
  // Which restart each BR kept: below population_members a seeded one, else from scratch.
  j["best_restart_ego"] = problem.last_best_response(Role::kEgo).best_restart;
  j["best_restart_opp"] = problem.last_best_response(Role::kOpp).best_restart;
  j["best_semantics_ego"] = problem.last_best_response(Role::kEgo).best_semantics;
  j["best_semantics_opp"] = problem.last_best_response(Role::kOpp).best_semantics;
  j["train_semantics"] = semantics_json(br.train_semantics);  // best_semantics_* index it
  j["epochs"] = br.epochs;
  j["opponent_samples"] = br.opponent_samples;
  j["action_noise"] = config.action_noise;  // the members' (the fresh BRs play without)
  j["noise_samples"] =
      config.action_noise > 0 ? nlohmann::json(options.noise_samples) : nlohmann::json(nullptr);
  j["seed"] = args.seed;
  // the run's own estimate, of its own averages only
  const bool logged = k < done && weights_file.empty() && first == k;
  j["logged_exploitability"] =
      logged ? nlohmann::json(state.history[static_cast<size_t>(k)].exploitability)
             : nlohmann::json(nullptr);
  io::write_file_atomic(out, j.dump(1) + "\n");
  std::fprintf(stderr, "\n");
  std::printf("iteration %d: independent exploitability %.4f (gain ego %.4f, opp %.4f)", k,
              s.exploitability, s.gain_ego, s.gain_opp);
  if (logged) std::printf(", logged %.4f", state.history[static_cast<size_t>(k)].exploitability);
  std::printf("\nwritten: %s\n", out.c_str());
}

// ---------------------------------------------------------------------------------
// `stlgame meta-game`: the restricted game of a run's populations, as a payoff matrix.

struct MetaGameArgs {
  std::string run;
  int iteration = -1;  // -1: the final populations
  int equilibria = 0;  // equilibria averaged (restricted_nash_weights); 0: the run's own
  // > 0: also the entropy-regularized equilibrium with this gap (0: none); not given: the
  // run's --nash-entropy-gap
  double entropy_gap = 0;
  bool entropy_gap_given = false;
  std::string out;
  std::string weights_out;
  std::string pure_weights_out;  // the best single members as weights (MixingValues)
};

void run_meta_game(const MetaGameArgs& args) {
  const std::string& dir = args.run;
  const RunFolder run = RunFolder::open(dir);
  const FspConfig& config = run.config;
  const int k = run.iteration(args.iteration);
  const std::string out =
      args.out.empty() ? dir + "/meta_game_" + std::to_string(k) + ".csv" : args.out;
  io::check_writable(out, "--out");
  const int equilibria = args.equilibria == 0 ? config.nash_equilibria : args.equilibria;
  if (args.entropy_gap_given) check_entropy_gap(args.entropy_gap, "--entropy-gap");
  const double entropy_gap = args.entropy_gap_given ? args.entropy_gap : config.nash_entropy_gap;
  if (!args.weights_out.empty()) io::check_writable(args.weights_out, "--weights-out");
  if (!args.pure_weights_out.empty())
    io::check_writable(args.pure_weights_out, "--pure-weights-out");
  const size_t n = run.population_size(k);
  // The run's own problem, so the matrix is evaluated in the batches the loop evaluated it
  // in (StlFspProblem::extend_payoffs grows it by iterations): with the run's thread count
  // these are the exact payoffs whose Nash gave the averages of iteration k. (The problem
  // needs an oracle; no BR is trained here.)
  const std::unique_ptr<trainers::BestResponseOracle> oracle = make_oracle(config);
  trainers::StlFspProblem problem(run.scenario, *oracle, fsp_options(config), "");
  problem.load_populations_from(dir + "/policies", n);
  std::fprintf(stderr, "[meta-game] %zu x %zu rollouts of %s, iteration %d\n", n, n, dir.c_str(),
               k);
  const std::vector<double> a = problem.payoff_matrix();
  const std::string csv = io::format_payoff_csv(a, n, n, payoff_precision(scalar_type(config)));
  io::write_file_atomic(out, csv);
  std::printf(
      "written: %s (%zu x %zu: the ego's hard robustness, ego slot i against opp slot "
      "j)\n",
      out.c_str(), n, n);
  // Its Nash equilibrium: under --averaging nash, the one the loop found, the averages of
  // iteration k (unless the run stepped toward it, --nash-step, or used the entropy-
  // regularized equilibrium below, --nash-entropy-gap).
  const trainers::ZeroSumSolution s = trainers::restricted_nash(a, n, n, equilibria, k);
  // (the tolerance is above 1e-9 x the range when the LP merged near-duplicate members)
  std::printf(
      "restricted Nash%s: value %.6f, support ego %zu, opp %zu, certified to %.2g\n",
      equilibria == 1 ? "" : (" (mean of " + std::to_string(s.equilibria) + " equilibria)").c_str(),
      s.value, trainers::played_members(s.row).size(), trainers::played_members(s.col).size(),
      s.tolerance);
  // The entropy-regularized equilibrium that gives up --entropy-gap against the
  // population's own members: a hedge that spreads over the near-equilibrium members.
  // When asked for, it is the mixture the lines below and --weights-out are about.
  std::vector<double> ego = s.row, opp = s.col;
  double value = s.value;
  if (entropy_gap > 0) {
    const trainers::EntropyEquilibrium e =
        trainers::solve_zero_sum_entropy_gap(a, n, n, entropy_gap);
    std::printf(
        "entropy-regularized equilibrium: temperature %.6g, gap %.6f, value %.6f, support ego "
        "%zu, opp %zu (%lld updates%s)\n",
        e.temperature, e.gap, e.solution.value, trainers::played_members(e.solution.row).size(),
        trainers::played_members(e.solution.col).size(), static_cast<long long>(e.updates),
        e.converged ? "" : ", stopped at the cap before converging");
    ego = e.solution.row;
    opp = e.solution.col;
    value = e.solution.value;
  }
  if (config.nash_step != 1.0) {
    std::fprintf(stderr,
                 "[meta-game] the run's averages moved a step %g toward each iteration's "
                 "equilibrium (--nash-step), so they are not this equilibrium\n",
                 config.nash_step);
  } else if (config.nash_entropy_gap > 0 && entropy_gap == config.nash_entropy_gap) {
    std::fprintf(stderr,
                 "[meta-game] the run's averages are the entropy-regularized equilibrium of gap "
                 "%g (--nash-entropy-gap)\n",
                 config.nash_entropy_gap);
  }
  // What mixing buys: a single member's guarantee, and the mixture against a member told
  // which member it meets (a closed-loop BR can learn that in an episode).
  const trainers::MixingValues m = trainers::mixing_values(a, n, n, ego, opp);
  std::printf(
      "pure members: the best ego member (slot %zu) guarantees %.6f, the best opp member "
      "(slot %zu) %.6f\n"
      "against an informed member: the ego's mixture %.6f (value - this: %.6f), the opp's "
      "%.6f (this - value: %.6f)\n",
      m.row_pure_index, m.row_pure, m.col_pure_index, m.col_pure, m.row_vs_informed,
      value - m.row_vs_informed, m.col_vs_informed, m.col_vs_informed - value);
  if (!args.weights_out.empty()) {
    write_weights_csv(args.weights_out, ego, opp);
    std::printf("written: %s (the %s's weights; stlgame exploit --weights checks them)\n",
                args.weights_out.c_str(),
                entropy_gap > 0 ? "entropy-regularized equilibrium" : "equilibrium");
  }
  if (!args.pure_weights_out.empty()) {
    std::vector<double> pure_ego(n, 0.0), pure_opp(n, 0.0);
    pure_ego[m.row_pure_index] = 1;
    pure_opp[m.col_pure_index] = 1;
    write_weights_csv(args.pure_weights_out, pure_ego, pure_opp);
    std::printf("written: %s (the two pure members as weights, ego slot %zu and opp slot %zu)\n",
                args.pure_weights_out.c_str(), m.row_pure_index, m.col_pure_index);
  }
}

// ---------------------------------------------------------------------------------
// `stlgame refine`: a run's profile refined by simultaneous gradient play on its
// components (trainers/profile_refinement.h), written to a folder of its own:
//
//   DIR/refine.json          the source (run, iteration, slots), settings, curves, results
//   DIR/refine.csv           per epoch: the refined profile's value and gap among its components
//   DIR/policies/*.pt        component c of each player: the refined policy of source slot
//                            slots[c] (a member of zero weight there is copied unrefined);
//                            with --objective exploitability, component |S| the exploiter
//   DIR/weights.csv          the Nash equilibrium of the union game: the populations of the
//                            iteration, slots 0..n-1, and the components, slots n..
//   DIR/union_game.csv       that game (as `stlgame meta-game` writes a run's)
//   DIR/held_weights.csv     the source weights held, on the components' slots
//   DIR/exploit*.json        `stlgame exploit --refined DIR` results (its default --out)
// The folder is written under a temporary name and renamed when complete.

struct RefineArgs {
  std::string run;
  int iteration = -1;
  std::string weights;              // a mixture file instead of the run's averages
  std::string objective = "value";  // value | exploitability (trainers::RefineObjective)
  int exploiter_steps = 5;          // exploitability: the exploiters' own steps per epoch
  int epochs = 200;
  double lr = 0;                    // 0: the run's
  std::vector<double> temperature;  // empty: the run's training semantics
  std::string out;
};

void write_refine_curve(const std::string& path, const trainers::RefinedProfile& r) {
  std::ostringstream out;
  out << "epoch,value,gap,exploiters\n";  // exploiters: empty under --objective value
  char row[96];
  for (size_t e = 0; e < r.value.size(); ++e) {
    std::snprintf(row, sizeof row, "%zu,%.9g,%.9g,", e, r.value[e], r.gap[e]);
    out << row;
    if (e < r.exploiters.size()) {
      std::snprintf(row, sizeof row, "%.9g", r.exploiters[e]);
      out << row;
    }
    out << "\n";
  }
  io::write_file_atomic(path, out.str());
}

void run_refine(const RefineArgs& args) {
  const auto start = std::chrono::steady_clock::now();
  const RunFolder run = RunFolder::open(args.run);
  run.refuse_stochastic("refine");
  const FspConfig& config = run.config;
  const int k = run.iteration(args.iteration);
  if (args.epochs < 1) throw UserError("--epochs must be >= 1");
  if (args.lr < 0 || !std::isfinite(args.lr)) {
    throw UserError("--lr must be > 0 (or 0: the run's)");
  }
  if (!args.temperature.empty()) check_temperatures(args.temperature);
  if (args.objective != "value" && args.objective != "exploitability") {
    throw UserError("--objective must be value or exploitability, not '" + args.objective + "'");
  }
  const bool exploiters = args.objective == "exploitability";
  if (args.exploiter_steps < 0) throw UserError("--exploiter-steps must be >= 0");
  const std::string out = args.out.empty() ? args.run + "/refined_" + std::to_string(k) : args.out;
  if (io::path_exists(out)) {
    throw UserError("--out " + out +
                    " exists; refine writes a new folder (remove it or choose "
                    "another)");
  }
  const std::string partial = out + ".partial";
  if (io::path_exists(partial)) {
    throw UserError(partial + " exists (left by a stopped refine?); remove it first");
  }
  io::check_writable(out, "--out");  // its folder; the partial one is written beside it
  const size_t n = run.population_size(k);
  std::vector<double> ego_weights, opp_weights;
  if (args.weights.empty()) {
    ego_weights = run.average_weights(k, Role::kEgo);
    opp_weights = run.average_weights(k, Role::kOpp);
  } else {
    std::tie(ego_weights, opp_weights) = read_slot_weights(args.weights, n, k, false);
  }
  // The slots either player plays: each becomes one component a side, so that the two
  // players' components share slots (a slot unplayed by one player is copied unrefined).
  std::vector<size_t> slots;
  for (size_t s = 0; s < n; ++s) {
    if (ego_weights[s] > 0 || opp_weights[s] > 0) slots.push_back(s);
  }

  const std::unique_ptr<trainers::BestResponseOracle> oracle = make_oracle(config);
  trainers::StlFspProblem problem(run.scenario, *oracle, fsp_options(config), "");
  problem.load_populations_from(args.run + "/policies", n);
  const trainers::GradientBrOptions br = gradient_options(config);
  trainers::RefineOptions options;
  options.epochs = args.epochs;
  options.lr = args.lr > 0 ? args.lr : br.lr;
  options.train_semantics =
      args.temperature.empty() ? br.train_semantics : training_semantics("lse", args.temperature);
  options.dtype = br.dtype;
  options.objective =
      exploiters ? trainers::RefineObjective::kExploitability : trainers::RefineObjective::kValue;
  options.exploiter_steps = exploiters ? args.exploiter_steps : 0;
  const policies::MixturePolicy ego = problem.mixture(Role::kEgo, ego_weights);
  const policies::MixturePolicy opp = problem.mixture(Role::kOpp, opp_weights);
  // The exploiters start where the check's seeded BRs do: from the population member that
  // does best against the other's mixture.
  policies::LstmStack ego_seed, opp_seed;
  if (exploiters) {
    ego_seed =
        problem.population(Role::kEgo)[problem.best_members(Role::kEgo, opp_weights, 1).front()];
    opp_seed =
        problem.population(Role::kOpp)[problem.best_members(Role::kOpp, ego_weights, 1).front()];
  }
  const double checksum =
      population_checksum(problem.population(Role::kEgo), problem.population(Role::kOpp)).sum;
  std::fprintf(stderr,
               "[refine] %s iteration %d: %lld ego x %lld opp components%s, %d epochs at lr "
               "%g under %zu training semantics\n",
               args.run.c_str(), k, static_cast<long long>(ego.stack.count()),
               static_cast<long long>(opp.stack.count()),
               exploiters ? " against an exploiter each" : "", options.epochs, options.lr,
               options.train_semantics.size());
  const bool live = ::isatty(STDERR_FILENO) != 0;
  const trainers::RefinedProfile refined = trainers::refine_profile(
      run.scenario, run.init, ego, opp, options,
      [live, exploiters](const trainers::RefineProgress& p) {
        if (live || p.epoch % 50 == 0 || p.epoch == p.epochs) {
          char gains[64] = "";
          if (exploiters)
            std::snprintf(gains, sizeof gains, "  exploiters' gains %.4f", p.exploiters);
          std::fprintf(stderr, "%s[refine] epoch %d/%d  value %.4f  gap among components %.4f%s%s",
                       live ? "\r" : "", p.epoch, p.epochs, p.value, p.gap, gains,
                       live ? "   " : "\n");
        }
      },
      exploiters ? &ego_seed : nullptr, exploiters ? &opp_seed : nullptr);
  if (live) std::fprintf(stderr, "\n");

  // The components, one per slot a side, and the union game of populations and components.
  const std::vector<int64_t> ego_played = trainers::played_members(ego_weights);
  const std::vector<int64_t> opp_played = trainers::played_members(opp_weights);
  auto components = [&](Role role) {
    const auto& pop = problem.population(role);
    const std::vector<int64_t>& played = role == Role::kEgo ? ego_played : opp_played;
    const policies::LstmStack& stack = role == Role::kEgo ? refined.ego : refined.opp;
    std::vector<policies::LstmStack> list;
    for (const size_t s : slots) {
      const auto it = std::find(played.begin(), played.end(), static_cast<int64_t>(s));
      list.push_back(it == played.end() ? pop[s] : stack.slice(it - played.begin(), 1).clone());
    }
    if (exploiters)
      list.push_back(role == Role::kEgo ? refined.ego_exploiter : refined.opp_exploiter);
    return list;
  };
  const std::vector<policies::LstmStack> ego_parts = components(Role::kEgo);
  const std::vector<policies::LstmStack> opp_parts = components(Role::kOpp);
  std::vector<policies::LstmStack> ego_union = problem.population(Role::kEgo);
  std::vector<policies::LstmStack> opp_union = problem.population(Role::kOpp);
  ego_union.insert(ego_union.end(), ego_parts.begin(), ego_parts.end());
  opp_union.insert(opp_union.end(), opp_parts.begin(), opp_parts.end());
  const size_t total = ego_union.size();
  std::fprintf(stderr, "[refine] the union game: %zu x %zu rollouts\n", total, total);
  int64_t union_steps = 0;
  const std::vector<double> a =
      trainers::population_payoffs(run.scenario, run.init, ego_union, opp_union,
                                   at::TensorOptions().dtype(br.dtype), &union_steps);
  const trainers::ZeroSumSolution nash = trainers::restricted_nash(
      a, total, total, config.nash_equilibria, k, config.nash_entropy_gap);
  double ego_share = 0, opp_share = 0;
  for (size_t s = n; s < total; ++s) {
    ego_share += nash.row[s];
    opp_share += nash.col[s];
  }
  std::vector<double> held_ego(total, 0.0), held_opp(total, 0.0);
  for (size_t c = 0; c < slots.size(); ++c) {
    held_ego[n + c] = ego_weights[slots[c]];
    held_opp[n + c] = opp_weights[slots[c]];
  }

  io::make_dirs(partial + "/policies");
  for (size_t c = 0; c < ego_parts.size(); ++c) {
    ego_parts[c].save(trainers::StlFspProblem::policy_path(partial + "/policies", Role::kEgo, c));
    opp_parts[c].save(trainers::StlFspProblem::policy_path(partial + "/policies", Role::kOpp, c));
  }
  write_weights_csv(partial + "/weights.csv", nash.row, nash.col);
  io::write_file_atomic(partial + "/union_game.csv",
                        io::format_payoff_csv(a, total, total, payoff_precision(br.dtype)));
  write_weights_csv(partial + "/held_weights.csv", held_ego, held_opp);
  write_refine_curve(partial + "/refine.csv", refined);
  nlohmann::json j;
  j["run"] = args.run;
  j["iteration"] = k;
  j["population"] = n;                 // the components are slots n.. of weights.csv
  j["slots"] = slots;                  // component c refines source slot slots[c]
  j["components"] = ego_parts.size();  // a side; with the exploiters one more than slots
  j["objective"] = args.objective;
  j["exploiter_steps"] = options.exploiter_steps;
  j["weights"] = args.weights.empty() ? nlohmann::json(nullptr) : nlohmann::json(args.weights);
  j["epochs"] = options.epochs;
  j["lr"] = options.lr;
  j["train_semantics"] = semantics_json(options.train_semantics);
  j["value"] = refined.value;  // per epoch, the components' profile (held weights)
  j["gap"] = refined.gap;
  j["exploiters"] = refined.exploiters;  // per epoch, their gains together
  j["union_value"] = nash.value;
  j["union_component_weight_ego"] = ego_share;
  j["union_component_weight_opp"] = opp_share;
  j["objective_curve"] = refined.objective;  // per epoch, the J its joint step follows
  // the refinement, the union game and the exploiters' seeding (best_members)
  j["simulated_steps"] = refined.simulated_steps + union_steps + problem.simulated_steps();
  j["population_checksum"] = checksum;
  j["wall_seconds"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  j["git"] = build_git_describe();
  io::write_file_atomic(partial + "/" + RefinedFolder::kFile, j.dump(1) + "\n");
  if (std::rename(partial.c_str(), out.c_str()) != 0) {
    throw UserError("cannot rename " + partial + " to " + out + ": " + std::strerror(errno));
  }
  std::printf(
      "refined profile (held weights): value %.6f -> %.6f, gap among its components %.6f -> "
      "%.6f\n"
      "union game (%zu members a side): value %.6f, weight on the refined components ego %.3f, "
      "opp %.3f\n"
      "written: %s (stlgame exploit --run %s --iteration %d --refined %s checks weights.csv)\n",
      refined.value.front(), refined.value.back(), refined.gap.front(), refined.gap.back(), total,
      nash.value, ego_share, opp_share, out.c_str(), args.run.c_str(), k, out.c_str());
}

}  // namespace

void register_exploit_command(CLI::App& app) {
  auto args = std::make_shared<ExploitArgs>();
  CLI::App* cmd = app.add_subcommand(
      "exploit", "independent exploitability check: fresh BRs against a run's saved averages");
  cmd->add_option("--run", args->run, "run folder")->required();
  cmd->add_option("--iteration", args->iteration,
                  "the averages of iteration k (default: the final averages)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--restarts", args->restarts, "BR initialisations")->capture_default_str();
  cmd->add_option("--epochs", args->epochs, "BR epochs")->capture_default_str();
  cmd->add_option("--seed", args->seed,
                  "seed of the fresh BRs (and, for a run with --action-noise, of the noise bank)")
      ->capture_default_str();
  cmd->add_flag("--from-population", args->from_population,
                "seed more restarts per BR (--population-members, default 1) with the "
                "population members that do best against the other's average (so no gain is "
                "below 0, unless the run's members are stochastic: --action-noise)");
  cmd->add_option("--population-members", args->population_members,
                  "with --from-population: that many seeded restarts, from the best members "
                  "down")
      ->capture_default_str();
  cmd->add_option("--opponent-samples", args->opponent_samples,
                  "sample N of the other's components per epoch once it has more than N, "
                  "judged on the exact expectation (0: every component, whatever the run "
                  "trained with)")
      ->capture_default_str();
  cmd->add_option("--temperature", args->temperature,
                  "train the fresh BRs with LSE at these temperatures (e.g. 10,30,100: every "
                  "initialisation once at each; default: the run's training semantics)")
      ->delimiter(',');
  cmd->add_option("--noise-samples", args->noise_samples,
                  "a run with --action-noise: how many noise sequences a player the check's "
                  "expectations are taken over, drawn from --seed (default: the run's count)");
  CLI::Option* weights =
      cmd->add_option("--weights", args->weights,
                      "check these mixtures of the iteration's populations instead of the run's "
                      "averages: a CSV 'slot,ego,opp' (stlgame meta-game --weights-out)");
  cmd->add_option("--tail", args->tail,
                  "check the mean of the run's last W averages up to the iteration (W = 10: "
                  "iterations k-9..k) instead of the averages of iteration k alone")
      ->capture_default_str()
      ->excludes(weights);
  CLI::Option* refined =
      cmd->add_option("--refined", args->refined,
                      "check a `stlgame refine` folder's profile (its weights.csv, or --weights "
                      "over the iteration's populations and its components) instead");
  cmd->add_option("--best-of", args->best_of,
                  "check the averages of the iteration with the lowest logged exploitability "
                  "among the last W up to --iteration (default: up to the last logged, the "
                  "final averages being never answered in the run)")
      ->excludes(weights)
      ->excludes(refined)
      ->excludes("--tail");
  cmd->add_option("--out", args->out,
                  "JSON result (default RUN/exploit_K.json; with --tail W, "
                  "RUN/exploit_K_tailW.json; with --refined DIR, DIR/exploit.json)");
  cmd->callback([args]() { run_exploit(*args); });
}

void register_refine_command(CLI::App& app) {
  auto args = std::make_shared<RefineArgs>();
  CLI::App* cmd = app.add_subcommand(
      "refine",
      "refine a run's profile by simultaneous gradient play on its components, and solve the "
      "game of the populations and the refined components (docs/fsp.md); exploit --refined DIR "
      "checks it, export --refined DIR and eval RUN:refined=DIR play it");
  cmd->add_option("--run", args->run, "run folder")->required();
  cmd->add_option("--iteration", args->iteration,
                  "the averages of iteration k (default: the final averages)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--weights", args->weights,
                  "refine these mixtures of the iteration's populations instead: a CSV "
                  "'slot,ego,opp' (stlgame meta-game --weights-out)");
  cmd->add_option("--objective", args->objective,
                  "value (each component plays the other's mixture) | exploitability (the "
                  "components counter an exploiter each that trains beside them)")
      ->capture_default_str();
  cmd->add_option("--exploiter-steps", args->exploiter_steps,
                  "with --objective exploitability: the exploiters' own Adam steps before each "
                  "joint step")
      ->capture_default_str();
  cmd->add_option("--epochs", args->epochs, "simultaneous Adam steps")->capture_default_str();
  cmd->add_option("--lr", args->lr, "Adam learning rate (default: the run's)");
  cmd->add_option("--temperature", args->temperature,
                  "train with LSE at these temperatures, the objective their mean (default: "
                  "the run's training semantics)")
      ->delimiter(',');
  cmd->add_option("--out", args->out, "new folder (default RUN/refined_K)");
  cmd->callback([args]() { run_refine(*args); });
}

void register_meta_game_command(CLI::App& app) {
  auto args = std::make_shared<MetaGameArgs>();
  CLI::App* cmd = app.add_subcommand(
      "meta-game",
      "the restricted game of a run: every ego population member against every opp member, "
      "as CSV, and its Nash equilibrium");
  cmd->add_option("--run", args->run, "run folder")->required();
  cmd->add_option("--iteration", args->iteration,
                  "the populations of iteration k (default: the final ones)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--out", args->out, "CSV file (default RUN/meta_game_K.csv)");
  cmd->add_option("--nash-equilibria", args->equilibria,
                  "the mean of N equilibria (the LP's vertex and N-1 from shuffled copies of "
                  "the game; degenerate games have many), default the run's --nash-equilibria")
      ->check(CLI::PositiveNumber);
  CLI::Option* entropy_gap = cmd->add_option(
      "--entropy-gap", args->entropy_gap,
      "also solve the entropy-regularized (logit) equilibrium that gives up this "
      "much against the population's members (its gap, e.g. 0.01), which spreads "
      "over the near-equilibrium members; --weights-out then writes it (default: the run's "
      "--nash-entropy-gap; 0: none)");
  cmd->add_option("--weights-out", args->weights_out,
                  "also write the equilibrium's weights, CSV 'slot,ego,opp'");
  cmd->add_option("--pure-weights-out", args->pure_weights_out,
                  "also write the best single members (the ego's max-min, the opp's min-max "
                  "member) as weights, CSV 'slot,ego,opp'");
  cmd->callback([args, entropy_gap]() {
    args->entropy_gap_given = entropy_gap->count() > 0;
    run_meta_game(*args);
  });
}

}  // namespace stlgame::apps
