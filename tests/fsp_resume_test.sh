#!/usr/bin/env bash
# Kill an FSP run with SIGKILL at several moments, resume it each time, and check that
# (1) every file in the run folder parses (complete or absent), and (2) the final
# exploitability curve equals that of a run that was never killed.
# Usage: fsp_resume_test.sh STLGAME SCENARIO [extra fsp flags, e.g. --averaging nash]
set -u
bin=$1
scenario=$2
shift 2
checker=$(dirname "$0")/check_run_folder.py
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
args=(--threads 1 fsp --scenario "$scenario" --init 1 --iterations 5 --epochs 25 --seed 3 --no-plots
      --plot-samples 2 "$@")

"$bin" "${args[@]}" --out "$tmp/whole" >/dev/null 2>"$tmp/whole.log" || { cat "$tmp/whole.log"; exit 1; }

# Each kill but the first waits for a progress line of the running process (its stderr:
# a BR's epochs 0 and 25, and one line per committed iteration), so the kills land at the
# same points of the run on a fast machine and a loaded one: at the start of a BR, at the
# end of one (the two BRs run on two threads, so the other may still be training), right
# after an iteration was committed. The first kill comes 0.1 s after the start, while
# libtorch is still loading: before config.yaml exists, so the run is started again.
targets=("(start-up)"
         "iteration 1/5 BR ego step 0/"
         "iteration 2/5 BR opp step 25/"
         "iteration 3/5 BR ego step 0/"
         "iteration 3/5  exploitability"
         "iteration 4/5 BR opp step 0/"
         "iteration 5/5 BR ego step 0/")
# Under the robust rule one kill lands in the robust members' training, after the BRs.
for flag in "$@"; do
  [ "$flag" = robust ] && targets[5]="iteration 4/5 robust opp step 0/"
done
round=0
"$bin" "${args[@]}" --out "$tmp/killed" >/dev/null 2>"$tmp/p$round.log" &
pid=$!
kills=0
for target in "${targets[@]}"; do
  if [ "$target" = "(start-up)" ]; then
    sleep 0.1
  else
    # Poll (up to 10 min) until the target line appears or the process ends.
    for _ in $(seq 12000); do
      grep -qF -- "$target" "$tmp/p$round.log" && break
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.05
    done
  fi
  if kill -0 "$pid" 2>/dev/null; then
    kill -9 "$pid" 2>/dev/null && kills=$((kills + 1))
    wait "$pid" 2>/dev/null
  else
    wait "$pid" 2>/dev/null
  fi
  # Whatever is in the folder must be complete: every .json parses, every .csv has whole
  # lines, every .yaml parses, every policies/*.pt loads (tests/check_run_folder.py).
  if [ -d "$tmp/killed" ]; then
    echo -n "after kill $kills: "
    /usr/bin/python3 "$checker" "$tmp/killed" || { echo "FAIL: a file is incomplete after a kill"; exit 1; }
  fi
  round=$((round + 1))
  if [ -f "$tmp/killed/config.yaml" ]; then
    "$bin" "${args[@]}" --resume "$tmp/killed" >/dev/null 2>"$tmp/p$round.log" &
    pid=$!
  else
    "$bin" "${args[@]}" --out "$tmp/killed" >/dev/null 2>"$tmp/p$round.log" &
    pid=$!
  fi
done
wait "$pid" || true
# Finish whatever is left.
"$bin" --threads 1 fsp --resume "$tmp/killed" --no-plots >/dev/null 2>"$tmp/final.log" \
  || { cat "$tmp/final.log"; exit 1; }
echo "killed $kills times"
echo -n "finished run: "
/usr/bin/python3 "$checker" "$tmp/killed" --no-tmp || { echo "FAIL: the finished run is incomplete"; exit 1; }
[ "$kills" -eq "${#targets[@]}" ] || { echo "FAIL: $kills kills, expected one per target (${#targets[@]})"; exit 1; }
# Compare all columns except wall_seconds (8).
cut -d, -f1-7,9- "$tmp/whole/exploitability.csv" >"$tmp/a"
cut -d, -f1-7,9- "$tmp/killed/exploitability.csv" >"$tmp/b"
if ! diff "$tmp/a" "$tmp/b"; then
  echo "FAIL: resumed curve differs from the uninterrupted one"
  exit 1
fi
[ "$(wc -l <"$tmp/a")" -eq 6 ] || { echo "FAIL: expected 5 iterations"; exit 1; }
echo "ok: identical exploitability curves"
# With stochastic members (--action-noise) the checks below do not apply: exploit answers
# them with deterministic BRs on a bank of its own, so it neither retrains the run's BRs nor
# keeps seeded gains >= 0 (docs/fsp.md).
for flag in "$@"; do
  [ "$flag" = "--action-noise" ] && exit 0
done

# `exploit` with the run's own BR settings and seed retrains the very same BRs, so its
# "independent" value must equal the logged one exactly; other seeds give other BRs.
"$bin" --threads 1 exploit --run "$tmp/whole" --iteration 4 --restarts 4 --epochs 25 --seed 3 \
  --out "$tmp/same.json" >/dev/null 2>&1 || { echo "FAIL: exploit"; exit 1; }
/usr/bin/python3 - "$tmp/same.json" <<'PY' || exit 1
import json, sys
j = json.load(open(sys.argv[1]))
assert j["iteration"] == 4, j
assert abs(j["exploitability"] - j["logged_exploitability"]) < 1e-6, j
print("ok: exploit reproduces the logged exploitability with the run's own seed")
PY

# --from-population seeds one restart with the population member that does best against
# the other's average; a member is never worse than a mixture of members, so even one
# epoch gives gains >= 0 (up to float32 round-off between batch layouts). A random
# restart alone would usually give negative gains here.
"$bin" --threads 1 exploit --run "$tmp/whole" --restarts 1 --epochs 1 --from-population \
  --out "$tmp/pop.json" >/dev/null 2>&1 || { echo "FAIL: exploit --from-population"; exit 1; }
/usr/bin/python3 - "$tmp/pop.json" <<'PY' || exit 1
import json, sys
j = json.load(open(sys.argv[1]))
assert j["from_population"] is True and j["restarts"] == 1, j
assert j["gain_ego"] >= -1e-5 and j["gain_opp"] >= -1e-5, j
print(f"ok: exploit --from-population gains {j['gain_ego']:.4f}, {j['gain_opp']:.4f} >= 0")
PY

# --population-members 3 seeds three restarts from the three best members, the best
# first, so the gains stay >= 0 and the JSON records the seeded count.
"$bin" --threads 1 exploit --run "$tmp/whole" --restarts 1 --epochs 1 --from-population \
  --population-members 3 --out "$tmp/pop3.json" >/dev/null 2>&1 ||
  { echo "FAIL: exploit --population-members 3"; exit 1; }
/usr/bin/python3 - "$tmp/pop3.json" <<'PY' || exit 1
import json, sys
j = json.load(open(sys.argv[1]))
assert j["population_members"] == 3 and j["restarts"] == 1, j
assert all(0 <= j[f"best_restart_{r}"] < 4 for r in ("ego", "opp")), j
assert j["gain_ego"] >= -1e-5 and j["gain_opp"] >= -1e-5, j
print(f"ok: exploit --population-members 3 gains {j['gain_ego']:.4f}, {j['gain_opp']:.4f} >= 0")
PY

# state.json logs the averages each iteration measured (what `exploit --iteration k`
# checks): policies 0..N k (N = keep_restarts members per iteration, one more under the
# robust rule), a probability vector each; uniform weights under the default rule, pure
# on the last member (the robust one) under the robust rule.
/usr/bin/python3 - "$tmp/whole/state.json" "$tmp/whole/config.yaml" <<'PY' || exit 1
import json, os, re, sys
j = json.load(open(sys.argv[1]))
config = open(sys.argv[2]).read()
uniform = "averaging: uniform" in config
robust = "averaging: robust" in config
n = int(re.search(r"^keep_restarts: (\d+)$", config, re.M).group(1)) + (1 if robust else 0)
pt = sorted(os.listdir(os.path.join(os.path.dirname(sys.argv[1]), "policies")))
assert len(pt) == 2 * (1 + n * len(j["history"])), (n, pt)
for k, h in enumerate(j["history"]):
    for role in ("ego_average", "opp_average"):
        w = h[role]
        assert len(w) == 1 + n * k and abs(sum(w) - 1) < 1e-9 and min(w) >= 0, (k, role, w)
        if uniform:
            assert max(abs(x - 1 / (k + 1)) for x in w) < 1e-12, (k, role, w)
        if robust:
            assert w[-1] == 1.0, (k, role, w)
print(f"ok: state.json logs the averages of every iteration ({n} members per iteration)")
PY

# trajectories.csv names population indices (policies/ROLE_k.pt) of components with weight
# in the final averages; under the nash rule many weights are 0, so mixture-local indices
# would name the wrong policies. sessions.csv: one row per session that ran iterations,
# the killed run's first session starting at 0 and every later one where it resumed.
/usr/bin/python3 - "$tmp/killed" <<'PY' || exit 1
import csv, json, sys
d = sys.argv[1]
j = json.load(open(f"{d}/state.json"))
rows = list(csv.DictReader(open(f"{d}/trajectories.csv")))
assert rows
for r in rows:
    for role in ("ego", "opp"):
        k = int(r[f"{role}_component"])
        assert j[f"{role}_weights"][k] > 0, (role, k, j[f"{role}_weights"])
sessions = list(csv.DictReader(open(f"{d}/sessions.csv")))
firsts = [int(s["first_iteration"]) for s in sessions]
assert firsts[0] == 0 and firsts == sorted(firsts) and max(firsts) <= 4, firsts
assert all(s["threads"] == "1" and s["git"] for s in sessions), sessions
print(f"ok: trajectories.csv names weighted population members; {len(sessions)} sessions logged")
PY

# --resume keeps the run's settings: a flag that disagrees with config.yaml is refused
# (exit 2, naming the flag) and leaves the folder as it was; the same value is accepted.
before=$(cat "$tmp/whole"/*.json "$tmp/whole/config.yaml" "$tmp/whole/exploitability.csv" | md5sum)
"$bin" --threads 1 fsp --resume "$tmp/whole" --iterations 6 --lr 0.5 --no-plots >/dev/null 2>"$tmp/err"
rc=$?
[ "$rc" -eq 2 ] || { echo "FAIL: --resume with a changed --lr exited $rc, expected 2"; exit 1; }
grep -q -- "--lr 0.5 differs from the run's 0.001" "$tmp/err" || { echo "FAIL: message: $(cat "$tmp/err")"; exit 1; }
after=$(cat "$tmp/whole"/*.json "$tmp/whole/config.yaml" "$tmp/whole/exploitability.csv" | md5sum)
[ "$before" = "$after" ] || { echo "FAIL: a refused --resume changed the run folder"; exit 1; }
"$bin" --threads 1 fsp --resume "$tmp/whole" --seed 3 --no-plots >/dev/null 2>"$tmp/err" \
  || { echo "FAIL: --resume with the run's own --seed: $(cat "$tmp/err")"; exit 1; }
echo "ok: --resume refuses a changed setting and accepts the run's own"
