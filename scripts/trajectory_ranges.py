#!/usr/bin/python3
"""The range of every state component in trajectories written by `stlgame eval --trajectories`.

Usage: scripts/trajectory_ranges.py TRAJECTORIES.csv [--bound NAME=LO,HI ...] [--tolerance T]
Prints one row per player and state component: its min and max over every sample of every
episode. With --bound (repeatable), also the share of that component's samples outside
[LO - T, HI + T], e.g. `--bound delta=-0.4189,0.4189` for the vehicles' steering limit.
Reads the CSV only; writes nothing.
"""
import argparse
import csv
import sys
from pathlib import Path

# Columns of the CSV that are not state components (`stlgame eval --trajectories`).
NOT_STATE = {"sample", "opponent", "ego_component", "opp_component", "rho", "t", "player"}


def parse_bound(text):
    name, sep, rest = text.partition("=")
    parts = rest.split(",")
    if not sep or not name or len(parts) != 2:
        raise ValueError(f"--bound wants NAME=LO,HI, not '{text}'")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"--bound {text}: LO and HI must be numbers") from None
    if not lo <= hi:
        raise ValueError(f"--bound {text}: LO must not exceed HI")
    return name, lo, hi


def state_columns(header):
    """The state components: every column after the fixed ones, up to the actions a0, a1, ..."""
    cols = []
    for c in header:
        if c in NOT_STATE:
            continue
        if c.startswith("a") and c[1:].isdigit():
            break
        cols.append(c)
    return cols


def ranges(rows, columns, bounds, tolerance):
    """{(player, column): (min, max, share outside its bound or None)}."""
    out = {}
    for player in sorted({r["player"] for r in rows}):
        values = {c: [float(r[c]) for r in rows if r["player"] == player] for c in columns}
        for c in columns:
            v = values[c]
            outside = None
            if c in bounds:
                lo, hi = bounds[c]
                outside = sum(x < lo - tolerance or x > hi + tolerance for x in v) / len(v)
            out[(player, c)] = (min(v), max(v), outside)
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("csv")
    p.add_argument("--bound", action="append", default=[], metavar="NAME=LO,HI")
    p.add_argument("--tolerance", type=float, default=1e-6,
                   help="slack on each bound (float32 states print as doubles; default 1e-6)")
    a = p.parse_args()
    if not Path(a.csv).is_file():
        p.error(f"{a.csv} does not exist")
    bounds = {}
    try:
        for b in a.bound:
            name, lo, hi = parse_bound(b)
            bounds[name] = (lo, hi)
    except ValueError as e:
        p.error(str(e))
    with open(a.csv, newline="") as f:
        reader = csv.DictReader(f)
        header = reader.fieldnames or []
        rows = list(reader)
    if "player" not in header:
        p.error(f"{a.csv} is not a trajectories CSV of `stlgame eval` (no 'player' column)")
    columns = state_columns(header)
    unknown = sorted(set(bounds) - set(columns))
    if unknown:
        p.error(f"--bound names {', '.join(unknown)}, not a state column of {a.csv} "
                f"(it has: {', '.join(columns)})")
    if not rows:
        p.error(f"{a.csv} has no samples")
    print("| player | component | min | max | outside its bound |")
    print("|---|---|---|---|---|")
    for (player, c), (lo, hi, outside) in ranges(rows, columns, bounds, a.tolerance).items():
        share = "" if outside is None else f"{100 * outside:.1f}%"
        print(f"| {player} | {c} | {lo:.4f} | {hi:.4f} | {share} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
