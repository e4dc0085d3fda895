// The game registry and the two benchmark games.
#include <ATen/ATen.h>
#include <ATen/Dispatch.h>
#include <torch/csrc/autograd/custom_function.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <mutex>
#include <set>

#include "envs/drones.h"
#include "envs/game.h"
#include "envs/vehicles.h"
#include "stlgame/error.h"
#include "stlgame/fused.h"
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

namespace {

at::Tensor vehicle_step_tensor_ops(const at::Tensor& state, const at::Tensor& action,
                                   const VehicleParams& p, double dt) {
  const at::Tensor x = state.select(1, 0), y = state.select(1, 1);
  const at::Tensor delta = state.select(1, 2), v = state.select(1, 3), psi = state.select(1, 4);
  // Explicit Euler, with delta and v saturated at their bounds within the step
  // (envs/vehicles.h).
  return at::stack(
      {x + dt * (v * at::cos(psi)), y + dt * (v * at::sin(psi)),
       at::clamp(delta + dt * f_steer(delta, action.select(1, 0), p), p.steer_min, p.steer_max),
       at::clamp(v + dt * f_acc(v, action.select(1, 1), p), p.v_min, p.v_max),
       psi + dt * (v * at::tan(delta) / p.wheelbase)},
      1);  // [B, 5]
}

// The fused step: the ~40 ops above as one autograd node, with the derivatives those ops
// give (including their conventions at the kinks: at::clamp passes the gradient on the
// closed interval, at::minimum splits it at a tie), in double arithmetic.
class VehicleStepFunction : public torch::autograd::Function<VehicleStepFunction> {
 public:
  static at::Tensor forward(torch::autograd::AutogradContext* ctx, const at::Tensor& state_in,
                            const at::Tensor& action_in, const VehicleParams& p, double dt) {
    const at::Tensor state = state_in.contiguous(), action = action_in.contiguous();
    at::Tensor next = at::empty_like(state);
    AT_DISPATCH_FLOATING_TYPES(state.scalar_type(), "vehicle_step_forward", [&] {
      const scalar_t* s = state.data_ptr<scalar_t>();
      const scalar_t* a = action.data_ptr<scalar_t>();
      scalar_t* out = next.data_ptr<scalar_t>();
      for (int64_t r = 0, n = state.size(0); r < n; ++r, s += 5, a += 2, out += 5) {
        const double delta = s[2], v = s[3], psi = s[4];
        out[0] = static_cast<scalar_t>(s[0] + dt * v * std::cos(psi));
        out[1] = static_cast<scalar_t>(s[1] + dt * v * std::sin(psi));
        out[2] =
            saturate<scalar_t>(delta + dt * steer(s[2], a[0], p).value, p.steer_min, p.steer_max)
                .value;
        out[3] = saturate<scalar_t>(v + dt * acc(s[3], a[1], p).value, p.v_min, p.v_max).value;
        out[4] = static_cast<scalar_t>(psi + dt * v * std::tan(delta) / p.wheelbase);
      }
    });
    ctx->save_for_backward({state, action});
    ctx->saved_data["dt"] = dt;
    ctx->saved_data["p"] = pack(p);
    return next;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    TORCH_CHECK(!at::GradMode::is_enabled(), "the fused vehicle step has no double backward");
    const auto saved = ctx->get_saved_variables();
    const at::Tensor &state = saved[0], &action = saved[1];
    const double dt = ctx->saved_data["dt"].toDouble();
    const VehicleParams p = unpack(ctx->saved_data["p"].toDoubleVector());
    const at::Tensor g = grads[0].contiguous();
    at::Tensor d_state = at::empty_like(state), d_action = at::empty_like(action);
    AT_DISPATCH_FLOATING_TYPES(state.scalar_type(), "vehicle_step_backward", [&] {
      const scalar_t* s = state.data_ptr<scalar_t>();
      const scalar_t* a = action.data_ptr<scalar_t>();
      const scalar_t* gr = g.data_ptr<scalar_t>();
      scalar_t* ds = d_state.data_ptr<scalar_t>();
      scalar_t* da = d_action.data_ptr<scalar_t>();
      for (int64_t r = 0, n = state.size(0); r < n;
           ++r, s += 5, a += 2, gr += 5, ds += 5, da += 2) {
        const double delta = s[2], v = s[3], psi = s[4];
        const double c = std::cos(psi), sn = std::sin(psi), tn = std::tan(delta);
        const Derivative st = steer(s[2], a[0], p), ac = acc(s[3], a[1], p);
        // A saturated component passes no gradient back (at::clamp's convention).
        const double g2 = saturate<scalar_t>(delta + dt * st.value, p.steer_min, p.steer_max).passes
                              ? gr[2]
                              : 0.0;
        const double g3 =
            saturate<scalar_t>(v + dt * ac.value, p.v_min, p.v_max).passes ? gr[3] : 0.0;
        ds[0] = gr[0];
        ds[1] = gr[1];
        ds[2] = static_cast<scalar_t>(g2 + gr[4] * dt * v * (1.0 + tn * tn) / p.wheelbase);
        ds[3] = static_cast<scalar_t>(gr[0] * dt * c + gr[1] * dt * sn +
                                      g3 * (1.0 + dt * ac.d_state) + gr[4] * dt * tn / p.wheelbase);
        ds[4] = static_cast<scalar_t>(gr[4] - gr[0] * dt * v * sn + gr[1] * dt * v * c);
        da[0] = static_cast<scalar_t>(g2 * dt * st.d_input);
        da[1] = static_cast<scalar_t>(g3 * dt * ac.d_input);
      }
    });
    return {d_state, d_action, at::Tensor(), at::Tensor()};
  }

 private:
  // The parameters travel to backward in saved_data, which holds IValues: one field list
  // for both directions.
  static std::array<double*, 9> fields(VehicleParams& p) {
    return {&p.wheelbase, &p.steer_min, &p.steer_max, &p.steer_rate_min, &p.steer_rate_max,
            &p.v_min,     &p.v_max,     &p.v_switch,  &p.a_max};
  }
  static std::vector<double> pack(VehicleParams p) {
    std::vector<double> v;
    for (const double* f : fields(p)) v.push_back(*f);
    return v;
  }
  static VehicleParams unpack(const std::vector<double>& v) {
    VehicleParams p;
    const auto f = fields(p);
    STLGAME_CHECK(v.size() == f.size(), "vehicle parameters: wrong field count");
    for (size_t k = 0; k < v.size(); ++k) *f[k] = v[k];
    return p;
  }

  // A constraint function's value and its partial derivatives, as the tensor ops give them.
  // Comparisons and the limit are in the data's precision T with the parameters rounded to
  // T, as a T tensor compared with a double scalar is, so that every branch and kink is
  // decided as in the tensor-op path.
  struct Derivative {
    double value, d_state, d_input;
  };

  // The Euler step's component x, rounded to T, clamped to [lo, hi] rounded to T, and
  // whether the clamp passes the gradient (on the closed interval, as at::clamp does).
  template <typename T>
  struct Saturated {
    T value;
    bool passes;
  };
  template <typename T>
  static Saturated<T> saturate(double x, double lo, double hi) {
    const T v = static_cast<T>(x), l = static_cast<T>(lo), h = static_cast<T>(hi);
    return {std::clamp(v, l, h), v >= l && v <= h};
  }

  template <typename T>
  static Derivative steer(T delta, T v_delta, const VehicleParams& p) {
    const T lo = static_cast<T>(p.steer_min), hi = static_cast<T>(p.steer_max);
    const T rate_lo = static_cast<T>(p.steer_rate_min), rate_hi = static_cast<T>(p.steer_rate_max);
    const bool blocked = (delta <= lo && v_delta <= 0) || (delta >= hi && v_delta >= 0);
    if (blocked) return {0.0, 0.0, 0.0};
    const bool inside = v_delta >= rate_lo && v_delta <= rate_hi;
    return {static_cast<double>(std::clamp(v_delta, rate_lo, rate_hi)), 0.0, inside ? 1.0 : 0.0};
  }

  template <typename T>
  static Derivative acc(T v, T a_long, const VehicleParams& p) {
    const bool blocked = (v <= static_cast<T>(p.v_min) && a_long <= 0) ||
                         (v >= static_cast<T>(p.v_max) && a_long >= 0);
    if (blocked) return {0.0, 0.0, 0.0};
    const T v_switch = static_cast<T>(p.v_switch), a_max = static_cast<T>(p.a_max);
    const bool above = v >= v_switch;
    const T m = above ? v : v_switch;
    const T limit = static_cast<T>(p.a_max * p.v_switch) / m;
    const double d_limit = above ? -static_cast<double>(limit) / m : 0.0;  // d limit / d v
    const T u = std::max(a_long, static_cast<T>(-a_max));
    const double d_u = a_long >= -a_max ? 1.0 : 0.0;
    const double to_u = u < limit ? 1.0 : (u == limit ? 0.5 : 0.0);  // at::minimum's split
    const double to_limit = limit < u ? 1.0 : (u == limit ? 0.5 : 0.0);
    return {static_cast<double>(std::min(u, limit)), to_limit * d_limit, to_u * d_u};
  }
};

bool fused_vehicle_step(const at::Tensor& state, const at::Tensor& action) {
  return !tensor_op_fallback_forced() && state.device().is_cpu() &&
         state.layout() == at::kStrided && state.dim() == 2 && state.size(1) == 5 &&
         (state.scalar_type() == at::kFloat || state.scalar_type() == at::kDouble) &&
         action.scalar_type() == state.scalar_type() && action.device().is_cpu();
}

}  // namespace

at::Tensor vehicle_step(const at::Tensor& state, const at::Tensor& action, const VehicleParams& p,
                        double dt) {
  if (fused_vehicle_step(state, action)) return VehicleStepFunction::apply(state, action, p, dt);
  return vehicle_step_tensor_ops(state, action, p, dt);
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
    // The fused step is one node per car; the tensor-op step is batched over both cars,
    // half the ops of stepping each on its own.
    if (fused_vehicle_step(s_ego, a_ego)) {
      return {vehicle_step(s_ego, a_ego, p_, dt_), vehicle_step(s_opp, a_opp, p_, dt_)};
    }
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
