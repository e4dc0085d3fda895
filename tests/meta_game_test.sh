#!/usr/bin/env bash
# `stlgame meta-game` writes a run's restricted game, and it is the game the run solved:
# on a tiny --averaging nash run with two members per BR (--keep-restarts 2), the CSV of
# iteration k has 1 + 2k rows and columns of slots, entry (0, 0) is the logged
# U(avg, avg) of iteration 0 (both averages are the initial policies), and the Nash value
# it prints for iteration k is the logged U(avg, avg) of iteration k (the rollout of the
# two averages the LP gave, in float32). --weights-out writes those averages, and `exploit
# --weights` of them gives the check of the run's own averages; --nash-equilibria 4 writes
# another equilibrium of the same value. A run with --nash-equilibria 3 logs the means of 3
# equilibria as its averages, and meta-game finds the same ones. `exploit --tail 2` checks
# the mean of the last two averages and records it, and `export --tail` and `eval
# RUN:avg=I-J` select that mean. `meta-game --entropy-gap` writes an entropy-regularized
# equilibrium whose gap in the game's CSV is the one it prints. `exploit --best-of W` and
# `export --best-of W` take the iteration of the lowest logged exploitability of the last W,
# and fsp names that of the last min(10, done) in summary.json and in its last lines.
# Usage: meta_game_test.sh STLGAME SCENARIO
set -u
bin=$1
scenario=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin" --threads 1 fsp --scenario "$scenario" --init 1 --iterations 3 --epochs 10 --restarts 2 \
  --keep-restarts 2 --averaging nash --seed 5 --hidden 8 --plot-samples 0 --no-plots \
  --out "$tmp/run" >"$tmp/fsp.out" 2>"$tmp/fsp.log" || { cat "$tmp/fsp.log"; exit 1; }
fail=0
# --best-of 2: the iteration of the lowest logged exploitability among 1 and 2, for exploit and
# export alike (checked against exploitability.csv below)
"$bin" --threads 1 exploit --run "$tmp/run" --best-of 2 --epochs 1 --restarts 1 \
  --out "$tmp/best.json" >/dev/null 2>"$tmp/best.log" || { cat "$tmp/best.log"; exit 1; }
"$bin" --threads 1 export --run "$tmp/run" --role ego --best-of 2 --out "$tmp/best.pt" \
  >"$tmp/best_export.txt" 2>&1 || { cat "$tmp/best_export.txt"; exit 1; }
for k in 0 2 3; do
  "$bin" --threads 1 meta-game --run "$tmp/run" --iteration $k >"$tmp/out$k.txt" 2>"$tmp/err$k.txt" ||
    { cat "$tmp/err$k.txt"; exit 1; }
done
"$bin" --threads 1 meta-game --run "$tmp/run" --weights-out "$tmp/w1.csv" \
  --pure-weights-out "$tmp/p1.csv" >"$tmp/w1.txt" 2>&1 || { cat "$tmp/w1.txt"; exit 1; }
# the two pure members play each other: eval gives their entry of the game
"$bin" --threads 1 eval --scenario "$scenario" --init 1 --ego "$tmp/run:weights=$tmp/p1.csv" \
  --opp "$tmp/run:weights=$tmp/p1.csv" --episodes 4 --out "$tmp/eval_pure.json" >/dev/null \
  2>"$tmp/eval_pure.log" || { cat "$tmp/eval_pure.log"; exit 1; }
"$bin" --threads 1 meta-game --run "$tmp/run" --nash-equilibria 4 --weights-out "$tmp/w4.csv" \
  >"$tmp/w4.txt" 2>&1 || { cat "$tmp/w4.txt"; exit 1; }
# --entropy-gap 0.01: the entropy-regularized equilibrium of the final game, as weights
"$bin" --threads 1 meta-game --run "$tmp/run" --entropy-gap 0.01 --weights-out "$tmp/we.csv" \
  >"$tmp/we.txt" 2>&1 || { cat "$tmp/we.txt"; exit 1; }
# a run whose averages are entropy-regularized equilibria of gap 0.01: meta-game, by
# default, finds its final averages and says so
"$bin" --threads 1 fsp --scenario "$scenario" --init 1 --iterations 2 --epochs 10 --restarts 2 \
  --keep-restarts 2 --averaging nash --nash-entropy-gap 0.01 --seed 5 --hidden 8 --plot-samples 0 \
  --no-plots --out "$tmp/rune" >/dev/null 2>"$tmp/fspe.log" || { cat "$tmp/fspe.log"; exit 1; }
"$bin" --threads 1 meta-game --run "$tmp/rune" --weights-out "$tmp/wre.csv" >"$tmp/wre.txt" \
  2>"$tmp/wre.log" || { cat "$tmp/wre.log"; exit 1; }
grep -q "the run's averages are the entropy-regularized equilibrium of gap 0.01" "$tmp/wre.log" ||
  { echo "FAIL meta-game of a --nash-entropy-gap run: no note in $(cat "$tmp/wre.log")"; exit 1; }
# a run whose averages are means of 3 equilibria: meta-game of iteration 1 finds them
"$bin" --threads 1 fsp --scenario "$scenario" --init 1 --iterations 2 --epochs 10 --restarts 2 \
  --keep-restarts 2 --averaging nash --nash-equilibria 3 --seed 5 --hidden 8 --plot-samples 0 \
  --no-plots --out "$tmp/run3" >/dev/null 2>"$tmp/fsp3.log" || { cat "$tmp/fsp3.log"; exit 1; }
"$bin" --threads 1 meta-game --run "$tmp/run3" --iteration 1 --weights-out "$tmp/w3.csv" \
  >"$tmp/w3.txt" 2>&1 || { cat "$tmp/w3.txt"; exit 1; }
# the same mixture as a selection: eval RUN:weights=FILE plays what RUN:avg plays, and
# export --weights writes it
for sel in avg weights="$tmp/w1.csv"; do
  "$bin" --threads 1 eval --scenario "$scenario" --init 1 --ego "$tmp/run:$sel" --opp "$tmp/run:avg" \
    --episodes 32 --out "$tmp/eval_${sel%%=*}.json" >/dev/null 2>"$tmp/eval.log" ||
    { cat "$tmp/eval.log"; exit 1; }
done
"$bin" --threads 1 export --run "$tmp/run" --role ego --weights "$tmp/w1.csv" --out "$tmp/ego_w.pt" \
  >"$tmp/export.txt" 2>&1 || { cat "$tmp/export.txt"; exit 1; }
grep -q "the mixture of $tmp/w1.csv" "$tmp/export.txt" || { echo "FAIL export --weights: $(cat "$tmp/export.txt")"; exit 1; }
for w in own w1; do
  flags=()
  [ $w = w1 ] && flags=(--weights "$tmp/w1.csv")
  "$bin" --threads 1 exploit --run "$tmp/run" --epochs 5 --restarts 1 "${flags[@]}" \
    --out "$tmp/exploit_$w.json" >/dev/null 2>"$tmp/exploit_$w.log" ||
    { cat "$tmp/exploit_$w.log"; exit 1; }
done
# --tail 2: the mean of the averages of iterations 2 and 3, in exploit, export and eval
"$bin" --threads 1 exploit --run "$tmp/run" --epochs 5 --restarts 1 --tail 2 \
  --out "$tmp/exploit_tail2.json" >/dev/null 2>"$tmp/exploit_tail2.log" ||
  { cat "$tmp/exploit_tail2.log"; exit 1; }
grep -q "against the mean of the averages of iterations 2..3" "$tmp/exploit_tail2.log" ||
  { echo "FAIL exploit --tail 2: $(cat "$tmp/exploit_tail2.log")"; exit 1; }
"$bin" --threads 1 export --run "$tmp/run" --role opp --tail 2 --out "$tmp/opp_tail.pt" \
  >"$tmp/export_tail.txt" 2>&1 || { cat "$tmp/export_tail.txt"; exit 1; }
grep -q "avg=2-3 (opp, the mean of the averages of iterations 2..3)" "$tmp/export_tail.txt" ||
  { echo "FAIL export --tail 2: $(cat "$tmp/export_tail.txt")"; exit 1; }
"$bin" --threads 1 eval --scenario "$scenario" --init 1 --ego "$tmp/run:avg=2-3" --opp "$tmp/run:avg" \
  --episodes 4 --out "$tmp/eval_tail.json" >/dev/null 2>"$tmp/eval_tail.log" ||
  { cat "$tmp/eval_tail.log"; exit 1; }
# benchmarks/informed_br.sh: one opp BR against the ego's final average, one per member
STLGAME=$bin "$(dirname "$0")/../benchmarks/informed_br.sh" "$tmp/run" opp --epochs 2 --restarts 1 \
  >"$tmp/informed.txt" 2>"$tmp/informed.log" || { cat "$tmp/informed.log"; exit 1; }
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
# the final averages (iteration 3), as --weights-out writes them
state = json.load(open(f"{tmp}/run/state.json"))
w1 = list(csv.reader(open(f"{tmp}/w1.csv")))
if w1[0] != ["slot", "ego", "opp"] or [r[0] for r in w1[1:]] != [str(i) for i in range(7)]:
    print(f"FAIL --weights-out: not 'slot,ego,opp' with slots 0..6: {w1[:2]}"); ok = False
elif [float(r[1]) for r in w1[1:]] != state["ego_weights"] or [float(r[2]) for r in w1[1:]] != state["opp_weights"]:
    print("FAIL --weights-out: the weights are not the run's final averages"); ok = False
own, given = (json.load(open(f"{tmp}/exploit_{w}.json")) for w in ("own", "w1"))
if given["exploitability"] != own["exploitability"] or given["weights"] != f"{tmp}/w1.csv":
    print(f"FAIL exploit --weights: {given['exploitability']} (weights {given['weights']}) against {own['exploitability']} for the run's averages"); ok = False
if given["logged_exploitability"] is not None:
    print("FAIL exploit --weights: a logged exploitability for weights the run did not log"); ok = False
# --entropy-gap: the printed gap is that of the written weights in the game's CSV (what the
# best pure deviations gain against them, together), within 1% below 0.01, and its value is
# theirs
me = re.search(r"entropy-regularized equilibrium: temperature ([0-9.e-]+), gap ([0-9.]+), value (-?[0-9.]+), support ego (\d+), opp (\d+)", open(f"{tmp}/we.txt").read())
we = [(float(r[1]), float(r[2])) for r in list(csv.reader(open(f"{tmp}/we.csv")))[1:]]
g3 = [[float(x) for x in r[1:]] for r in list(csv.reader(open(f"{tmp}/run/meta_game_3.csv")))[1:]]
if not me or len(we) != 7:
    print(f"FAIL --entropy-gap: {open(f'{tmp}/we.txt').read()!r}"); ok = False
else:
    ex, ey = [w[0] for w in we], [w[1] for w in we]
    row_pay = [sum(g3[i][j] * ey[j] for j in range(7)) for i in range(7)]
    col_pay = [sum(g3[i][j] * ex[i] for i in range(7)) for j in range(7)]
    gap = max(row_pay) - min(col_pay)
    value = sum(ex[i] * row_pay[i] for i in range(7))
    if abs(gap - float(me.group(2))) > 2e-6 or not 0.0099 - 2e-6 <= gap <= 0.01 + 2e-6:
        print(f"FAIL --entropy-gap: gap {gap} from the weights, printed {me.group(2)}"); ok = False
    if abs(value - float(me.group(3))) > 2e-6:
        print(f"FAIL --entropy-gap: value {value}, printed {me.group(3)}"); ok = False
    if (sum(w > 0 for w in ex), sum(w > 0 for w in ey)) != (int(me.group(4)), int(me.group(5))):
        print("FAIL --entropy-gap: the printed supports are not the written weights'"); ok = False
    if abs(sum(ex) - 1) > 1e-9 or abs(sum(ey) - 1) > 1e-9:
        print("FAIL --entropy-gap: the weights are not distributions"); ok = False
staten = json.load(open(f"{tmp}/rune/state.json"))
wre = [(float(r[1]), float(r[2])) for r in list(csv.reader(open(f"{tmp}/wre.csv")))[1:]]
if [w[0] for w in wre] != staten["ego_weights"] or [w[1] for w in wre] != staten["opp_weights"]:
    print("FAIL meta-game of a --nash-entropy-gap run: its weights are not the run's final averages"); ok = False
# exploit records the mixtures it checked: the final averages, or under --tail 2 the mean
# of iteration 2's averages (5 slots, padded to 7) and the final ones
tail2 = json.load(open(f"{tmp}/exploit_tail2.json"))
if own["tail"] != 1 or own["ego_weights"] != state["ego_weights"] or own["opp_weights"] != state["opp_weights"]:
    print("FAIL exploit: its JSON does not give the final averages as the mixtures checked"); ok = False
for role in ("ego", "opp"):
    before = state["history"][2][f"{role}_average"]
    want_mean = [(x + y) / 2 for x, y in zip(before + [0.0] * (7 - len(before)), state[f"{role}_weights"])]
    got = tail2[f"{role}_weights"]
    if len(before) != 5 or len(got) != 7 or any(abs(g - w) > 1e-15 for g, w in zip(got, want_mean)):
        print(f"FAIL exploit --tail 2: {role} weights {got}, want the mean {want_mean}"); ok = False
if tail2["tail"] != 2 or tail2["logged_exploitability"] is not None:
    print("FAIL exploit --tail 2: tail field or a logged value for a mixture the run did not log"); ok = False
if "the mean of the averages of iterations 2..3" not in json.load(open(f"{tmp}/eval_tail.json"))["ego"]["description"]:
    print("FAIL eval RUN:avg=2-3: not described as the mean of the averages"); ok = False
m1 = re.search(r"restricted Nash: value (-?[0-9.]+)", open(f"{tmp}/w1.txt").read())
m4 = re.search(r"restricted Nash \(mean of 4 equilibria\): value (-?[0-9.]+)", open(f"{tmp}/w4.txt").read())
w4 = list(csv.reader(open(f"{tmp}/w4.csv")))[1:]
if not (m1 and m4) or abs(float(m1.group(1)) - float(m4.group(1))) > 1e-6:
    print("FAIL --nash-equilibria 4: not the value of the vertex"); ok = False
for col in (1, 2):
    if abs(sum(float(r[col]) for r in w4) - 1) > 1e-9 or min(float(r[col]) for r in w4) < 0:
        print(f"FAIL --nash-equilibria 4: column {col} is not a distribution"); ok = False
# the mixing lines of iteration 3, recomputed from its game and its equilibrium (w1.csv)
game = [[float(x) for x in r[1:]] for r in list(csv.reader(open(f"{tmp}/run/meta_game_3.csv")))[1:]]
row_w, col_w = [float(r[1]) for r in w1[1:]], [float(r[2]) for r in w1[1:]]
row_min = [min(r) for r in game]
col_max = [max(r[j] for r in game) for j in range(len(game))]
want = (row_min.index(max(row_min)), max(row_min), col_max.index(min(col_max)), min(col_max),
        sum(w * v for w, v in zip(row_w, row_min)), sum(w * v for w, v in zip(col_w, col_max)))
out3 = open(f"{tmp}/out3.txt").read()
mp = re.search(r"best ego member \(slot (\d+)\) guarantees (-?[0-9.]+), the best opp member \(slot (\d+)\) (-?[0-9.]+)", out3)
mi = re.search(r"informed member: the ego's mixture (-?[0-9.]+) .*, the opp's (-?[0-9.]+) ", out3)
if not (mp and mi):
    print(f"FAIL mixing lines missing: {out3!r}"); ok = False
else:
    got = (int(mp.group(1)), float(mp.group(2)), int(mp.group(3)), float(mp.group(4)), float(mi.group(1)), float(mi.group(2)))
    if got[0] != want[0] or got[2] != want[2] or any(abs(g - w) > 2e-6 for g, w in zip(got[1:], want[1:]) if isinstance(g, float)):
        print(f"FAIL mixing values {got}, recomputed {want}"); ok = False
# --pure-weights-out: one-hot at the max-min ego row and the min-max opp column, which meet
# at their entry of the game
p1 = [(float(r[1]), float(r[2])) for r in list(csv.reader(open(f"{tmp}/p1.csv")))[1:]]
if p1 != [(float(i == want[0]), float(j == want[2])) for i, j in zip(range(7), range(7))]:
    print(f"FAIL --pure-weights-out: {p1}, want ego slot {want[0]} and opp slot {want[2]}"); ok = False
pure_rho = json.load(open(f"{tmp}/eval_pure.json"))["opp"][0]["rho_mean"]
if abs(pure_rho - game[want[0]][want[2]]) > 1e-5:
    print(f"FAIL pure members: eval rho {pure_rho}, game entry {game[want[0]][want[2]]}"); ok = False
informed = list(csv.DictReader(open(f"{tmp}/run/informed_br_opp.csv")))
support = [(str(i), w) for i, w in enumerate(state["ego_weights"]) if w > 0]
if informed[0]["slot"] != "avg" or [(r["slot"], float(r["weight"])) for r in informed[1:]] != support:
    print(f"FAIL informed_br.sh: rows {[(r['slot'], r['weight']) for r in informed]}, ego support {support}"); ok = False
mi = re.search(r"opp BR against the mixture: -rho (-?[0-9.]+); told the member \(weighted over (\d+)\): -rho (-?[0-9.]+); informed advantage (-?[0-9.]+)", open(f"{tmp}/informed.txt").read())
if not mi or int(mi.group(2)) != len(support) or abs(float(mi.group(1)) - float(informed[0]["br_utility"])) > 1e-4:
    print(f"FAIL informed_br.sh summary: {open(f'{tmp}/informed.txt').read()!r}"); ok = False
elif abs(float(mi.group(4)) - (float(mi.group(3)) - float(mi.group(1)))) > 2e-4:
    print("FAIL informed_br.sh: the advantage is not informed - mixture utility"); ok = False
ea, ew = (json.load(open(f"{tmp}/eval_{s}.json")) for s in ("avg", "weights"))
if ea["opp"][0]["rho_mean"] != ew["opp"][0]["rho_mean"] or "the mixture of" not in ew["ego"]["description"]:
    print(f"FAIL eval RUN:weights=: {ew['opp'][0]['rho_mean']} ({ew['ego']['description']}) against RUN:avg {ea['opp'][0]['rho_mean']}"); ok = False
history3 = json.load(open(f"{tmp}/run3/state.json"))["history"]
w3 = list(csv.reader(open(f"{tmp}/w3.csv")))[1:]
m3 = re.search(r"restricted Nash \(mean of 3 equilibria\): value (-?[0-9.]+)", open(f"{tmp}/w3.txt").read())
if [float(r[1]) for r in w3] != history3[1]["ego_average"] or [float(r[2]) for r in w3] != history3[1]["opp_average"]:
    print("FAIL --nash-equilibria 3: meta-game's weights are not the run's averages of iteration 1"); ok = False
if not m3 or abs(float(m3.group(1)) - history3[1]["average_value"]) > 1e-5:
    print(f"FAIL --nash-equilibria 3: value {m3 and m3.group(1)}, logged {history3[1]['average_value']}"); ok = False
# --best-of 2 (the run logged iterations 0..2): the lower of iterations 1 and 2
rows = list(csv.DictReader(open(f"{tmp}/run/exploitability.csv")))
logged = {int(r["iteration"]): float(r["exploitability"]) for r in rows}
want = 1 if logged[1] <= logged[2] else 2  # the earliest on ties
best = json.load(open(f"{tmp}/best.json"))
if best["iteration"] != want or best["best_of"] != 2 or abs(best["logged_exploitability"] - logged[want]) > 1e-6:
    print(f"FAIL exploit --best-of 2: iteration {best['iteration']}, want {want} (logged {logged})"); ok = False
if f"avg={want} " not in open(f"{tmp}/best_export.txt").read():
    print(f"FAIL export --best-of 2 does not export avg={want}: {open(f'{tmp}/best_export.txt').read()}"); ok = False
# summary.json and fsp's last lines: the best iterate of the last min(10, 3) logged, 0..2,
# and the checks it prints, at the run's 10 epochs
want_all = min(range(3), key=lambda k: (logged[k], k))
summary = json.load(open(f"{tmp}/run/summary.json"))["best_logged_iterate"]
if (summary["iteration"], summary["first"], summary["last"], summary["best_of"]) != (want_all, 0, 2, 3) \
        or abs(summary["logged_exploitability"] - logged[want_all]) > 1e-6:
    print(f"FAIL summary.json best_logged_iterate {summary}, want iteration {want_all} of 0..2 (logged {logged})"); ok = False
fsp_out = open(f"{tmp}/fsp.out").read()
if f"best iterate: iteration {want_all} has the lowest logged exploitability" not in fsp_out \
        or f"stlgame exploit --run {tmp}/run --best-of 3 --epochs 10 --restarts 4 --from-population" not in fsp_out \
        or f"stlgame exploit --run {tmp}/run --epochs 10 --restarts 4 --from-population" not in fsp_out \
        or "--best-of 3 --out ego.pt" not in fsp_out:
    print(f"FAIL fsp does not name the best iterate {want_all}, its checks and its export command: {fsp_out}"); ok = False
sys.exit(0 if ok else 1)
PY
exit $fail
