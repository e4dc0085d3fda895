#!/usr/bin/env python3
"""Tail average of a run's averages: the mean of the averages of iterations K-W+1..K.

    benchmarks/tail_weights.py RUN --iteration K --window W --out FILE.csv

Every iteration's averages are weights over the populations of that iteration, and the
populations only grow, so the mean is a mixture over the populations of iteration K,
written in the 'slot,ego,opp' form that `stlgame exploit --weights`, `eval
DIR:weights=FILE` and `export --weights` read. Iteration K = the run's length is its
final averages (state.json's weights); earlier ones are the averages logged in its
history, the ones that iteration's BRs were trained against.

In a zero-sum game a profile's exploitability is the sum of the best answers' values
against each player's mixture (the U(avg, avg) terms cancel), each a maximum of linear
functions, so it is convex in the profile: the tail average is never more exploitable
than the mean exploitability of the iterates it averages (docs/fsp.md, "Smoothed
averages").
"""
import argparse
import json
import os
import sys


def averages(state, k):
    """The (ego, opp) averages of iteration k of a run whose state is `state`."""
    done = len(state["history"])
    if k == done:
        return state["ego_weights"], state["opp_weights"]
    entry = state["history"][k]
    if not entry.get("ego_average"):
        sys.exit(f"tail_weights.py: iteration {k} has no logged averages (a state file "
                 "written before they were logged)")
    return entry["ego_average"], entry["opp_average"]


def tail_weights(state, k, window):
    done = len(state["history"])
    if not 0 <= k <= done:
        sys.exit(f"tail_weights.py: --iteration {k} is outside the run's 0..{done}")
    if window < 1 or window > k + 1:
        sys.exit(f"tail_weights.py: --window {window} must be in 1..{k + 1} (iterations 0..{k})")
    last_ego, last_opp = averages(state, k)
    n = len(last_ego)
    ego, opp = [0.0] * n, [0.0] * n
    for i in range(k - window + 1, k + 1):
        e, o = averages(state, i)
        if len(e) > n or len(o) > n:
            sys.exit(f"tail_weights.py: iteration {i} has more members than iteration {k}")
        for j, w in enumerate(e):
            ego[j] += w / window
        for j, w in enumerate(o):
            opp[j] += w / window
    return ego, opp


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", help="run folder (reads RUN/state.json)")
    p.add_argument("--iteration", type=int, default=None,
                   help="the last averaged iteration K (default: the run's final averages)")
    p.add_argument("--window", type=int, required=True, help="W: iterations averaged")
    p.add_argument("--out", required=True, help="CSV 'slot,ego,opp' to write")
    args = p.parse_args()
    path = os.path.join(args.run, "state.json")
    try:
        with open(path) as f:
            state = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"tail_weights.py: cannot read {path}: {e}")
    k = len(state["history"]) if args.iteration is None else args.iteration
    ego, opp = tail_weights(state, k, args.window)
    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        f.write("slot,ego,opp\n")
        for j, (e, o) in enumerate(zip(ego, opp)):
            f.write(f"{j},{e:.17g},{o:.17g}\n")
    os.replace(tmp, args.out)
    played = sum(1 for w in ego if w > 0), sum(1 for w in opp if w > 0)
    print(f"{args.out}: iterations {k - args.window + 1}..{k}, {len(ego)} slots, "
          f"{played[0]} ego and {played[1]} opp members played")


if __name__ == "__main__":
    main()
