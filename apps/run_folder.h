// An FSP run folder (written by `stlgame fsp`, layout in apps/cmd_fsp.cc) as the commands
// that use its policies read it: `export`, `eval`, `br`, `exploit`, `meta-game` and
// `refine`, and the folders `stlgame refine` writes from a run. RunFolder and RefinedFolder
// only read. Beside them: the run's settings turned into trainer options (the same for
// `fsp` and for the commands that train against a run), and the two files `fsp` and
// `meta-game` write, state.json and weights files.
//
// A run's policies are named by a selection string:
//   avg       the final average (weights of the last finished iteration)
//   avg=k     the averages of iteration k (k FSP updates: the first 1 + N k population
//             members, N = keep_restarts, 1 by default, and one more under the robust
//             rule: members_per_iteration), k in 0..done
//   avg=i-j   the mean of the averages of iterations i..j (a tail mean: a mixture over the
//             populations of iteration j, never more exploitable than those averages are
//             on average, docs/fsp.md "Smoothed averages")
//   br=k      the single policy of the BR computed in FSP iteration k - 1 (k >= 1:
//             policies/ROLE_00s.pt with s = 1 + N (k - 1), s = k when N = 1; 0: the
//             initial random policy). The runners-up kept by --keep-restarts are the
//             slots after it; they are components of the averages.
//   brs=i-j   the uniform mixture of br=i .. br=j
//   weights=F the role's column of a mixture file over the run's population slots
//             (`stlgame meta-game --weights-out`)
//   refined=D the profile of a `stlgame refine` folder D of this run: D/weights.csv over
//             the populations of the iteration it refined and its components after them
#pragma once

#include <ATen/core/Tensor.h>

#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>

#include "apps/fsp_config.h"
#include "envs/scenario.h"
#include "policies/lstm_policy.h"
#include "trainers/best_response.h"
#include "trainers/fictitious_play.h"
#include "trainers/ppo.h"
#include "trainers/stl_fsp.h"

namespace stlgame::apps {

// The trainers a run's settings imply. The PPO budget matches the gradient BR's unless
// ppo_episodes > 0 fixes it.
at::ScalarType scalar_type(const FspConfig& config);
trainers::GradientBrOptions gradient_options(const FspConfig& config);
// The gradient BR's training semantics: `semantics` (hard | lse) at each temperature.
std::vector<stl::RobustnessOptions> training_semantics(const std::string& semantics,
                                                       const std::vector<double>& temperatures);
trainers::PpoOptions ppo_options(const FspConfig& config);
std::unique_ptr<trainers::BestResponseOracle> make_oracle(const FspConfig& config);
// The FSP problem's options a run's settings imply (trainers::StlFspProblem).
trainers::StlFspOptions fsp_options(const FspConfig& config);
// The population members a run adds per iteration (StlFspOptions::members_per_iteration).
size_t members_per_iteration(const FspConfig& config);

// RUN/state.json: the mixture weights and the per-iteration log. Written atomically;
// read_state checks that the weights match the history, with `members_per_iteration`
// population members per iteration (UserError otherwise).
void write_state(const std::string& dir, const trainers::FspState& state);
trainers::FspState read_state(const std::string& dir, size_t members_per_iteration);
// One iteration's log entry as JSON (state.json, summary.json, exploit results).
nlohmann::json summary_json(const trainers::IterationSummary& s);

// A run's best iterate by its own estimate: of the `window` logged iterations ending at
// `last` (-1: the last logged, history.size() - 1), the one whose averages have the lowest
// logged exploitability (exploitability.csv: the run's own BRs against them), the earliest
// on ties. No check takes part in choosing it. `history` is the run's log, one entry per
// iteration in order. UserError naming `flag` and the run folder `dir` if the final
// averages (never answered in the run) are asked for, or unless 1 <= window <= last + 1.
struct BestIterate {
  int iteration = 0;                               // the chosen one
  int first = 0, last = 0;                         // the window it was chosen from
  double logged = 0;                               // its logged exploitability
  int window() const { return last - first + 1; }  // its size
  std::string describe() const;                    // for the commands' logs
};
BestIterate best_logged_iterate(const std::vector<trainers::IterationSummary>& history, int last,
                                int window, const std::string& flag, const std::string& dir);

// The window `stlgame fsp` reports its best iterate over (summary.json, and the commands
// that check and export it): docs/fsp.md, "The run's best iterate".
constexpr int kDeployWindow = 10;

struct RunFolder {
  std::string dir;
  FspConfig config;         // RUN/config.yaml, read strictly and validated
  envs::Scenario scenario;  // RUN/scenario.yaml
  int64_t init = 0;
  trainers::AveragingRule averaging = trainers::AveragingRule::kUniform;
  // gradient-BR options from the run's settings (dtype, semantics, epochs, ...); for a
  // --br ppo run too, since `stlgame br` trains gradient BRs against any run
  trainers::GradientBrOptions br;
  trainers::FspState state;  // RUN/state.json: the final averages and the per-iteration log
  int done() const { return state.next_iteration(); }  // finished iterations
  // Members of each population after k iterations (the averages of iteration k have this
  // many weights), and the population slot of the BR computed in iteration k - 1 (br=k).
  size_t population_size(int k) const;
  int best_response_slot(int k) const;

  // UserError if `dir` is not a run folder or its files do not read.
  static RunFolder open(const std::string& dir);
  // UserError naming `command` if this run's members are stochastic (--action-noise): only
  // fsp, exploit and meta-game play them with their noise so far.
  void refuse_stochastic(const std::string& command) const;

  // The iteration a command's --iteration names: `requested` (-1: the final averages,
  // done()); UserError if it is past the finished iterations.
  int iteration(int requested) const;
  // best_logged_iterate (above) over this run's log.
  BestIterate best_logged_iteration(int last, int window, const std::string& flag) const;

  // `role`'s average of iteration k (k in 0..done): the weights the BRs of iteration k
  // answered, as logged in state.json (k = done: the final averages). State files from
  // before that log rebuild them; under the 'nash' rule by solving the restricted game.
  std::vector<double> average_weights(int k, trainers::Role role) const;
  // The mean of `role`'s averages of iterations first..last (0 <= first <= last <= done),
  // over the population_size(last) slots: the averages of an iteration weight only the
  // members it had, and the populations only grow.
  std::vector<double> mean_average_weights(int first, int last, trainers::Role role) const;
  policies::LstmStack policy(trainers::Role role, int index, at::TensorOptions options) const;
};

// A folder `stlgame refine` wrote from a run (layout in apps/cmd_analysis.cc): a profile over
// the run's populations of one iteration and `components` refined policies a side after
// them, DIR/policies/ROLE_00c.pt, with its mixtures in DIR/weights.csv.
struct RefinedFolder {
  static constexpr const char* kFile = "refine.json";  // its source, settings and results
  std::string dir;
  int iteration = 0;      // the iteration whose populations it refined
  size_t population = 0;  // their members a side; the components are the slots after them
  size_t components = 0;
  size_t slots() const { return population + components; }
  std::string weights_path() const { return dir + "/weights.csv"; }
  std::string component_path(trainers::Role role, size_t c) const;

  // Reads DIR/refine.json and checks that the folder refines `run`'s populations: its
  // iteration is one the run finished, with as many members, whose parameters sum to its
  // population_checksum (when it has one). UserError otherwise, naming `what` (the flag)
  // when DIR is no refine folder.
  static RefinedFolder open(const RunFolder& run, const std::string& dir, const std::string& what);
};

// The sum of every parameter of both populations (in float64): what refine.json records
// of the populations it refined (population_checksum), so that a refined profile is never
// played over another run's (or another iteration's) populations of the same size. A
// recorded sum matches within 1e-6 of the sum of the parameters' magnitudes: summation
// order, and so round-off, differs between machines and versions (folders of Session 32
// recorded float32 sums).
struct PopulationChecksum {
  double sum = 0, magnitude = 0;
  bool matches(double recorded) const;
};
PopulationChecksum population_checksum(const std::vector<policies::LstmStack>& ego,
                                       const std::vector<policies::LstmStack>& opp);

struct RunSelection {
  enum class Kind { kAverage, kBestResponse, kBestResponses, kWeights, kRefined };
  Kind kind = Kind::kAverage;
  // avg: -1, -1 (the final); avg=k: k, k; avg=i-j: i, j (the mean of the averages);
  // br=k: k, k; brs=i-j: i, j
  int first = -1, last = -1;
  std::string path;  // weights=FILE: a mixture file (read_weights_csv); refined=DIR: the folder
  std::string text;
};

// Parses a selection string (see above); UserError naming `what` otherwise.
RunSelection parse_run_selection(const std::string& text, const std::string& what);
// Whether `text` starts with a selection's key (avg, br, brs, weights, refined), as the
// part after DIR: in `eval --ego DIR:SELECTION` does (a policy file's name otherwise).
bool is_run_selection(const std::string& text);
// The first iteration of the tail mean of the `window` averages ending at iteration k,
// k - window + 1; UserError naming `flag` unless 1 <= window <= k + 1.
int tail_first_iteration(int k, int window, const std::string& flag);
// The selection of the mean of the `window` averages ending at iteration k (-1: the final
// averages; window 1: avg=k alone), as a command's --iteration and --tail name it.
RunSelection tail_selection(const RunFolder& run, int k, int window, const std::string& flag);

// The selected mixture of `role`'s policies (a single policy is a mixture of one).
// UserError if an index is out of the run's range.
policies::MixturePolicy select_policy(const RunFolder& run, trainers::Role role,
                                      const RunSelection& selection, at::TensorOptions options,
                                      const std::string& what);

// Text for logs and file metadata, e.g. "runs/x:avg=20 (ego, 21 components)".
std::string describe(const RunFolder& run, trainers::Role role, const RunSelection& selection);

// "ego" | "opp" -> Role; UserError naming `what` otherwise.
trainers::Role parse_role(const std::string& text, const std::string& what);

// A mixture file: "slot,ego,opp" then one row per population slot 0..n-1 with the two
// players' weights (each >= 0, each column summing to 1 within 1e-6), as `stlgame
// meta-game --weights-out` writes them. UserError naming the file and line otherwise.
std::pair<std::vector<double>, std::vector<double>> read_weights_csv(const std::string& path);
// Writes one (atomically), the weights with 17 digits so that they read back exactly.
void write_weights_csv(const std::string& path, const std::vector<double>& ego,
                       const std::vector<double>& opp);

}  // namespace stlgame::apps
