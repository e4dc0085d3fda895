# Ackermann-steering vehicles (paper section 5; numbers from ../shared/reference/SCENARIOS.md).
# Kinematic single-track model with CommonRoad f_steer / f_acc and F1TENTH parameters.
name: vehicles
game: vehicles
dt: 0.1            # s, explicit Euler
horizon: 50        # samples s_0 .. s_49 (49 joint actions)
params:
  wheelbase: 0.3302      # l_wb = 0.15875 + 0.17145 m
  steer_min: -0.4189     # rad
  steer_max: 0.4189
  steer_rate_min: -3.2   # rad/s
  steer_rate_max: 3.2
  v_min: -5.0            # m/s
  v_max: 20.0
  v_switch: 7.319
  a_max: 9.51            # m/s^2
action_bounds:           # the policy's bounds, [v_delta, a_long]; f_steer/f_acc apply on top
  low: [-3.2, -3.0]
  high: [3.2, 3.0]
observation_scale: [1.0, 1.0, 0.42, 2.0, 3.14]   # policy inputs are state / scale
d_min: 0.2             # m; the spec names it (d_min^2)
regions:                 # drawn in plots; the spec below is the task
  intermediate_goal: {type: box, low: [0.0, -1.0], high: [0.9, -0.5]}
  final_goal: {type: box, low: [0.2, 0.8], high: [0.7, 1.2]}
  red_circle: {type: circle, center: [0.0, 0.0], radius: 0.4}
initial_conditions:      # [s_x, s_y, delta, v, psi]
  - {ego: [-1.0, -1.0, 0, 0, 0], opp: [-0.5, -0.5, 0, 0, 0]}
  - {ego: [-0.5, -1.0, 0, 0, 0], opp: [0.0, 0.0, 0, 0, 0]}
  - {ego: [-1.0, -0.5, 0, 0, 0], opp: [-0.25, -0.25, 0, 0, 0]}
  - {ego: [-0.75, -0.75, 0, 0, 0], opp: [-0.5, -1.0, 0, 0, 0]}
  - {ego: [-0.5, -0.75, 0, 0, 0], opp: [-0.5, -0.9, 0, 0, 0]}
# Reach the intermediate goal, reach the final goal, stay out of the red circle
# (robustness |p| - r), and keep |q_ego - q_opp|^2 >= d_min^2, all within [0, 49].
spec: >
  eventually[0,49](ego_x >= 0.0 and ego_x <= 0.9 and ego_y >= -1.0 and ego_y <= -0.5)
  and eventually[0,49](ego_x >= 0.2 and ego_x <= 0.7 and ego_y >= 0.8 and ego_y <= 1.2)
  and always[0,49](not(sqrt(ego_x^2 + ego_y^2) <= 0.4))
  and always[0,49]((ego_x - opp_x)^2 + (ego_y - opp_y)^2 >= d_min^2)
