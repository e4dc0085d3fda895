// Every setting of an FSP run: the one list of fields that `stlgame fsp` writes to
// RUN/config.yaml and that --resume, `exploit`, `export`, `eval` and the fuzz target read
// back, with its validation. Torch-free (the fuzz target links only the readers); the
// trainers a config implies are built in apps/run_folder.h.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace stlgame::apps {

// The command-line flag of a config key: "ppo_lr" -> "--ppo-lr".
std::string flag_name(const std::string& key);

// Refuses an empty --temperature list or a value that is not > 0 and finite.
void check_temperatures(const std::vector<double>& temperatures);

// Refuses an entropy gap (`flag`: --nash-entropy-gap, meta-game's --entropy-gap) that is
// neither 0 (the LP's equilibrium) nor at least trainers::kMinEntropyGap and finite.
void check_entropy_gap(double gap, const std::string& flag);

// Every setting of a run. Written to RUN/config.yaml and read back by --resume.
struct FspConfig {
  std::string scenario;  // path as given
  int64_t init = 0;
  int iterations = 50;
  std::string br = "grad";
  uint64_t seed = 0;
  std::string averaging = "uniform";
  int epochs = 200;
  double lr = 1e-3;
  int restarts = 4;
  bool warm_start = false;
  std::string warm_start_from = "previous";  // previous | best (the best population member)
  int warm_start_members = 1;  // with best: the restarts started from the best members
  int keep_restarts = 1;       // population members per BR: the BR and its best runners-up
  int nash_equilibria = 1;     // with averaging nash: equilibria averaged (1: the LP's vertex)
  double nash_step = 1.0;      // with averaging nash: the averages' step toward the equilibrium
  // with averaging nash: > 0 makes the averages the restricted game's entropy-regularized
  // equilibrium with this gap instead of its LP's (0)
  double nash_entropy_gap = 0;
  std::string train_semantics = "lse";
  // LSE temperatures; with several, every BR initialisation trains once at each (the
  // file holds a number for one, a list for several).
  std::vector<double> temperature{10.0};
  int64_t opponent_samples = 0;
  // > 0: gradient BRs train from the pair's initial states plus Gaussian noise of this std
  // times observation_scale, per state component (GradientBrOptions::init_noise)
  double init_noise = 0;
  // > 0: stochastic components with --br grad: every population member plays with per-step
  // Gaussian noise of this std on its pre-squash action, expectations taken over
  // noise_samples sequences a player (trainers::StlFspOptions::action_noise)
  double action_noise = 0;
  int64_t noise_samples = 8;
  // with averaging robust: the soft-min temperature over the other's population at which
  // the robust members train (trainers::StlFspOptions::robust_temperature)
  double robust_temperature = 50;
  // with opponent_samples, init_noise or action_noise: epochs between exact judgements
  int select_every = 10;
  int64_t hidden = 32;
  std::string dtype = "float32";
  bool parallel_brs = true;
  int plot_samples = 12;
  // --br ppo (docs/ppo.md). The budget matches the gradient BR's (--epochs, --restarts,
  // --opponent-samples) unless ppo_episodes > 0 fixes it.
  int64_t ppo_episodes = 0;
  int64_t ppo_episodes_per_update = 32;
  int ppo_update_epochs = 10;
  int ppo_minibatches = 4;
  double ppo_lr = 3e-4;
  bool ppo_anneal_lr = true;
  double ppo_gamma = 0.99;
  double ppo_gae_lambda = 0.95;
  double ppo_clip = 0.2;
  double ppo_ent_coef = 0.0;
  double ppo_vf_coef = 0.5;
  double ppo_max_grad_norm = 0.5;
  double ppo_target_kl = 0.0;
  double ppo_init_log_std = 0.0;

  // YAML text of every field (defaults included).
  std::string to_yaml() const;
  // Every field's key (as in config.yaml) and its value as YAML text.
  std::map<std::string, std::string> fields() const;
  // Every key is read strictly: an unknown key or a wrong type is a UserError naming it;
  // a missing key keeps its default.
  static FspConfig from_yaml(const std::string& text, const std::string& source);
  // Refuses bad settings before any work starts; each message names the flag.
  void validate() const;
  // Refuses a key set on the command line (`given`, config.yaml spelling) that this run's
  // trainer never reads: the gradient BR's optimiser and training semantics with --br ppo,
  // the --ppo-* settings with --br grad, and the budget flags --br ppo reads only when
  // --ppo-episodes is 0. Otherwise config.yaml would record a setting that did nothing.
  void check_given_flags_apply(const std::vector<std::string>& given) const;
};

}  // namespace stlgame::apps
