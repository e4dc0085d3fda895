#!/usr/bin/python3
"""The Table 1 markdown of benchmarks/table1_experiment.sh: our numbers beside the paper's.

Usage: benchmarks/table1.py GAME OUT_DIR ITERS RUN0 RUN1 [--br-flags="FLAGS"]
(prints markdown on stdout; FLAGS are the extra `stlgame br` flags of the BR, which the
table names with its command)
Reads OUT_DIR/{nash,br}_{seen,unseen}.json (written by `stlgame eval`), OUT_DIR/br.log,
OUT_DIR/times.txt, and RUN0 and RUN1's summary.json and config.yaml: the runs' settings
are named as their config.yaml records them, and two runs whose settings differ in
anything but the seed are refused.
"""
import argparse
import json
import yaml
from pathlib import Path

# The paper's Table 1 (Yang et al., L4DC 2025): (rho mean, rho std, satisfaction rate %).
PAPER = {
    "vehicles": {"nash": {"seen": (-0.06, 0.12, 18.7), "unseen": (-0.12, 0.17, 16.7)},
                 "br": {"seen": (-0.02, 0.02, 20.0), "unseen": (-0.21, 0.24, 2.0)}},
    "drones": {"nash": {"seen": (0.10, 0.06, 94.7), "unseen": (0.01, 0.27, 88.0)},
               "br": {"seen": (0.09, 0.05, 96.0), "unseen": (-0.73, 0.16, 0.0)}},
}


def main():
    parser = argparse.ArgumentParser(prog="table1.py", description=__doc__.splitlines()[0])
    parser.add_argument("game", choices=sorted(PAPER))
    parser.add_argument("out", type=Path, metavar="OUT_DIR")
    parser.add_argument("iters", type=int, metavar="ITERS")
    parser.add_argument("runs", type=Path, nargs=2, metavar="RUN")
    parser.add_argument("--br-flags", default="", metavar="FLAGS",
                        help="the extra flags of `stlgame br` (default: none)")
    args = parser.parse_args()
    game, out, iters, runs = args.game, args.out, args.iters, args.runs
    needed = [out / f"{p}_{s}.json" for p in ("nash", "br") for s in ("seen", "unseen")]
    needed += [out / "br.log", out / "times.txt"]
    needed += [r / f for r in runs for f in ("summary.json", "config.yaml")]
    for path in needed:
        if not path.is_file():
            parser.error(f"{path} does not exist")
    configs = [yaml.safe_load((r / "config.yaml").read_text()) for r in runs]
    differ = sorted(k for k in set(configs[0]) | set(configs[1])
                    if k != "seed" and configs[0].get(k) != configs[1].get(k))
    if differ:
        parser.error(f"{runs[0]} and {runs[1]} differ in {', '.join(differ)} "
                     f"(their config.yaml): Table 1 compares runs of one setting")
    res = {(p, s): json.loads((out / f"{p}_{s}.json").read_text())
           for p in ("nash", "br") for s in ("seen", "unseen")}
    lines = [f"| policy | seen rho | seen rate | unseen rho | unseen rate | "
             f"paper seen rho | paper seen rate | paper unseen rho | paper unseen rate |",
             "|---|---|---|---|---|---|---|---|---|"]
    for p, name in (("nash", "Nash"), ("br", "BR")):
        cells = [name]
        for s in ("seen", "unseen"):
            j = res[(p, s)]
            cells += [f"{j['rho_mean']:.2f} ± {j['rho_std']:.2f}",
                      f"{100 * j['satisfaction_rate']:.1f}%"]
        for s in ("seen", "unseen"):
            m, sd, rate = PAPER[game][p][s]
            cells += [f"{m:.2f} ± {sd:.2f}", f"{rate:.1f}%"]
        lines.append("| " + " | ".join(cells) + " |")
    print(f"Table 1, {game}, initial pair 0, FSP {iters} iterations; 150 episodes per cell, "
          f"opponent noise U(-0.25, 0.25).\n")
    print("\n".join(lines))
    print("\nUnseen opponents, per group (episodes split evenly):\n")
    print("| group | Nash rho | Nash rate | BR rho | BR rate |")
    print("|---|---|---|---|---|")
    for i, o in enumerate(res[("nash", "unseen")]["opp"]):
        b = res[("br", "unseen")]["opp"][i]
        print(f"| `{o['policy']}` ({o['episodes']} ep.) | {o['rho_mean']:.2f} ± {o['rho_std']:.2f} "
              f"| {100 * o['satisfaction_rate']:.1f}% | {b['rho_mean']:.2f} ± {b['rho_std']:.2f} "
              f"| {100 * b['satisfaction_rate']:.1f}% |")
    print()
    keys = ("averaging", "epochs", "restarts", "warm_start", "warm_start_from",
            "warm_start_members", "keep_restarts", "nash_equilibria", "opponent_samples",
            "temperature", "hidden")
    def text(v):  # as config.yaml writes it
        return str(v).lower() if isinstance(v, bool) else str(v)
    settings = ", ".join(f"{k} {text(configs[0][k])}" for k in keys if k in configs[0])
    print(f"- FSP runs, seeds 0 and 1, with these settings among the rest of their "
          f"config.yaml: {settings}.")
    for seed, run in enumerate(runs):
        s = json.loads((run / "summary.json").read_text())
        f = s.get("final", {})
        print(f"- FSP `{run}` (seed {seed}): {s['iterations_done']} iterations, final logged "
              f"exploitability {f.get('exploitability', float('nan')):.3f}, "
              f"U(avg, avg) {f.get('average_value', float('nan')):.3f}, "
              f"{s.get('total_wall_seconds', float('nan')):.0f} s of iteration wall time.")
    br = (out / "br.log").read_text().strip().splitlines()
    br_flags = f" {args.br_flags}" if args.br_flags else ""
    print(f"- BR: `stlgame br --run RUN0 --role ego --against brs=1-{iters // 2} --seed 1"
          f"{br_flags}`: {br[0] if br else 'br.log is empty'}")
    times = (out / "times.txt").read_text().split("\n")
    print("- Wall times of this invocation: " +
          ", ".join(t for t in times if t.strip()) + ".")


if __name__ == "__main__":
    main()
