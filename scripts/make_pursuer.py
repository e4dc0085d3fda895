#!/usr/bin/python3
"""A hand-written pursuer as a TorchScript policy file (docs/torchscript.md).

Usage: scripts/make_pursuer.py SCENARIO.yaml OUT.pt

The pursuer plays the opponent and steers straight at the ego's current position; it has
no memory (h and c are unused placeholders of size 1). It is written here, outside the
framework, against the documented interface only, so `stlgame eval` plays it like any
exported policy: an opponent the Nash ego never met (the Table 1 experiment).

- vehicles: pure pursuit. Steering target = clamp(2 * heading error, +-steer_max), steering
  rate = 10 * (target - delta); speed target = min(2, 2 * distance) m/s, acceleration
  = 4 * (target - v). Actions clamped to the scenario's bounds.
- drones: a PD law towards the ego's position, desired acceleration
  2.25 * (p_ego - p) - 3 * v, mapped to (roll, pitch, thrust) with the paper's gains
  (9.8, -9.8, 2.0 per unit of action; envs/games.cc, DroneModel::paper) and clamped.
"""
import argparse
import sys
from typing import Tuple

import torch
import yaml


class Pursuer(torch.nn.Module):
    """The interface attributes and the (unused) recurrent state; subclasses define step()."""

    def __init__(self, scenario, obs_dim: int, action_dim: int, source: str):
        super().__init__()
        self.interface_version = 1
        self.num_policies = 1
        self.obs_dim = obs_dim
        self.action_dim = action_dim
        self.dt = float(scenario["dt"])
        self.scenario = str(scenario["name"])
        self.role = "opp"
        self.source = source
        self.register_buffer("weights", torch.tensor([1.0], dtype=torch.float64))
        bounds = scenario["action_bounds"]
        self.register_buffer("action_low", torch.tensor(bounds["low"], dtype=torch.float64))
        self.register_buffer("action_high", torch.tensor(bounds["high"], dtype=torch.float64))

    @torch.jit.export
    def initial_state(self, batch: int) -> Tuple[torch.Tensor, torch.Tensor]:
        return torch.zeros(batch, 1), torch.zeros(batch, 1)


class VehiclePursuer(Pursuer):
    def __init__(self, scenario):
        super().__init__(scenario, 10, 2, "scripts/make_pursuer.py: pure pursuit of the ego")
        self.steer_max = float(scenario.get("params", {}).get("steer_max", 0.4189))

    @torch.jit.export
    def step(self, k: int, obs: torch.Tensor, h: torch.Tensor,
             c: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        x = obs.to(torch.float64)
        # own state [s_x, s_y, delta, v, psi], then the ego's
        dx = x[:, 5] - x[:, 0]
        dy = x[:, 6] - x[:, 1]
        err = torch.atan2(dy, dx) - x[:, 4]
        err = torch.atan2(torch.sin(err), torch.cos(err))
        delta_target = torch.clamp(2.0 * err, -self.steer_max, self.steer_max)
        v_delta = 10.0 * (delta_target - x[:, 2])
        dist = torch.sqrt(dx * dx + dy * dy)
        v_target = torch.clamp(2.0 * dist, 0.0, 2.0)
        accel = 4.0 * (v_target - x[:, 3])
        a = torch.stack([v_delta, accel], 1)
        a = torch.max(torch.min(a, self.action_high), self.action_low)
        return a.to(obs.dtype), h, c


class DronePursuer(Pursuer):
    def __init__(self, scenario):
        super().__init__(scenario, 12, 3, "scripts/make_pursuer.py: PD pursuit of the ego")
        self.register_buffer("gain", torch.tensor([9.8, -9.8, 2.0], dtype=torch.float64))

    @torch.jit.export
    def step(self, k: int, obs: torch.Tensor, h: torch.Tensor,
             c: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        x = obs.to(torch.float64)
        # own state [vx, vy, vz, x, y, z], then the ego's
        accel = 2.25 * (x[:, 9:12] - x[:, 3:6]) - 3.0 * x[:, 0:3]
        a = accel / self.gain
        a = torch.max(torch.min(a, self.action_high), self.action_low)
        return a.to(obs.dtype), h, c


def main():
    parser = argparse.ArgumentParser(prog="make_pursuer.py",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("scenario", metavar="SCENARIO.yaml", help="a game's scenario file")
    parser.add_argument("out", metavar="OUT.pt", help="the TorchScript file to write")
    args = parser.parse_args()
    try:
        with open(args.scenario) as f:
            scenario = yaml.safe_load(f)
    except OSError as e:
        parser.error(f"cannot read {args.scenario}: {e.strerror}")
    games = {"vehicles": VehiclePursuer, "drones": DronePursuer}
    game = scenario.get("game")
    if game not in games:
        sys.exit(f"error: no pursuer for game '{game}' (have: {', '.join(games)})")
    module = torch.jit.script(games[game](scenario))
    module.save(args.out)
    print(f"written: {args.out} ({game} pursuer, scenario {scenario['name']})")


if __name__ == "__main__":
    main()
