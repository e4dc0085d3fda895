#!/usr/bin/python3
"""Plots of an FSP run folder: exploitability.png and trajectories.png.

Usage: scripts/plot_run.py RUN_DIR
Reads RUN_DIR/exploitability.csv, trajectories.csv and scenario.yaml (for the regions).
Vehicles get a top-down x-y plot; drones get the x-y and x-z projections.
"""
import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import yaml  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def plot_exploitability(run, rows):
    it = [int(r["iteration"]) for r in rows]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(it, [float(r["exploitability"]) for r in rows], label="exploitability E_k", lw=2)
    ax.plot(it, [float(r["gain_ego"]) for r in rows], label="gain ego", lw=1, alpha=0.7)
    ax.plot(it, [float(r["gain_opp"]) for r in rows], label="gain opponent", lw=1, alpha=0.7)
    ax.plot(it, [float(r["average_value"]) for r in rows], label="U(avg, avg)", lw=1, ls="--")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("FSP iteration")
    ax.set_ylabel("robustness")
    ax.set_title("Exploitability (a lower bound: BRs are approximate)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(run / "exploitability.png", dpi=120)
    plt.close(fig)


def draw_regions(ax, regions, axes):
    colors = {"red_circle": "red", "unsafe": "red"}
    for name, r in (regions or {}).items():
        color = colors.get(name, "green")
        if r["type"] == "box":
            lo = [r["low"][a] for a in axes]
            hi = [r["high"][a] for a in axes]
            ax.add_patch(Rectangle(lo, hi[0] - lo[0], hi[1] - lo[1], alpha=0.2, color=color))
            ax.text(lo[0], hi[1], name, fontsize=7)
        elif r["type"] == "circle" and axes == (0, 1):
            ax.add_patch(Circle(r["center"], r["radius"], alpha=0.2, color=color))
            ax.text(r["center"][0], r["center"][1], name, fontsize=7, ha="center")


def arena(regions, rows, view, margin=1.0):
    xs, ys = [], []
    for r in (regions or {}).values():
        if r["type"] == "box":
            xs += [r["low"][view[0]], r["high"][view[0]]]
            ys += [r["low"][view[1]], r["high"][view[1]]]
        elif view == (0, 1):
            xs += [r["center"][0] - r["radius"], r["center"][0] + r["radius"]]
            ys += [r["center"][1] - r["radius"], r["center"][1] + r["radius"]]
    names = "xyz"
    for p in rows:
        if int(p["t"]) == 0:
            xs.append(float(p[names[view[0]]]))
            ys.append(float(p[names[view[1]]]))
    return (min(xs) - margin, min(ys) - margin), (max(xs) + margin, max(ys) + margin)


def plot_trajectories(run, rows, scenario):
    samples = sorted({int(r["sample"]) for r in rows})
    dims = 3 if "z" in rows[0] else 2
    views = [(0, 1)] if dims == 2 else [(0, 1), (0, 2)]
    names = "xyz"
    fig, axs = plt.subplots(1, len(views), figsize=(5.5 * len(views), 5), squeeze=False)
    for ax, view in zip(axs[0], views):
        draw_regions(ax, scenario.get("regions"), view)
        for s in samples:
            for player, color in (("ego", "tab:blue"), ("opp", "tab:orange")):
                pts = [r for r in rows if int(r["sample"]) == s and r["player"] == player]
                xs = [float(p[names[view[0]]]) for p in pts]
                ys = [float(p[names[view[1]]]) for p in pts]
                ax.plot(xs, ys, color=color, alpha=0.6, lw=1)
                ax.plot(xs[0], ys[0], "o", color=color, ms=4)
        ax.set_xlabel(names[view[0]])
        ax.set_ylabel(names[view[1]])
        # Frame the arena (regions and start points, plus a margin): policies that leave
        # it run off the plot instead of shrinking the task to a dot.
        lo, hi = arena(scenario.get("regions"), rows, view)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
    rhos = sorted({(int(r["sample"]), float(r["rho"])) for r in rows})
    mean_rho = sum(r for _, r in rhos) / len(rhos)
    axs[0][0].set_title(f"average profile: ego (blue) vs opponent (orange), "
                        f"mean rho {mean_rho:.3f}", fontsize=9)
    fig.tight_layout()
    fig.savefig(run / "trajectories.png", dpi=120)
    plt.close(fig)


def main():
    parser = argparse.ArgumentParser(prog="plot_run.py", description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, metavar="RUN_DIR", help="an `stlgame fsp` run folder")
    run = parser.parse_args().run
    if not (run / "exploitability.csv").is_file():
        parser.error(f"{run / 'exploitability.csv'} does not exist")
    rows = read_csv(run / "exploitability.csv")
    if rows:
        plot_exploitability(run, rows)
    traj = run / "trajectories.csv"
    if traj.exists():
        scenario = yaml.safe_load((run / "scenario.yaml").read_text())
        plot_trajectories(run, read_csv(traj), scenario)


if __name__ == "__main__":
    main()
