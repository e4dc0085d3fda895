#include <ATen/ATen.h>
#include <torch/nn/utils/clip_grad.h>
#include <torch/optim/adam.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "stlgame/error.h"
#include "trainers/ppo.h"
#include "trainers/rollout.h"

namespace stlgame::trainers {

int64_t ppo_budget_episodes(const PpoOptions& options, int64_t components) {
  return options.total_episodes > 0 ? options.total_episodes
                                    : options.episodes_per_component * components;
}

void match_gradient_budget(PpoOptions& options, const GradientBrOptions& grad) {
  const int64_t per_row = static_cast<int64_t>(grad.epochs + 1) * grad.restarts *
                          static_cast<int64_t>(grad.train_semantics.size());
  if (grad.opponent_samples > 0) {
    options.total_episodes = per_row * grad.opponent_samples;
  } else {
    options.total_episodes = 0;
    options.episodes_per_component = per_row;
  }
}

GaeResult compute_gae(const at::Tensor& rewards, const at::Tensor& values,
                      const at::Tensor& next_value, double gamma, double lambda) {
  STLGAME_CHECK(rewards.sizes() == values.sizes() && rewards.dim() == 2, "GAE shapes");
  const int64_t steps = rewards.size(1);
  std::vector<at::Tensor> advantages(steps);
  at::Tensor running = at::zeros({rewards.size(0)}, rewards.options());
  for (int64_t t = steps - 1; t >= 0; --t) {
    const at::Tensor next = t + 1 < steps          ? values.select(1, t + 1)
                            : next_value.defined() ? next_value
                                                   : at::zeros_like(running);
    const at::Tensor delta = rewards.select(1, t) + gamma * next - values.select(1, t);
    running = delta + gamma * lambda * running;
    advantages[t] = running;
  }
  GaeResult g;
  g.advantages = at::stack(advantages, 1);
  g.returns = g.advantages + values;
  return g;
}

PpoLoss ppo_loss(const at::Tensor& new_log_prob, const at::Tensor& old_log_prob,
                 const at::Tensor& advantages, const at::Tensor& new_value,
                 const at::Tensor& old_value, const at::Tensor& returns, const at::Tensor& entropy,
                 const PpoOptions& o) {
  PpoLoss l;
  const at::Tensor log_ratio = new_log_prob - old_log_prob;
  const at::Tensor ratio = at::exp(log_ratio);
  {
    at::NoGradGuard no_grad;
    l.approx_kl = ((ratio - 1) - log_ratio).mean().item<double>();
    l.clip_fraction = ((ratio - 1).abs() > o.clip).to(at::kDouble).mean().item<double>();
  }
  at::Tensor adv = advantages;
  if (o.normalize_advantages) adv = (adv - adv.mean()) / (adv.std() + 1e-8);
  l.policy = at::max(-adv * ratio, -adv * at::clamp(ratio, 1 - o.clip, 1 + o.clip)).mean();
  const at::Tensor unclipped = (new_value - returns).pow(2);
  if (o.clip_value_loss) {
    const at::Tensor clipped = old_value + at::clamp(new_value - old_value, -o.clip, o.clip);
    l.value = 0.5 * at::max(unclipped, (clipped - returns).pow(2)).mean();
  } else {
    l.value = 0.5 * unclipped.mean();
  }
  l.entropy = entropy.mean();
  l.total = l.policy - o.ent_coef * l.entropy + o.vf_coef * l.value;
  return l;
}

BestResponse PpoBestResponse::train(const BrRequest& req) const {
  const envs::Scenario& scenario = *req.scenario;
  const policies::MixturePolicy& opponent = *req.opponent;
  const PpoOptions& o = options_;
  // (FspConfig::validate refuses --action-noise with --br ppo before any work starts)
  STLGAME_CHECK(!opponent.stochastic() && req.trainee_noise == 0,
                "PPO best responses play deterministic components only");
  // (and refuses the 'robust' averaging rule with --br ppo)
  STLGAME_CHECK(req.worst_case_temperature == 0, "PPO best responses maximise expectations only");
  const auto options = at::TensorOptions().dtype(o.dtype);
  const double sign = req.role == Role::kEgo ? 1.0 : -1.0;
  const int64_t components = opponent.stack.count();
  const int64_t episodes = o.episodes_per_update * components;
  const int64_t budget = ppo_budget_episodes(o, components);
  // The initial evaluation, then per update: the rollout and one evaluation of every
  // component. At least one update, however small the budget.
  const int64_t updates = std::max<int64_t>(1, (budget - components) / (episodes + components));
  const int64_t minibatch = std::max<int64_t>(1, episodes / o.minibatches);

  at::Generator gen = at::detail::createCPUGenerator(req.seed);
  const policies::LstmShape shape{2 * scenario.game->state_dim(), scenario.game->action_dim(),
                                  o.hidden};
  policies::GaussianLstmPolicy policy = policies::GaussianLstmPolicy::orthogonal(
      shape, gen, options, o.lstm_gain, o.actor_gain, o.critic_gain, o.init_log_std);
  policy.set_requires_grad(true);
  const std::vector<at::Tensor> params = policy.parameters();
  torch::optim::Adam adam(params, torch::optim::AdamOptions(o.lr).eps(o.adam_eps));
  const policies::LstmStack frozen = opponent.stack.to(options);
  const ActionSpace space = action_space(scenario, options);
  const at::Tensor opp_weights =
      at::tensor(at::ArrayRef<double>(opponent.weights), at::kDouble).to(options);
  const at::Tensor opp_weights_cpu =
      at::tensor(at::ArrayRef<double>(opponent.weights), at::kDouble);
  const stl::RobustnessOptions hard{stl::Semantics::kHard, 1.0};

  BestResponse out;
  auto play = [&](policies::Actor& trainee, policies::Actor& opp, int64_t batch) {
    const RolloutResult r = req.role == Role::kEgo
                                ? rollout(scenario, req.init, batch, trainee, opp, hard, options)
                                : rollout(scenario, req.init, batch, opp, trainee, hard, options);
    out.simulated_steps += r.simulated_steps;
    return r.robustness.rho;
  };
  // The deterministic policy (u = mu) against every component once, weighted: exact.
  auto evaluate = [&]() {
    at::NoGradGuard no_grad;
    policies::LstmEpisode trainee(policy.lstm, at::Tensor(), false, components, space.low,
                                  space.high, space.input);
    policies::LstmEpisode opp(frozen, at::Tensor(), /*tiled=*/true, components, space.low,
                              space.high, space.input);
    const double v = (play(trainee, opp, components) * opp_weights).sum().item<double>() * sign;
    if (!std::isfinite(v)) {
      throw UserError("PPO BR (" + to_string(req.role) + ") diverged: non-finite robustness");
    }
    return v;
  };
  auto record = [&](const char* name, double value) { out.diagnostics[name].push_back(value); };

  double best = evaluate();
  policies::LstmStack best_params = policy.lstm.clone();
  int best_update = 0;
  for (int64_t update = 0; update < updates; ++update) {
    const double lr =
        o.anneal_lr ? o.lr * (1.0 - static_cast<double>(update) / static_cast<double>(updates))
                    : o.lr;
    for (auto& group : adam.param_groups()) {
      static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
    }

    // Collect: each episode plays one opponent component drawn from the mixture.
    at::Tensor obs, u, old_log_prob, old_value, rho;
    {
      at::NoGradGuard no_grad;
      const at::Tensor rows = at::multinomial(opp_weights_cpu, episodes, /*replacement=*/true, gen);
      policies::GaussianLstmEpisode trainee(policy, episodes, space.low, space.high, space.input,
                                            gen);
      policies::LstmEpisode opp(frozen, rows, false, episodes, space.low, space.high, space.input);
      rho = play(trainee, opp, episodes);
      obs = trainee.observations();
      u = trainee.samples();
      old_log_prob = trainee.log_probs();
      old_value = trainee.values();
    }
    // The paper's reward: 0 at every step, the (signed) robustness at the last.
    at::Tensor rewards = at::zeros_like(old_value);
    rewards.select(1, rewards.size(1) - 1).copy_(rho * sign);
    const GaeResult gae = compute_gae(rewards, old_value, at::Tensor(), o.gamma, o.gae_lambda);

    double policy_loss = 0, value_loss = 0, entropy = 0, kl = 0, clip_fraction = 0;
    int minibatch_count = 0;
    for (int epoch = 0; epoch < o.update_epochs; ++epoch) {
      const at::Tensor perm = at::randperm(episodes, gen, at::TensorOptions().dtype(at::kLong));
      double epoch_kl = 0;
      int epoch_minibatches = 0;
      for (int64_t start = 0; start < episodes; start += minibatch) {
        const at::Tensor idx = perm.narrow(0, start, std::min(minibatch, episodes - start));
        // Whole episodes, the LSTM re-run from each one's initial (zero) state.
        const policies::GaussianEvaluation ev =
            policies::evaluate_episodes(policy, obs.index_select(0, idx), u.index_select(0, idx),
                                        space.low, space.high, space.input);
        const PpoLoss loss =
            ppo_loss(ev.log_prob, old_log_prob.index_select(0, idx),
                     gae.advantages.index_select(0, idx), ev.value, old_value.index_select(0, idx),
                     gae.returns.index_select(0, idx), ev.entropy, o);
        if (!std::isfinite(loss.total.item<double>())) {
          throw UserError("PPO BR (" + to_string(req.role) + ") diverged: non-finite loss at " +
                          "update " + std::to_string(update) + "; lower --ppo-lr");
        }
        adam.zero_grad();
        loss.total.backward();
        torch::nn::utils::clip_grad_norm_(params, o.max_grad_norm);
        adam.step();
        policy_loss += loss.policy.item<double>();
        value_loss += loss.value.item<double>();
        entropy += loss.entropy.item<double>();
        kl += loss.approx_kl;
        epoch_kl += loss.approx_kl;
        clip_fraction += loss.clip_fraction;
        ++minibatch_count;
        ++epoch_minibatches;
      }
      if (o.target_kl > 0 && epoch_kl / epoch_minibatches > o.target_kl) break;
    }

    const double value = evaluate();
    if (value > best) {
      best = value;
      best_params = policy.lstm.clone();
      best_update = static_cast<int>(update) + 1;
    }
    out.curve.push_back(best);
    const double n = std::max(1, minibatch_count);
    const at::Tensor residual = (gae.returns - old_value).to(at::kDouble);
    const double returns_var = gae.returns.to(at::kDouble).var().item<double>();
    record("mean_return", (rho * sign).mean().item<double>());
    record("eval_value", value);
    record("policy_loss", policy_loss / n);
    record("value_loss", value_loss / n);
    record("entropy", entropy / n);
    record("approx_kl", kl / n);
    record("clip_fraction", clip_fraction / n);
    record("explained_variance", returns_var > 0 ? 1.0 - residual.var().item<double>() / returns_var
                                                 : std::numeric_limits<double>::quiet_NaN());
    record("lr", lr);
    record("episodes", static_cast<double>(episodes));
    if (req.progress) {
      req.progress({req.role, static_cast<int>(update) + 1, static_cast<int>(updates), best});
    }
  }
  out.policy = best_params;
  out.value = best;
  out.best_epoch = best_update;
  out.best_restart = 0;
  return out;
}

}  // namespace stlgame::trainers
