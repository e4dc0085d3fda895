#!/usr/bin/env bash
# `stlgame meta-game` writes a run's restricted game, and it is the game the run solved:
# on a tiny --averaging nash run with two members per BR (--keep-restarts 2), the CSV of
# iteration k has 1 + 2k rows and columns of slots, entry (0, 0) is the logged
# U(avg, avg) of iteration 0 (both averages are the initial policies), and the Nash value
# it prints for iteration k is the logged U(avg, avg) of iteration k (the rollout of the
# two averages the LP gave, in float32).
# Usage: meta_game_test.sh STLGAME SCENARIO
set -u
bin=$1
scenario=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin" --threads 1 fsp --scenario "$scenario" --init 1 --iterations 3 --epochs 10 --restarts 2 \
  --keep-restarts 2 --averaging nash --seed 5 --hidden 8 --plot-samples 0 --no-plots \
  --out "$tmp/run" >/dev/null 2>"$tmp/fsp.log" || { cat "$tmp/fsp.log"; exit 1; }
fail=0
for k in 0 2 3; do
  "$bin" --threads 1 meta-game --run "$tmp/run" --iteration $k >"$tmp/out$k.txt" 2>"$tmp/err$k.txt" ||
    { cat "$tmp/err$k.txt"; exit 1; }
done
/usr/bin/python3 - "$tmp" <<'PY' || fail=1
import csv, json, re, sys
tmp = sys.argv[1]
history = json.load(open(f"{tmp}/run/state.json"))["history"]
ok = True
for k in (0, 2, 3):
    rows = list(csv.reader(open(f"{tmp}/run/meta_game_{k}.csv")))
    n = 1 + 2 * k
    if rows[0] != ["ego_slot"] + [str(j) for j in range(n)] or len(rows) != n + 1:
        print(f"FAIL iteration {k}: expected a {n} x {n} game with slot headers"); ok = False
        continue
    if [r[0] for r in rows[1:]] != [str(i) for i in range(n)] or any(len(r) != n + 1 for r in rows):
        print(f"FAIL iteration {k}: rows are not slots 0..{n - 1} with {n} values"); ok = False
    out = open(f"{tmp}/out{k}.txt").read()
    m = re.search(r"restricted Nash: value (-?[0-9.]+), support ego (\d+), opp (\d+)", out)
    if not m:
        print(f"FAIL iteration {k}: no Nash line in {out!r}"); ok = False
        continue
    if k < len(history):
        logged = history[k]["average_value"]
        if abs(float(m.group(1)) - logged) > 1e-5:
            print(f"FAIL iteration {k}: Nash value {m.group(1)}, logged U(avg, avg) {logged}"); ok = False
        support = (sum(w > 0 for w in history[k]["ego_average"]), sum(w > 0 for w in history[k]["opp_average"]))
        if (int(m.group(2)), int(m.group(3))) != support:
            print(f"FAIL iteration {k}: supports {m.group(2)}/{m.group(3)}, logged {support}"); ok = False
    if k == 0 and abs(float(rows[1][1]) - history[0]["average_value"]) > 1e-6:
        print(f"FAIL: entry (0, 0) {rows[1][1]}, logged U(pi_0, pi_0) {history[0]['average_value']}"); ok = False
sys.exit(0 if ok else 1)
PY
exit $fail
