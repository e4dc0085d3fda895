#include <ATen/ATen.h>
#include <torch/optim/adam.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>

#include "stlgame/error.h"
#include "trainers/best_response.h"
#include "trainers/rollout.h"

namespace stlgame::trainers {
namespace {

at::Tensor long_tensor(const std::vector<int64_t>& v) {
  return at::tensor(at::ArrayRef<int64_t>(v), at::kLong);
}

// Pair p and sample s of a bank's sequences `bank` [S, T - 1, m] -> row p * S + s, with
// noise sd[p] * bank[s] (sd [P]): the layout of every expectation over a NoiseBank
// (pair_robustness and the gradient BR's judgements), so the two take the same rows.
at::Tensor bank_rows(const at::Tensor& bank, const at::Tensor& sd, at::TensorOptions options) {
  return (bank.to(options).unsqueeze(0) * sd.to(options).view({-1, 1, 1, 1})).flatten(0, 1);
}

// [rows.size()]: sd[rows[i]] for each row (sd: one per component of a stack of `count`,
// or empty), or undefined when every sd is 0.
at::Tensor row_noise_std(const std::vector<double>& sd, int64_t count,
                         const std::vector<int64_t>& rows) {
  STLGAME_CHECK(sd.empty() || static_cast<int64_t>(sd.size()) == count,
                "one noise std per component");
  if (std::none_of(sd.begin(), sd.end(), [](double v) { return v != 0.0; })) return {};
  std::vector<double> per_row;
  per_row.reserve(rows.size());
  for (const int64_t r : rows) per_row.push_back(sd[static_cast<size_t>(r)]);
  return at::tensor(at::ArrayRef<double>(per_row), at::kDouble);
}

bool all_finite(const std::vector<at::Tensor>& grads) {
  for (const auto& g : grads) {
    if (g.defined() && !at::isfinite(g).all().item<bool>()) return false;
  }
  return true;
}

}  // namespace

BestResponse GradientBestResponse::train(const BrRequest& req) const {
  const envs::Scenario& scenario = *req.scenario;
  const policies::MixturePolicy& opponent = *req.opponent;
  const auto options = at::TensorOptions().dtype(options_.dtype);
  const std::vector<stl::RobustnessOptions>& semantics = options_.train_semantics;
  STLGAME_CHECK(!semantics.empty(), "a gradient BR needs a training semantics");
  // Trainee slot p = v * inits + i trains initialisation i under semantics v.
  const int64_t inits = options_.restarts;
  const int64_t variants = static_cast<int64_t>(semantics.size());
  const int64_t restarts = inits * variants;
  const int64_t components = opponent.stack.count();
  // Sampling pays once the mixture has more components than samples; a smaller one is
  // taken exactly, which costs no more rows and has no sampling noise.
  const bool sampled = options_.opponent_samples > 0 && components > options_.opponent_samples;
  const int64_t per_restart = sampled ? options_.opponent_samples : components;
  const int64_t batch = restarts * per_restart;
  const bool noisy_start = options_.init_noise > 0;
  // Stochastic players: training rows draw fresh action noise each epoch; the restarts are
  // judged on the bank's S sequences (S rows per component), as pair_robustness takes them.
  const bool noisy_play = opponent.stochastic() || req.trainee_noise > 0;
  STLGAME_CHECK(opponent.noise.empty() || static_cast<int64_t>(opponent.noise.size()) == components,
                "one noise std per component");
  STLGAME_CHECK(!noisy_play || (req.noise_bank && req.noise_bank->samples() > 0),
                "stochastic players need a noise bank to be judged on");
  const int64_t judge_samples = noisy_play ? req.noise_bank->samples() : 1;
  // Whether the training rows are the exact expectation, which then also judges the restarts.
  const bool exact_rows = !sampled && !noisy_start && !noisy_play;
  const double worst_case = req.worst_case_temperature;
  STLGAME_CHECK(worst_case >= 0, "a worst-case temperature >= 0");
  if (worst_case > 0 && !exact_rows) {
    throw UserError(
        "a worst-case BR plays every opponent component from the pair's own states "
        "deterministically: it cannot sample opponents, perturb the initial states or "
        "play stochastic players");
  }
  const double sign = req.role == Role::kEgo ? 1.0 : -1.0;

  at::Generator gen = at::detail::createCPUGenerator(req.seed);
  policies::LstmShape shape{2 * scenario.game->state_dim(), scenario.game->action_dim(),
                            options_.hidden};
  policies::LstmStack trainee = policies::LstmStack::random(inits, shape, gen, options);
  if (options_.warm_start && req.warm_start) {
    // Warm policy i seeds initialisation i; the ones after them start at random.
    const policies::LstmStack warm = req.warm_start->to(options);
    STLGAME_CHECK(warm.count() <= inits, "more warm starts than restarts");
    for (size_t i = 0; i < 4; ++i) {
      trainee.parameters()[i].narrow(0, 0, warm.count()).copy_(warm.parameters()[i]);
    }
  }
  if (variants > 1) {
    trainee = policies::LstmStack::concat(std::vector<policies::LstmStack>(variants, trainee));
  }
  trainee.set_requires_grad(true);
  torch::optim::Adam adam(trainee.parameters(), torch::optim::AdamOptions(options_.lr));
  const policies::LstmStack frozen = opponent.stack.to(options);  // requires_grad off

  BestResponse out;
  // Both players step at once; the trainee takes the role's slot.
  auto play = [&](const InitialStates& start, const PlayerBatch& other,
                  const stl::RobustnessOptions& sem, const at::Tensor& own_noise) {
    // restart r: a contiguous block of rows
    const PlayerBatch own{&trainee, at::Tensor(), false, own_noise};
    const RolloutResult r = req.role == Role::kEgo
                                ? rollout(scenario, start, own, other, sem, options)
                                : rollout(scenario, start, other, own, sem, options);
    out.simulated_steps += r.simulated_steps;
    return r;
  };
  const InitialStates exact_start = scenario.initial_states(req.init, batch, options);
  const InitialStates judge_start =
      exact_rows
          ? exact_start
          : scenario.initial_states(req.init, restarts * components * judge_samples, options);
  auto training_start = [&]() {
    return noisy_start ? perturbed(scenario, exact_start, options_.init_noise, gen) : exact_start;
  };
  // Exact expectation: row r * K + j plays component j (a tiled layout, dense GEMMs),
  // weighted by its FP weight.
  const PlayerBatch every_component{&frozen, at::Tensor(), true};
  const at::Tensor opp_weights_cpu =
      at::tensor(at::ArrayRef<double>(opponent.weights), at::kDouble);
  const at::Tensor exact_weight = opp_weights_cpu.to(options).repeat({restarts});
  const at::Tensor row_weight =
      sampled ? at::full({batch}, 1.0 / per_restart, options) : exact_weight;
  // Stochastic players. Training: fresh N(0, std^2) noise per row and step. Judging: row
  // (r, j, s) plays component j with sample s of the bank, as pair_robustness does, so a
  // restart's judged value is its policy's U against the mixture on the bank.
  const at::Tensor opp_std_cpu =
      at::tensor(at::ArrayRef<double>(opponent.noise.empty() ? std::vector<double>(components, 0.0)
                                                             : opponent.noise),
                 at::kDouble);
  auto fresh_noise = [&](const at::Tensor& std_per_row) {  // std [rows] (CPU double)
    return (draw_action_noise(scenario, std_per_row.size(0), gen) * std_per_row.view({-1, 1, 1}))
        .to(options);
  };
  const at::Tensor trainee_std_rows = at::full({batch}, req.trainee_noise, at::kDouble);
  PlayerBatch judge_other{&frozen, at::Tensor(), true};
  at::Tensor judge_own_noise;
  at::Tensor judge_weight = exact_weight;
  if (noisy_play) {
    const NoiseBank& bank = *req.noise_bank;
    const bool ego = req.role == Role::kEgo;
    const at::Tensor& own_bank = ego ? bank.ego : bank.opp;
    const at::Tensor& other_bank = ego ? bank.opp : bank.ego;
    // Pair r * K + j: restart r against component j, each with the bank's S samples.
    judge_other.tiled = false;
    judge_other.rows =
        at::arange(components, at::kLong).repeat({restarts}).repeat_interleave(judge_samples);
    judge_other.noise = bank_rows(other_bank, opp_std_cpu.repeat({restarts}), options);
    if (req.trainee_noise > 0) {
      judge_own_noise = bank_rows(
          own_bank, at::full({restarts * components}, req.trainee_noise, at::kDouble), options);
    }
    judge_weight =
        (opp_weights_cpu.repeat_interleave(judge_samples) / static_cast<double>(judge_samples))
            .to(options)
            .repeat({restarts});
  }
  const stl::RobustnessOptions hard{stl::Semantics::kHard, 1.0};
  // One semantics: the rollout computes it. Several: the rollout computes hard rho (the
  // judge's), and each semantics' block of rows is evaluated again under its own.
  const bool rollout_hard = variants > 1 || semantics[0].semantics == stl::Semantics::kHard;
  const stl::RobustnessOptions& rollout_semantics = rollout_hard ? hard : semantics[0];
  const int64_t variant_rows = inits * per_restart;
  auto train_rho = [&](const RolloutResult& r) {
    if (variants == 1) return r.robustness.rho;
    std::vector<at::Tensor> blocks;
    for (int64_t v = 0; v < variants; ++v) {
      const int64_t first = v * variant_rows;
      if (semantics[v].semantics == stl::Semantics::kHard) {
        blocks.push_back(r.robustness.rho.narrow(0, first, variant_rows));
        continue;
      }
      RolloutResult block;
      block.ego_traj = r.ego_traj.narrow(0, first, variant_rows);
      block.opp_traj = r.opp_traj.narrow(0, first, variant_rows);
      blocks.push_back(spec_robustness(scenario, block, semantics[v]).rho);
    }
    return at::cat(blocks);
  };
  // sign * E[hard rho] of each restart, from rows laid out [restarts, per restart]; with a
  // worst-case trainee, the min over its rows (the components) of sign * hard rho.
  auto restart_values = [&](const at::Tensor& rho_hard, const at::Tensor& weight) {
    const at::Tensor u = rho_hard.detach() * sign;
    const at::Tensor value = worst_case > 0 ? std::get<0>(u.view({restarts, -1}).min(1))
                                            : (u * weight).view({restarts, -1}).sum(1);
    return value.to(at::kDouble).contiguous();
  };
  // The training objective, summed over the restarts: the expectation over the rows, or the
  // soft-min over each restart's components.
  auto objective = [&](const at::Tensor& rho) {
    if (worst_case == 0) return (rho * row_weight).sum() * sign;
    return soft_min((rho * sign).view({restarts, -1}), worst_case).sum();
  };

  std::vector<double> best(restarts, -std::numeric_limits<double>::infinity());
  std::vector<int> best_epoch(restarts, 0);
  std::vector<policies::LstmStack> best_params(restarts);

  // Epoch `epochs` only judges, so the parameters after the last step are judged too.
  for (int epoch = 0;; ++epoch) {
    const bool last = epoch == options_.epochs;
    // Sampled opponents or noisy initial states train on this epoch's draw, but the
    // restarts are judged on the exact expectation (every select_every epochs and the
    // last): the best of many noisy sample means would be an optimistic pick.
    const bool judged = exact_rows || last || epoch % options_.select_every == 0;
    std::optional<RolloutResult> r;
    if (!last || exact_rows) {
      const InitialStates start = training_start();  // before the draws: all use `gen`
      PlayerBatch other = every_component;
      if (sampled) {
        other.tiled = false;
        other.rows = at::multinomial(opp_weights_cpu, batch, /*replacement=*/true, gen);
      }
      at::Tensor own_noise;
      if (noisy_play) {  // the opponent's rows first, then the trainee's
        const at::Tensor component =
            sampled ? other.rows : at::arange(components, at::kLong).repeat({restarts});
        other.noise = fresh_noise(opp_std_cpu.index_select(0, component));
        if (req.trainee_noise > 0) own_noise = fresh_noise(trainee_std_rows);
      }
      r = play(start, other, rollout_semantics, own_noise);
    }
    if (judged) {
      at::Tensor value;
      if (!exact_rows) {
        at::NoGradGuard no_grad;  // judging only
        value = restart_values(play(judge_start, judge_other, hard, judge_own_noise).robustness.rho,
                               judge_weight);
      } else {
        value = restart_values(
            rollout_hard ? r->robustness.rho : spec_robustness(scenario, *r, hard).rho,
            exact_weight);
      }
      const auto* v = value.data_ptr<double>();
      for (int64_t i = 0; i < restarts; ++i) {
        if (!std::isfinite(v[i])) {
          throw UserError("gradient BR (" + to_string(req.role) + ") diverged: non-finite " +
                          "robustness at epoch " + std::to_string(epoch) +
                          "; lower --lr or --temperature");
        }
        if (v[i] > best[i]) {
          best[i] = v[i];
          best_epoch[i] = epoch;
          best_params[i] = trainee.slice(i, 1).clone();
        }
      }
    }
    const double epoch_best = *std::max_element(best.begin(), best.end());
    out.curve.push_back(epoch_best);
    if (req.progress) req.progress({req.role, epoch, options_.epochs, epoch_best, worst_case > 0});
    if (last) break;

    const at::Tensor loss = -objective(train_rho(*r));
    if (!std::isfinite(loss.item<double>())) {
      throw UserError("gradient BR (" + to_string(req.role) + ") diverged: non-finite loss at " +
                      "epoch " + std::to_string(epoch) + "; lower --lr or --temperature");
    }
    adam.zero_grad();
    loss.backward();
    std::vector<at::Tensor> grads;
    for (const auto& p : trainee.parameters()) grads.push_back(p.grad());
    if (!all_finite(grads)) {
      throw UserError("gradient BR (" + to_string(req.role) +
                      ") diverged: non-finite gradient "
                      "at epoch " +
                      std::to_string(epoch) + "; lower --lr or --temperature");
    }
    adam.step();
  }
  // Best first; a stable sort keeps the lowest restart first among equals.
  std::vector<int> order(static_cast<size_t>(restarts));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&best](int a, int b) { return best[a] > best[b]; });
  const int n = static_cast<int>(inits);
  for (const int p : order) out.ranked.push_back({best_params[p], best[p], p % n, p / n});
  const int chosen = order.front();
  out.policy = best_params[chosen];
  out.value = best[chosen];
  out.best_epoch = best_epoch[chosen];
  out.best_restart = chosen % n;
  out.best_semantics = chosen / n;
  return out;
}

at::Tensor soft_min(const at::Tensor& u, double temperature) {
  STLGAME_CHECK(u.dim() == 2 && temperature > 0, "rows of utilities and a temperature > 0");
  return -at::logsumexp(u * -temperature, 1) / temperature;
}

PairBatch weighted_pairs(const std::vector<double>& ego_weights,
                         const std::vector<double>& opp_weights) {
  PairBatch pairs;
  for (size_t i = 0; i < ego_weights.size(); ++i) {
    for (size_t j = 0; j < opp_weights.size(); ++j) {
      const double w = ego_weights[i] * opp_weights[j];
      if (w == 0.0) continue;
      pairs.ego_rows.push_back(static_cast<int64_t>(i));
      pairs.opp_rows.push_back(static_cast<int64_t>(j));
      pairs.weights.push_back(w);
    }
  }
  return pairs;
}

std::vector<double> pair_robustness(const envs::Scenario& scenario, int64_t init,
                                    const policies::LstmStack& ego, const policies::LstmStack& opp,
                                    const PairBatch& pairs, at::TensorOptions options,
                                    int64_t* simulated_steps, const PairNoise& noise) {
  STLGAME_CHECK(!pairs.ego_rows.empty() && pairs.ego_rows.size() == pairs.opp_rows.size(),
                "one row per pair");
  at::NoGradGuard no_grad;  // evaluation only: nothing here is trained
  const policies::LstmStack ego_stack = ego.to(options), opp_stack = opp.to(options);
  const int64_t batch = static_cast<int64_t>(pairs.ego_rows.size());
  const at::Tensor ego_std = row_noise_std(noise.ego, ego.count(), pairs.ego_rows);
  const at::Tensor opp_std = row_noise_std(noise.opp, opp.count(), pairs.opp_rows);
  if (!ego_std.defined() && !opp_std.defined()) {
    const RolloutResult r =
        rollout(scenario, init, batch, {&ego_stack, long_tensor(pairs.ego_rows)},
                {&opp_stack, long_tensor(pairs.opp_rows)}, {stl::Semantics::kHard, 1.0}, options);
    if (simulated_steps) *simulated_steps += r.simulated_steps;
    const at::Tensor rho = r.robustness.rho.to(at::kDouble).contiguous();
    return {rho.data_ptr<double>(), rho.data_ptr<double>() + batch};
  }
  // Row p * S + s plays pair p with sample s of the bank for both players.
  STLGAME_CHECK(noise.bank && noise.bank->samples() > 0, "stochastic components need a bank");
  const int64_t samples = noise.bank->samples();
  auto repeat = [samples](const std::vector<int64_t>& rows) {
    return long_tensor(rows).repeat_interleave(samples);
  };
  PlayerBatch ego_batch{&ego_stack, repeat(pairs.ego_rows)};
  if (ego_std.defined()) ego_batch.noise = bank_rows(noise.bank->ego, ego_std, options);
  PlayerBatch opp_batch{&opp_stack, repeat(pairs.opp_rows)};
  if (opp_std.defined()) opp_batch.noise = bank_rows(noise.bank->opp, opp_std, options);
  const RolloutResult r = rollout(scenario, init, batch * samples, ego_batch, opp_batch,
                                  {stl::Semantics::kHard, 1.0}, options);
  if (simulated_steps) *simulated_steps += r.simulated_steps;
  const at::Tensor rho = r.robustness.rho.to(at::kDouble).view({batch, samples}).mean(1);
  return {rho.data_ptr<double>(), rho.data_ptr<double>() + batch};
}

double expected_robustness(const envs::Scenario& scenario, int64_t init,
                           const policies::MixturePolicy& ego, const policies::MixturePolicy& opp,
                           at::TensorOptions options, int64_t* simulated_steps,
                           const NoiseBank* bank) {
  const PairBatch pairs = weighted_pairs(ego.weights, opp.weights);
  STLGAME_CHECK(!pairs.weights.empty(), "mixtures without weight");
  const std::vector<double> rho =
      pair_robustness(scenario, init, ego.stack, opp.stack, pairs, options, simulated_steps,
                      {bank, ego.noise, opp.noise});
  double sum = 0;
  for (size_t p = 0; p < rho.size(); ++p) sum += rho[p] * pairs.weights[p];
  return sum;
}

}  // namespace stlgame::trainers
