#!/usr/bin/env bash
# `stlgame refine` and `exploit --refined` on a tiny --averaging nash run (two members per
# BR): the refined folder holds one component a side per slot either average plays, its
# epoch-0 value is the run's logged U(avg, avg) of that iteration, a component of zero
# weight is its source member unrefined and a played one is moved, held_weights.csv puts
# the source weights on the components' slots, weights.csv is an equilibrium of
# union_game.csv, whose populations' block is meta-game's game, and `exploit --refined`
# checks it over the populations and the components (and refuses a folder whose
# population_checksum is not the run's). Under --objective exploitability the exploiters
# are one more component a side, which exploit --refined loads. `export --refined` writes
# the weights.csv mixture of the members and components, and `eval RUN:refined=DIR` plays
# it as the exported files do, and `br --against refined=DIR` answers it. The run is in
# float64, so that the two ways of playing agree to round-off. A refused refine writes
# nothing.
# Usage: refine_test.sh STLGAME SCENARIO
set -u
bin=$1
scenario=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin" --threads 1 fsp --scenario "$scenario" --init 1 --iterations 3 --epochs 10 --restarts 2 \
  --keep-restarts 2 --averaging nash --seed 5 --hidden 8 --dtype float64 --plot-samples 0 --no-plots \
  --out "$tmp/run" >/dev/null 2>"$tmp/fsp.log" || { cat "$tmp/fsp.log"; exit 1; }
"$bin" --threads 1 refine --run "$tmp/run" --iteration 2 --epochs 4 --out "$tmp/ref" \
  >"$tmp/ref.txt" 2>"$tmp/ref.log" || { cat "$tmp/ref.log"; exit 1; }
"$bin" --threads 1 refine --run "$tmp/run" --iteration 2 --epochs 3 --objective exploitability \
  --exploiter-steps 2 --out "$tmp/refx" >"$tmp/refx.txt" 2>"$tmp/refx.log" ||
  { cat "$tmp/refx.log"; exit 1; }
"$bin" --threads 1 exploit --run "$tmp/run" --refined "$tmp/ref" --epochs 3 --restarts 1 \
  >"$tmp/exploit.txt" 2>"$tmp/exploit.log" || { cat "$tmp/exploit.log"; exit 1; }
"$bin" --threads 1 exploit --run "$tmp/run" --refined "$tmp/refx" --epochs 1 --restarts 1 \
  >/dev/null 2>"$tmp/exploitx.log" || { cat "$tmp/exploitx.log"; exit 1; }
for role in ego opp; do
  "$bin" --threads 1 export --run "$tmp/run" --role $role --refined "$tmp/ref" --out "$tmp/ref_$role.pt" \
    >/dev/null 2>"$tmp/export.log" || { cat "$tmp/export.log"; exit 1; }
done
# the refined profile played from the folder (DIR:refined=R) and from the exported files
"$bin" --threads 1 eval --scenario "$scenario" --init 1 --ego "$tmp/run:refined=$tmp/ref" \
  --opp "$tmp/run:refined=$tmp/ref" --episodes 24 --opp-noise 0.1 --seed 3 --out "$tmp/eval_dir.json" \
  >/dev/null 2>"$tmp/eval.log" || { cat "$tmp/eval.log"; exit 1; }
"$bin" --threads 1 eval --scenario "$scenario" --init 1 --ego "$tmp/ref_ego.pt" --opp "$tmp/ref_opp.pt" \
  --episodes 24 --opp-noise 0.1 --seed 3 --out "$tmp/eval_pt.json" >/dev/null 2>"$tmp/eval.log" ||
  { cat "$tmp/eval.log"; exit 1; }
# a BR against the refined profile trains against its mixture (the log names it)
"$bin" --threads 1 br --run "$tmp/run" --role opp --against "refined=$tmp/ref" --epochs 2 --restarts 1 \
  --out "$tmp/br_ref.pt" >"$tmp/br.txt" 2>"$tmp/br.log" || { cat "$tmp/br.log"; exit 1; }
"$bin" --threads 1 meta-game --run "$tmp/run" --iteration 2 --out "$tmp/meta2.csv" >/dev/null 2>&1 ||
  { echo "FAIL meta-game"; exit 1; }
fail=0
grep -q "the refined profile of $tmp/ref" "$tmp/br.txt" ||
  { echo "FAIL br --against refined=DIR does not say what it answered: $(cat "$tmp/br.txt")"; fail=1; }
grep -q "the refined components" "$tmp/exploit.log" ||
  { echo "FAIL exploit --refined does not say what it checks: $(cat "$tmp/exploit.log")"; fail=1; }
# a second refine into the same folder is refused, and leaves it as it was
before=$(cat "$tmp/ref/refine.json")
"$bin" --threads 1 refine --run "$tmp/run" --iteration 2 --epochs 1 --out "$tmp/ref" >/dev/null 2>"$tmp/again.log" &&
  { echo "FAIL refine into an existing folder succeeded"; fail=1; }
grep -q "exists" "$tmp/again.log" || { echo "FAIL refine into an existing folder: $(cat "$tmp/again.log")"; fail=1; }
[ "$before" = "$(cat "$tmp/ref/refine.json")" ] || { echo "FAIL a refused refine changed the folder"; fail=1; }
# a refine folder of other populations of the same size (here: its checksum altered) is refused
cp -r "$tmp/ref" "$tmp/ref_other"
/usr/bin/python3 -c 'import json,sys; p=sys.argv[1]; j=json.load(open(p)); j["population_checksum"] += 1; json.dump(j, open(p, "w"))' \
  "$tmp/ref_other/refine.json"
"$bin" --threads 1 exploit --run "$tmp/run" --refined "$tmp/ref_other" --epochs 1 --restarts 1 \
  >/dev/null 2>"$tmp/other.log" && { echo "FAIL exploit --refined of other populations succeeded"; fail=1; }
grep -q "population_checksum differs" "$tmp/other.log" ||
  { echo "FAIL exploit --refined of other populations: $(cat "$tmp/other.log")"; fail=1; }
/usr/bin/python3 - "$tmp" <<'PY' || fail=1
import csv, json, sys
tmp = sys.argv[1]
state = json.load(open(f"{tmp}/run/state.json"))
ref = json.load(open(f"{tmp}/ref/refine.json"))
refx = json.load(open(f"{tmp}/refx/refine.json"))
ok = True
def weights(path):
    rows = list(csv.DictReader(open(path)))
    return [float(r["ego"]) for r in rows], [float(r["opp"]) for r in rows]
h = state["history"][2]
ego_avg, opp_avg = h["ego_average"], h["opp_average"]
n = len(ego_avg)
slots = [s for s in range(n) if ego_avg[s] > 0 or opp_avg[s] > 0]
if ref["population"] != n or ref["slots"] != slots or ref["components"] != len(slots):
    print(f"FAIL refine: population {ref['population']}, slots {ref['slots']}, want {n}, {slots}"); ok = False
if refx["components"] != len(slots) + 1 or refx["objective"] != "exploitability":
    print(f"FAIL refine --objective exploitability: {refx['components']} components, want {len(slots) + 1}"); ok = False
if len(ref["value"]) != 5 or len(ref["gap"]) != 5 or ref["exploiters"] != [] or len(refx["exploiters"]) != 4:
    print(f"FAIL refine curves: {len(ref['value'])} values, {len(refx['exploiters'])} exploiter gains"); ok = False
if abs(ref["value"][0] - h["average_value"]) > 1e-6:
    print(f"FAIL refine: epoch-0 value {ref['value'][0]}, the run logged U(avg, avg) {h['average_value']}"); ok = False
if abs(ref["gap"][0]) > 1e-6:
    print(f"FAIL refine: the run's equilibrium has gap {ref['gap'][0]} among its own members"); ok = False
he, ho = weights(f"{tmp}/ref/held_weights.csv")
want_e = [0.0] * n + [ego_avg[s] for s in slots]
want_o = [0.0] * n + [opp_avg[s] for s in slots]
if max(abs(a - b) for a, b in zip(he + ho, want_e + want_o)) > 1e-12 or len(he) != n + len(slots):
    print(f"FAIL held_weights.csv: {he}, {ho}"); ok = False
we, wo = weights(f"{tmp}/ref/weights.csv")
if len(we) != n + len(slots) or abs(sum(we) - 1) > 1e-6 or abs(sum(wo) - 1) > 1e-6:
    print(f"FAIL weights.csv: {len(we)} slots, sums {sum(we)}, {sum(wo)}"); ok = False
def game(path):  # header "ego_slot,0,1,...", then per row its slot and payoffs
    return [[float(x) for x in r[1:]] for r in list(csv.reader(open(path)))[1:]]
a = game(f"{tmp}/ref/union_game.csv")
meta = game(f"{tmp}/meta2.csv")
# (in other batches than the run's, so equal to round-off)
if len(a) != n + len(slots) or any(abs(x - y) > 1e-5 for i in range(n) for x, y in zip(a[i][:n], meta[i])):
    print(f"FAIL union_game.csv: {len(a)} rows, or its populations' block is not meta-game's"); ok = False
value = sum(we[i] * a[i][j] * wo[j] for i in range(len(a)) for j in range(len(a)))
best_row = max(sum(a[i][j] * wo[j] for j in range(len(a))) for i in range(len(a)))
best_col = min(sum(we[i] * a[i][j] for i in range(len(a))) for j in range(len(a)))
if best_row > value + 1e-6 or best_col < value - 1e-6 or abs(value - ref["union_value"]) > 1e-6:
    print(f"FAIL weights.csv is no equilibrium of the union game: value {value} ({ref['union_value']}), pure deviations {best_row}, {best_col}"); ok = False
ex = json.load(open(f"{tmp}/ref/exploit.json"))
if ex["refined"] != f"{tmp}/ref" or ex["ego_weights"] != we or ex["opp_weights"] != wo:
    print(f"FAIL exploit --refined: refined {ex['refined']}, weights {ex['ego_weights']}"); ok = False
if ex["logged_exploitability"] is not None or ex["iteration"] != 2:
    print(f"FAIL exploit --refined: logged {ex['logged_exploitability']}, iteration {ex['iteration']}"); ok = False
if abs(ex["average_value"] - ref["union_value"]) > 1e-5:
    print(f"FAIL exploit --refined: U(avg, avg) {ex['average_value']}, the union game's value {ref['union_value']}"); ok = False
exx = json.load(open(f"{tmp}/refx/exploit.json"))
if len(exx["ego_weights"]) != n + len(slots) + 1:
    print(f"FAIL exploit --refined with exploiters: {len(exx['ego_weights'])} slots, want {n + len(slots) + 1}"); ok = False
# components: each of zero weight for its role is its source member, each played one has moved
import torch
def tensors(path):  # a checkpoint's four parameter tensors, w, b, head_w, head_b
    return [p for _, p in sorted(torch.jit.load(path).named_parameters())]
unplayed_seen = 0
for role, avg in (("ego", ego_avg), ("opp", opp_avg)):
    for c, s in enumerate(slots):
        a = tensors(f"{tmp}/ref/policies/{role}_{c:03d}.pt")
        b = tensors(f"{tmp}/run/policies/{role}_{s:03d}.pt")
        same = len(a) == len(b) == 4 and all(torch.equal(x, y) for x, y in zip(a, b))
        unplayed_seen += avg[s] == 0
        if same != (avg[s] == 0):
            print(f"FAIL {role} component {c} (slot {s}, weight {avg[s]}): {'unchanged' if same else 'moved'}"); ok = False
# export --refined: the weights.csv mixture, its played slots in order, each the policy of
# its slot (a run member or a refined component)
for role, w in (("ego", we), ("opp", wo)):
    m = torch.jit.load(f"{tmp}/ref_{role}.pt")
    played = [s for s in range(len(w)) if w[s] > 0]
    got = m.weights.tolist()
    if m.num_policies != len(played) or max(abs(a - w[s]) for a, s in zip(got, played)) > 1e-12:
        print(f"FAIL export --refined {role}: weights {got}, want {[w[s] for s in played]}"); ok = False
        continue
    for k, s in enumerate(played):
        src = (f"{tmp}/run/policies/{role}_{s:03d}.pt" if s < n
               else f"{tmp}/ref/policies/{role}_{s - n:03d}.pt")
        if not all(torch.equal(getattr(m, name)[k], t[0]) for name, t in zip(("w", "b", "head_w", "head_b"), tensors(src))):
            print(f"FAIL export --refined {role} component {k} is not slot {s} ({src})"); ok = False
if not any(s >= n for s in range(len(we)) if we[s] > 0) and not any(s >= n for s in range(len(wo)) if wo[s] > 0):
    print("FAIL weights.csv plays no refined component: export --refined is not checked on one"); ok = False
ed, ep = json.load(open(f"{tmp}/eval_dir.json")), json.load(open(f"{tmp}/eval_pt.json"))
# (a float64 run: the exported module steps in TorchScript, the framework in its fused
# kernels, so they agree to round-off; 1e-6, as the TorchScript tests allow)
if (any(abs(ed[key] - ep[key]) > 1e-6 for key in ("rho_mean", "rho_std", "rho_min", "rho_max"))
        or ed["episodes"] != 24 or ep["episodes"] != 24 or ed["satisfaction_rate"] != ep["satisfaction_rate"]):
    print(f"FAIL eval RUN:refined=DIR: rho_mean {ed['rho_mean']}, "
          f"its exported files: {ep['rho_mean']}"); ok = False
if unplayed_seen == 0:
    print(f"FAIL the test run's averages play the same slots: no unplayed component to check ({ego_avg}, {opp_avg})"); ok = False
sys.exit(0 if ok else 1)
PY
[ $fail -eq 0 ] && echo "ok refine"
exit $fail
