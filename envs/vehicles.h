// Ackermann-steering vehicles: the CommonRoad kinematic single-track model (KS) with the
// f_steer / f_acc constraint functions, F1TENTH parameters, explicit Euler.
//
// State [s_x, s_y, delta, v, psi], input [v_delta, a_long]:
//   s_x' = v cos(psi), s_y' = v sin(psi), delta' = f_steer(delta, v_delta),
//   v' = f_acc(v, a_long), psi' = v / l_wb * tan(delta).
//
// The constraint functions hold delta and v in their ranges in continuous time, but an
// explicit Euler step of length dt would carry them past a bound by up to dt times the
// rate (0.32 rad of steering at dt = 0.1, 76% past delta_max). So the step saturates
// them at the bound they reach within the step, which is the exact solution of
// delta' = f_steer(delta, v_delta) over a step with the input held:
//   delta_{t+1} = clamp(delta_t + dt f_steer(delta_t, v_delta), delta_min, delta_max),
// and v likewise in [v_min, v_max]. The other components are explicit Euler.
#pragma once

#include <ATen/core/Tensor.h>

namespace stlgame::envs {

struct VehicleParams {
  double wheelbase = 0.3302;     // l_wb [m] = 0.15875 + 0.17145 (F1TENTH)
  double steer_min = -0.4189;    // delta_min [rad]
  double steer_max = 0.4189;     // delta_max [rad]
  double steer_rate_min = -3.2;  // v_delta_min [rad/s]
  double steer_rate_max = 3.2;   // v_delta_max [rad/s]
  double v_min = -5.0;           // [m/s]
  double v_max = 20.0;           // [m/s]
  double v_switch = 7.319;       // [m/s], above it the acceleration limit falls as 1/v
  double a_max = 9.51;           // [m/s^2]
};

// CommonRoad steering constraint, elementwise on tensors.
at::Tensor f_steer(const at::Tensor& delta, const at::Tensor& v_delta, const VehicleParams& p);
// CommonRoad acceleration constraint, elementwise on tensors.
at::Tensor f_acc(const at::Tensor& v, const at::Tensor& a_long, const VehicleParams& p);
// One step of one vehicle (explicit Euler, delta and v saturated at their bounds, as
// above): [B, 5], [B, 2] -> [B, 5]. On CPU it is one fused autograd node with hand-written
// derivatives (those the tensor ops give); elsewhere, or under a ScopedTensorOpFallback
// (stlgame/fused.h), the tensor ops of f_steer / f_acc and the clamps.
at::Tensor vehicle_step(const at::Tensor& state, const at::Tensor& action, const VehicleParams& p,
                        double dt);

}  // namespace stlgame::envs
