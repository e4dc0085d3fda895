# Quadrotor drones (paper section 5 and appendix; numbers from ../shared/reference/SCENARIOS.md).
# Linear discrete model, state [vx, vy, vz, x, y, z]: velocity first, position last.
name: drones
game: drones
dt: 0.2            # s per step (the paper's matrices are for 0.2 s)
horizon: 50
action_bounds:     # [theta (roll), phi (pitch), tau (thrust)]
  low: [-0.5236, -0.5236, -0.15]
  high: [0.5236, 0.5236, 0.15]
observation_scale: [1.0, 1.0, 1.0, 2.0, 2.0, 2.0]
d_min: 0.2         # m; the spec names it (d_min^2)
regions:          # drawn in plots; the spec below is the task
  goal: {type: box, low: [1.5, 1.5, 0.0], high: [2.5, 2.5, 0.5]}
  unsafe: {type: box, low: [0.0, 0.0, 0.0], high: [1.0, 1.0, 2.0]}
  zone1: {type: box, low: [-1.0, -3.0, 1.0], high: [1.0, 3.0, 5.0]}
  zone2: {type: box, low: [1.0, -3.0, 0.0], high: [3.0, 3.0, 3.0]}
initial_conditions:      # velocities 0, positions (x, y, z)
  - {ego: [0, 0, 0, -1.0, -1.0, 1.4], opp: [0, 0, 0, 0.0, 0.5, 1.3]}
  - {ego: [0, 0, 0, -0.5, -1.0, 1.1], opp: [0, 0, 0, 0.0, 0.0, 1.1]}
  - {ego: [0, 0, 0, -1.0, -0.5, 1.5], opp: [0, 0, 0, -0.25, -0.25, 0.8]}
  - {ego: [0, 0, 0, 0.5, -0.75, 1.2], opp: [0, 0, 0, -0.5, -1.0, 0.8]}
  - {ego: [0, 0, 0, 0.0, -0.75, 1.2], opp: [0, 0, 0, -0.5, -0.9, 1.4]}
# Reach the goal; always avoid the unsafe column and keep d_min from the opponent; obey
# the altitude rule of each zone (zone 1: x in [-1, 1] -> z in [1, 5]; zone 2: x in
# [1, 3] -> z in [0, 3]).
spec: >
  eventually[0,49](ego_x >= 1.5 and ego_x <= 2.5 and ego_y >= 1.5 and ego_y <= 2.5
                   and ego_z >= 0 and ego_z <= 0.5)
  and always[0,49](not(ego_x >= 0 and ego_x <= 1 and ego_y >= 0 and ego_y <= 1
                       and ego_z >= 0 and ego_z <= 2)
                   and (ego_x - opp_x)^2 + (ego_y - opp_y)^2 + (ego_z - opp_z)^2 >= d_min^2)
  and always[0,49]((ego_x >= -1 and ego_x <= 1) -> (ego_z >= 1 and ego_z <= 5))
  and always[0,49]((ego_x >= 1 and ego_x <= 3) -> (ego_z >= 0 and ego_z <= 3))
