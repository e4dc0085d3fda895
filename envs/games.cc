// The game registry and the two benchmark games.
#include <ATen/ATen.h>
#include <yaml-cpp/yaml.h>

#include <map>
#include <mutex>
#include <set>

#include "envs/drones.h"
#include "envs/game.h"
#include "envs/vehicles.h"
#include "stlgame/error.h"
#include "stlgame/io/yaml_config.h"

namespace stlgame::envs {

// ---------------------------------------------------------------------------------
// Game

stl::SignalMap Game::signals(const at::Tensor& ego_traj, const at::Tensor& opp_traj) const {
  const auto names = state_names();
  stl::SignalMap out;
  for (size_t i = 0; i < names.size(); ++i) {
    out["ego_" + names[i]] = ego_traj.select(2, static_cast<int64_t>(i));  // [B, T]
    out["opp_" + names[i]] = opp_traj.select(2, static_cast<int64_t>(i));
  }
  return out;
}

std::vector<std::string> Game::signal_names() const {
  std::vector<std::string> out;
  for (const char* prefix : {"ego_", "opp_"}) {
    for (const auto& n : state_names()) out.push_back(prefix + n);
  }
  return out;
}

namespace {

std::map<std::string, GameFactory>& registry() {
  static std::map<std::string, GameFactory> games;
  return games;
}
std::mutex& registry_mutex() {
  static std::mutex m;
  return m;
}

}  // namespace

void register_game(const std::string& name, GameFactory factory) {
  std::lock_guard<std::mutex> lock(registry_mutex());
  registry()[name] = std::move(factory);
}

void register_builtin_games();

std::unique_ptr<Game> make_game(const std::string& name, const YAML::Node& params, double dt) {
  register_builtin_games();
  GameFactory factory;
  {
    std::lock_guard<std::mutex> lock(registry_mutex());
    auto it = registry().find(name);
    if (it == registry().end()) {
      std::string list;
      for (const auto& kv : registry()) list += (list.empty() ? "" : ", ") + kv.first;
      throw UserError("unknown game '" + name + "' (registered: " + list + ")");
    }
    factory = it->second;
  }
  return factory(params, dt);
}

std::vector<std::string> registered_games() {
  register_builtin_games();
  std::lock_guard<std::mutex> lock(registry_mutex());
  std::vector<std::string> out;
  for (const auto& kv : registry()) out.push_back(kv.first);
  return out;
}

// ---------------------------------------------------------------------------------
// Vehicles

at::Tensor f_steer(const at::Tensor& delta, const at::Tensor& v_delta, const VehicleParams& p) {
  const at::Tensor blocked =
      ((delta <= p.steer_min) & (v_delta <= 0)) | ((delta >= p.steer_max) & (v_delta >= 0));
  return at::where(blocked, at::zeros_like(v_delta),
                   at::clamp(v_delta, p.steer_rate_min, p.steer_rate_max));
}

at::Tensor f_acc(const at::Tensor& v, const at::Tensor& a_long, const VehicleParams& p) {
  // a_max * v_switch / v above v_switch, a_max below. Dividing by max(v, v_switch) gives
  // both without a where(): a where() would send 0 * inf = NaN into the gradient at v = 0.
  const at::Tensor a_limit = (p.a_max * p.v_switch) / at::clamp_min(v, p.v_switch);
  const at::Tensor blocked = ((v <= p.v_min) & (a_long <= 0)) | ((v >= p.v_max) & (a_long >= 0));
  return at::where(blocked, at::zeros_like(a_long),
                   at::minimum(at::clamp_min(a_long, -p.a_max), a_limit));
}

at::Tensor vehicle_step(const at::Tensor& state, const at::Tensor& action, const VehicleParams& p,
                        double dt) {
  const at::Tensor delta = state.select(1, 2), v = state.select(1, 3), psi = state.select(1, 4);
  const at::Tensor derivative =
      at::stack({v * at::cos(psi), v * at::sin(psi), f_steer(delta, action.select(1, 0), p),
                 f_acc(v, action.select(1, 1), p), v * at::tan(delta) / p.wheelbase},
                1);  // [B, 5]
  return state + dt * derivative;
}

namespace {

class VehiclesGame final : public Game {
 public:
  VehiclesGame(VehicleParams params, double dt) : p_(params), dt_(dt) {}
  std::string name() const override { return "vehicles"; }
  int64_t state_dim() const override { return 5; }
  int64_t action_dim() const override { return 2; }
  double dt() const override { return dt_; }
  std::vector<std::string> state_names() const override { return {"x", "y", "delta", "v", "psi"}; }
  std::vector<int64_t> position_indices() const override { return {0, 1}; }
  std::pair<at::Tensor, at::Tensor> step(const at::Tensor& s_ego, const at::Tensor& s_opp,
                                         const at::Tensor& a_ego,
                                         const at::Tensor& a_opp) const override {
    // Both cars share one batched step: half the ops of stepping each on its own.
    const int64_t b = s_ego.size(0);
    const at::Tensor next =
        vehicle_step(at::cat({s_ego, s_opp}, 0), at::cat({a_ego, a_opp}, 0), p_, dt_);
    return {next.narrow(0, 0, b), next.narrow(0, b, b)};
  }

 private:
  VehicleParams p_;
  double dt_;
};

// ---------------------------------------------------------------------------------
// Drones

class DronesGame final : public Game {
 public:
  DronesGame(const DroneModel& model, double dt) : dt_(dt) {
    // s' = s A^T + u B^T, as one addmm per step; the matrices are built with Eigen.
    Eigen::Matrix<double, 6, 6, Eigen::RowMajor> at = model.A.transpose();
    Eigen::Matrix<double, 3, 6, Eigen::RowMajor> bt = model.B.transpose();
    a_t_ = at::from_blob(at.data(), {6, 6}, at::kDouble).clone();
    b_t_ = at::from_blob(bt.data(), {3, 6}, at::kDouble).clone();
    a_t_float_ = a_t_.to(at::kFloat);
    b_t_float_ = b_t_.to(at::kFloat);
  }
  std::string name() const override { return "drones"; }
  int64_t state_dim() const override { return 6; }
  int64_t action_dim() const override { return 3; }
  double dt() const override { return dt_; }
  std::vector<std::string> state_names() const override {
    return {"vx", "vy", "vz", "x", "y", "z"};
  }
  std::vector<int64_t> position_indices() const override { return {3, 4, 5}; }
  std::pair<at::Tensor, at::Tensor> step(const at::Tensor& s_ego, const at::Tensor& s_opp,
                                         const at::Tensor& a_ego,
                                         const at::Tensor& a_opp) const override {
    const int64_t b = s_ego.size(0);
    const at::Tensor s = at::cat({s_ego, s_opp}, 0), u = at::cat({a_ego, a_opp}, 0);
    const bool single = s.scalar_type() == at::kFloat;
    const at::Tensor next = at::addmm(at::mm(u, matrix(single ? b_t_float_ : b_t_, u)), s,
                                      matrix(single ? a_t_float_ : a_t_, s));
    return {next.narrow(0, 0, b), next.narrow(0, b, b)};
  }

 private:
  // The matrix in the dtype and on the device of `like`.
  static at::Tensor matrix(const at::Tensor& m, const at::Tensor& like) {
    return m.scalar_type() == like.scalar_type() && m.device() == like.device()
               ? m
               : m.to(like.options());
  }
  double dt_;
  at::Tensor a_t_, b_t_;              // [6, 6], [3, 6]: A^T and B^T, float64 on CPU
  at::Tensor a_t_float_, b_t_float_;  // the same in float32
};

}  // namespace

DroneModel DroneModel::paper(double dt) {
  // 9.8 m/s^2 per rad of roll/pitch, 2.0 per unit thrust; at dt = 0.2 these give the
  // paper's 1.96 / 0.4 (velocity rows) and 0.196 / 0.04 (position rows).
  const Eigen::Vector3d gain(9.8, -9.8, 2.0);
  DroneModel m;
  m.A.setIdentity();
  m.A.block<3, 3>(3, 0) = dt * Eigen::Matrix3d::Identity();
  m.B.setZero();
  m.B.block<3, 3>(0, 0) = (dt * gain).asDiagonal();
  m.B.block<3, 3>(3, 0) = (0.5 * dt * dt * gain).asDiagonal();
  return m;
}

void register_builtin_games() {
  static std::once_flag once;
  std::call_once(once, []() {
    register_game("vehicles", [](const YAML::Node& params, double dt) -> std::unique_ptr<Game> {
      VehicleParams p;
      io::YamlMap r(params, "params");
      p.wheelbase = r.number("wheelbase", p.wheelbase);
      p.steer_min = r.number("steer_min", p.steer_min);
      p.steer_max = r.number("steer_max", p.steer_max);
      p.steer_rate_min = r.number("steer_rate_min", p.steer_rate_min);
      p.steer_rate_max = r.number("steer_rate_max", p.steer_rate_max);
      p.v_min = r.number("v_min", p.v_min);
      p.v_max = r.number("v_max", p.v_max);
      p.v_switch = r.number("v_switch", p.v_switch);
      p.a_max = r.number("a_max", p.a_max);
      r.finish();
      if (!(p.wheelbase > 0)) throw UserError("params.wheelbase must be > 0");
      if (!(p.steer_min < p.steer_max)) throw UserError("params.steer_min must be < steer_max");
      if (!(p.steer_rate_min < p.steer_rate_max)) {
        throw UserError("params.steer_rate_min must be < steer_rate_max");
      }
      if (!(p.v_min < p.v_max)) throw UserError("params.v_min must be < v_max");
      if (!(p.v_switch > 0)) throw UserError("params.v_switch must be > 0");
      if (!(p.a_max > 0)) throw UserError("params.a_max must be > 0");
      return std::make_unique<VehiclesGame>(p, dt);
    });
    register_game("drones", [](const YAML::Node& params, double dt) -> std::unique_ptr<Game> {
      io::YamlMap r(params, "params");
      r.finish();  // the model has no parameters besides dt
      return std::make_unique<DronesGame>(DroneModel::paper(dt), dt);
    });
  });
}

}  // namespace stlgame::envs
