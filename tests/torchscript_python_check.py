#!/usr/bin/python3
"""Loads an exported policy with torch.jit.load (no stlgame code), rolls it through the
episodes of a `stlgame eval --trajectories` CSV (observation at step t = [ego state_t,
opponent state_t], unscaled, the documented layout), prints the actions of episode 0 and
exits 1 unless every action equals the C++ one to 1e-6.

Usage: torchscript_python_check.py EGO.pt TRAJECTORIES.csv
"""
import csv
import sys

import torch


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: torchscript_python_check.py EGO.pt TRAJECTORIES.csv")
    m = torch.jit.load(sys.argv[1])
    with open(sys.argv[2], newline="") as f:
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
        ego = [r for r in rows if int(r["sample"]) == e and r["player"] == "ego"]
        opp = [r for r in rows if int(r["sample"]) == e and r["player"] == "opp"]
        k = int(ego[0]["ego_component"])
        h, c = m.initial_state(1)
        for t in range(len(ego) - 1):
            obs = torch.tensor([[float(ego[t][s]) for s in states] +
                                [float(opp[t][s]) for s in states]], dtype=torch.float64)
            a, h, c = m.step(k, obs, h, c)
            want = torch.tensor([float(ego[t][x]) for x in actions], dtype=torch.float64)
            worst = max(worst, (a[0].to(torch.float64) - want).abs().max().item())
            checked += 1
            if e == episodes[0]:
                print(f"t={t} component={k} action=" + " ".join(f"{v:.9f}" for v in a[0].tolist()))
    print(f"{len(episodes)} episodes, {checked} steps, max |python - C++| = {worst:.3g}")
    if not worst < 1e-6:
        sys.exit(1)


if __name__ == "__main__":
    main()
