// Commands that write policy files from a run folder:
//
//   stlgame export --run DIR --role ego|opp [--iteration k [--tail W | --best-of W] | --br k |
//   --weights F.csv | --refined R] --out FILE.pt
//       a run's average (the mean of its last W averages, one of its BRs, a mixture file's
//       or a `stlgame refine` folder's profile) as a self-contained TorchScript module
//       (policies/torchscript_policy.h, docs/torchscript.md);
//   stlgame br --run DIR --role ego|opp --against SELECTION --out FILE.pt [--temperature T,...]
//       a fresh gradient best response against a chosen mixture of the other player's
//       policies of a run (e.g. the seen opponents of the Table 1 experiment), written as
//       TorchScript so that `stlgame eval` plays it like any other policy file.
#include <ATen/ATen.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>

#include "apps/commands.h"
#include "apps/run_folder.h"
#include "policies/torchscript_policy.h"
#include "stlgame/error.h"
#include "stlgame/io/files.h"
#include "stlgame/io/yaml_config.h"
#include "trainers/best_response.h"

namespace stlgame::apps {
namespace {

using trainers::Role;

struct ExportArgs {
  std::string run, role, out;
  int iteration = -1;
  int br = -1;
  int tail = 1;         // the mean of the last `tail` averages up to the iteration
  std::string weights;  // a mixture file instead of the run's averages
  std::string refined;  // a `stlgame refine` folder of the run: its profile instead
  int best_of = 0;      // > 0: the best logged of the last `best_of` iterations
};

void run_export(const ExportArgs& args) {
  const Role role = parse_role(args.role, "--role");
  io::check_writable(args.out, "--out");
  const RunFolder run = RunFolder::open(args.run);
  run.refuse_stochastic("export");
  RunSelection sel;
  const char* flag = args.br >= 0            ? "--br"
                     : !args.weights.empty() ? "--weights"
                     : !args.refined.empty() ? "--refined"
                                             : "--iteration";
  if (args.br >= 0) {
    sel = parse_run_selection("br=" + std::to_string(args.br), flag);
  } else if (!args.weights.empty()) {
    sel = parse_run_selection("weights=" + args.weights, flag);
  } else if (!args.refined.empty()) {
    sel = parse_run_selection("refined=" + args.refined, flag);
  } else if (args.best_of != 0) {
    const BestIterate best = run.best_logged_iteration(args.iteration, args.best_of, "--best-of");
    std::fprintf(stderr, "[export] %s (--best-of %d)\n", best.describe().c_str(), args.best_of);
    sel = parse_run_selection("avg=" + std::to_string(best.iteration), "--best-of");
  } else {
    sel = tail_selection(run, args.iteration, args.tail, "--tail");
  }
  const auto options = at::TensorOptions().dtype(run.br.dtype);
  const policies::MixturePolicy policy = select_policy(run, role, sel, options, flag);
  const std::string source = describe(run, role, sel);
  policies::export_torchscript(
      policy.stack, policy.weights, run.scenario.observation_scale, run.scenario.observation_squash,
      policies::scenario_metadata(run.scenario, args.role, source), args.out);
  std::printf("exported %s: %lld component%s, scenario %s\nwritten: %s\n", source.c_str(),
              static_cast<long long>(policy.stack.count()), policy.stack.count() == 1 ? "" : "s",
              run.scenario.name.c_str(), args.out.c_str());
}

struct BrArgs {
  std::string run, role, against, out;
  int epochs = -1, restarts = -1;
  uint64_t seed = 12345;
  std::vector<double> temperature;  // LSE temperatures; empty: the run's training semantics
};

void run_br(const BrArgs& args) {
  const Role role = parse_role(args.role, "--role");
  const Role other = role == Role::kEgo ? Role::kOpp : Role::kEgo;
  io::check_writable(args.out, "--out");
  const RunFolder run = RunFolder::open(args.run);
  run.refuse_stochastic("br");
  const RunSelection sel = parse_run_selection(args.against, "--against");
  trainers::GradientBrOptions br = run.br;
  if (args.epochs != -1) br.epochs = args.epochs;
  if (args.restarts != -1) br.restarts = args.restarts;
  if (br.epochs < 1 || br.restarts < 1) throw UserError("--epochs and --restarts must be >= 1");
  if (!args.temperature.empty()) {
    check_temperatures(args.temperature);
    br.train_semantics = training_semantics("lse", args.temperature);
  }
  br.warm_start = false;
  const auto options = at::TensorOptions().dtype(br.dtype);
  const policies::MixturePolicy opponent = select_policy(run, other, sel, options, "--against");
  const std::string against = describe(run, other, sel);

  trainers::BrRequest req;
  req.scenario = &run.scenario;
  req.init = run.init;
  req.role = role;
  req.opponent = &opponent;
  req.seed = args.seed;
  req.progress = [](const trainers::BrProgress& p) {
    if (p.epoch % 50 == 0 || p.epoch == p.epochs) {
      std::fprintf(stderr, "[br] %s epoch %d/%d best %.4f\n", trainers::to_string(p.role).c_str(),
                   p.epoch, p.epochs, p.best_value);
    }
  };
  std::fprintf(stderr,
               "[br] training a gradient BR (%s, %d restarts x %d epochs, each under %zu "
               "training semantics) against %s\n",
               args.role.c_str(), br.restarts, br.epochs, br.train_semantics.size(),
               against.c_str());
  const auto start = std::chrono::steady_clock::now();
  const trainers::BestResponse result = trainers::GradientBestResponse(br).train(req);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const std::string source = "gradient BR (" + args.role + ") against " + against;
  policies::export_torchscript(
      result.policy, {1.0}, run.scenario.observation_scale, run.scenario.observation_squash,
      policies::scenario_metadata(run.scenario, args.role, source), args.out);
  std::printf(
      "BR %s against %s: expected hard %s %.4f (best epoch %d, restart %d), %.1f s\nwritten: "
      "%s\n",
      args.role.c_str(), against.c_str(), role == Role::kEgo ? "rho" : "-rho", result.value,
      result.best_epoch, result.best_restart, seconds, args.out.c_str());
}

}  // namespace

void register_export_command(CLI::App& app) {
  auto args = std::make_shared<ExportArgs>();
  CLI::App* cmd = app.add_subcommand(
      "export",
      "write a run's average policy (or one BR, or a refined profile) as a self-contained "
      "TorchScript file");
  cmd->add_option("--run", args->run, "run folder")->required();
  cmd->add_option("--role", args->role, "ego | opp")->required();
  CLI::Option* it = cmd->add_option("--iteration", args->iteration,
                                    "the averages of iteration k (default: the final averages)")
                        ->check(CLI::NonNegativeNumber);
  CLI::Option* br =
      cmd->add_option("--br", args->br,
                      "the single BR of iteration k - 1 instead (0 = the initial policy)")
          ->check(CLI::NonNegativeNumber);
  CLI::Option* weights =
      cmd->add_option("--weights", args->weights,
                      "the role's mixture in this file instead (CSV 'slot,ego,opp', e.g. the "
                      "mean of several equilibria from meta-game --weights-out)");
  CLI::Option* tail =
      cmd->add_option("--tail", args->tail,
                      "the mean of the run's last W averages up to the iteration (W = 10: "
                      "iterations k-9..k)")
          ->capture_default_str();
  CLI::Option* refined = cmd->add_option(
      "--refined", args->refined,
      "the profile of this `stlgame refine` folder of the run instead (its weights.csv over "
      "the populations it refined and its components)");
  it->excludes(br);
  weights->excludes(it)->excludes(br);
  tail->excludes(br)->excludes(weights);
  refined->excludes(it)->excludes(br)->excludes(weights)->excludes(tail);
  cmd->add_option("--best-of", args->best_of,
                  "the averages of the iteration with the lowest logged exploitability among "
                  "the last W up to --iteration (default: up to the last logged)")
      ->excludes(br)
      ->excludes(weights)
      ->excludes(refined)
      ->excludes(tail);
  cmd->add_option("--out", args->out, "the TorchScript file to write (e.g. nash_ego.pt)")
      ->required();
  cmd->callback([args]() { run_export(*args); });
}

void register_br_command(CLI::App& app) {
  auto args = std::make_shared<BrArgs>();
  CLI::App* cmd = app.add_subcommand(
      "br",
      "train a fresh gradient best response against a mixture of a run's policies and write "
      "it as TorchScript");
  cmd->add_option("--run", args->run, "run folder")->required();
  cmd->add_option("--role", args->role, "the player to train: ego | opp")->required();
  cmd->add_option("--against", args->against,
                  "the other player's policies: avg, avg=K, avg=I-J (mean of the averages), br=K, "
                  "brs=I-J (uniform), "
                  "weights=FILE.csv (meta-game --weights-out) or refined=DIR (a refine folder)")
      ->required();
  cmd->add_option("--out", args->out, "the TorchScript file to write")->required();
  cmd->add_option("--epochs", args->epochs, "BR epochs (default: the run's)");
  cmd->add_option("--restarts", args->restarts, "BR initialisations (default: the run's)");
  cmd->add_option("--seed", args->seed, "seed of the BR's initialisation")->capture_default_str();
  cmd->add_option("--temperature", args->temperature,
                  "train with LSE at these temperatures (e.g. 10,30,100: every initialisation "
                  "once at each; default: the run's training semantics)")
      ->delimiter(',');
  cmd->callback([args]() { run_br(*args); });
}

}  // namespace stlgame::apps
