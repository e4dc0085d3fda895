// Recurrent PPO: GAE and the clipped losses against values computed by hand, the squashed
// Gaussian's log-density, the sampling episode against the re-run used by the update, the
// orthogonal init, and a learning test (a drone learns to reach a box from the terminal
// robustness reward alone, with no opponent in play).
#include "trainers/ppo.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <memory>

#include "envs/scenario.h"
#include "policies/lstm_policy.h"
#include "tests/scenarios.h"
#include "tests/test_config.h"
#include "trainers/best_response.h"
#include "trainers/rollout.h"

namespace stlgame {
namespace {

using trainers::PpoOptions;

TEST(Ppo, GaeByHandTerminalAndBootstrapped) {
  const auto r = torch::tensor({{0.0, 0.0, 1.0}}, torch::kDouble);
  const auto v = torch::tensor({{0.5, 0.2, 0.4}}, torch::kDouble);
  // gamma 0.9, lambda 0.8, episode ends after the last step:
  //   d2 = 1 - 0.4 = 0.6                   A2 = 0.6
  //   d1 = 0.9 * 0.4 - 0.2 = 0.16          A1 = 0.16 + 0.72 * 0.6   = 0.592
  //   d0 = 0.9 * 0.2 - 0.5 = -0.32         A0 = -0.32 + 0.72 * 0.592 = 0.10624
  const auto g = trainers::compute_gae(r, v, torch::Tensor(), 0.9, 0.8);
  EXPECT_NEAR(g.advantages[0][0].item<double>(), 0.10624, 1e-12);
  EXPECT_NEAR(g.advantages[0][1].item<double>(), 0.592, 1e-12);
  EXPECT_NEAR(g.advantages[0][2].item<double>(), 0.6, 1e-12);
  EXPECT_NEAR(g.returns[0][0].item<double>(), 0.60624, 1e-12);
  EXPECT_NEAR(g.returns[0][2].item<double>(), 1.0, 1e-12);
  // Truncated with V(s_T) = 2: d2 = 1 + 1.8 - 0.4 = 2.4, A1 = 0.16 + 0.72 * 2.4 = 1.888,
  // A0 = -0.32 + 0.72 * 1.888 = 1.03936.
  const auto b = trainers::compute_gae(r, v, torch::tensor({2.0}, torch::kDouble), 0.9, 0.8);
  EXPECT_NEAR(b.advantages[0][2].item<double>(), 2.4, 1e-12);
  EXPECT_NEAR(b.advantages[0][1].item<double>(), 1.888, 1e-12);
  EXPECT_NEAR(b.advantages[0][0].item<double>(), 1.03936, 1e-12);
}

TEST(Ppo, ClippedLossesByHand) {
  // Ratios 1.5 and 0.7 (new log-prob 0), advantages +1 and -1.
  const auto opt = torch::kDouble;
  const auto new_lp = torch::zeros({2}, opt);
  const auto old_lp = torch::tensor({-std::log(1.5), -std::log(0.7)}, opt);
  const auto adv = torch::tensor({1.0, -1.0}, opt);
  const auto new_v = torch::tensor({1.0, 0.0}, opt), old_v = torch::tensor({0.5, 0.5}, opt);
  const auto ret = torch::tensor({2.0, 0.4}, opt);
  const auto entropy = torch::tensor(1.3, opt);
  PpoOptions o;
  o.clip = 0.2;
  o.ent_coef = 0.01;
  o.vf_coef = 0.5;
  o.normalize_advantages = false;
  const auto l = trainers::ppo_loss(new_lp, old_lp, adv, new_v, old_v, ret, entropy, o);
  // Policy: max(-1.5, -1.2) = -1.2 and max(0.7, 0.8) = 0.8, mean -0.2.
  EXPECT_NEAR(l.policy.item<double>(), -0.2, 1e-12);
  // Value, clipped: old + clamp(new - old, +-0.2) = 0.7, 0.3; max((1-2)^2, (0.7-2)^2) = 1.69,
  // max((0-0.4)^2, (0.3-0.4)^2) = 0.16; 0.5 * mean = 0.4625.
  EXPECT_NEAR(l.value.item<double>(), 0.4625, 1e-12);
  EXPECT_NEAR(l.total.item<double>(), -0.2 - 0.013 + 0.23125, 1e-12);
  EXPECT_NEAR(l.clip_fraction, 1.0, 1e-12);
  EXPECT_NEAR(l.approx_kl, ((0.5 - std::log(1.5)) + (-0.3 - std::log(0.7))) / 2, 1e-12);

  o.clip_value_loss = false;  // 0.5 * mean(1, 0.16)
  EXPECT_NEAR(
      trainers::ppo_loss(new_lp, old_lp, adv, new_v, old_v, ret, entropy, o).value.item<double>(),
      0.29, 1e-12);
  // Normalised per minibatch: (1, -1) / std = (0.7071, -0.7071) (unbiased std sqrt 2).
  o.normalize_advantages = true;
  const double a = 1.0 / std::sqrt(2.0);
  EXPECT_NEAR(
      trainers::ppo_loss(new_lp, old_lp, adv, new_v, old_v, ret, entropy, o).policy.item<double>(),
      (-1.2 * a + 0.8 * a) / 2, 1e-7);
}

TEST(Ppo, SquashedGaussianLogProbIsTheActionDensity) {
  const auto u = torch::tensor({{0.3, -1.1}}, torch::kDouble);
  const auto mu = torch::tensor({{0.1, -0.5}}, torch::kDouble);
  const auto log_std = torch::tensor({-0.2, 0.4}, torch::kDouble);
  const auto half = torch::tensor({2.0, 0.5}, torch::kDouble);
  double expected = 0;
  for (int i = 0; i < 2; ++i) {
    const double x = u[0][i].item<double>(), m = mu[0][i].item<double>();
    const double s = std::exp(log_std[i].item<double>()), h = half[i].item<double>();
    const double gauss = std::exp(-0.5 * (x - m) * (x - m) / (s * s)) / (s * std::sqrt(2 * M_PI));
    const double jacobian = h * (1 - std::tanh(x) * std::tanh(x));  // da/du
    expected += std::log(gauss / jacobian);
  }
  EXPECT_NEAR(policies::squashed_gaussian_log_prob(u, mu, log_std, half).item<double>(), expected,
              1e-12);
  // Far in the tail, where 1 - tanh(u)^2 underflows in floating point, the Jacobian term
  // is its asymptote log(1 - tanh^2 u) = log 4 - 2|u| (exact to e^-80 at |u| = 40), not a
  // clamped or infinite value.
  const auto far = torch::tensor({{40.0, -40.0}}, torch::kDouble);
  double far_expected = 0;
  for (int i = 0; i < 2; ++i) {
    const double x = far[0][i].item<double>(), m = mu[0][i].item<double>();
    const double ls = log_std[i].item<double>(), s = std::exp(ls), h = half[i].item<double>();
    const double log_gauss = -0.5 * (x - m) * (x - m) / (s * s) - ls - 0.5 * std::log(2 * M_PI);
    far_expected += log_gauss - std::log(h) - (std::log(4.0) - 2 * std::abs(x));
  }
  const double far_got =
      policies::squashed_gaussian_log_prob(far, mu, log_std, half).item<double>();
  EXPECT_NEAR(far_got, far_expected, 1e-9 * std::abs(far_expected));
}

envs::Scenario reach_scenario() {
  // A drone starts at the origin and must be inside a box around (1, 0.5, 1) at some step
  // of 20; the opponent is far away and never moves (its policy's head is zero).
  return envs::parse_scenario(R"(
name: reach
game: drones
dt: 0.2
horizon: 20
action_bounds: {low: [-0.5236, -0.5236, -0.15], high: [0.5236, 0.5236, 0.15]}
observation_scale: [1.0, 1.0, 1.0, 2.0, 2.0, 2.0]
d_min: 0.2
regions:
  target: {type: box, low: [0.8, 0.3, 0.8], high: [1.2, 0.7, 1.2]}
initial_conditions:
  - {ego: [0, 0, 0, 0, 0, 1], opp: [0, 0, 0, 5, 5, 1]}
spec: >
  eventually[0,19](ego_x >= 0.8 and ego_x <= 1.2 and ego_y >= 0.3 and ego_y <= 0.7
                   and ego_z >= 0.8 and ego_z <= 1.2)
)",
                              "reach.yaml");
}

policies::MixturePolicy still_opponent(const envs::Scenario& s) {
  at::Generator gen = at::detail::createCPUGenerator(7);
  policies::LstmStack stack = policies::LstmStack::random(
      1, {2 * s.game->state_dim(), s.game->action_dim(), 8}, gen, torch::kFloat);
  stack.head_w.zero_();
  stack.head_b.zero_();  // action = mid of the bounds = 0
  return {stack, {1.0}};
}

// `batch` sampled episodes of `policy` (float64) on the reach scenario against the still
// opponent, as PPO's collection plays them.
struct SampledEpisodes {
  envs::Scenario scenario = reach_scenario();
  trainers::ActionSpace space;
  std::unique_ptr<policies::GaussianLstmEpisode> trainee;
};
SampledEpisodes sample_episodes(const policies::GaussianLstmPolicy& policy, int64_t batch,
                                at::Generator& gen, bool squash = false) {
  const auto opt = torch::TensorOptions().dtype(torch::kDouble);
  SampledEpisodes out;
  out.scenario.observation_squash = squash;
  out.space = trainers::action_space(out.scenario, opt);
  const policies::LstmStack opp = still_opponent(out.scenario).stack.to(opt);
  out.trainee = std::make_unique<policies::GaussianLstmEpisode>(
      policy, batch, out.space.low, out.space.high, out.space.input, gen);
  policies::LstmEpisode still(opp, torch::Tensor(), false, batch, out.space.low, out.space.high,
                              out.space.input);
  trainers::rollout(out.scenario, 0, batch, *out.trainee, still, {stl::Semantics::kHard, 1.0}, opt);
  return out;
}

// With plain and with squashed observations (the scenario's observation_squash): the
// rerun reads the recorded raw observations through the same input map.
TEST(Ppo, SamplingEpisodeMatchesTheUpdatesRerun) {
  const auto opt = torch::TensorOptions().dtype(torch::kDouble);
  for (const bool squash : {false, true}) {
    SCOPED_TRACE(squash ? "squashed" : "plain");
    at::Generator gen = at::detail::createCPUGenerator(3);
    const policies::GaussianLstmPolicy policy =
        policies::GaussianLstmPolicy::orthogonal({12, 3, 16}, gen, opt, 1.0, 0.5, 1.0, -0.5);
    const SampledEpisodes episodes = sample_episodes(policy, 6, gen, squash);
    const policies::GaussianLstmEpisode& trainee = *episodes.trainee;
    const trainers::ActionSpace& space = episodes.space;
    EXPECT_EQ(space.input.tanh, squash);
    const auto ev = policies::evaluate_episodes(policy, trainee.observations(), trainee.samples(),
                                                space.low, space.high, space.input);
    // The first update epoch starts at ratio 1 exactly: same log-probs, same values.
    EXPECT_LT((ev.log_prob - trainee.log_probs()).abs().max().item<double>(), 1e-10);
    EXPECT_LT((ev.value - trainee.values()).abs().max().item<double>(), 1e-10);
    EXPECT_EQ(trainee.samples().size(1), 19);
    // Read the other way, the rerun disagrees: the test can tell the two maps apart.
    const policies::ObservationInput other{space.input.scale, !squash};
    const auto wrong = policies::evaluate_episodes(policy, trainee.observations(),
                                                   trainee.samples(), space.low, space.high, other);
    EXPECT_GT((wrong.log_prob - trainee.log_probs()).abs().max().item<double>(), 1e-3);
  }
}

// The sampler draws u ~ N(mu, exp(log_std)): with a zero mean head (actor gain 0) and
// log_std -0.5, 200 episodes x 19 steps x 3 actions have mean 0 and std exp(-0.5) = 0.607.
TEST(Ppo, SamplerHasTheGaussiansMeanAndSpread) {
  const auto opt = torch::TensorOptions().dtype(torch::kDouble);
  at::Generator gen = at::detail::createCPUGenerator(5);
  const policies::GaussianLstmPolicy policy =
      policies::GaussianLstmPolicy::orthogonal({12, 3, 16}, gen, opt, 1.0, 0.0, 1.0, -0.5);
  const at::Tensor u = sample_episodes(policy, 200, gen).trainee->samples();
  ASSERT_EQ(u.numel(), 200 * 19 * 3);
  EXPECT_NEAR(u.mean().item<double>(), 0.0, 0.02);
  EXPECT_NEAR(u.std().item<double>(), std::exp(-0.5), 0.02);
}

TEST(Ppo, OrthogonalInitHasOrthonormalColumnsTimesGain) {
  at::Generator gen = at::detail::createCPUGenerator(1);
  const auto opt = torch::TensorOptions().dtype(torch::kDouble);
  const auto p = policies::GaussianLstmPolicy::orthogonal({12, 3, 16}, gen, opt, 1.5, 0.01, 1.0, 0);
  const auto w_ih = p.lstm.w[0].narrow(1, 0, 12);  // [64, 12]: columns orthonormal
  EXPECT_LT((w_ih.t().mm(w_ih) - 2.25 * torch::eye(12, opt)).abs().max().item<double>(), 1e-10);
  const auto head = p.lstm.head_w[0];  // [3, 16]: rows orthonormal
  EXPECT_LT((head.mm(head.t()) - 1e-4 * torch::eye(3, opt)).abs().max().item<double>(), 1e-12);
  EXPECT_EQ(p.lstm.b.abs().sum().item<double>(), 0.0);
}

// As the opponent, PPO minimises rho: on the pursuit spec (the distance term alone) it
// learns to close in on the ego, and the BR's value is E[-rho] of the returned
// (deterministic) policy against the ego mixture, with the players in their own slots.
TEST(Ppo, OpponentRoleLearnsToMinimiseRobustness) {
  const envs::Scenario s = test::pursuit_scenario();
  at::Generator gen = at::detail::createCPUGenerator(8);
  const policies::MixturePolicy ego{policies::LstmStack::random(2, {10, 2, 16}, gen, torch::kFloat),
                                    {0.4, 0.6}};
  PpoOptions o;
  o.hidden = 16;
  o.episodes_per_update = 8;
  o.total_episodes = 2 * 8 * 40;  // about 38 updates of 16 episodes
  o.lr = 1e-3;
  trainers::BrRequest req;
  req.scenario = &s;
  req.init = 1;
  req.role = trainers::Role::kOpp;
  req.opponent = &ego;
  req.seed = 3;
  const trainers::BestResponse br = trainers::PpoBestResponse(o).train(req);
  const double rho = trainers::expected_robustness(s, 1, ego, {br.policy, {1.0}}, torch::kFloat);
  EXPECT_NEAR(br.value, -rho, 1e-5);
  std::printf("opponent PPO: value %.4f, after the first update %.4f\n", br.value,
              br.curve.front());
  EXPECT_GT(br.value, br.curve.front() + 0.05);
}

TEST(Ppo, LearnsToReachFromTheTerminalRewardAlone) {
  const envs::Scenario s = reach_scenario();
  const policies::MixturePolicy opp = still_opponent(s);
  PpoOptions o;
  o.hidden = 16;
  o.total_episodes = 32 * 60;  // 58 updates of 32 episodes, each with 1 evaluation episode
  o.lr = 1e-3;
  trainers::PpoBestResponse ppo(o);
  trainers::BrRequest req;
  req.scenario = &s;
  req.role = trainers::Role::kEgo;
  req.opponent = &opp;
  req.seed = 11;
  const trainers::BestResponse br = ppo.train(req);
  const auto& ret = br.diagnostics.at("mean_return");
  ASSERT_GE(ret.size(), 50u);
  auto mean = [&](size_t from, size_t n) {
    double sum = 0;
    for (size_t i = from; i < from + n; ++i) sum += ret[i];
    return sum / n;
  };
  const double first = mean(0, 5), last = mean(ret.size() - 5, 5);
  std::printf("mean return: first 5 updates %.4f, last 5 %.4f; best deterministic %.4f\n", first,
              last, br.value);
  EXPECT_GT(last - first, 0.3);
  EXPECT_GT(br.value, first + 0.3);
  // The budget is spent exactly as counted: the rollouts plus one evaluation per update.
  EXPECT_EQ(br.simulated_steps, (32 * 60 / 33 * 33 + 1) * 19);
}

}  // namespace
}  // namespace stlgame
