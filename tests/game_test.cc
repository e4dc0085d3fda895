// The games, the rollout and the gradient path: single dynamics steps against values
// computed by hand (every f_steer / f_acc branch), the compiled spec against a
// hand-written evaluation, finite-difference gradients through a rollout with both
// players' LSTMs reacting, scenario-file validation, the fused CPU kernels against the
// tensor ops they replace, and the thread settings.
#include <dlfcn.h>
#include <gtest/gtest.h>
#include <torch/torch.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <optional>
#include <random>
#include <sstream>
#include <thread>
#include <tuple>
#include <utility>

#include "envs/drones.h"
#include "envs/scenario.h"
#include "envs/vehicles.h"
#include "policies/actor.h"
#include "policies/lstm_policy.h"
#include "stlgame/error.h"
#include "stlgame/fast_math.h"
#include "stlgame/fused.h"
#include "stlgame/threads.h"
#include "tests/scenarios.h"
#include "trainers/best_response.h"
#include "trainers/profile_refinement.h"
#include "trainers/rollout.h"
#include "trainers/stl_fsp.h"

namespace stlgame {
namespace {

const envs::VehicleParams kCar;  // F1TENTH defaults

double steer(double delta, double rate) {
  return envs::f_steer(torch::tensor({delta}, torch::kDouble),
                       torch::tensor({rate}, torch::kDouble), kCar)
      .item<double>();
}
double acc(double v, double a) {
  return envs::f_acc(torch::tensor({v}, torch::kDouble), torch::tensor({a}, torch::kDouble), kCar)
      .item<double>();
}

TEST(Vehicles, SteeringConstraintBranches) {
  EXPECT_DOUBLE_EQ(steer(0.0, 1.5), 1.5);       // free
  EXPECT_DOUBLE_EQ(steer(0.0, 5.0), 3.2);       // rate clamped to v_delta_max
  EXPECT_DOUBLE_EQ(steer(0.0, -5.0), -3.2);     // ... and v_delta_min
  EXPECT_DOUBLE_EQ(steer(0.4189, 1.0), 0.0);    // at delta_max, turning further: blocked
  EXPECT_DOUBLE_EQ(steer(0.5, 0.0), 0.0);       // past delta_max, zero rate: blocked
  EXPECT_DOUBLE_EQ(steer(0.4189, -1.0), -1.0);  // at delta_max, turning back: free
  EXPECT_DOUBLE_EQ(steer(-0.4189, -1.0), 0.0);  // at delta_min, further: blocked
  EXPECT_DOUBLE_EQ(steer(-0.4189, 2.0), 2.0);   // at delta_min, back: free
}

TEST(Vehicles, AccelerationConstraintBranches) {
  EXPECT_DOUBLE_EQ(acc(1.0, 2.0), 2.0);                     // free
  EXPECT_DOUBLE_EQ(acc(1.0, 12.0), 9.51);                   // clamped to a_max below v_switch
  EXPECT_DOUBLE_EQ(acc(1.0, -12.0), -9.51);                 // clamped to -a_max
  EXPECT_NEAR(acc(10.0, 9.0), 9.51 * 7.319 / 10.0, 1e-12);  // above v_switch: a_max v_s / v
  EXPECT_DOUBLE_EQ(acc(10.0, 5.0), 5.0);                    // below that limit: free
  EXPECT_DOUBLE_EQ(acc(20.0, 1.0), 0.0);                    // at v_max, speeding up: blocked
  EXPECT_DOUBLE_EQ(acc(20.0, -1.0), -1.0);                  // at v_max, braking: free
  EXPECT_DOUBLE_EQ(acc(-5.0, -1.0), 0.0);                   // at v_min, more reverse: blocked
  EXPECT_DOUBLE_EQ(acc(-5.0, 1.0), 1.0);                    // at v_min, forward: free
  // The limit must not put NaN into the gradient at v = 0 (where() trap).
  auto v = torch::zeros({1}, torch::kDouble).requires_grad_(true);
  envs::f_acc(v, torch::tensor({1.0}, torch::kDouble), kCar).sum().backward();
  EXPECT_TRUE(torch::isfinite(v.grad()).all().item<bool>());
}

TEST(Vehicles, OneEulerStepByHand) {
  const auto s = torch::tensor({{0.0, 0.0, 0.1, 1.0, 0.5}}, torch::kDouble);
  const auto a = torch::tensor({{1.0, 2.0}}, torch::kDouble);
  const auto next = envs::vehicle_step(s, a, kCar, 0.1);
  // x + dt v cos(psi), y + dt v sin(psi), delta + dt v_delta, v + dt a, psi + dt v tan(delta)/l.
  const double expected[5] = {0.1 * std::cos(0.5), 0.1 * std::sin(0.5), 0.2, 1.2,
                              0.5 + 0.1 * std::tan(0.1) / 0.3302};
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(next[0][i].item<double>(), expected[i], 1e-12) << i;
}

// Full steering from delta = 0 at 3.2 rad/s: Euler alone would give 0.32, 0.64, 0.96 rad;
// the step stops the angle at delta_max = 0.4189 in its second step, and there the angle
// passes no gradient to the state or the action. Speed saturates at v_max likewise. Both
// the fused step and the tensor ops.
TEST(Vehicles, StepSaturatesSteeringAndSpeedAtTheirBounds) {
  for (const bool fallback : {false, true}) {
    std::optional<ScopedTensorOpFallback> guard;
    if (fallback) guard.emplace();
    auto s = torch::tensor({{0.0, 0.0, 0.0, 19.8, 0.0}}, torch::kDouble);
    const auto a = torch::tensor({{3.2, 3.0}}, torch::kDouble);
    const double delta[4] = {0.32, 0.4189, 0.4189, 0.4189};
    const double v[4] = {20.0, 20.0, 20.0, 20.0};  // 19.8 + 0.3 = 20.1 -> 20; then blocked
    for (int k = 0; k < 4; ++k) {
      s = envs::vehicle_step(s, a, kCar, 0.1);
      EXPECT_NEAR(s[0][2].item<double>(), delta[k], 1e-12) << "fallback " << fallback << " k " << k;
      EXPECT_NEAR(s[0][3].item<double>(), v[k], 1e-12) << "fallback " << fallback << " k " << k;
    }
    // Gradients of the next angle and speed, saturated (0.4 + 0.32 > 0.4189; 19.9 + 0.3 >
    // 20) and free (0.0 + 0.32; 1.0 + 0.3).
    const auto x =
        torch::tensor({{0.0, 0.0, 0.4, 19.9, 0.0}, {0.0, 0.0, 0.0, 1.0, 0.0}}, torch::kDouble)
            .requires_grad_(true);
    const auto u = torch::tensor({{3.2, 3.0}, {3.2, 3.0}}, torch::kDouble).requires_grad_(true);
    const auto next = envs::vehicle_step(x, u, kCar, 0.1);
    EXPECT_NEAR(next[0][2].item<double>(), 0.4189, 1e-12);
    EXPECT_NEAR(next[0][3].item<double>(), 20.0, 1e-12);
    (next.select(1, 2) + next.select(1, 3)).sum().backward();
    EXPECT_EQ(x.grad()[0][2].item<double>(), 0.0) << "fallback " << fallback;
    EXPECT_EQ(x.grad()[0][3].item<double>(), 0.0) << "fallback " << fallback;
    EXPECT_EQ(u.grad()[0][0].item<double>(), 0.0) << "fallback " << fallback;
    EXPECT_EQ(u.grad()[0][1].item<double>(), 0.0) << "fallback " << fallback;
    EXPECT_NEAR(x.grad()[1][2].item<double>(), 1.0, 1e-12) << "fallback " << fallback;
    EXPECT_NEAR(x.grad()[1][3].item<double>(), 1.0, 1e-12) << "fallback " << fallback;
    EXPECT_NEAR(u.grad()[1][0].item<double>(), 0.1, 1e-12) << "fallback " << fallback;
    EXPECT_NEAR(u.grad()[1][1].item<double>(), 0.1, 1e-12) << "fallback " << fallback;
  }
}

TEST(Drones, OneStepByHand) {
  const auto m = envs::DroneModel::paper(0.2);
  EXPECT_NEAR(m.B(0, 0), 1.96, 1e-12);
  EXPECT_NEAR(m.B(1, 1), -1.96, 1e-12);
  EXPECT_NEAR(m.B(2, 2), 0.4, 1e-12);
  EXPECT_NEAR(m.B(3, 0), 0.196, 1e-12);
  EXPECT_NEAR(m.B(5, 2), 0.04, 1e-12);
  EXPECT_NEAR(m.A(3, 0), 0.2, 1e-12);
  const auto game = envs::make_game("drones", YAML::Node(), 0.2);
  const auto s = torch::tensor({{1.0, 2.0, 3.0, 4.0, 5.0, 6.0}}, torch::kDouble);
  const auto u = torch::tensor({{0.1, 0.2, 0.3}}, torch::kDouble);
  const auto [next, other] = game->step(s, s, u, u * 0);
  // v + B_v u; p + 0.2 v + B_p u.
  const double expected[6] = {1.196, 1.608, 3.12, 4.2196, 5.3608, 6.612};
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(next[0][i].item<double>(), expected[i], 1e-12) << i;
  EXPECT_NEAR(other[0][3].item<double>(), 4.2, 1e-12);  // zero input: position + 0.2 v only
}

using test::pursuit_scenario;
using test::scenario_text;
using test::shipped_scenario;

TEST(Scenario, VehicleSpecMatchesHandWrittenEvaluation) {
  const envs::Scenario s = shipped_scenario("vehicles");
  ASSERT_EQ(s.initial_conditions.size(), 5u);
  ASSERT_EQ(s.horizon, 50);
  const int64_t T = 50;
  auto ego = torch::zeros({1, T, 5}, torch::kDouble), opp = torch::zeros({1, T, 5}, torch::kDouble);
  double ex[T], ey[T], ox[T], oy[T];
  for (int t = 0; t < T; ++t) {
    // A path from (-0.5, -1) through the intermediate goal towards the final goal.
    ex[t] = -0.5 + 1.4 * t / (T - 1.0) - 0.3 * std::sin(0.1 * t);
    ey[t] = -1.0 + 2.1 * t / (T - 1.0);
    ox[t] = 0.3 * std::cos(0.2 * t);
    oy[t] = 0.3 * std::sin(0.2 * t) - 0.2;
    ego[0][t][0] = ex[t], ego[0][t][1] = ey[t], opp[0][t][0] = ox[t], opp[0][t][1] = oy[t];
  }
  double reach1 = -1e9, reach2 = -1e9, avoid = 1e9, dist = 1e9;
  for (int t = 0; t < T; ++t) {
    reach1 = std::max(reach1, std::min({ex[t] - 0.0, 0.9 - ex[t], ey[t] + 1.0, -0.5 - ey[t]}));
    reach2 = std::max(reach2, std::min({ex[t] - 0.2, 0.7 - ex[t], ey[t] - 0.8, 1.2 - ey[t]}));
    avoid = std::min(avoid, std::sqrt(ex[t] * ex[t] + ey[t] * ey[t]) - 0.4);
    dist = std::min(dist, std::pow(ex[t] - ox[t], 2) + std::pow(ey[t] - oy[t], 2) - 0.04);
  }
  const double expected = std::min({reach1, reach2, avoid, dist});
  const auto rho = stl::robustness(s.spec, s.game->signals(ego, opp)).rho.item<double>();
  EXPECT_NEAR(rho, expected, 1e-12);
}

// The drones spec reads positions, s[3:6] (the authors' code read the velocities,
// ../shared/reference/SCENARIOS.md): velocities of 7 everywhere would change every term.
TEST(Scenario, DroneSpecMatchesHandWrittenEvaluation) {
  const envs::Scenario s = shipped_scenario("drones");
  ASSERT_EQ(s.horizon, 50);
  const int64_t T = 50;
  auto ego = torch::full({1, T, 6}, 7.0, torch::kDouble);
  auto opp = torch::full({1, T, 6}, 7.0, torch::kDouble);
  double e[T][3], o[T][3];
  for (int t = 0; t < T; ++t) {
    // From (-1, -1, 1.4) past the unsafe column towards the goal, descending at the end.
    const double u = t / (T - 1.0);
    e[t][0] = -1.0 + 3.0 * u + 0.2 * std::sin(0.3 * t);
    e[t][1] = -1.0 + 3.0 * u;
    e[t][2] = 1.4 - 1.2 * u * u;
    o[t][0] = 0.5 * std::cos(0.15 * t);
    o[t][1] = 0.5 * std::sin(0.15 * t);
    o[t][2] = 1.0 + 0.1 * t / T;
    for (int i = 0; i < 3; ++i) ego[0][t][3 + i] = e[t][i], opp[0][t][3 + i] = o[t][i];
  }
  auto box = [](const double* p, std::array<double, 3> lo, std::array<double, 3> hi) {
    double m = 1e9;
    for (int i = 0; i < 3; ++i) m = std::min({m, p[i] - lo[i], hi[i] - p[i]});
    return m;
  };
  double reach = -1e9, safe = 1e9, zone1 = 1e9, zone2 = 1e9;
  for (int t = 0; t < T; ++t) {
    const double* p = e[t];
    reach = std::max(reach, box(p, {1.5, 1.5, 0.0}, {2.5, 2.5, 0.5}));
    const double d2 =
        std::pow(p[0] - o[t][0], 2) + std::pow(p[1] - o[t][1], 2) + std::pow(p[2] - o[t][2], 2);
    safe = std::min(safe, std::min(-box(p, {0.0, 0.0, 0.0}, {1.0, 1.0, 2.0}), d2 - 0.04));
    // a -> b is max(-a, b); the zones constrain x only, so their boxes are intervals.
    zone1 = std::min(zone1,
                     std::max(-std::min(p[0] + 1.0, 1.0 - p[0]), std::min(p[2] - 1.0, 5.0 - p[2])));
    zone2 = std::min(zone2,
                     std::max(-std::min(p[0] - 1.0, 3.0 - p[0]), std::min(p[2] - 0.0, 3.0 - p[2])));
  }
  const double expected = std::min({reach, safe, zone1, zone2});
  const auto rho = stl::robustness(s.spec, s.game->signals(ego, opp)).rho.item<double>();
  EXPECT_NEAR(rho, expected, 1e-12);
  // The terms are not all alike, so a mixed-up term would show.
  EXPECT_GT(std::abs(reach - safe), 0.05);
}

// The spec reads the scenario's d_min and its `constants` by name, so editing d_min changes
// the task (the shipped specs use d_min^2), and a name that is neither stays an error.
TEST(Scenario, SpecReadsDminAndConstantsByName) {
  for (const char* game : {"vehicles", "drones"}) {
    EXPECT_NE(scenario_text(game).find(">= d_min^2)"), std::string::npos) << game;
    EXPECT_EQ(shipped_scenario(game).spec_constants.at("d_min"), 0.2) << game;
  }
  std::string text = scenario_text("vehicles");
  text = text.substr(0, text.find("spec: >"));
  const std::string spec =
      "constants: {margin: 0.1}\n"
      "spec: always[0,49]((ego_x - opp_x)^2 + (ego_y - opp_y)^2 >= d_min^2 + margin)\n";
  auto ego = torch::zeros({1, 50, 5}, torch::kDouble),
       opp = torch::zeros({1, 50, 5}, torch::kDouble);
  opp.select(2, 0).fill_(0.6);
  opp.select(2, 1).fill_(0.8);
  opp[0][7][0] = 0.3;  // the closest sample: 0.09 + 0.64 = 0.73
  for (const double d_min : {0.2, 0.5}) {
    std::string t = text;
    t.replace(t.find("d_min: 0.2"), 10, "d_min: " + std::to_string(d_min));
    const envs::Scenario s = envs::parse_scenario(t + spec, "constants.yaml");
    const double rho = stl::robustness(s.spec, s.game->signals(ego, opp)).rho.item<double>();
    EXPECT_NEAR(rho, 0.73 - d_min * d_min - 0.1, 1e-12) << "d_min " << d_min;
  }
  // Without the constants mapping, 'margin' is an unknown signal.
  try {
    envs::parse_scenario(text + spec.substr(spec.find("spec:")), "constants.yaml");
    ADD_FAILURE() << "an undefined constant was accepted";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown signal 'margin'"), std::string::npos) << e.what();
  }
}

// A game of the user's own, as envs/game.h says to add one: a Game subclass registered by
// name, then a scenario file that names it. Two cars on a line, x' = x + dt u.
class LineGame : public envs::Game {
 public:
  explicit LineGame(double dt) : dt_(dt) {}
  std::string name() const override { return "line"; }
  int64_t state_dim() const override { return 1; }
  int64_t action_dim() const override { return 1; }
  double dt() const override { return dt_; }
  std::vector<std::string> state_names() const override { return {"x"}; }
  std::pair<at::Tensor, at::Tensor> step(const at::Tensor& s_ego, const at::Tensor& s_opp,
                                         const at::Tensor& a_ego,
                                         const at::Tensor& a_opp) const override {
    return {s_ego + dt_ * a_ego, s_opp + dt_ * a_opp};
  }
  std::vector<int64_t> position_indices() const override { return {0}; }

 private:
  double dt_;
};

TEST(Scenario, AGameRegisteredByTheUserRunsFromItsScenarioFile) {
  envs::register_game("line", [](const YAML::Node&, double dt) -> std::unique_ptr<envs::Game> {
    return std::make_unique<LineGame>(dt);
  });
  const auto games = envs::registered_games();
  EXPECT_NE(std::find(games.begin(), games.end(), "line"), games.end());
  EXPECT_NE(std::find(games.begin(), games.end(), "vehicles"), games.end());
  const std::string head =
      "name: line\ngame: line\ndt: 0.5\nhorizon: 3\n"
      "action_bounds: {low: [-1.0], high: [1.0]}\nd_min: 0.2\n"
      "regions: {goal: {type: box, low: [0.8], high: [3.0]}}\n"
      "initial_conditions:\n  - {ego: [0.0], opp: [2.0]}\n";
  // Reach x >= 0.8 while keeping d_min from the opponent.
  const envs::Scenario s = envs::parse_scenario(
      head + "spec: eventually[0,2](ego_x >= 0.8) and always[0,2](opp_x - ego_x >= d_min)\n",
      "line.yaml");
  ASSERT_EQ(s.game->name(), "line");
  // Three samples by hand: the ego drives at +1, the opponent at -1 (x' = x + 0.5 u):
  // ego 0, 0.5, 1.0; opp 2, 1.5, 1.0. Reach: max(-0.8, -0.3, 0.2) = 0.2; gap: min(2, 1, 0)
  // - 0.2 = -0.2; rho = min(0.2, -0.2) = -0.2.
  auto [ego, opp] = s.initial_states(0, 1, torch::kDouble);
  std::vector<at::Tensor> ego_t{ego}, opp_t{opp};
  for (int t = 0; t < 2; ++t) {
    std::tie(ego, opp) = s.game->step(ego, opp, torch::ones({1, 1}, torch::kDouble),
                                      -torch::ones({1, 1}, torch::kDouble));
    ego_t.push_back(ego);
    opp_t.push_back(opp);
  }
  const auto traj_ego = torch::stack(ego_t, 1), traj_opp = torch::stack(opp_t, 1);
  EXPECT_NEAR(traj_ego[0][2][0].item<double>(), 1.0, 1e-15);
  EXPECT_NEAR(traj_opp[0][2][0].item<double>(), 1.0, 1e-15);
  EXPECT_NEAR(stl::robustness(s.spec, s.game->signals(traj_ego, traj_opp)).rho.item<double>(), -0.2,
              1e-12);
  // The rollout plays LSTM policies in it: their actions within the file's bounds, each
  // sample one step of the game from the last, rho the spec's on the trajectory.
  const auto opts = torch::TensorOptions().dtype(torch::kDouble);
  at::Generator gen = at::detail::createCPUGenerator(11);
  const policies::LstmShape shape{2, 1, 8};
  policies::LstmStack ego_policy = policies::LstmStack::random(1, shape, gen, opts);
  policies::LstmStack opp_policy = policies::LstmStack::random(1, shape, gen, opts);
  for (auto* st : {&ego_policy, &opp_policy})
    for (auto& p : st->parameters()) p.mul_(5.0);  // actions near the bounds
  const trainers::RolloutResult r =
      trainers::rollout(s, 0, 1, {&ego_policy, at::Tensor()}, {&opp_policy, at::Tensor()},
                        {stl::Semantics::kHard, 1.0}, opts);
  ASSERT_EQ(r.ego_traj.sizes(), (std::vector<int64_t>{1, 3, 1}));
  EXPECT_LE(r.ego_actions.abs().max().item<double>(), 1.0);
  EXPECT_GT(r.ego_actions.abs().max().item<double>(), 0.5);
  for (const auto& [traj, actions] :
       {std::pair(r.ego_traj, r.ego_actions), std::pair(r.opp_traj, r.opp_actions)}) {
    EXPECT_TRUE(torch::allclose(traj.slice(1, 1) - traj.slice(1, 0, 2), 0.5 * actions, 0, 1e-15));
  }
  EXPECT_NEAR(r.robustness.rho.item<double>(),
              stl::robustness(s.spec, s.game->signals(r.ego_traj, r.opp_traj)).rho.item<double>(),
              1e-15);
  // The spec may read only the game's own signals.
  try {
    envs::parse_scenario(head + "spec: eventually[0,2](ego_y >= 0.8)\n", "line.yaml");
    ADD_FAILURE() << "a spec reading ego_y was accepted for a game without y";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown signal 'ego_y'"), std::string::npos) << e.what();
  }
}

TEST(Scenario, BadConfigsNameTheField) {
  const std::string good = scenario_text("vehicles");
  auto expect_error = [](const std::string& text, const std::string& fragment) {
    try {
      envs::parse_scenario(text, "test.yaml");
      ADD_FAILURE() << "accepted a bad scenario, expected: " << fragment;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    const size_t at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return t.replace(at, from.size(), to);
  };
  expect_error(good + "colour: blue\n", "unknown key 'colour'");
  expect_error(replace("dt: 0.1", "dt: -0.1"), "'dt' must be > 0");
  expect_error(replace("dt: 0.1", "dt: fast"), "'dt' must be a number");
  expect_error(replace("horizon: 50", "horizon: [50]"), "'horizon' must be an integer");
  expect_error(replace("v_max: 20.0", "vmax: 20.0"), "unknown key 'params.vmax'");
  expect_error(replace("low: [-3.2, -3.0]", "low: [-3.2]"), "'action_bounds.low' has 1 values");
  expect_error(replace("and always[0,49]((ego_x - opp_x)", "and always[0,49]((ego_w - opp_x)"),
               "unknown signal 'ego_w'");
  expect_error(replace("spec: >\n  eventually[0,49]", "spec: >\n  eventually[0,49]]"),
               "spec syntax error");
  expect_error(replace("horizon: 50", "horizon: 40"),
               "'spec' reads samples up to t = 49 (its horizon) but 'horizon' is 40 samples");
  expect_error(replace("and always[0,49]((ego_x - opp_x)", "and always[50,60]((ego_x - opp_x)"),
               "raise 'horizon' to 61");
  expect_error(replace("game: vehicles", "game: boats"), "unknown game 'boats'");
  expect_error(good + "constants: {ego_x: 1}\n",
               "'constants.ego_x' would hide the signal 'ego_x' of game 'vehicles'");
  expect_error(good + "constants: {d_min: 1}\n", "'constants.d_min' would hide the scenario's own");
  expect_error(good + "constants: {always: 1}\n",
               "'constants.always' is not a name a spec can use");
  expect_error(good + "constants: {k: fast}\n", "'constants.k' must be a number");
  expect_error(good + "constants: [1, 2]\n", "'constants' must be a mapping of name: number");
  expect_error(replace("d_min: 0.2", "d_min: -0.2"), "'d_min' must be >= 0");
  expect_error(good + "observation_squash: tanh\n", "'observation_squash' must be true or false");
  expect_error("", "empty");
  expect_error("name: [unclosed\n", "YAML syntax error");
  const envs::Scenario s = envs::parse_scenario(good, "good.yaml");
  EXPECT_FALSE(s.observation_squash);  // the default
  EXPECT_TRUE(
      envs::parse_scenario(good + "observation_squash: true\n", "squash.yaml").observation_squash);
  EXPECT_THROW(s.initial_states(5, 1, torch::kDouble), UserError);
  EXPECT_THROW(s.initial_states(-1, 1, torch::kDouble), UserError);
}

// A short-horizon copy of a scenario, for gradient checks.
envs::Scenario short_scenario(const std::string& name, int horizon) {
  std::string text = scenario_text(name);
  const size_t at = text.find("horizon: 50");
  text.replace(at, 11, "horizon: " + std::to_string(horizon));
  // The spec's windows [0,49] shrink to the trace, [0, horizon - 1], which the scenario
  // requires of them.
  const std::string window = "[0," + std::to_string(horizon - 1) + "]";
  for (size_t w = text.find("[0,49]"); w != std::string::npos;
       w = text.find("[0,49]", w + window.size())) {
    text.replace(w, 6, window);
  }
  return envs::parse_scenario(text, name);
}

// d loss / d theta through a 5-step rollout (6 samples) with both LSTMs in the loop:
// the opponent reacts to the ego's state, so finite differences include that reaction,
// and they only match if the gradient flows through the opponent's forward pass too.
TEST(Rollout, GradientsThroughBothPoliciesMatchFiniteDifferences) {
  for (const std::string name : {"vehicles", "drones"}) {
    SCOPED_TRACE(name);
    const envs::Scenario s = short_scenario(name, 6);
    const auto opts = torch::TensorOptions().dtype(torch::kDouble);
    at::Generator gen = at::detail::createCPUGenerator(3);
    const policies::LstmShape shape{2 * s.game->state_dim(), s.game->action_dim(), 8};
    policies::LstmStack ego = policies::LstmStack::random(1, shape, gen, opts);
    policies::LstmStack opp = policies::LstmStack::random(2, shape, gen, opts);
    // Larger weights so that actions, and the opponent's reaction, matter.
    for (auto* st : {&ego, &opp})
      for (auto& p : st->parameters()) p.mul_(3.0);
    const at::Tensor opp_rows = torch::tensor({0, 1}, torch::kLong);
    const stl::RobustnessOptions lse{stl::Semantics::kLse, 5.0};
    auto loss = [&](const policies::LstmStack& e) {
      auto r = trainers::rollout(s, 1, 2, {&e, at::Tensor()}, {&opp, opp_rows}, lse, opts);
      return r.robustness.rho.sum() + 0.1 * r.ego_traj.pow(2).sum();
    };
    ego.set_requires_grad(true);
    loss(ego).backward();
    std::mt19937 rng(5);
    // Differences of 0 would match a missing gradient path too: half at least must not be 0.
    int informative = 0;
    ASSERT_GE(ego.parameters().size(), 4u);
    for (size_t pi = 0; pi < 4; ++pi) {
      at::Tensor p = ego.parameters()[pi];
      const at::Tensor grad = p.grad().clone();
      for (int trial = 0; trial < 6; ++trial) {
        const int64_t i = std::uniform_int_distribution<int64_t>(0, p.numel() - 1)(rng);
        policies::LstmStack plus = ego.clone(), minus = ego.clone();
        const double eps = 1e-6;
        plus.parameters()[pi].view({-1})[i] += eps;
        minus.parameters()[pi].view({-1})[i] -= eps;
        const double fd = (loss(plus).item<double>() - loss(minus).item<double>()) / (2 * eps);
        EXPECT_NEAR(grad.view({-1})[i].item<double>(), fd, 1e-5 * std::max(1.0, std::abs(fd)))
            << "parameter " << pi << " element " << i;
        if (std::abs(fd) > 1e-3) ++informative;
      }
    }
    EXPECT_GE(informative, 12) << "of 24 differences above 1e-3";
  }
}

// The ways a stack plays its rows (one shared policy, contiguous blocks, tiles, rows in any
// order grouped by component) give the same rollout.
TEST(Rollout, EveryRowLayoutGivesTheSameRollout) {
  const envs::Scenario s = short_scenario("vehicles", 8);
  const auto opts = torch::TensorOptions().dtype(torch::kDouble);
  at::Generator gen = at::detail::createCPUGenerator(9);
  const policies::LstmShape shape{10, 2, 8};
  const policies::LstmStack ego = policies::LstmStack::random(3, shape, gen, opts);
  const policies::LstmStack opp = policies::LstmStack::random(1, shape, gen, opts);
  const stl::RobustnessOptions hard{stl::Semantics::kHard, 1.0};
  const auto blocks =
      trainers::rollout(s, 2, 6, {&ego, at::Tensor()}, {&opp, at::Tensor()}, hard, opts);
  const auto rows = trainers::rollout(s, 2, 6, {&ego, torch::tensor({0, 0, 1, 1, 2, 2})},
                                      {&opp, torch::zeros({6}, torch::kLong)}, hard, opts);
  EXPECT_TRUE(torch::allclose(blocks.ego_traj, rows.ego_traj, 1e-12, 1e-12));
  EXPECT_TRUE(torch::allclose(blocks.opp_traj, rows.opp_traj, 1e-12, 1e-12));
  const auto tiles =
      trainers::rollout(s, 2, 6, {&opp, at::Tensor()}, {&ego, at::Tensor(), true}, hard, opts);
  const auto tile_rows = trainers::rollout(s, 2, 6, {&opp, torch::zeros({6}, torch::kLong)},
                                           {&ego, torch::tensor({0, 1, 2, 0, 1, 2})}, hard, opts);
  EXPECT_TRUE(torch::allclose(tiles.opp_traj, tile_rows.opp_traj, 1e-12, 1e-12));
  EXPECT_TRUE(torch::allclose(tiles.ego_traj, tile_rows.ego_traj, 1e-12, 1e-12));
  // Different components really act differently.
  EXPECT_FALSE(torch::allclose(blocks.ego_traj[0], blocks.ego_traj[2]));
}

// An actor that plays a fixed action and records what it observed.
class RecordingActor final : public policies::Actor {
 public:
  explicit RecordingActor(at::Tensor action) : action_(std::move(action)) {}
  at::Tensor act(const at::Tensor& obs) override {
    seen.push_back(obs.clone());
    return action_.expand({obs.size(0), action_.size(0)});
  }
  std::vector<at::Tensor> seen;

 private:
  at::Tensor action_;
};

// Each player observes [own state, other's state]: the ego [s_ego, s_opp], the opponent
// [s_opp, s_ego] (policies/actor.h). The first step is one vehicle_step of each player.
TEST(Rollout, EachPlayerObservesItsOwnStateFirst) {
  const envs::Scenario s = shipped_scenario("vehicles");
  const auto opts = torch::TensorOptions().dtype(torch::kDouble);
  RecordingActor ego(torch::tensor({0.5, 1.0}, opts)), opp(torch::tensor({-0.25, 2.0}, opts));
  const auto r = trainers::rollout(s, 1, 1, ego, opp, {stl::Semantics::kHard, 1.0}, opts);
  ASSERT_EQ(ego.seen.size(), 49u);
  ASSERT_EQ(opp.seen.size(), 49u);
  EXPECT_EQ(r.simulated_steps, 49);
  EXPECT_EQ(r.ego_actions.size(1), 49);
  // configs/vehicles.yaml, pair 1: ego at (-0.5, -1), opponent at the origin, at rest.
  const auto ego0 = torch::tensor({{-0.5, -1.0, 0.0, 0.0, 0.0}}, opts);
  const auto opp0 = torch::zeros({1, 5}, opts);
  EXPECT_TRUE(torch::equal(ego.seen[0], torch::cat({ego0, opp0}, 1)));
  EXPECT_TRUE(torch::equal(opp.seen[0], torch::cat({opp0, ego0}, 1)));
  const auto ego1 = envs::vehicle_step(ego0, torch::tensor({{0.5, 1.0}}, opts), kCar, 0.1);
  const auto opp1 = envs::vehicle_step(opp0, torch::tensor({{-0.25, 2.0}}, opts), kCar, 0.1);
  EXPECT_TRUE(torch::allclose(r.ego_traj[0][1], ego1[0], 1e-15, 1e-15));
  EXPECT_TRUE(torch::allclose(r.opp_traj[0][1], opp1[0], 1e-15, 1e-15));
  EXPECT_TRUE(torch::allclose(ego.seen[1], torch::cat({ego1, opp1}, 1), 1e-15, 1e-15));
  EXPECT_TRUE(torch::allclose(opp.seen[1], torch::cat({opp1, ego1}, 1), 1e-15, 1e-15));
}

// population_payoffs is row-major [ego x opp] (the orientation the 'nash' rule solves):
// entry (i, j) is the robustness of ego i against opponent j, and a weighted sum of the
// entries is the expected robustness of the two mixtures.
TEST(Rollout, PopulationPayoffsAreEgoRowsByOpponentColumns) {
  const envs::Scenario s = pursuit_scenario();
  const auto opts = torch::TensorOptions().dtype(torch::kDouble);
  at::Generator gen = at::detail::createCPUGenerator(17);
  const policies::LstmShape shape{10, 2, 6};
  std::vector<policies::LstmStack> ego, opp;
  for (int i = 0; i < 2; ++i) ego.push_back(policies::LstmStack::random(1, shape, gen, opts));
  for (int j = 0; j < 3; ++j) opp.push_back(policies::LstmStack::random(1, shape, gen, opts));
  for (auto* v : {&ego, &opp})
    for (auto& st : *v)
      for (auto& p : st.parameters()) p.mul_(3.0);
  const std::vector<double> p = trainers::population_payoffs(s, 2, ego, opp, opts);
  ASSERT_EQ(p.size(), 6u);
  for (size_t i = 0; i < 2; ++i) {
    for (size_t j = 0; j < 3; ++j) {
      const double rho =
          trainers::expected_robustness(s, 2, {ego[i], {1.0}}, {opp[j], {1.0}}, opts);
      EXPECT_NEAR(p[i * 3 + j], rho, 1e-12) << i << "," << j;
    }
  }
  EXPECT_GT(std::abs(p[1] - p[3]), 1e-6);  // a transposed read would not go unnoticed
  const std::vector<double> we{0.3, 0.7}, wo{0.5, 0.0, 0.5};
  double sum = 0;
  for (size_t i = 0; i < 2; ++i)
    for (size_t j = 0; j < 3; ++j) sum += we[i] * wo[j] * p[i * 3 + j];
  const auto ego_mix = trainers::played_mixture(ego, we);
  const auto opp_mix = trainers::played_mixture(opp, wo);
  EXPECT_EQ(opp_mix.stack.count(), 2);  // the zero-weight opponent is left out
  EXPECT_NEAR(trainers::expected_robustness(s, 2, ego_mix, opp_mix, opts), sum, 1e-12);
}

// The fused CPU kernels (stlgame/fused.h) against the tensor ops they replace: values and
// gradients, for random inputs and for every constraint branch and kink of the vehicle.
struct ValueAndGrads {
  std::vector<torch::Tensor> values, grads;
};

template <typename F>
ValueAndGrads run_both_ways(const std::vector<torch::Tensor>& inputs, const F& f, bool fallback,
                            int seed) {
  std::vector<torch::Tensor> leaves;
  for (const auto& x : inputs) leaves.push_back(x.detach().clone().requires_grad_(true));
  std::optional<ScopedTensorOpFallback> guard;
  if (fallback) guard.emplace();
  const std::vector<torch::Tensor> out = f(leaves);
  torch::manual_seed(seed);
  torch::Tensor loss = torch::zeros({}, inputs[0].options());
  for (const auto& y : out) loss = loss + (y * torch::randn_like(y)).sum();
  loss.backward();
  ValueAndGrads r;
  for (const auto& y : out) r.values.push_back(y.detach());
  for (const auto& x : leaves) r.grads.push_back(x.grad());
  return r;
}

template <typename F>
void expect_fused_matches_tensor_ops(const std::vector<torch::Tensor>& inputs, const F& f,
                                     double tol) {
  const ValueAndGrads fused = run_both_ways(inputs, f, false, 5);
  const ValueAndGrads ops = run_both_ways(inputs, f, true, 5);
  for (size_t i = 0; i < fused.values.size(); ++i) {
    EXPECT_TRUE(torch::allclose(fused.values[i], ops.values[i], tol, tol)) << "value " << i;
  }
  for (size_t i = 0; i < fused.grads.size(); ++i) {
    ASSERT_TRUE(fused.grads[i].defined() && ops.grads[i].defined()) << "grad " << i;
    EXPECT_TRUE(torch::allclose(fused.grads[i], ops.grads[i], tol, tol))
        << "grad " << i << "\n"
        << (fused.grads[i] - ops.grads[i]).abs().max();
  }
}

TEST(FusedKernels, VehicleStepMatchesTensorOps) {
  // Every branch: free, rate clamped both ways, steering blocked at both limits and free
  // there when turning back; acceleration free, clamped to -a_max, limited above v_switch,
  // the tie u == limit at v = v_switch (at::minimum splits the gradient), blocked at v_max
  // and v_min, and v = 0; the angle and the speed saturating within the step at both
  // bounds; then random states.
  const std::vector<std::array<double, 7>> cases = {
      {0.0, 0.0, 0.1, 1.0, 0.5, 1.0, 2.0},     {1.0, -2.0, 0.0, 3.0, -2.0, 5.0, -12.0},
      {0.0, 0.0, 0.0, 1.0, 0.0, -5.0, 12.0},   {0.0, 0.0, 0.4189, 10.0, 1.0, 1.0, 9.0},
      {0.0, 0.0, 0.4189, 2.0, 1.0, -1.0, 1.0}, {0.0, 0.0, -0.4189, 2.0, 1.0, -1.0, 1.0},
      {0.0, 0.0, -0.4189, 2.0, 1.0, 2.0, 1.0}, {0.0, 0.0, 0.2, 7.319, 3.0, 0.0, 9.51},
      {0.0, 0.0, 0.2, 20.0, 3.0, 0.0, 1.0},    {0.0, 0.0, 0.2, 20.0, 3.0, 0.0, -1.0},
      {0.0, 0.0, 0.2, -5.0, 3.0, 0.0, -1.0},   {0.0, 0.0, 0.2, 0.0, 3.0, 0.0, 1.0},
      {0.0, 0.0, 0.4, 19.9, 1.0, 3.2, 3.0},    {0.0, 0.0, -0.4, -4.9, 1.0, -3.2, -3.0},
  };
  std::vector<double> state, action;
  for (const auto& c : cases) {
    state.insert(state.end(), c.begin(), c.begin() + 5);
    action.insert(action.end(), c.begin() + 5, c.end());
  }
  const int64_t n = static_cast<int64_t>(cases.size());
  torch::manual_seed(3);
  const auto random_state = torch::randn({64, 5}, torch::kDouble) * 3;
  const auto random_action = torch::randn({64, 2}, torch::kDouble) * 6;
  const auto s = torch::cat({torch::tensor(state, torch::kDouble).view({n, 5}), random_state});
  const auto a = torch::cat({torch::tensor(action, torch::kDouble).view({n, 2}), random_action});
  const auto step = [](const std::vector<torch::Tensor>& x) {
    return std::vector<torch::Tensor>{envs::vehicle_step(x[0], x[1], kCar, 0.1)};
  };
  expect_fused_matches_tensor_ops({s, a}, step, 1e-12);
  expect_fused_matches_tensor_ops({s.to(torch::kFloat), a.to(torch::kFloat)}, step, 1e-5);
}

// The activations of the fused LSTM kernels against libm: float to a few ulp (relative,
// also near 0 where tanh's exponential formula would cancel), double to 1e-15 absolute.
// x runs densely near 0 and out to +-100, past the clamps of both.
TEST(FusedKernels, FastActivationsMatchLibm) {
  double worst_sig_f = 0, worst_tanh_f = 0, worst_sig_d = 0, worst_tanh_d = 0;
  for (int k = -200000; k <= 200000; ++k) {
    const double x = k * 5e-4 * (std::abs(k) < 2000 ? 0.01 : 1.0);  // dense near 0, to +-100
    const double sig = 1.0 / (1.0 + std::exp(-x)), th = std::tanh(x);
    const float xf = static_cast<float>(x);
    const double sig_xf = 1.0 / (1.0 + std::exp(-static_cast<double>(xf)));
    const double th_xf = std::tanh(static_cast<double>(xf));
    // Relative where the result is a normal float; below that (x < -80) within 1e-34.
    const double err_sig_f = std::abs(fast_math::sigmoid(xf) - sig_xf);
    worst_sig_f = std::max(worst_sig_f, x > -80 ? err_sig_f / sig_xf : err_sig_f * 1e27);
    if (th_xf != 0.0) {
      worst_tanh_f =
          std::max(worst_tanh_f, std::abs(fast_math::tanh(xf) - th_xf) / std::abs(th_xf));
    }
    worst_sig_d = std::max(worst_sig_d, std::abs(fast_math::sigmoid(x) - sig));
    worst_tanh_d = std::max(worst_tanh_d, std::abs(fast_math::tanh(x) - th));
  }
  EXPECT_LT(worst_sig_f, 4e-7);  // float epsilon is 1.19e-7
  EXPECT_LT(worst_tanh_f, 4e-7);
  EXPECT_LT(worst_sig_d, 1e-15);
  EXPECT_LT(worst_tanh_d, 1e-15);
}

// The fused policy step against the tensor ops, in every row layout: three steps of an
// episode with gradients into the observations and every stack parameter, through the
// actions and the last hidden state (the last c reaches no loss).
TEST(FusedKernels, LstmStepMatchesTensorOpsInEveryLayout) {
  const policies::LstmShape shape{6, 2, 5};
  struct Layout {
    const char* name;
    int64_t count;
    bool tiled;
    std::vector<int64_t> rows;
  };
  const std::vector<Layout> layouts = {{"shared", 1, false, {}},
                                       {"blocks", 3, false, {}},
                                       {"tiles", 3, true, {}},
                                       {"groups", 3, false, {2, 0, 1, 1, 0, 2}},
                                       {"groups, one empty", 3, false, {2, 0, 2, 2, 0, 2}}};
  for (const torch::Dtype dtype : {torch::kDouble, torch::kFloat}) {
    const auto opts = torch::TensorOptions().dtype(dtype);
    for (const bool squash : {false, true}) {
      for (const auto& layout : layouts) {
        at::Generator gen = at::detail::createCPUGenerator(21);
        const policies::LstmStack stack =
            policies::LstmStack::random(layout.count, shape, gen, opts);
        torch::manual_seed(22);
        std::vector<torch::Tensor> inputs = stack.parameters();
        inputs[0] = inputs[0] * 3;  // larger weights: saturated gates too
        for (int t = 0; t < 3; ++t) inputs.push_back(torch::randn({6, 6}, opts));
        const auto episode = [&](const std::vector<torch::Tensor>& x) {
          const policies::LstmStack params{x[0], x[1], x[2], x[3]};
          const auto rows = layout.rows.empty() ? torch::Tensor() : torch::tensor(layout.rows);
          policies::LstmEpisode ep(params, rows, layout.tiled, 6, -torch::ones({2}, opts),
                                   torch::ones({2}, opts), {torch::full({6}, 2.0, opts), squash});
          std::vector<torch::Tensor> out;
          for (int t = 0; t < 3; ++t) {  // both outputs of the fused step: act and pre_squash
            out.push_back(t == 1 ? ep.pre_squash(x[4 + t]) : ep.act(x[4 + t]));
          }
          out.push_back(ep.hidden());
          return out;
        };
        SCOPED_TRACE(std::string(layout.name) + (dtype == torch::kDouble ? " double" : " float") +
                     (squash ? " squashed" : ""));
        expect_fused_matches_tensor_ops(inputs, episode, dtype == torch::kDouble ? 1e-12 : 1e-5);
      }
    }
  }
}

// observation_squash: the policy reads tanh(obs / scale). Two steps of an episode with the
// squash equal two steps without it fed tanh(obs / scale) at scale 1, on the fused and the
// tensor-op paths alike; observations as far out as the drones fly (|obs / scale| up to
// 60) give other actions than the plain map; and d action / d obs matches central finite
// differences through the tanh (float64).
TEST(Policies, SquashedObservationsAreTanhOfTheScaledState) {
  const auto opts = torch::TensorOptions().dtype(torch::kDouble);
  at::Generator gen = at::detail::createCPUGenerator(31);
  policies::LstmStack stack = policies::LstmStack::random(1, {4, 2, 5}, gen, opts);
  stack.w = stack.w * 3;  // gates that the input moves
  const at::Tensor scale = torch::tensor({1.0, 2.0, 1.0, 2.0}, opts);
  const at::Tensor ones = torch::ones({4}, opts), lo = -torch::ones({2}, opts);
  const at::Tensor obs = torch::tensor(
      {{0.3, -1.5, 2.0, 4.0}, {-20.0, 120.0, 0.1, -60.0}, {0.0, 0.5, -0.7, 1.0}}, opts);
  const auto identity = [](const at::Tensor& x) { return x; };
  const auto by_hand = [&](const at::Tensor& x) { return torch::tanh(x / scale); };
  const auto run = [&](const policies::ObservationInput& input, const auto& map,
                       const at::Tensor& x) {
    policies::LstmEpisode ep(stack, at::Tensor(), false, 3, lo, -lo, input);
    ep.act(map(x));
    return ep.act(map(x * 0.5 + 0.25));  // the second step reads the first's (h, c)
  };
  for (const bool fallback : {false, true}) {
    SCOPED_TRACE(fallback ? "tensor ops" : "fused");
    std::optional<ScopedTensorOpFallback> guard;
    if (fallback) guard.emplace();
    const at::Tensor squashed = run({scale, true}, identity, obs);
    EXPECT_LT((squashed - run({ones, false}, by_hand, obs)).abs().max().item<double>(), 1e-12);
    EXPECT_GT((squashed - run({scale, false}, identity, obs)).abs().max().item<double>(), 1e-2);

    const at::Tensor x = obs.clone().requires_grad_(true);
    const at::Tensor w = torch::tensor({{0.7, -1.3}, {0.2, 0.9}, {-1.1, 0.4}}, opts);
    (run({scale, true}, identity, x) * w).sum().backward();
    const at::Tensor grad = x.grad();
    int moved = 0;
    for (int64_t i = 0; i < obs.numel(); ++i) {
      const double eps = 1e-6;
      at::Tensor up = obs.clone(), down = obs.clone();
      up.view({-1})[i] += eps;
      down.view({-1})[i] -= eps;
      const double fd = ((run({scale, true}, identity, up) * w).sum().item<double>() -
                         (run({scale, true}, identity, down) * w).sum().item<double>()) /
                        (2 * eps);
      EXPECT_NEAR(grad.view({-1})[i].item<double>(), fd, 1e-7) << "obs element " << i;
      moved += std::abs(fd) > 1e-3;
    }
    EXPECT_GE(moved, 6);  // most inputs move the actions; the far row's saturate
  }
}

// --threads sets libtorch's OpenMP team and OpenBLAS's own pool together, and the two
// concurrent BRs of an FSP iteration each get half (stlgame/threads.h): two BRs on a
// 2-thread BLAS each spent a third of the CPU time spinning (docs/benchmarks.md).
TEST(Threads, SetTogetherAndSplitBetweenWorkers) {
  using GetThreads = int (*)();
  const auto blas_threads =
      reinterpret_cast<GetThreads>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  ASSERT_NE(blas_threads, nullptr) << "libtorch should run on OpenBLAS (libopenblas0-pthread)";
  set_compute_threads(2);
  EXPECT_EQ(compute_threads(), 2);
  EXPECT_EQ(at::get_num_threads(), 2);
  EXPECT_EQ(blas_threads(), 2);
  {
    const ScopedThreadSplit split(2);
    EXPECT_EQ(compute_threads(), 1);
    EXPECT_EQ(at::get_num_threads(), 1);
    EXPECT_EQ(blas_threads(), 1);
    int worker_threads = 0;
    std::thread worker([&]() {
      split.enter_worker();
      worker_threads = at::get_num_threads();
    });
    worker.join();
    EXPECT_EQ(worker_threads, 1);
  }
  EXPECT_EQ(compute_threads(), 2);
  EXPECT_EQ(at::get_num_threads(), 2);
  EXPECT_EQ(blas_threads(), 2);
}

// A BR request on initial pair 1 against `against`.
trainers::BrRequest br_request(const envs::Scenario& s, const policies::MixturePolicy& against,
                               trainers::Role role, uint64_t seed) {
  trainers::BrRequest req;
  req.scenario = &s;
  req.init = 1;
  req.role = role;
  req.opponent = &against;
  req.seed = seed;
  return req;
}

// A fixed mixture of two random vehicle policies (float, hidden 32), drawn from `gen`.
policies::MixturePolicy random_pair(at::Generator& gen, double first_weight) {
  return {policies::LstmStack::random(2, {10, 2, 32}, gen, torch::kFloat),
          {first_weight, 1.0 - first_weight}};
}
// The same, drawn from a generator of its own seeded with `seed`.
policies::MixturePolicy random_pair(uint64_t seed, double first_weight) {
  at::Generator gen = at::detail::createCPUGenerator(seed);
  return random_pair(gen, first_weight);
}
trainers::GradientBrOptions one_restart(int epochs) {
  trainers::GradientBrOptions options;
  options.epochs = epochs;
  options.restarts = 1;
  return options;
}

TEST(GradientBestResponse, ImprovesOnItsInitialPolicy) {
  const envs::Scenario s = shipped_scenario("vehicles");
  const policies::MixturePolicy opp = random_pair(1, 0.5);
  const trainers::GradientBestResponse oracle(one_restart(60));
  const trainers::BestResponse br = oracle.train(br_request(s, opp, trainers::Role::kEgo, 4));
  ASSERT_EQ(br.curve.size(), 61u);
  EXPECT_GT(br.value, br.curve.front() + 0.1);
  EXPECT_EQ(br.simulated_steps, 61 * 2 * 49);
  // The value is the exact expectation of the returned policy.
  policies::MixturePolicy ego{br.policy, {1.0}};
  EXPECT_NEAR(trainers::expected_robustness(s, 1, ego, opp, torch::kFloat), br.value, 1e-5);
}

// A BR of 2 restarts whose training rows are not the exact expectation (sampled opponents,
// noisy initial states, stochastic players) is judged on it every `every` epochs and at the
// last: its curve moves only there, and each restart's value is its policy's exact E[rho]
// against `opp` (stochastic players: on `bank`, the trainee with noise std `trainee_noise`).
void expect_judged_exactly(const trainers::BestResponse& br, const envs::Scenario& s,
                           const policies::MixturePolicy& opp, int epochs, int every,
                           const trainers::NoiseBank* bank = nullptr, double trainee_noise = 0) {
  ASSERT_EQ(br.curve.size(), static_cast<size_t>(epochs + 1));
  EXPECT_TRUE(br.best_epoch % every == 0 || br.best_epoch == epochs) << br.best_epoch;
  for (int e = 1; e <= epochs; ++e) {
    if (e % every != 0 && e != epochs) {
      EXPECT_EQ(br.curve[e], br.curve[e - 1]) << "epoch " << e;
    }
  }
  ASSERT_EQ(br.ranked.size(), 2u);
  for (const auto& ranked : br.ranked) {
    const policies::MixturePolicy trainee{ranked.policy, {1.0}, {trainee_noise}};
    EXPECT_NEAR(trainers::expected_robustness(s, 1, trainee, opp, torch::kFloat, nullptr, bank),
                ranked.value, 1e-5)
        << "restart " << ranked.restart;
  }
}

// With --opponent-samples the gradient comes from one draw per restart, but the restarts
// are judged on the exact expectation, every select_every epochs and at the last: the
// value is the returned policy's exact E[rho], not the best of many one-sample means.
TEST(GradientBestResponse, SampledOpponentsAreJudgedOnTheExactExpectation) {
  const envs::Scenario s = shipped_scenario("vehicles");
  const policies::MixturePolicy opp = random_pair(3, 0.3);
  trainers::GradientBrOptions options;
  options.epochs = 20;
  options.restarts = 2;
  options.opponent_samples = 1;
  options.select_every = 4;
  const trainers::BestResponse br =
      trainers::GradientBestResponse(options).train(br_request(s, opp, trainers::Role::kEgo, 5));
  expect_judged_exactly(br, s, opp, 20, 4);
  EXPECT_EQ(br.value, br.ranked[0].value);
  // 20 training epochs of 2 rows (2 restarts x 1 sample) and 6 judgements (epochs 0, 4,
  // ..., 20) of 4 rows (2 restarts x 2 components), 49 joint steps each.
  EXPECT_EQ(br.simulated_steps, (20 * 2 + 6 * 4) * 49);
}

// With --init-noise every training row starts next to the pair's initial states, so the
// BR trains on other episodes than without it, but the restarts are judged from the pair's
// own states every select_every epochs: the value is the returned policy's exact E[rho].
TEST(GradientBestResponse, NoisyInitialStatesAreJudgedFromThePairsOwnStates) {
  const envs::Scenario s = shipped_scenario("vehicles");
  const policies::MixturePolicy opp = random_pair(3, 0.3);
  trainers::GradientBrOptions options;
  options.epochs = 22;  // not a multiple of select_every: the last epoch is judged on its own
  options.restarts = 2;
  const trainers::BestResponse exact =
      trainers::GradientBestResponse(options).train(br_request(s, opp, trainers::Role::kEgo, 5));
  options.init_noise = 0.05;
  options.select_every = 4;
  const trainers::BestResponse br =
      trainers::GradientBestResponse(options).train(br_request(s, opp, trainers::Role::kEgo, 5));
  expect_judged_exactly(br, s, opp, 22, 4);
  // Epoch 0 judges the same initialisations from the same states (one rollout with the
  // training semantics' graph, one without gradient: equal up to round-off).
  EXPECT_NEAR(br.curve[0], exact.curve[0], 1e-6);
  // 22 training epochs and 7 judgements (epochs 0, 4, ..., 20 and 22), each of 4 rows (2
  // restarts x 2 components), 49 joint steps each.
  EXPECT_EQ(br.simulated_steps, (22 * 4 + 7 * 4) * 49);
  // The noise changes what is trained: judged every epoch, the curve leaves the
  // noise-free one after the first step.
  options.select_every = 1;
  const trainers::BestResponse every =
      trainers::GradientBestResponse(options).train(br_request(s, opp, trainers::Role::kEgo, 5));
  ASSERT_EQ(every.curve.size(), exact.curve.size());
  double largest = 0;
  for (size_t e = 1; e < exact.curve.size(); ++e) {
    largest = std::max(largest, std::abs(every.curve[e] - exact.curve[e]));
  }
  EXPECT_GT(largest, 1e-4);
}

// Stochastic components: an LSTM step with action noise acts squash(pre_squash + noise_t),
// the noise of step t at step t, in the caller's row order (here kGroups, which sorts the
// rows by component internally).
TEST(StochasticComponents, NoisyActionIsTheSquashOfThePreSquashPlusTheNoise) {
  at::Generator gen = at::detail::createCPUGenerator(3);
  const policies::LstmStack stack = policies::LstmStack::random(2, {10, 2, 8}, gen, torch::kFloat);
  const at::Tensor rows = torch::tensor({1, 0, 1}, torch::kLong);
  const at::Tensor low = torch::tensor({-0.4, -2.0}), high = torch::tensor({0.4, 3.0});
  const policies::ObservationInput input{torch::ones({10}), false};
  policies::LstmEpisode noisy(stack, rows, false, 3, low, high, input);
  policies::LstmEpisode mean(stack, rows, false, 3, low, high, input);
  const at::Tensor noise = at::randn({3, 2, 2}, gen) * 0.5;
  noisy.set_action_noise(noise);
  for (int64_t t = 0; t < 2; ++t) {
    const at::Tensor obs = at::randn({3, 10}, gen);
    const at::Tensor a = noisy.act(obs);
    const at::Tensor u = mean.pre_squash(obs);
    EXPECT_TRUE(torch::allclose(a, mean.squash(u + noise.select(1, t)), 1e-6, 1e-6)) << t;
    EXPECT_GT((a - mean.squash(u)).abs().max().item<double>(), 1e-3) << "step " << t;
  }
}

// pair_robustness of stochastic components is the mean over the bank's S sequences of the
// pair's rollouts with sample s of both players' noise, each scaled by its component's std;
// with every std 0 it is the deterministic payoff.
TEST(StochasticComponents, PairRobustnessIsTheMeanOverTheBank) {
  const envs::Scenario s = shipped_scenario("vehicles");
  const policies::MixturePolicy ego = random_pair(11, 0.5), opp = random_pair(12, 0.5);
  const trainers::NoiseBank bank = trainers::NoiseBank::draw(s, 3, 7, torch::kFloat);
  ASSERT_EQ(bank.samples(), 3);
  ASSERT_EQ(bank.ego.sizes(), at::IntArrayRef({3, 49, 2}));
  const trainers::PairBatch pairs{{0, 1, 1}, {1, 0, 1}, {1, 1, 1}};
  const std::vector<double> ego_std{0.3, 0.1}, opp_std{0.0, 0.2};
  const std::vector<double> got = trainers::pair_robustness(
      s, 1, ego.stack, opp.stack, pairs, torch::kFloat, nullptr, {&bank, ego_std, opp_std});
  ASSERT_EQ(got.size(), 3u);
  for (size_t p = 0; p < 3; ++p) {
    const int64_t i = pairs.ego_rows[p], j = pairs.opp_rows[p];
    double sum = 0;
    for (int64_t k = 0; k < 3; ++k) {
      const policies::LstmStack e = ego.stack.slice(i, 1), o = opp.stack.slice(j, 1);
      trainers::PlayerBatch eb{&e, at::Tensor()}, ob{&o, at::Tensor()};
      eb.noise = bank.ego.narrow(0, k, 1) * ego_std[i];
      ob.noise = bank.opp.narrow(0, k, 1) * opp_std[j];
      torch::NoGradGuard no_grad;
      sum += trainers::rollout(s, 1, 1, eb, ob, {stl::Semantics::kHard, 1.0}, torch::kFloat)
                 .robustness.rho.item<double>();
    }
    EXPECT_NEAR(got[p], sum / 3, 1e-5) << "pair " << p;
  }
  const std::vector<double> exact =
      trainers::pair_robustness(s, 1, ego.stack, opp.stack, pairs, torch::kFloat);
  EXPECT_GT(std::abs(got[0] - exact[0]) + std::abs(got[1] - exact[1]), 1e-4)
      << "the noise changes the payoffs";
  // Rows of a component of std 0 go through the noisy path with zero noise: ego component
  // 1 plays pairs 1 and 2 deterministically, while pair 0's ego is noisy.
  const std::vector<double> mixed = trainers::pair_robustness(
      s, 1, ego.stack, opp.stack, pairs, torch::kFloat, nullptr, {&bank, {0.3, 0.0}, {0.0, 0.0}});
  EXPECT_GT(std::abs(mixed[0] - exact[0]), 1e-4);
  EXPECT_NEAR(mixed[1], exact[1], 1e-6);
  EXPECT_NEAR(mixed[2], exact[2], 1e-6);
}

// A BR against a stochastic mixture, itself stochastic, trains on fresh noise each epoch
// but is judged on the bank every select_every epochs and at the last: each restart's value
// is its policy's U against the mixture on the bank, as the restricted game takes it.
TEST(GradientBestResponse, StochasticPlayersAreJudgedOnTheBank) {
  const envs::Scenario s = shipped_scenario("vehicles");
  policies::MixturePolicy opp = random_pair(3, 0.3);
  opp.noise = {0.2, 0.4};
  const trainers::NoiseBank bank = trainers::NoiseBank::draw(s, 2, 9, torch::kFloat);
  trainers::GradientBrOptions options;
  options.epochs = 14;
  options.restarts = 2;
  options.select_every = 4;
  for (const trainers::Role role : {trainers::Role::kEgo, trainers::Role::kOpp}) {
    trainers::BrRequest req = br_request(s, opp, role, 5);
    req.noise_bank = &bank;
    req.trainee_noise = 0.3;
    const trainers::BestResponse br = trainers::GradientBestResponse(options).train(req);
    if (role == trainers::Role::kEgo) {
      expect_judged_exactly(br, s, opp, 14, 4, &bank, 0.3);
    } else {
      for (const auto& ranked : br.ranked) {
        const policies::MixturePolicy trainee{ranked.policy, {1.0}, {0.3}};
        EXPECT_NEAR(
            -trainers::expected_robustness(s, 1, opp, trainee, torch::kFloat, nullptr, &bank),
            ranked.value, 1e-5)
            << "opponent, restart " << ranked.restart;
      }
    }
    // 14 training epochs of 4 rows (2 restarts x 2 components) and 5 judgements (epochs 0,
    // 4, 8, 12 and 14) of 8 rows (2 restarts x 2 components x 2 samples), 49 steps each.
    EXPECT_EQ(br.simulated_steps, (14 * 4 + 5 * 8) * 49);
  }
  // A deterministic trainee against the stochastic mixture: judged the same way.
  trainers::BrRequest req = br_request(s, opp, trainers::Role::kEgo, 5);
  req.noise_bank = &bank;
  expect_judged_exactly(trainers::GradientBestResponse(options).train(req), s, opp, 14, 4, &bank);
}

// An FSP iteration with stochastic members: the BRs' judged values are the logged
// U(BR, avg), on the same bank as the restricted game; the check's problem
// (deterministic_best_responses) adds deterministic members.
TEST(StlFspProblem, StochasticMembersShareOneBank) {
  const envs::Scenario s = shipped_scenario("vehicles");
  trainers::GradientBrOptions br = one_restart(3);
  br.hidden = 8;
  const trainers::GradientBestResponse oracle(br);
  trainers::StlFspOptions options{1, 5, false, br.hidden, torch::kFloat};
  options.action_noise = 0.3;
  options.noise_samples = 2;
  trainers::StlFspProblem problem(s, oracle, options, "");
  const trainers::IterationSummary it = trainers::play_iteration(problem, {1.0}, {1.0}, 0);
  EXPECT_NEAR(it.br_ego_value, problem.last_best_response(trainers::Role::kEgo).value, 1e-5);
  EXPECT_NEAR(it.br_opp_value, -problem.last_best_response(trainers::Role::kOpp).value, 1e-5);
  const policies::MixturePolicy avg = problem.mixture(trainers::Role::kEgo, {0.5, 0.5});
  EXPECT_EQ(avg.noise, (std::vector<double>{0.3, 0.3}));
  // The restricted game is on the bank too: U(avg, avg) is its weighted mean.
  const std::vector<double> a = problem.payoff_matrix();
  ASSERT_EQ(a.size(), 4u);
  const double u = problem.utility({0.5, 0.5}, {0.5, 0.5});
  EXPECT_NEAR(u, 0.25 * (a[0] + a[1] + a[2] + a[3]), 1e-5);
  const std::vector<double> deterministic =
      trainers::population_payoffs(s, 1, problem.population(trainers::Role::kEgo),
                                   problem.population(trainers::Role::kOpp), torch::kFloat);
  double moved = 0;
  for (size_t e = 0; e < a.size(); ++e) moved = std::max(moved, std::abs(a[e] - deterministic[e]));
  EXPECT_GT(moved, 1e-4) << "the restricted game is not the members' deterministic payoffs";
  options.deterministic_best_responses = true;
  trainers::StlFspProblem check(s, oracle, options, "");
  trainers::play_iteration(check, {1.0}, {1.0}, 0);
  EXPECT_EQ(check.mixture(trainers::Role::kEgo, {0.0, 1.0}).noise, (std::vector<double>{0.0}));
  EXPECT_EQ(check.mixture(trainers::Role::kEgo, {1.0, 0.0}).noise, (std::vector<double>{0.3}));
}

// A mixture of no more components than --opponent-samples is taken exactly: the same BR,
// curve and cost as without sampling (sampling N >= K rows would cost more, and be noisy).
TEST(GradientBestResponse, SmallMixturesAreTakenExactly) {
  const envs::Scenario s = shipped_scenario("vehicles");
  const policies::MixturePolicy opp = random_pair(3, 0.3);
  trainers::GradientBrOptions options;
  options.epochs = 12;
  options.restarts = 2;
  const trainers::BestResponse exact =
      trainers::GradientBestResponse(options).train(br_request(s, opp, trainers::Role::kEgo, 5));
  for (const int64_t samples : {2, 5}) {
    options.opponent_samples = samples;
    const trainers::BestResponse br =
        trainers::GradientBestResponse(options).train(br_request(s, opp, trainers::Role::kEgo, 5));
    EXPECT_EQ(br.curve, exact.curve) << samples << " samples";
    EXPECT_EQ(br.simulated_steps, exact.simulated_steps) << samples << " samples";
    // 13 epochs (12 steps and the last judgement) of 4 rows, 49 joint steps each
    EXPECT_EQ(br.simulated_steps, 13 * 4 * 49);
    for (size_t i = 0; i < 4; ++i) {
      EXPECT_TRUE(torch::equal(br.policy.parameters()[i], exact.policy.parameters()[i])) << i;
    }
  }
}

// The opponent's BR minimises rho: its value is E[-rho] of the returned policy against the
// ego mixture, with the players in their own rollout slots.
TEST(GradientBestResponse, OpponentRoleMinimisesRobustness) {
  const envs::Scenario s = pursuit_scenario();
  const policies::MixturePolicy ego = random_pair(2, 0.25);
  const trainers::BestResponse br = trainers::GradientBestResponse(one_restart(60))
                                        .train(br_request(s, ego, trainers::Role::kOpp, 4));
  ASSERT_EQ(br.curve.size(), 61u);
  EXPECT_GT(br.value, br.curve.front() + 0.05);
  const double rho = trainers::expected_robustness(s, 1, ego, {br.policy, {1.0}}, torch::kFloat);
  EXPECT_NEAR(rho, -br.value, 1e-5);
}

// With warm_start, restart 0 starts from the given policy: with 0 epochs the BR is that
// policy, and its value is the policy's expected robustness.
TEST(GradientBestResponse, WarmStartBeginsAtTheGivenPolicy) {
  const envs::Scenario s = shipped_scenario("vehicles");
  at::Generator gen = at::detail::createCPUGenerator(6);
  const policies::MixturePolicy opp = random_pair(gen, 0.5);
  const policies::LstmStack warm = policies::LstmStack::random(1, {10, 2, 32}, gen, torch::kFloat);
  trainers::GradientBrOptions options = one_restart(0);
  options.warm_start = true;
  trainers::BrRequest req = br_request(s, opp, trainers::Role::kEgo, 0);
  req.warm_start = warm;
  const trainers::BestResponse br = trainers::GradientBestResponse(options).train(req);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_TRUE(torch::equal(br.policy.parameters()[i], warm.parameters()[i])) << i;
  }
  ASSERT_EQ(br.curve.size(), 1u);
  EXPECT_NEAR(br.curve[0], trainers::expected_robustness(s, 1, {warm, {1.0}}, opp, torch::kFloat),
              1e-6);
}

// Several warm policies seed one restart each: with 0 epochs and no random restart left,
// the BR is the better of the two, and its value that policy's expected robustness.
TEST(GradientBestResponse, EachWarmPolicySeedsItsOwnRestart) {
  const envs::Scenario s = shipped_scenario("vehicles");
  at::Generator gen = at::detail::createCPUGenerator(8);
  const policies::MixturePolicy opp = random_pair(gen, 0.5);
  const policies::LstmStack warm = policies::LstmStack::random(2, {10, 2, 32}, gen, torch::kFloat);
  double value[2];
  for (int64_t i = 0; i < 2; ++i) {
    value[i] = trainers::expected_robustness(s, 1, {warm.slice(i, 1), {1.0}}, opp, torch::kFloat);
  }
  ASSERT_GT(std::abs(value[0] - value[1]), 1e-4) << "the test needs two distinguishable policies";
  const int64_t better = value[1] > value[0] ? 1 : 0;
  trainers::GradientBrOptions options = one_restart(0);
  options.restarts = 2;
  options.warm_start = true;
  trainers::BrRequest req = br_request(s, opp, trainers::Role::kEgo, 0);
  req.warm_start = warm;
  const trainers::BestResponse br = trainers::GradientBestResponse(options).train(req);
  EXPECT_EQ(br.best_restart, better);
  EXPECT_NEAR(br.value, value[better], 1e-6);
  const policies::LstmStack chosen = warm.slice(better, 1);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_TRUE(torch::equal(br.policy.parameters()[i], chosen.parameters()[i])) << i;
  }
}

// best_members ranks a role's population by its expected utility against the other's
// average: the same order as the utilities computed one member at a time.
TEST(StlFspProblem, BestMembersAreRankedByUtilityAgainstTheAverage) {
  const envs::Scenario s = shipped_scenario("vehicles");
  trainers::GradientBrOptions br = one_restart(3);
  br.hidden = 8;
  const trainers::GradientBestResponse oracle(br);
  trainers::StlFspProblem problem(s, oracle, {1, 3, false, br.hidden, torch::kFloat}, "");
  for (int k = 0; k < 3; ++k) {  // populations of 4: the random policy and three BRs
    std::vector<double> w(static_cast<size_t>(k) + 1, 1.0 / (k + 1));
    problem.add_best_responses(w, w, k);
  }
  const std::vector<double> opp_avg{0.5, 0.0, 0.25, 0.25};
  for (const trainers::Role role : {trainers::Role::kEgo, trainers::Role::kOpp}) {
    const bool ego = role == trainers::Role::kEgo;
    const auto& pop = problem.population(role);
    ASSERT_EQ(pop.size(), 4u);
    std::vector<double> value;
    for (const auto& member : pop) {
      const policies::MixturePolicy self{member, {1.0}};
      const policies::MixturePolicy other =
          problem.mixture(ego ? trainers::Role::kOpp : trainers::Role::kEgo, opp_avg);
      const double rho = ego ? trainers::expected_robustness(s, 1, self, other, torch::kFloat)
                             : trainers::expected_robustness(s, 1, other, self, torch::kFloat);
      value.push_back(ego ? rho : -rho);
    }
    const std::vector<size_t> top = problem.best_members(role, opp_avg, 3);
    ASSERT_EQ(top.size(), 3u);
    for (size_t r = 0; r + 1 < top.size(); ++r) {
      EXPECT_GE(value[top[r]], value[top[r + 1]]) << "rank " << r;
    }
    for (size_t i = 0; i < value.size(); ++i) {
      if (std::find(top.begin(), top.end(), i) == top.end()) {
        EXPECT_LE(value[i], value[top.back()]) << "member " << i << " left out";
      }
    }
    EXPECT_EQ(problem.best_members(role, opp_avg, 10).size(), 4u);
  }
}

// The BR ranks every restart by its best hard value, best first, the BR itself leading;
// each ranked value is that policy's expected robustness, evaluated afresh.
TEST(GradientBestResponse, RanksEveryRestartBestFirst) {
  const envs::Scenario s = shipped_scenario("vehicles");
  const policies::MixturePolicy opp = random_pair(4, 0.5);
  trainers::GradientBrOptions options = one_restart(3);
  options.restarts = 3;
  const trainers::BestResponse br =
      trainers::GradientBestResponse(options).train(br_request(s, opp, trainers::Role::kEgo, 2));
  ASSERT_EQ(br.ranked.size(), 3u);
  EXPECT_EQ(br.ranked[0].restart, br.best_restart);
  EXPECT_EQ(br.ranked[0].value, br.value);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_TRUE(torch::equal(br.ranked[0].policy.parameters()[i], br.policy.parameters()[i]));
  }
  std::vector<int> restarts;
  for (size_t r = 0; r < br.ranked.size(); ++r) {
    const auto& entry = br.ranked[r];
    restarts.push_back(entry.restart);
    if (r > 0) {
      EXPECT_GE(br.ranked[r - 1].value, entry.value) << "rank " << r;
    }
    EXPECT_NEAR(trainers::expected_robustness(s, 1, {entry.policy, {1.0}}, opp, torch::kFloat),
                entry.value, 1e-5)
        << "rank " << r;
  }
  std::sort(restarts.begin(), restarts.end());
  EXPECT_EQ(restarts, (std::vector<int>{0, 1, 2}));
  EXPECT_GT(br.ranked[0].value, br.ranked[2].value) << "the test needs distinct restarts";
}

// With two training semantics every initialisation trains once under each. Each
// semantics' block is the BR that semantics alone trains from the same seed (a parameter's
// Adam step depends on its own gradient only), and the BR is the best of all the blocks.
TEST(GradientBestResponse, SeveralSemanticsTrainEveryInitialisationUnderEach) {
  const envs::Scenario s = shipped_scenario("vehicles");
  const policies::MixturePolicy opp = random_pair(4, 0.5);
  const std::vector<stl::RobustnessOptions> semantics{{stl::Semantics::kLse, 3.0},
                                                      {stl::Semantics::kHard, 1.0}};
  trainers::GradientBrOptions options = one_restart(8);
  options.restarts = 2;
  options.train_semantics = semantics;
  const trainers::BrRequest request = br_request(s, opp, trainers::Role::kEgo, 2);
  const trainers::BestResponse both = trainers::GradientBestResponse(options).train(request);
  ASSERT_EQ(both.ranked.size(), 4u);
  double best = -1e9;
  for (const auto& entry : both.ranked) best = std::max(best, entry.value);
  EXPECT_EQ(both.value, best);
  EXPECT_EQ(both.ranked[0].restart, both.best_restart);
  EXPECT_EQ(both.ranked[0].semantics, both.best_semantics);
  std::vector<double> by_semantics[2];
  for (int v = 0; v < 2; ++v) {
    trainers::GradientBrOptions alone = options;
    alone.train_semantics = {semantics[static_cast<size_t>(v)]};
    const trainers::BestResponse one = trainers::GradientBestResponse(alone).train(request);
    ASSERT_EQ(one.ranked.size(), 2u);
    for (const auto& entry : one.ranked) {
      const auto same = std::find_if(both.ranked.begin(), both.ranked.end(), [&](const auto& e) {
        return e.restart == entry.restart && e.semantics == v;
      });
      ASSERT_NE(same, both.ranked.end()) << "restart " << entry.restart << ", semantics " << v;
      EXPECT_NEAR(same->value, entry.value, 1e-5) << "restart " << entry.restart;
      for (size_t i = 0; i < 4; ++i) {
        EXPECT_TRUE(
            at::allclose(same->policy.parameters()[i], entry.policy.parameters()[i], 1e-4, 1e-5))
            << "restart " << entry.restart << ", semantics " << v << ", parameter " << i;
      }
      by_semantics[v].push_back(entry.value);
    }
  }
  std::sort(by_semantics[0].begin(), by_semantics[0].end());
  std::sort(by_semantics[1].begin(), by_semantics[1].end());
  EXPECT_NE(by_semantics[0], by_semantics[1]) << "the test needs semantics that train apart";
}

// Passes requests on to another oracle and records the warm start of each (the BRs train
// one after the other: parallel_best_responses is off where it is used).
class WarmStartRecorder final : public trainers::BestResponseOracle {
 public:
  explicit WarmStartRecorder(const trainers::BestResponseOracle& inner) : inner_(inner) {}
  std::string name() const override { return inner_.name(); }
  trainers::BestResponse train(const trainers::BrRequest& request) const override {
    offered[request.role == trainers::Role::kEgo ? 0 : 1].push_back(request.warm_start);
    return inner_.train(request);
  }
  mutable std::vector<std::optional<policies::LstmStack>> offered[2];  // ego, opp

 private:
  const trainers::BestResponseOracle& inner_;
};

// With keep_restarts 2 each iteration appends the BR and its best runner-up, and the
// restricted game, cached and grown one iteration at a time, equals the payoffs of the
// whole populations evaluated at once. The warm start offered is the previous BR, not
// the runner-up appended after it.
TEST(StlFspProblem, KeptRestartsJoinThePopulationAndTheRestrictedGame) {
  const envs::Scenario s = shipped_scenario("vehicles");
  trainers::GradientBrOptions br = one_restart(2);
  br.hidden = 8;
  br.restarts = 3;
  const trainers::GradientBestResponse gradient(br);
  const WarmStartRecorder oracle(gradient);
  trainers::StlFspOptions options{1, 5, false, br.hidden, torch::kFloat};
  options.keep_restarts = 2;
  trainers::StlFspProblem problem(s, oracle, options, "");
  EXPECT_EQ(problem.members_per_iteration(), 2u);
  for (int k = 0; k < 3; ++k) {
    const size_t n = trainers::population_size(k, 2);
    problem.add_best_responses(std::vector<double>(n, 1.0 / n), std::vector<double>(n, 1.0 / n), k);
    for (const trainers::Role role : {trainers::Role::kEgo, trainers::Role::kOpp}) {
      const auto& pop = problem.population(role);
      ASSERT_EQ(pop.size(), n + 2);
      const auto& offered = oracle.offered[role == trainers::Role::kEgo ? 0 : 1];
      ASSERT_EQ(offered.size(), static_cast<size_t>(k + 1));
      if (k == 0) {
        EXPECT_FALSE(offered[0].has_value()) << "no warm start before the first BR";
      } else {
        ASSERT_TRUE(offered[k].has_value());
        const size_t previous = n - 2;  // the BR of iteration k - 1; n - 1 is its runner-up
        for (size_t i = 0; i < 4; ++i) {
          EXPECT_TRUE(torch::equal(offered[k]->parameters()[i], pop[previous].parameters()[i]))
              << "iteration " << k << ", parameter " << i;
        }
      }
      const trainers::BestResponse& last = problem.last_best_response(role);
      for (size_t i = 0; i < 4; ++i) {
        EXPECT_TRUE(torch::equal(pop[n].parameters()[i], last.policy.parameters()[i]));
        EXPECT_TRUE(
            torch::equal(pop[n + 1].parameters()[i], last.ranked[1].policy.parameters()[i]));
      }
    }
    const std::vector<double> cached = problem.payoff_matrix();
    const std::vector<double> whole =
        trainers::population_payoffs(s, 1, problem.population(trainers::Role::kEgo),
                                     problem.population(trainers::Role::kOpp), torch::kFloat);
    ASSERT_EQ(cached.size(), (n + 2) * (n + 2));
    for (size_t e = 0; e < whole.size(); ++e) EXPECT_NEAR(cached[e], whole[e], 1e-5) << e;
  }
}

// The worst-case BR's training objective: the soft-min lies within log(K) / t below each
// row's min, and its gradient is the softmax of -t u, the most weight on the smallest entry
// (a soft-max, or a sign slip, would put it on the largest).
TEST(GradientBestResponse, SoftMinLiesBelowTheMinAndWeighsItMost) {
  const at::Tensor u = torch::tensor({0.3, 0.1, 0.2, -0.5, 0.4, 0.4}, torch::kDouble)
                           .view({2, 3})
                           .requires_grad_(true);
  const double t = 10;
  const at::Tensor m = trainers::soft_min(u, t);
  ASSERT_EQ(m.sizes(), at::IntArrayRef({2}));
  // By hand: -(1/t) log(exp(-3) + exp(-1) + exp(-2)) and -(1/t) log(exp(5) + 2 exp(-4)).
  EXPECT_NEAR(m[0].item<double>(), -std::log(std::exp(-3.0) + std::exp(-1.0) + std::exp(-2.0)) / t,
              1e-12);
  EXPECT_NEAR(m[1].item<double>(), -std::log(std::exp(5.0) + 2 * std::exp(-4.0)) / t, 1e-12);
  for (int r = 0; r < 2; ++r) {
    const double row_min = u[r].min().item<double>();
    EXPECT_LE(m[r].item<double>(), row_min);
    EXPECT_GE(m[r].item<double>(), row_min - std::log(3.0) / t);
  }
  m.sum().backward();
  const at::Tensor g = u.grad();
  const double z0 = std::exp(-3.0) + std::exp(-1.0) + std::exp(-2.0);
  EXPECT_NEAR(g[0][1].item<double>(), std::exp(-1.0) / z0, 1e-12);  // the row's min
  EXPECT_NEAR(g[0][0].item<double>(), std::exp(-3.0) / z0, 1e-12);
  EXPECT_NEAR(g.sum(1)[0].item<double>(), 1.0, 1e-12);
  EXPECT_NEAR(g.sum(1)[1].item<double>(), 1.0, 1e-12);
  EXPECT_GT(g[1][0].item<double>(), 0.99);  // -0.5, far below the others
}

// A worst-case trainee (BrRequest::worst_case_temperature) is judged on its worst component,
// whatever the mixture's weights: each restart's value is the min over the components of
// its role's hard utility. Every epoch trains on every component and is judged on that
// rollout.
TEST(GradientBestResponse, WorstCaseTraineeIsJudgedOnItsWorstComponent) {
  const envs::Scenario s = shipped_scenario("vehicles");
  const policies::MixturePolicy opp = random_pair(3, 0.9);
  trainers::GradientBrOptions options = one_restart(10);
  options.restarts = 2;
  bool worst_is_not_the_mean = false;
  for (const trainers::Role role : {trainers::Role::kEgo, trainers::Role::kOpp}) {
    trainers::BrRequest req = br_request(s, opp, role, 5);
    req.worst_case_temperature = 50;
    const trainers::BestResponse br = trainers::GradientBestResponse(options).train(req);
    const bool ego = role == trainers::Role::kEgo;
    ASSERT_EQ(br.ranked.size(), 2u);
    for (const auto& ranked : br.ranked) {
      // The trainee against each of the two components.
      const trainers::PairBatch pairs = ego ? trainers::weighted_pairs({1.0}, {1.0, 1.0})
                                            : trainers::weighted_pairs({1.0, 1.0}, {1.0});
      const std::vector<double> rho =
          ego ? trainers::pair_robustness(s, 1, ranked.policy, opp.stack, pairs, torch::kFloat)
              : trainers::pair_robustness(s, 1, opp.stack, ranked.policy, pairs, torch::kFloat);
      const double sign = ego ? 1.0 : -1.0;
      const double worst = std::min(sign * rho[0], sign * rho[1]);
      const double mean = sign * (0.9 * rho[0] + 0.1 * rho[1]);
      EXPECT_NEAR(ranked.value, worst, 1e-5) << to_string(role) << ", restart " << ranked.restart;
      if (std::abs(worst - mean) > 1e-3) worst_is_not_the_mean = true;
    }
    EXPECT_EQ(br.simulated_steps, 11 * 4 * 49);  // 11 rollouts of 2 restarts x 2 components
  }
  EXPECT_TRUE(worst_is_not_the_mean) << "the test cannot tell the min from the mean";
}

// Against one component the worst case is the expectation: -(1/t) log exp(-t u) = u, so a
// worst-case BR trains as the plain BR does. (The ego role: against the vehicles' random
// policies an opponent BR cannot move the ego's robustness, which the unreached goals
// fix; the roles share the objective's sign.)
TEST(GradientBestResponse, WorstCaseAgainstOneComponentIsThePlainBestResponse) {
  const envs::Scenario s = shipped_scenario("vehicles");
  at::Generator gen = at::detail::createCPUGenerator(8);
  const policies::MixturePolicy opp{policies::LstmStack::random(1, {10, 2, 32}, gen, torch::kFloat),
                                    {1.0}};
  const trainers::GradientBestResponse oracle(one_restart(12));
  trainers::BrRequest req = br_request(s, opp, trainers::Role::kEgo, 6);
  const trainers::BestResponse plain = oracle.train(req);
  req.worst_case_temperature = 50;
  const trainers::BestResponse worst = oracle.train(req);
  EXPECT_GT(plain.value, plain.curve.front() + 0.01) << "the BR must move for the test to bite";
  EXPECT_NEAR(worst.value, plain.value, 1e-4);
  EXPECT_EQ(worst.best_epoch, plain.best_epoch);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_LT(
        (worst.policy.parameters()[i] - plain.policy.parameters()[i]).abs().max().item<double>(),
        1e-3)
        << "parameter " << i;
  }
}

// The robust rule's problem appends, after each iteration's BRs, one robust member a player:
// trained for its worst case against the other's whole population (the new BRs included),
// its value that worst case.
TEST(StlFspProblem, RobustMembersFaceTheWholePopulationLast) {
  const envs::Scenario s = shipped_scenario("vehicles");
  trainers::GradientBrOptions br = one_restart(3);
  br.hidden = 8;
  br.restarts = 2;
  br.warm_start = true;
  const trainers::GradientBestResponse gradient(br);
  const WarmStartRecorder oracle(gradient);
  trainers::StlFspOptions options{1, 5, false, br.hidden, torch::kFloat};
  options.robust_members = true;
  options.warm_from_best_member = true;
  trainers::StlFspProblem problem(s, oracle, options, "");
  EXPECT_EQ(problem.members_per_iteration(), 2u);
  EXPECT_TRUE(problem.adds_robust_member());
  for (int k = 0; k < 2; ++k) {
    const size_t n = trainers::population_size(k, 2);
    std::vector<double> last(n, 0.0);
    last.back() = 1.0;
    problem.add_best_responses(last, last, k);
    const auto& ego = problem.population(trainers::Role::kEgo);
    const auto& opp = problem.population(trainers::Role::kOpp);
    ASSERT_EQ(ego.size(), n + 2);
    // The ego's robust member faced opp[0..n] (the opponent's robust member came after it).
    const std::vector<double> ego_row = trainers::population_payoffs(
        s, 1, {ego[n + 1]}, {opp.begin(), opp.begin() + static_cast<ptrdiff_t>(n + 1)},
        torch::kFloat);
    const std::vector<double> opp_col = trainers::population_payoffs(
        s, 1, {ego.begin(), ego.begin() + static_cast<ptrdiff_t>(n + 1)}, {opp[n + 1]},
        torch::kFloat);
    EXPECT_NEAR(problem.last_robust_member(trainers::Role::kEgo).value,
                *std::min_element(ego_row.begin(), ego_row.end()), 1e-5);
    EXPECT_NEAR(problem.last_robust_member(trainers::Role::kOpp).value,
                -*std::max_element(opp_col.begin(), opp_col.end()), 1e-5);
    for (const trainers::Role role : {trainers::Role::kEgo, trainers::Role::kOpp}) {
      const auto& pop = problem.population(role);
      const trainers::BestResponse& robust = problem.last_robust_member(role);
      for (size_t i = 0; i < 4; ++i) {
        EXPECT_TRUE(torch::equal(pop[n + 1].parameters()[i], robust.policy.parameters()[i]));
        EXPECT_TRUE(torch::equal(pop[n].parameters()[i],
                                 problem.last_best_response(role).policy.parameters()[i]));
      }
      // Two requests an iteration, the BR's and the robust member's; the robust member's
      // warm start (warm_from_best_member) is a member of the restricted game so far.
      const auto& offered = oracle.offered[role == trainers::Role::kEgo ? 0 : 1];
      ASSERT_EQ(offered.size(), static_cast<size_t>(2 * (k + 1)));
      ASSERT_TRUE(offered.back().has_value());
      EXPECT_EQ(offered.back()->count(), 1);
    }
  }
  // Iteration 1's robust warm starts are the best guaranteed of the 3 members a player of
  // iteration 0: the ego's by its row's min, the opponent's by its column's max (the
  // least), the guarantees distinct so that a wrong order would show.
  const auto& ego = problem.population(trainers::Role::kEgo);
  const auto& opp = problem.population(trainers::Role::kOpp);
  const std::vector<double> a = trainers::population_payoffs(
      s, 1, {ego.begin(), ego.begin() + 3}, {opp.begin(), opp.begin() + 3}, torch::kFloat);
  std::vector<double> ego_worst(3), opp_worst(3);
  for (size_t i = 0; i < 3; ++i) {
    ego_worst[i] = std::min({a[3 * i], a[3 * i + 1], a[3 * i + 2]});
    opp_worst[i] = -std::max({a[i], a[3 + i], a[6 + i]});
  }
  for (const auto* worst : {&ego_worst, &opp_worst}) {
    std::vector<double> sorted = *worst;
    std::sort(sorted.begin(), sorted.end());
    EXPECT_GT(sorted[2] - sorted[1], 1e-6) << "tied guarantees cannot test the ranking";
  }
  const size_t best_ego = std::max_element(ego_worst.begin(), ego_worst.end()) - ego_worst.begin();
  const size_t best_opp = std::max_element(opp_worst.begin(), opp_worst.end()) - opp_worst.begin();
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_TRUE(
        torch::equal(oracle.offered[0].back()->parameters()[i], ego[best_ego].parameters()[i]));
    EXPECT_TRUE(
        torch::equal(oracle.offered[1].back()->parameters()[i], opp[best_opp].parameters()[i]));
  }
  // Without warm_from_best_member the warm start is the previous robust member (none at
  // iteration 0).
  const WarmStartRecorder plain_oracle(gradient);
  options.warm_from_best_member = false;
  trainers::StlFspProblem previous(s, plain_oracle, options, "");
  previous.add_best_responses({1.0}, {1.0}, 0);
  previous.add_best_responses({0.0, 0.0, 1.0}, {0.0, 0.0, 1.0}, 1);
  for (const trainers::Role role : {trainers::Role::kEgo, trainers::Role::kOpp}) {
    const auto& offered = plain_oracle.offered[role == trainers::Role::kEgo ? 0 : 1];
    ASSERT_EQ(offered.size(), 4u);
    EXPECT_FALSE(offered[1].has_value());
    ASSERT_TRUE(offered[3].has_value());
    for (size_t i = 0; i < 4; ++i) {
      EXPECT_TRUE(
          torch::equal(offered[3]->parameters()[i], previous.population(role)[2].parameters()[i]));
    }
  }
}

// A spec whose robustness is NaN (sqrt of a negative margin) stops training with a
// UserError naming the epoch, instead of training on garbage.
TEST(GradientBestResponse, NonFiniteRobustnessStopsTraining) {
  std::string text = scenario_text("vehicles");
  const size_t at = text.find("spec: >");
  text = text.substr(0, at) + "spec: sqrt(ego_x - 5) > 0\n";
  const envs::Scenario s = envs::parse_scenario(text, "nan.yaml");
  at::Generator gen = at::detail::createCPUGenerator(1);
  policies::MixturePolicy opp{policies::LstmStack::random(1, {10, 2, 8}, gen, torch::kFloat),
                              {1.0}};
  trainers::GradientBrOptions options;
  options.epochs = 5;
  options.hidden = 8;
  trainers::BrRequest req;
  req.scenario = &s;
  req.opponent = &opp;
  try {
    trainers::GradientBestResponse(options).train(req);
    ADD_FAILURE() << "trained on NaN robustness";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("non-finite robustness at epoch 0"), std::string::npos)
        << e.what();
  }
}

// Refinement fixtures: random float64 policies, the options of one epoch, and the
// objective J = sum_r w_r rho(r) (the mean over `semantics`) of rows (ego[er_r],
// opp[or_r]) with its gradients, by hand.
policies::MixturePolicy double_pair(uint64_t seed, double first_weight) {
  policies::MixturePolicy m = random_pair(seed, first_weight);
  m.stack = m.stack.to(at::kDouble);
  return m;
}
policies::LstmStack double_policy(uint64_t seed) {
  return random_pair(seed, 0.5).stack.slice(0, 1).to(at::kDouble).clone();
}
trainers::RefineOptions one_refine_epoch(trainers::RefineObjective objective) {
  trainers::RefineOptions options;
  options.objective = objective;
  options.epochs = 1;
  options.lr = 1e-4;
  options.dtype = at::kDouble;
  options.train_semantics = {{stl::Semantics::kLse, 10.0}};
  return options;
}
struct HandObjective {
  double value = 0;
  std::vector<at::Tensor> ego_grads, opp_grads;  // one per parameter tensor of each stack
};
HandObjective hand_objective(const envs::Scenario& s, const policies::LstmStack& ego,
                             const policies::LstmStack& opp, const std::vector<int64_t>& er,
                             const std::vector<int64_t>& orows, const std::vector<double>& w,
                             const std::vector<stl::RobustnessOptions>& semantics) {
  const auto dbl = at::TensorOptions().dtype(at::kDouble);
  policies::LstmStack e = ego.clone(), o = opp.clone();
  e.set_requires_grad(true);
  o.set_requires_grad(true);
  const trainers::RolloutResult roll = trainers::rollout(
      s, 1, static_cast<int64_t>(er.size()), {&e, at::tensor(at::ArrayRef<int64_t>(er), at::kLong)},
      {&o, at::tensor(at::ArrayRef<int64_t>(orows), at::kLong)}, {stl::Semantics::kHard, 1.0}, dbl);
  at::Tensor j = at::zeros({}, dbl);
  for (const auto& sem : semantics) {
    j = j + (trainers::spec_robustness(s, roll, sem).rho * at::tensor(at::ArrayRef<double>(w), dbl))
                    .sum() /
                static_cast<double>(semantics.size());
  }
  j.backward();
  HandObjective out{j.item<double>(), {}, {}};
  for (size_t i = 0; i < 4; ++i) {
    out.ego_grads.push_back(e.parameters()[i].grad());
    out.opp_grads.push_back(o.parameters()[i].grad());
  }
  return out;
}
// The exploitability objective by hand for two components a side: ego stack [e0, e1,
// x_ego], opp stack [o0, o1, x_opp], rows every pair of components, then the ego exploiter
// against each opp component and each ego component against the opp exploiter.
HandObjective hand_exploitability_objective(const envs::Scenario& s,
                                            const policies::MixturePolicy& ego,
                                            const policies::LstmStack& ego_x,
                                            const policies::MixturePolicy& opp,
                                            const policies::LstmStack& opp_x,
                                            const std::vector<stl::RobustnessOptions>& semantics) {
  const std::vector<double>& p = ego.weights;
  const std::vector<double>& q = opp.weights;
  return hand_objective(
      s, policies::LstmStack::concat({ego.stack, ego_x}),
      policies::LstmStack::concat({opp.stack, opp_x}), {0, 0, 1, 1, 2, 2, 0, 1},
      {0, 1, 0, 1, 0, 1, 2, 2},
      {p[0] * q[0], p[0] * q[1], p[1] * q[0], p[1] * q[1], q[0], q[1], p[0], p[1]}, semantics);
}
// Adam's first step from zero moments: lr g / (|g| + eps).
at::Tensor adam_first_step(const at::Tensor& g) { return 1e-4 * g / (g.abs() + 1e-8); }

// One refinement step is one Adam step of each player along its own objective: the ego's
// components ascend J = sum_ij p_i q_j rho(i, j), the mean over two LSE temperatures, and
// the opponent's descend it. Each parameter moves by Adam's first step along its gradient
// of J, computed here by hand with each player's gradient flowing through the other's
// reaction (which fixes the signs), and J is the hand value (which fixes its scale and
// weights). Epoch 0 reports the profile's exact expected hard robustness and its gap
// among the components, epoch 1 those of the refined components.
TEST(ProfileRefinement, OneStepAscendsForTheEgoAndDescendsForTheOpponent) {
  const envs::Scenario s = pursuit_scenario();
  const auto dbl = at::TensorOptions().dtype(at::kDouble);
  const policies::MixturePolicy ego = double_pair(11, 0.3), opp = double_pair(12, 0.6);
  trainers::RefineOptions options = one_refine_epoch(trainers::RefineObjective::kValue);
  options.train_semantics = {{stl::Semantics::kLse, 10.0}, {stl::Semantics::kLse, 100.0}};
  const trainers::RefinedProfile r = trainers::refine_profile(s, 1, ego, opp, options);

  // one batch row per pair of components, in an order of its own: (0, 1), (0, 0), (1, 1), (1, 0)
  const HandObjective j =
      hand_objective(s, ego.stack, opp.stack, {0, 0, 1, 1}, {1, 0, 1, 0},
                     {0.3 * 0.4, 0.3 * 0.6, 0.7 * 0.4, 0.7 * 0.6}, options.train_semantics);
  ASSERT_EQ(r.objective.size(), 2u);
  EXPECT_NEAR(r.objective[0], j.value, 1e-12);
  for (size_t i = 0; i < 4; ++i) {
    const at::Tensor &ge = j.ego_grads[i], &go = j.opp_grads[i];
    ASSERT_GT(ge.abs().max().item<double>(), 1e-6) << "ego parameter " << i;
    ASSERT_GT(go.abs().max().item<double>(), 1e-6) << "opp parameter " << i;
    EXPECT_TRUE(at::allclose(r.ego.parameters()[i] - ego.stack.parameters()[i], adam_first_step(ge),
                             0, 1e-9))
        << i;
    EXPECT_TRUE(at::allclose(r.opp.parameters()[i] - opp.stack.parameters()[i],
                             -adam_first_step(go), 0, 1e-9))
        << i;
  }

  ASSERT_EQ(r.value.size(), 2u);
  ASSERT_EQ(r.gap.size(), 2u);
  EXPECT_NEAR(r.value[0], trainers::expected_robustness(s, 1, ego, opp, dbl), 1e-12);
  const std::vector<double> a = trainers::pair_robustness(
      s, 1, ego.stack, opp.stack, trainers::weighted_pairs({1, 1}, {1, 1}), dbl);  // row-major
  const std::vector<double> p = ego.weights, q = opp.weights;
  const double ego_best = std::max(a[0] * q[0] + a[1] * q[1], a[2] * q[0] + a[3] * q[1]);
  const double opp_best = std::min(p[0] * a[0] + p[1] * a[2], p[0] * a[1] + p[1] * a[3]);
  EXPECT_NEAR(r.gap[0], ego_best - opp_best, 1e-12);
  EXPECT_GT(r.gap[0], 0) << a[0] << " " << a[1] << " " << a[2] << " " << a[3];
  EXPECT_NEAR(r.value[1],
              trainers::expected_robustness(s, 1, {r.ego, ego.weights}, {r.opp, opp.weights}, dbl),
              1e-12);
  EXPECT_EQ(r.simulated_steps, 2 * 4 * 49);  // two rollouts of 4 pairs, 49 joint steps
}

// Weights must be positive: a component of weight 0 has no gradient and no say in the
// profile, and the caller leaves it out.
TEST(ProfileRefinement, RefusesAComponentOfNoWeight) {
  const envs::Scenario s = shipped_scenario("vehicles");
  EXPECT_THROW(trainers::refine_profile(s, 1, random_pair(11, 1.0), random_pair(12, 0.5), {}),
               std::logic_error);
}

// Under the exploitability objective each side's components play the other's mixture and
// the other's exploiter, and each exploiter plays the other's mixture: one joint step (no
// exploiter steps of its own) moves all four sets of parameters by Adam's first step along
// their gradients of J = U(p, q) + U(x_ego, q) + U(p, x_opp) (lse), up for the ego's,
// down for the opponent's. Epoch 0 reports the exploiters' gains against the profile.
TEST(ProfileRefinement, ExploitersTrainBesideTheComponents) {
  const envs::Scenario s = pursuit_scenario();
  const auto dbl = at::TensorOptions().dtype(at::kDouble);
  const policies::MixturePolicy ego = double_pair(21, 0.4), opp = double_pair(22, 0.7);
  const policies::LstmStack ego_x = double_policy(23), opp_x = double_policy(24);
  const trainers::RefineOptions options =
      one_refine_epoch(trainers::RefineObjective::kExploitability);
  const trainers::RefinedProfile r =
      trainers::refine_profile(s, 1, ego, opp, options, {}, &ego_x, &opp_x);

  const HandObjective j =
      hand_exploitability_objective(s, ego, ego_x, opp, opp_x, options.train_semantics);
  EXPECT_NEAR(r.objective[0], j.value, 1e-12);
  for (size_t i = 0; i < 4; ++i) {
    const at::Tensor &ge = j.ego_grads[i], &go = j.opp_grads[i];
    const at::Tensor ego_after = at::cat({r.ego.parameters()[i], r.ego_exploiter.parameters()[i]});
    const at::Tensor opp_after = at::cat({r.opp.parameters()[i], r.opp_exploiter.parameters()[i]});
    const at::Tensor ego_before = at::cat({ego.stack.parameters()[i], ego_x.parameters()[i]});
    const at::Tensor opp_before = at::cat({opp.stack.parameters()[i], opp_x.parameters()[i]});
    ASSERT_GT(ge.narrow(0, 2, 1).abs().max().item<double>(), 1e-6) << "ego exploiter " << i;
    ASSERT_GT(go.narrow(0, 2, 1).abs().max().item<double>(), 1e-6) << "opp exploiter " << i;
    EXPECT_TRUE(at::allclose(ego_after - ego_before, adam_first_step(ge), 0, 1e-9)) << i;
    EXPECT_TRUE(at::allclose(opp_after - opp_before, -adam_first_step(go), 0, 1e-9)) << i;
  }
  // epoch 0: U(x_ego, q) - U(p, q) + U(p, q) - U(p, x_opp)
  ASSERT_EQ(r.exploiters.size(), 2u);
  const double u_x_ego = trainers::expected_robustness(s, 1, {ego_x, {1.0}}, opp, dbl);
  const double u_x_opp = trainers::expected_robustness(s, 1, ego, {opp_x, {1.0}}, dbl);
  EXPECT_NEAR(r.exploiters[0], u_x_ego - u_x_opp, 1e-12);
  EXPECT_NEAR(r.value[0], trainers::expected_robustness(s, 1, ego, opp, dbl), 1e-12);
  // two rollouts of the 4 pairs and the 4 rows against the exploiters, 49 joint steps
  EXPECT_EQ(r.simulated_steps, 2 * 8 * 49);
}

// With --exploiter-steps 1 an epoch first takes one Adam step of the exploiters alone,
// along their gradients of U(x_ego, q) + U(p, x_opp) (the components stay put), then the
// joint step at the moved exploiters: the components take their first Adam step there, the
// exploiters their second (m = b1 (1 - b1) g1 + (1 - b1) g2, v likewise, bias-corrected).
TEST(ProfileRefinement, ExploitersTakeTheirOwnStepsFirst) {
  const envs::Scenario s = pursuit_scenario();
  const policies::MixturePolicy ego = double_pair(31, 0.4), opp = double_pair(32, 0.7);
  const policies::LstmStack ego_x = double_policy(33), opp_x = double_policy(34);
  trainers::RefineOptions options = one_refine_epoch(trainers::RefineObjective::kExploitability);
  options.exploiter_steps = 1;
  const trainers::RefinedProfile r =
      trainers::refine_profile(s, 1, ego, opp, options, {}, &ego_x, &opp_x);

  const std::vector<double> p = ego.weights, q = opp.weights;
  // the exploiters' own step: rows (x_ego, o_0), (x_ego, o_1), (e_0, x_opp), (e_1, x_opp)
  const HandObjective j1 =
      hand_objective(s, policies::LstmStack::concat({ego.stack, ego_x}),
                     policies::LstmStack::concat({opp.stack, opp_x}), {2, 2, 0, 1}, {0, 1, 2, 2},
                     {q[0], q[1], p[0], p[1]}, options.train_semantics);
  policies::LstmStack xe1 = ego_x.clone(), xo1 = opp_x.clone();
  for (size_t i = 0; i < 4; ++i) {
    xe1.parameters()[i].add_(adam_first_step(j1.ego_grads[i].narrow(0, 2, 1)));
    xo1.parameters()[i].sub_(adam_first_step(j1.opp_grads[i].narrow(0, 2, 1)));
  }
  // the joint step at (components, moved exploiters): every pair, then the exploiter rows
  const HandObjective j2 =
      hand_exploitability_objective(s, ego, xe1, opp, xo1, options.train_semantics);
  EXPECT_NEAR(r.objective[0], j2.value, 1e-12);
  const double lr = 1e-4, b1 = 0.9, b2 = 0.999, eps = 1e-8;
  auto second_step = [&](const at::Tensor& g1, const at::Tensor& g2) {
    const at::Tensor m = (b1 * (1 - b1) * g1 + (1 - b1) * g2) / (1 - b1 * b1);
    const at::Tensor v = (b2 * (1 - b2) * g1 * g1 + (1 - b2) * g2 * g2) / (1 - b2 * b2);
    return lr * m / (v.sqrt() + eps);
  };
  for (size_t i = 0; i < 4; ++i) {
    const at::Tensor g1e = j1.ego_grads[i].narrow(0, 2, 1), g1o = j1.opp_grads[i].narrow(0, 2, 1);
    const at::Tensor g2e = j2.ego_grads[i].narrow(0, 2, 1), g2o = j2.opp_grads[i].narrow(0, 2, 1);
    EXPECT_TRUE(at::allclose(r.ego.parameters()[i] - ego.stack.parameters()[i],
                             adam_first_step(j2.ego_grads[i].narrow(0, 0, 2)), 0, 1e-9))
        << i;
    EXPECT_TRUE(at::allclose(r.opp.parameters()[i] - opp.stack.parameters()[i],
                             -adam_first_step(j2.opp_grads[i].narrow(0, 0, 2)), 0, 1e-9))
        << i;
    EXPECT_TRUE(at::allclose(r.ego_exploiter.parameters()[i] - ego_x.parameters()[i],
                             adam_first_step(g1e) + second_step(g1e, g2e), 0, 1e-9))
        << i;
    EXPECT_TRUE(at::allclose(r.opp_exploiter.parameters()[i] - opp_x.parameters()[i],
                             -adam_first_step(g1o) - second_step(g1o, g2o), 0, 1e-9))
        << i;
  }
  // one rollout of the 4 exploiter rows (epoch 0 only), and per epoch one of all 8 rows
  EXPECT_EQ(r.simulated_steps, (4 + 8 + 8) * 49);
}

}  // namespace
}  // namespace stlgame
