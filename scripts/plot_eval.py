#!/usr/bin/python3
"""Trajectories written by `stlgame eval --trajectories` drawn over the scenario's regions.

Usage: scripts/plot_eval.py --scenario S.yaml --out FIG.png CSV [CSV ...]
                            [--title TITLE] [--titles T1 T2 ...]   (CSVs before --titles)
One column per CSV (the paper's Figure 4 is four of them side by side). Vehicles get the
x-y view; drones get x-y above x-z. Ego blue, opponent orange, dots at the start; a
dashed ego line is an episode with rho < 0.
"""
import argparse
import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import yaml  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from plot_run import arena, draw_regions  # noqa: E402


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--title", default="")
    p.add_argument("--titles", nargs="*", default=[])
    p.add_argument("csv", nargs="+")
    a = p.parse_args()
    for path in [a.scenario] + a.csv:
        if not Path(path).is_file():
            p.error(f"{path} does not exist")
    if a.titles and len(a.titles) != len(a.csv):
        p.error(f"--titles has {len(a.titles)} entries for {len(a.csv)} CSV files")
    scenario = yaml.safe_load(Path(a.scenario).read_text())
    data = [read_csv(c) for c in a.csv]
    for path, rows in zip(a.csv, data):
        if not rows:
            p.error(f"{path} has no trajectory rows")
    dims = 3 if "z" in data[0][0] else 2
    views = [(0, 1)] if dims == 2 else [(0, 1), (0, 2)]
    names = "xyz"
    fig, axs = plt.subplots(len(views), len(data), figsize=(4.6 * len(data), 4.4 * len(views)),
                            squeeze=False)
    for col, rows in enumerate(data):
        samples = sorted({int(r["sample"]) for r in rows})
        rho = {int(r["sample"]): float(r["rho"]) for r in rows}
        for row, view in enumerate(views):
            ax = axs[row][col]
            draw_regions(ax, scenario.get("regions"), view)
            for s in samples:
                for player, color in (("ego", "tab:blue"), ("opp", "tab:orange")):
                    pts = [r for r in rows if int(r["sample"]) == s and r["player"] == player]
                    xs = [float(q[names[view[0]]]) for q in pts]
                    ys = [float(q[names[view[1]]]) for q in pts]
                    ls = "--" if player == "ego" and rho[s] < 0 else "-"
                    ax.plot(xs, ys, color=color, alpha=0.6, lw=1, ls=ls)
                    ax.plot(xs[0], ys[0], "o", color=color, ms=4)
            lo, hi = arena(scenario.get("regions"), rows, view)
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
            ax.set_aspect("equal")
            ax.set_xlabel(names[view[0]])
            ax.set_ylabel(names[view[1]])
            if row == 0:
                mean = sum(rho.values()) / len(rho)
                rate = sum(1 for v in rho.values() if v >= 0) / len(rho)
                head = a.titles[col] if col < len(a.titles) else (a.title if len(data) == 1 else "")
                ax.set_title(f"{head}\n{len(samples)} samples: mean rho {mean:.3f}, "
                             f"rho>=0 {100 * rate:.0f}%", fontsize=9)
    if a.title and len(data) > 1:
        fig.suptitle(a.title, fontsize=10)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
