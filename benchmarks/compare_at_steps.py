#!/usr/bin/python3
"""Compares two FSP runs of one pair at the same simulation budget.

Usage: compare_at_steps.py RUN_A (RUN_B | --budget STEPS) [--window W]
Finds the first iteration of RUN_A whose cumulative simulated steps reach RUN_B's total
(from the exploitability.csv files), or STEPS, and prints the mean logged exploitability
of RUN_A over the W iterations (default 10) that end there, and RUN_B's over its last W.
A variant that costs more per iteration is judged at equal compute this way; --budget
takes the total of a run whose folder is gone (from the table in docs/results.md).
"""
import argparse
import csv
import statistics
from pathlib import Path


def read_rows(parser, d):
    path = Path(d) / "exploitability.csv"
    if not path.is_file():
        parser.error(f"{path} does not exist")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        parser.error(f"{path} has no iterations")
    return rows


def window_mean(rows, end, w):
    return statistics.mean(float(r["exploitability"]) for r in rows[max(0, end - w + 1):end + 1])


def main():
    parser = argparse.ArgumentParser(prog="compare_at_steps.py",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("run_a", metavar="RUN_A", help="run folder judged at RUN_B's budget")
    parser.add_argument("run_b", metavar="RUN_B", nargs="?",
                        help="run folder whose total budget is used")
    parser.add_argument("--budget", type=int, help="a budget in simulated steps instead of RUN_B's")
    parser.add_argument("--window", type=int, default=10, help="iterations averaged (default 10)")
    args = parser.parse_args()
    if args.window < 1:
        parser.error("--window must be >= 1")
    if (args.run_b is None) == (args.budget is None):
        parser.error("give RUN_B or --budget STEPS, not both or neither")
    if args.budget is not None and args.budget < 1:
        parser.error("--budget must be >= 1")
    a = read_rows(parser, args.run_a)
    b = read_rows(parser, args.run_b) if args.run_b else None
    budget = int(b[-1]["cumulative_simulated_steps"]) if b else args.budget
    source = args.run_b if b else "--budget"
    k = next((i for i, r in enumerate(a) if int(r["cumulative_simulated_steps"]) >= budget), None)
    if k is None:
        parser.error(f"{args.run_a} never reaches {source}'s {budget:,} steps "
                     f"(it ends at {int(a[-1]['cumulative_simulated_steps']):,})")
    print(f"budget {budget:,} steps ({args.run_b + f', {len(b)} iterations' if b else 'given'})")
    print(f"{args.run_a}: reaches it at iteration {k}; mean E over iterations "
          f"{max(0, k - args.window + 1)}..{k}: {window_mean(a, k, args.window):.3f}")
    if b is None:
        return
    print(f"{args.run_b}: mean E over iterations {max(0, len(b) - args.window)}..{len(b) - 1}: "
          f"{window_mean(b, len(b) - 1, args.window):.3f}")


if __name__ == "__main__":
    main()
