#!/usr/bin/python3
"""Loads a TorchScript policy with torch.jit.load (no stlgame code), rolls it through the
episodes of a `stlgame eval --trajectories` CSV (observation at step t = [own state_t,
other's state_t], unscaled, the documented layout), prints the actions of episode 0 and
exits 1 unless every action equals the C++ one to 1e-6. The policy plays the ego, or with
`--role opp` the opponent.

Usage: torchscript_python_check.py POLICY.pt TRAJECTORIES.csv [--role ego|opp]
"""
import argparse
import csv
import sys

import torch


def main():
    p = argparse.ArgumentParser(prog="torchscript_python_check.py",
                                description="Replays the episodes of `stlgame eval "
                                "--trajectories` through a TorchScript policy in Python; exits 1 "
                                "unless every action matches the C++ one to 1e-6.")
    p.add_argument("policy", help="TorchScript policy file (.pt)")
    p.add_argument("trajectories", help="CSV written by `stlgame eval --trajectories`")
    p.add_argument("--role", choices=("ego", "opp"), default="ego",
                   help="the player whose actions the policy must reproduce (default ego)")
    args = p.parse_args()
    role = args.role
    other_role = "opp" if role == "ego" else "ego"
    m = torch.jit.load(args.policy)
    with open(args.trajectories, newline="") as f:
        rows = list(csv.DictReader(f))
    n = m.obs_dim // 2
    fields = list(rows[0].keys())
    states = fields[7:7 + n]
    actions = fields[7 + n:7 + n + m.action_dim]
    assert len(actions) == m.action_dim, fields
    episodes = sorted({int(r["sample"]) for r in rows})
    worst = 0.0
    checked = 0
    for e in episodes:
        own = [r for r in rows if int(r["sample"]) == e and r["player"] == role]
        other = [r for r in rows if int(r["sample"]) == e and r["player"] == other_role]
        k = int(own[0][f"{role}_component"])
        h, c = m.initial_state(1)
        for t in range(len(own) - 1):
            obs = torch.tensor([[float(own[t][s]) for s in states] +
                                [float(other[t][s]) for s in states]], dtype=torch.float64)
            a, h, c = m.step(k, obs, h, c)
            want = torch.tensor([float(own[t][x]) for x in actions], dtype=torch.float64)
            worst = max(worst, (a[0].to(torch.float64) - want).abs().max().item())
            checked += 1
            if e == episodes[0]:
                print(f"t={t} component={k} action=" + " ".join(f"{v:.9f}" for v in a[0].tolist()))
    print(f"{role}: {len(episodes)} episodes, {checked} steps, max |python - C++| = {worst:.3g}")
    if not worst < 1e-6:
        sys.exit(1)


if __name__ == "__main__":
    main()
