#include <ATen/ATen.h>
#include <torch/optim/adam.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "stlgame/error.h"
#include "trainers/best_response.h"
#include "trainers/rollout.h"

namespace stlgame::trainers {
namespace {

at::Tensor long_tensor(const std::vector<int64_t>& v) {
  return at::tensor(at::ArrayRef<int64_t>(v), at::kLong);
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
  const int64_t restarts = options_.restarts;
  const int64_t components = opponent.stack.count();
  const bool sampled = options_.opponent_samples > 0;
  const int64_t per_restart = sampled ? options_.opponent_samples : components;
  const int64_t batch = restarts * per_restart;
  const double sign = req.role == Role::kEgo ? 1.0 : -1.0;

  at::Generator gen = at::detail::createCPUGenerator(req.seed);
  policies::LstmShape shape{2 * scenario.game->state_dim(), scenario.game->action_dim(),
                            options_.hidden};
  policies::LstmStack trainee = policies::LstmStack::random(restarts, shape, gen, options);
  if (options_.warm_start && req.warm_start) {
    // Warm policy i seeds restart i; the restarts after them start at random.
    const policies::LstmStack warm = req.warm_start->to(options);
    STLGAME_CHECK(warm.count() <= restarts, "more warm starts than restarts");
    for (size_t i = 0; i < 4; ++i) {
      trainee.parameters()[i].narrow(0, 0, warm.count()).copy_(warm.parameters()[i]);
    }
  }
  trainee.set_requires_grad(true);
  torch::optim::Adam adam(trainee.parameters(), torch::optim::AdamOptions(options_.lr));
  const policies::LstmStack frozen = opponent.stack.to(options);  // requires_grad off

  // Row r * per_restart + j: restart r (a block) against opponent component j (a tile),
  // or against the j-th sample drawn this epoch.
  at::Tensor opp_index;  // [B], sampled mode only
  at::Tensor row_weight = at::tensor(at::ArrayRef<double>(opponent.weights), at::kDouble)
                              .to(options)
                              .repeat({restarts});
  const at::Tensor opp_weights_cpu =
      at::tensor(at::ArrayRef<double>(opponent.weights), at::kDouble);
  if (sampled) row_weight = at::full({batch}, 1.0 / per_restart, options);

  std::vector<double> best(restarts, -std::numeric_limits<double>::infinity());
  std::vector<int> best_epoch(restarts, 0);
  std::vector<policies::LstmStack> best_params(restarts);
  BestResponse out;
  const stl::RobustnessOptions hard{stl::Semantics::kHard, 1.0};
  const bool train_hard = options_.train_semantics.semantics == stl::Semantics::kHard;

  // Epoch `epochs` only evaluates, so the parameters after the last step are judged too.
  for (int epoch = 0; epoch <= options_.epochs; ++epoch) {
    if (sampled) {
      opp_index = at::multinomial(opp_weights_cpu, batch, /*replacement=*/true, gen);
    }
    // Restart r plays the contiguous rows [r * per_restart, (r + 1) * per_restart): one
    // batched GEMM over the blocks.
    const PlayerBatch trainee_batch{&trainee, at::Tensor()};
    // Exact expectation: row r * K + j plays component j, a tiled layout (dense GEMMs).
    const PlayerBatch opp_batch =
        sampled ? PlayerBatch{&frozen, opp_index} : PlayerBatch{&frozen, at::Tensor(), true};
    const RolloutResult r = req.role == Role::kEgo
                                ? rollout(scenario, req.init, batch, trainee_batch, opp_batch,
                                          options_.train_semantics, options)
                                : rollout(scenario, req.init, batch, opp_batch, trainee_batch,
                                          options_.train_semantics, options);
    out.simulated_steps += r.simulated_steps;
    const at::Tensor rho_hard =
        train_hard ? r.robustness.rho.detach() : spec_robustness(scenario, r, hard).rho.detach();
    const at::Tensor value =
        (rho_hard * row_weight * sign).view({restarts, per_restart}).sum(1).to(at::kDouble);
    const auto* v = value.contiguous().data_ptr<double>();
    double epoch_best = -std::numeric_limits<double>::infinity();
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
      epoch_best = std::max(epoch_best, best[i]);
    }
    out.curve.push_back(epoch_best);
    if (req.progress) req.progress({req.role, epoch, options_.epochs, epoch_best});
    if (epoch == options_.epochs) break;

    const at::Tensor loss = -(r.robustness.rho * row_weight).sum() * sign;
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
  for (const int i : order) out.ranked.push_back({best_params[i], best[i], i});
  const int chosen = order.front();
  out.policy = best_params[chosen];
  out.value = best[chosen];
  out.best_epoch = best_epoch[chosen];
  out.best_restart = chosen;
  return out;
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
                                    int64_t* simulated_steps) {
  STLGAME_CHECK(!pairs.ego_rows.empty() && pairs.ego_rows.size() == pairs.opp_rows.size(),
                "one row per pair");
  at::NoGradGuard no_grad;  // evaluation only: nothing here is trained
  const policies::LstmStack ego_stack = ego.to(options), opp_stack = opp.to(options);
  const int64_t batch = static_cast<int64_t>(pairs.ego_rows.size());
  const RolloutResult r =
      rollout(scenario, init, batch, {&ego_stack, long_tensor(pairs.ego_rows)},
              {&opp_stack, long_tensor(pairs.opp_rows)}, {stl::Semantics::kHard, 1.0}, options);
  if (simulated_steps) *simulated_steps += r.simulated_steps;
  const at::Tensor rho = r.robustness.rho.to(at::kDouble).contiguous();
  return {rho.data_ptr<double>(), rho.data_ptr<double>() + batch};
}

double expected_robustness(const envs::Scenario& scenario, int64_t init,
                           const policies::MixturePolicy& ego, const policies::MixturePolicy& opp,
                           at::TensorOptions options, int64_t* simulated_steps) {
  const PairBatch pairs = weighted_pairs(ego.weights, opp.weights);
  STLGAME_CHECK(!pairs.weights.empty(), "mixtures without weight");
  const std::vector<double> rho =
      pair_robustness(scenario, init, ego.stack, opp.stack, pairs, options, simulated_steps);
  double sum = 0;
  for (size_t p = 0; p < rho.size(); ++p) sum += rho[p] * pairs.weights[p];
  return sum;
}

}  // namespace stlgame::trainers
