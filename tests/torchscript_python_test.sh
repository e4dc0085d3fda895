#!/usr/bin/env bash
# TorchScript files outside the framework: a tiny float64 run, its final ego average
# exported; the C++ evaluation writes its episodes (states and actions) to a CSV, and
# tests/torchscript_python_check.py steps the exported file with Debian's python3-torch
# over the same observations and must print the same actions. A hand-written Python
# pursuer (scripts/make_pursuer.py) must play in `stlgame eval` as an opponent, acting as
# its Python source does.
# Usage: torchscript_python_test.sh STLGAME SOURCE_DIR
set -eu
bin=$1
src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin" --threads 1 fsp --scenario "$src/configs/vehicles.yaml" --init 0 --iterations 2 \
  --epochs 3 --restarts 1 --hidden 8 --dtype float64 --plot-samples 0 --no-plots \
  --out "$tmp/run" >/dev/null 2>&1
"$bin" export --run "$tmp/run" --role ego --out "$tmp/ego.pt"
"$bin" --threads 1 eval --scenario "$src/configs/vehicles.yaml" --ego "$tmp/run:avg" \
  --opp "$tmp/run:avg" --episodes 6 --opp-noise 0.25 --seed 3 --plot-samples 6 \
  --trajectories "$tmp/traj.csv"
/usr/bin/python3 "$src/tests/torchscript_python_check.py" "$tmp/ego.pt" "$tmp/traj.csv"
/usr/bin/python3 "$src/scripts/make_pursuer.py" "$src/configs/vehicles.yaml" "$tmp/pursuer.pt"
# The pursuer, played by the C++ eval, must act as its Python source does on the same
# observations, the way the exported ego does above.
"$bin" --threads 1 eval --scenario "$src/configs/vehicles.yaml" --ego "$tmp/ego.pt" \
  --opp "$tmp/pursuer.pt" --episodes 4 --plot-samples 4 --trajectories "$tmp/pursuit.csv"
/usr/bin/python3 "$src/tests/torchscript_python_check.py" "$tmp/pursuer.pt" "$tmp/pursuit.csv" \
  --role opp
# eval's statistics recomputed from its own per-episode CSV: mean, population std,
# P(rho >= 0), min, max, overall and per opponent (episode e plays opponent e mod 2).
"$bin" --threads 1 eval --scenario "$src/configs/vehicles.yaml" --ego "$tmp/ego.pt" \
  --opp "$tmp/pursuer.pt" --opp "$tmp/run:br=1" --episodes 7 --opp-noise 0.25 --seed 5 \
  --plot-samples 7 --trajectories "$tmp/stats.csv" --out "$tmp/stats.json" >/dev/null
/usr/bin/python3 - "$tmp/stats.csv" "$tmp/stats.json" <<'PY'
import csv, json, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
j = json.load(open(sys.argv[2]))
rho = {}
for r in rows:
    rho[int(r["sample"])] = (int(r["opponent"]), float(r["rho"]))
assert sorted(rho) == list(range(7)), sorted(rho)
assert all(o == e % 2 for e, (o, _) in rho.items()), rho
def check(stats, values, what):
    expected = {"episodes": len(values), "rho_mean": statistics.mean(values),
                "rho_std": statistics.pstdev(values),
                "satisfaction_rate": sum(v >= 0 for v in values) / len(values),
                "rho_min": min(values), "rho_max": max(values)}
    for key, want in expected.items():
        assert abs(stats[key] - want) <= 1e-12 * (1 + abs(want)), (what, key, stats[key], want)
check(j, [v for _, v in rho.values()], "all")
for k in range(2):
    check(j["opp"][k], [v for o, v in rho.values() if o == k], f"opp {k}")
print("ok: eval statistics match its per-episode CSV")
PY
# --init-noise s: every episode starts from the pair's states plus N(0, (s * scale)^2) in
# each state component of both players; without it, from the pair's states exactly.
"$bin" --threads 1 eval --scenario "$src/configs/vehicles.yaml" --init 0 --ego "$tmp/ego.pt" \
  --opp "$tmp/run:avg" --episodes 200 --init-noise 0.05 --seed 4 --plot-samples 200 \
  --trajectories "$tmp/init_noise.csv" --out "$tmp/init_noise.json" >/dev/null
/usr/bin/python3 - "$src/configs/vehicles.yaml" "$tmp/init_noise.csv" "$tmp/init_noise.json" \
  "$tmp/stats.csv" <<'PY'
import csv, json, statistics, sys, yaml
cfg = yaml.safe_load(open(sys.argv[1]))
pair, scale = cfg["initial_conditions"][0], cfg["observation_scale"]
names = ["x", "y", "delta", "v", "psi"]
def starts(path):
    return [r for r in csv.DictReader(open(path)) if r["t"] == "0"]
rows = starts(sys.argv[2])
assert len(rows) == 400, len(rows)
assert json.load(open(sys.argv[3]))["init_noise"] == 0.05
for i, name in enumerate(names):
    z = [(float(r[name]) - pair[r["player"]][i]) / scale[i] for r in rows]
    assert abs(statistics.mean(z)) < 0.01, (name, statistics.mean(z))
    assert 0.045 < statistics.pstdev(z) < 0.055, (name, statistics.pstdev(z))
for r in starts(sys.argv[4]):  # the run without --init-noise (init 0)
    assert all(float(r[n]) == pair[r["player"]][i] for i, n in enumerate(names)), r
print("ok: eval --init-noise perturbs the initial states by the asked std")
PY
echo "ok"
