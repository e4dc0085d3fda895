#include "trainers/stl_fsp.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cstdio>
#include <exception>
#include <limits>
#include <numeric>
#include <thread>

#include "stlgame/error.h"
#include "stlgame/threads.h"

namespace stlgame::trainers {

std::pair<BestResponse, BestResponse> train_best_responses(const BestResponseOracle& oracle,
                                                           const BrRequest& ego_req,
                                                           const BrRequest& opp_req,
                                                           bool parallel) {
  BestResponse ego_br, opp_br;
  if (!parallel) {
    ego_br = oracle.train(ego_req);
    opp_br = oracle.train(opp_req);
    return {std::move(ego_br), std::move(opp_br)};
  }
  // The two BRs are independent; at these sizes each is bound by op dispatch on one core,
  // so two threads nearly halve the wall time. The cores are split between them, BLAS
  // pool included (stlgame/threads.h).
  const ScopedThreadSplit split(2);
  std::exception_ptr error;
  std::thread worker([&]() {
    try {
      split.enter_worker();
      opp_br = oracle.train(opp_req);
    } catch (...) {
      error = std::current_exception();
    }
  });
  try {
    ego_br = oracle.train(ego_req);
  } catch (...) {
    worker.join();
    throw;
  }
  worker.join();
  if (error) std::rethrow_exception(error);
  return {std::move(ego_br), std::move(opp_br)};
}

std::vector<double> population_payoffs(const envs::Scenario& scenario, int64_t init,
                                       const std::vector<policies::LstmStack>& ego,
                                       const std::vector<policies::LstmStack>& opp,
                                       at::TensorOptions options, int64_t* simulated_steps) {
  const PairBatch all =
      weighted_pairs(std::vector<double>(ego.size(), 1.0), std::vector<double>(opp.size(), 1.0));
  return pair_robustness(scenario, init, policies::LstmStack::concat(ego),
                         policies::LstmStack::concat(opp), all, options, simulated_steps);
}

std::vector<int64_t> played_members(const std::vector<double>& weights) {
  std::vector<int64_t> members;
  for (size_t i = 0; i < weights.size(); ++i) {
    if (weights[i] > 0) members.push_back(static_cast<int64_t>(i));
  }
  return members;
}

policies::MixturePolicy played_mixture(const std::vector<policies::LstmStack>& parts,
                                       const std::vector<double>& weights) {
  STLGAME_CHECK(parts.size() == weights.size(), "one weight per component");
  std::vector<policies::LstmStack> kept;
  std::vector<double> kept_weights;
  for (const int64_t i : played_members(weights)) {
    kept.push_back(parts[static_cast<size_t>(i)]);
    kept_weights.push_back(weights[static_cast<size_t>(i)]);
  }
  STLGAME_CHECK(!kept.empty(), "a mixture with weight");
  return {policies::LstmStack::concat(kept), kept_weights};
}

std::string StlFspProblem::policy_path(const std::string& dir, Role role, size_t index) {
  char name[32];
  std::snprintf(name, sizeof name, "%s_%03zu.pt", role == Role::kEgo ? "ego" : "opp", index);
  return dir + "/" + name;
}

uint64_t StlFspProblem::derived_seed(uint64_t seed, size_t index, Role role) {
  // splitmix64 of (seed, index, role): independent streams per policy.
  uint64_t z = seed * 0x9E3779B97F4A7C15ull + index * 2 + (role == Role::kEgo ? 0 : 1) + 1;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return (z ^ (z >> 31)) >> 1;  // keep it positive for generators that take int64
}

StlFspProblem::StlFspProblem(const envs::Scenario& scenario, const BestResponseOracle& oracle,
                             StlFspOptions options, std::string policy_dir,
                             BrProgressCallback progress)
    : scenario_(scenario),
      oracle_(oracle),
      options_(options),
      policy_dir_(std::move(policy_dir)),
      progress_(std::move(progress)) {
  // Validates the pair before any work starts.
  scenario_.initial_states(options_.init, 1, at::TensorOptions().dtype(options_.dtype));
  const policies::LstmShape shape{2 * scenario.game->state_dim(), scenario.game->action_dim(),
                                  options_.hidden};
  for (Role role : {Role::kEgo, Role::kOpp}) {
    at::Generator gen = at::detail::createCPUGenerator(derived_seed(options_.seed, 0, role));
    policies::LstmStack initial =
        policies::LstmStack::random(1, shape, gen, at::TensorOptions().dtype(options_.dtype));
    if (!policy_dir_.empty()) initial.save(policy_path(policy_dir_, role, 0));
    (role == Role::kEgo ? ego_ : opp_).push_back(initial);
    (role == Role::kEgo ? ego_noise_ : opp_noise_).push_back(options_.action_noise);
  }
  STLGAME_CHECK(options_.action_noise >= 0 && options_.noise_samples >= 1,
                "action noise >= 0 over at least one sample");
  if (options_.action_noise > 0) {
    // A stream of its own: the seed's policies and BRs draw from derived_seed(seed, i, role).
    bank_ = NoiseBank::draw(scenario_, options_.noise_samples,
                            derived_seed(options_.seed ^ 0x6E6F697365ull, 0, Role::kEgo),
                            at::TensorOptions().dtype(options_.dtype));
  }
}

void StlFspProblem::load_populations_from(const std::string& dir, size_t count) {
  const auto options = at::TensorOptions().dtype(options_.dtype);
  payoffs_.clear();
  payoff_size_ = 0;
  // Iterations 0..k-1 evaluated the restricted game of these members; before iteration 0
  // (count 1) nothing was evaluated yet. The robust members' warm starts evaluate it at the
  // start of an iteration, so there iteration k - 1 evaluated it without its own members.
  const size_t m = members_per_iteration();
  loaded_size_ = !options_.robust_members ? (count > 1 ? count : 0) : (count > m ? count - m : 0);
  for (Role role : {Role::kEgo, Role::kOpp}) {
    auto& pop = role == Role::kEgo ? ego_ : opp_;
    pop.clear();
    // (the run's members: all stochastic when it is)
    (role == Role::kEgo ? ego_noise_ : opp_noise_).assign(count, options_.action_noise);
    for (size_t i = 0; i < count; ++i) {
      const std::string path = policy_path(dir, role, i);
      policies::LstmStack stack = policies::LstmStack::load(path, options);
      check_loaded_policy(stack, path);
      pop.push_back(std::move(stack));
    }
  }
}

void StlFspProblem::append_members(const std::vector<policies::LstmStack>& ego,
                                   const std::vector<policies::LstmStack>& opp,
                                   const std::vector<std::string>& paths) {
  STLGAME_CHECK(ego.size() == opp.size() && paths.size() == 2 * ego.size(),
                "as many members for each population, a path each");
  for (size_t i = 0; i < ego.size(); ++i) {
    check_loaded_policy(ego[i], paths[2 * i]);
    check_loaded_policy(opp[i], paths[2 * i + 1]);
    ego_.push_back(ego[i]);
    opp_.push_back(opp[i]);
    ego_noise_.push_back(options_.action_noise);
    opp_noise_.push_back(options_.action_noise);
  }
}

// A checkpoint from elsewhere (another game, hidden size or a hand-made file) would fail
// deep inside a rollout, or give NaN robustness; refuse it here, naming the file.
void StlFspProblem::check_loaded_policy(const policies::LstmStack& stack,
                                        const std::string& path) const {
  const policies::LstmShape want{2 * scenario_.game->state_dim(), scenario_.game->action_dim(),
                                 options_.hidden};
  const policies::LstmShape got = stack.shape();
  const int64_t h = want.hidden;
  const bool ok = stack.count() == 1 && got.obs_dim == want.obs_dim &&
                  got.action_dim == want.action_dim && got.hidden == h &&
                  stack.w.sizes() == at::IntArrayRef({1, 4 * h, want.obs_dim + h}) &&
                  stack.b.sizes() == at::IntArrayRef({1, 4 * h}) &&
                  stack.head_w.sizes() == at::IntArrayRef({1, want.action_dim, h}) &&
                  stack.head_b.sizes() == at::IntArrayRef({1, want.action_dim});
  if (!ok) {
    throw UserError("policy checkpoint '" + path + "' does not match this run: it holds " +
                    std::to_string(stack.count()) + " policy(ies) with obs " +
                    std::to_string(got.obs_dim) + ", actions " + std::to_string(got.action_dim) +
                    ", hidden " + std::to_string(got.hidden) + "; the run needs 1 with " +
                    std::to_string(want.obs_dim) + ", " + std::to_string(want.action_dim) + ", " +
                    std::to_string(h));
  }
  for (const auto& t : stack.parameters()) {
    if (!at::isfinite(t).all().item<bool>()) {
      throw UserError("policy checkpoint '" + path + "' holds non-finite (NaN or Inf) weights");
    }
  }
}

policies::MixturePolicy StlFspProblem::mixture(Role role,
                                               const std::vector<double>& weights) const {
  const auto& pop = population(role);
  STLGAME_CHECK(weights.size() <= pop.size(), "more weights than policies");
  policies::MixturePolicy m =
      played_mixture({pop.begin(), pop.begin() + static_cast<ptrdiff_t>(weights.size())}, weights);
  if (options_.action_noise > 0) {
    const auto& noise = role == Role::kEgo ? ego_noise_ : opp_noise_;
    for (const int64_t i : played_members(weights)) m.noise.push_back(noise[i]);
  }
  return m;
}

std::optional<policies::LstmStack> StlFspProblem::previous_best_response(Role role) const {
  const auto& pop = population(role);
  const size_t added = members_per_iteration();  // after pi_0; the BR first
  if (pop.size() <= added) return std::nullopt;
  return pop[pop.size() - added];
}

void StlFspProblem::add_best_responses(const std::vector<double>& ego_weights,
                                       const std::vector<double>& opp_weights, int iteration) {
  (void)iteration;  // the populations' sizes say where the new members go
  STLGAME_CHECK(ego_.size() == opp_.size(), "populations of one size");
  // The robust members' warm starts (used when the oracle warm-starts): the previous robust
  // member, or with warm_from_best_member the members with the best worst cases in the
  // restricted game of whole iterations, ranked before the BRs join it.
  std::optional<policies::LstmStack> robust_warm[2];
  if (options_.robust_members) {
    for (const Role role : {Role::kEgo, Role::kOpp}) {
      auto& warm = robust_warm[role == Role::kEgo ? 0 : 1];
      if (!options_.warm_from_best_member) {
        if (population(role).size() > 1) warm = population(role).back();
        continue;
      }
      warm = members(role, best_guaranteed_members(role, options_.warm_members));
    }
  }
  const size_t index = ego_.size();  // population slot of the new BRs
  const policies::MixturePolicy ego_avg = mixture(Role::kEgo, ego_weights);
  const policies::MixturePolicy opp_avg = mixture(Role::kOpp, opp_weights);
  BrRequest ego_req = request(Role::kEgo, opp_avg, index, previous_best_response(Role::kEgo));
  BrRequest opp_req = request(Role::kOpp, ego_avg, index, previous_best_response(Role::kOpp));
  for (BrRequest* req : {&ego_req, &opp_req}) {
    req->trainee_noise = best_response_noise();
    if (options_.action_noise > 0) req->noise_bank = &bank_;
  }
  if (options_.warm_from_best_member) {
    ego_req.warm_start =
        members(Role::kEgo, best_members(Role::kEgo, opp_weights, options_.warm_members));
    opp_req.warm_start =
        members(Role::kOpp, best_members(Role::kOpp, ego_weights, options_.warm_members));
  }

  auto [ego_br, opp_br] =
      train_best_responses(oracle_, ego_req, opp_req, options_.parallel_best_responses);
  for (auto* br : {&ego_br, &opp_br}) simulated_steps_ += br->simulated_steps;
  const size_t keep = options_.keep_restarts;
  for (const Role role : {Role::kEgo, Role::kOpp}) {
    const BestResponse& br = role == Role::kEgo ? ego_br : opp_br;
    std::vector<policies::LstmStack> members{br.policy};
    if (keep > 1) {
      STLGAME_CHECK(br.ranked.size() >= keep, "the oracle ranks fewer restarts than it keeps");
      for (size_t j = 1; j < keep; ++j) members.push_back(br.ranked[j].policy);
    }
    auto& pop = role == Role::kEgo ? ego_ : opp_;
    for (size_t j = 0; j < members.size(); ++j) {
      if (!policy_dir_.empty()) members[j].save(policy_path(policy_dir_, role, index + j));
      pop.push_back(members[j]);
      (role == Role::kEgo ? ego_noise_ : opp_noise_).push_back(best_response_noise());
    }
  }
  last_ego_ = std::move(ego_br);
  last_opp_ = std::move(opp_br);
  if (!options_.robust_members) return;

  // Each robust member faces the other's whole population, uniformly weighted (the worst
  // case reads only the support), in the slot after the BRs' members.
  const size_t slot = ego_.size();
  const policies::MixturePolicy every_ego =
      mixture(Role::kEgo, std::vector<double>(ego_.size(), 1.0 / ego_.size()));
  const policies::MixturePolicy every_opp =
      mixture(Role::kOpp, std::vector<double>(opp_.size(), 1.0 / opp_.size()));
  BrRequest robust_ego = request(Role::kEgo, every_opp, slot, robust_warm[0]);
  BrRequest robust_opp = request(Role::kOpp, every_ego, slot, robust_warm[1]);
  robust_ego.worst_case_temperature = options_.robust_temperature;
  robust_opp.worst_case_temperature = options_.robust_temperature;
  auto [ego_robust, opp_robust] =
      train_best_responses(oracle_, robust_ego, robust_opp, options_.parallel_best_responses);
  for (const Role role : {Role::kEgo, Role::kOpp}) {
    const BestResponse& r = role == Role::kEgo ? ego_robust : opp_robust;
    simulated_steps_ += r.simulated_steps;
    if (!policy_dir_.empty()) r.policy.save(policy_path(policy_dir_, role, slot));
    (role == Role::kEgo ? ego_ : opp_).push_back(r.policy);
    (role == Role::kEgo ? ego_noise_ : opp_noise_).push_back(0.0);
  }
  last_robust_ego_ = std::move(ego_robust);
  last_robust_opp_ = std::move(opp_robust);
}

BrRequest StlFspProblem::request(Role role, const policies::MixturePolicy& against, size_t slot,
                                 std::optional<policies::LstmStack> warm_start) const {
  BrRequest req;
  req.scenario = &scenario_;
  req.init = options_.init;
  req.role = role;
  req.opponent = &against;
  req.seed = derived_seed(options_.seed, slot, role);
  req.warm_start = std::move(warm_start);
  req.progress = progress_;
  return req;
}

policies::LstmStack StlFspProblem::members(Role role, const std::vector<size_t>& indices) const {
  std::vector<policies::LstmStack> chosen;
  for (const size_t i : indices) chosen.push_back(population(role)[i]);
  return policies::LstmStack::concat(chosen);
}

std::vector<size_t> StlFspProblem::best_guaranteed_members(Role role, size_t count) {
  extend_payoffs();
  const size_t n = payoff_size_;
  const bool ego = role == Role::kEgo;
  std::vector<double> guarantee(n);  // role's worst-case utility per member
  for (size_t i = 0; i < n; ++i) {
    double worst = std::numeric_limits<double>::infinity();
    for (size_t j = 0; j < n; ++j) {
      const double u = ego ? payoffs_[i * n + j] : -payoffs_[j * n + i];
      worst = std::min(worst, u);
    }
    guarantee[i] = worst;
  }
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&guarantee](size_t a, size_t b) { return guarantee[a] > guarantee[b]; });
  order.resize(std::min(count, order.size()));
  return order;
}

std::vector<size_t> StlFspProblem::best_members(Role role, const std::vector<double>& other_weights,
                                                size_t count) {
  // Every member of `role` (weight 1) against every component of the other's average.
  const bool ego = role == Role::kEgo;
  const std::vector<double> members(population(role).size(), 1.0);
  const PairBatch pairs =
      ego ? weighted_pairs(members, other_weights) : weighted_pairs(other_weights, members);
  const std::vector<double> rho =
      pair_robustness(scenario_, options_.init, policies::LstmStack::concat(ego_),
                      policies::LstmStack::concat(opp_), pairs,
                      at::TensorOptions().dtype(options_.dtype), &simulated_steps_, pair_noise());
  std::vector<double> value(members.size(), 0.0);  // role's expected utility per member
  for (size_t p = 0; p < rho.size(); ++p) {
    const int64_t member = ego ? pairs.ego_rows[p] : pairs.opp_rows[p];
    value[static_cast<size_t>(member)] += (ego ? 1.0 : -1.0) * pairs.weights[p] * rho[p];
  }
  std::vector<size_t> order(value.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&value](size_t a, size_t b) { return value[a] > value[b]; });
  order.resize(std::min(count, order.size()));
  return order;
}

void StlFspProblem::extend_payoffs() {
  STLGAME_CHECK(ego_.size() == opp_.size(), "populations of one size");
  const size_t m = members_per_iteration();
  STLGAME_CHECK(ego_.size() % m == 1 % m, "populations grown by whole iterations");
  if (payoff_size_ == ego_.size()) return;  // up to date: nothing to stack or roll out
  const policies::LstmStack ego = policies::LstmStack::concat(ego_);
  const policies::LstmStack opp = policies::LstmStack::concat(opp_);
  while (payoff_size_ < ego_.size()) {
    // From n to n + step members: the new rows against every column, then the old rows
    // against the new columns.
    const size_t n = payoff_size_, step = n == 0 ? 1 : m, size = n + step;
    PairBatch block;
    for (size_t i = 0; i < size; ++i) {
      for (size_t j = i < n ? n : 0; j < size; ++j) {
        block.ego_rows.push_back(static_cast<int64_t>(i));
        block.opp_rows.push_back(static_cast<int64_t>(j));
      }
    }
    // Rebuilding what a stopped run had already evaluated (after load_populations) is
    // not counted again, so a resumed run logs the steps of one never stopped.
    int64_t steps = 0;
    const std::vector<double> rho =
        pair_robustness(scenario_, options_.init, ego, opp, block,
                        at::TensorOptions().dtype(options_.dtype), &steps, pair_noise());
    if (size > loaded_size_) simulated_steps_ += steps;
    std::vector<double> grown(size * size, 0.0);
    for (size_t i = 0; i < n; ++i) {
      std::copy_n(payoffs_.begin() + static_cast<ptrdiff_t>(i * n), n,
                  grown.begin() + static_cast<ptrdiff_t>(i * size));
    }
    for (size_t p = 0; p < rho.size(); ++p) {
      grown[static_cast<size_t>(block.ego_rows[p]) * size +
            static_cast<size_t>(block.opp_rows[p])] = rho[p];
    }
    payoffs_ = std::move(grown);
    payoff_size_ = size;
  }
}

std::vector<double> StlFspProblem::payoff_matrix() {
  extend_payoffs();
  return payoffs_;
}

double StlFspProblem::utility(const std::vector<double>& ego_weights,
                              const std::vector<double>& opp_weights) {
  return expected_robustness(scenario_, options_.init, mixture(Role::kEgo, ego_weights),
                             mixture(Role::kOpp, opp_weights),
                             at::TensorOptions().dtype(options_.dtype), &simulated_steps_, &bank_);
}

}  // namespace stlgame::trainers
