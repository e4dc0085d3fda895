#!/usr/bin/env bash
# The command-line contract of the project's scripts (scripts/, benchmarks/): `--help`
# exits 0 and prints the usage without doing any work; bad arguments exit non-zero with a
# message that names the problem and write nothing. Usage: scripts_cli_test.sh SOURCE_DIR
set -u
src=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0
py=/usr/bin/python3

# expect_help NAME FRAGMENT COMMAND...: exit 0, FRAGMENT in stdout.
expect_help() {
  local name=$1 fragment=$2
  shift 2
  if ! "$@" >"$tmp/out" 2>"$tmp/err"; then
    echo "FAIL $name --help: exit code $?"; fail=1
  elif ! grep -qF -- "$fragment" "$tmp/out"; then
    echo "FAIL $name --help: '$fragment' not in:"; head -3 "$tmp/out"; fail=1
  fi
}
# expect_error NAME FRAGMENT COMMAND...: non-zero exit, FRAGMENT on stderr.
expect_error() {
  local name=$1 fragment=$2
  shift 2
  "$@" >"$tmp/out" 2>"$tmp/err"
  local rc=$?
  if [ "$rc" -eq 0 ]; then
    echo "FAIL $name: exit code 0"; fail=1
  elif ! grep -qF -- "$fragment" "$tmp/err"; then
    echo "FAIL $name: '$fragment' not in:"; cat "$tmp/err"; fail=1
  fi
}

# Shell scripts: the header comment is the help text. --help must exit before any work
# (scripts/demo and scripts/test would install and build otherwise).
expect_help demo "short fictitious self-play" "$src/scripts/demo" --help
expect_help test "runs every test through ctest" "$src/scripts/test" -h
expect_help setup "Usage: scripts/setup" "$src/scripts/setup" --help
expect_help hardening "Usage: scripts/hardening" "$src/scripts/hardening" --help
expect_help exploitability_experiment "Usage: benchmarks/exploitability_experiment.sh" \
  "$src/benchmarks/exploitability_experiment.sh" --help
expect_help table1_experiment "Usage: benchmarks/table1_experiment.sh" \
  "$src/benchmarks/table1_experiment.sh" --help
expect_help br_defaults_study "Usage: benchmarks/br_defaults_study.sh" \
  "$src/benchmarks/br_defaults_study.sh" --help

expect_help informed_br "Usage: benchmarks/informed_br.sh" "$src/benchmarks/informed_br.sh" --help
expect_error informed_br_role "ROLE must be ego or opp, got 'both'" \
  "$src/benchmarks/informed_br.sh" "$tmp" both
expect_error informed_br_run "is not a started run (no state.json)" \
  "$src/benchmarks/informed_br.sh" "$tmp" ego

# Python scripts: argparse help, and input checked before anything is written.
for s in benchmarks/plot_exploitability.py benchmarks/exploitability_table.py \
         benchmarks/compare_at_steps.py benchmarks/table1.py scripts/plot_run.py \
         scripts/plot_eval.py scripts/make_pursuer.py scripts/trajectory_ranges.py; do
  expect_help "$s" "usage: $(basename "$s")" "$py" "$src/$s" --help
done
expect_error plot_exploitability_no_method "required: --method" \
  "$py" "$src/benchmarks/plot_exploitability.py" drones
expect_error plot_exploitability_missing_run "$tmp/nope/exploitability.csv does not exist" \
  "$py" "$src/benchmarks/plot_exploitability.py" drones --figure scripts_cli_test_figure \
  --method grad "$tmp/nope"
mkdir -p "$tmp/empty"
printf 'iteration,exploitability\n' >"$tmp/empty/exploitability.csv"
expect_error plot_exploitability_empty_run "has no iterations" \
  "$py" "$src/benchmarks/plot_exploitability.py" drones --figure scripts_cli_test_figure \
  --method grad "$tmp/empty"
printf '%s\n' "iteration,exploitability" "0,1.0" "1,0.5" > "$tmp/two.csv"
mkdir -p "$tmp/two" && cp "$tmp/two.csv" "$tmp/two/exploitability.csv"
expect_error plot_exploitability_iterations_short "has 2 iterations, fewer than --iterations 3" \
  "$py" "$src/benchmarks/plot_exploitability.py" drones --figure scripts_cli_test_figure \
  --iterations 3 --method grad "$tmp/two"
expect_error plot_exploitability_check_path "--check names a file in each run folder" \
  "$py" "$src/benchmarks/plot_exploitability.py" drones --figure scripts_cli_test_figure \
  --check ../x.json --method grad "$tmp/two"
echo '{"iteration": 2, "exploitability": 0.3}' > "$tmp/two/exploit_final.json"
expect_error plot_exploitability_check_keys "exploit_final.json is not a check's JSON: it lacks gain_ego" \
  "$py" "$src/benchmarks/plot_exploitability.py" drones --figure scripts_cli_test_figure \
  --method grad "$tmp/two"
rm "$tmp/two/exploit_final.json"
if ls "$src"/docs/scripts_cli_test_figure.* >/dev/null 2>&1; then
  echo "FAIL plot_exploitability: wrote docs/scripts_cli_test_figure.* on bad input"; fail=1
  rm -f "$src"/docs/scripts_cli_test_figure.*
fi
# Two versions of one variant (the tag's trailing digits: a run length or a setting) must
# be told apart in the legend, by distinct labels and colours, and a tag with digits is
# named as given even alone (nashkeep64 is not nashkeep).
if ! "$py" -c 'import sys; sys.path.insert(0, sys.argv[1]); import plot_exploitability as p
e = p.legend_entries(["grad-nashkeep", "grad-nashkeep400", "grad"])
assert e["grad-nashkeep"][0] != e["grad-nashkeep400"][0], e
assert len({c for _, c in e.values()}) == 3, e
assert e["grad"] == ("stlgame, gradient BR", "tab:blue"), e
assert p.legend_entries(["grad-nashkeep64"])["grad-nashkeep64"][0].endswith("(nashkeep64)")
assert p.method_label("grad-100") == "stlgame, gradient BR (100)", p.method_label("grad-100")
# No method, known or not, takes a colour of the reference curves of the authors.
many = ["grad-nashtop", "grad-newvariant", "ppo-other"] + [f"grad-v{c}x" for c in "abcdefghijkl"]
taken = {c for _, c in p.legend_entries(many).values()}
assert not taken & set(p.REFERENCE_COLORS.values()), taken' "$src/benchmarks"; then
  echo "FAIL plot_exploitability legend_entries"; fail=1
fi
# A curve drawn to n iterations averages only the checks of iteration n: here a 2-iteration
# run with a check of its end (0.9) and one of iteration 1 (0.3), and the check's
# semantics are named.
mkdir -p "$tmp/p1"
printf '%s\n' "iteration,exploitability,average_value,wall_seconds,simulated_steps,cumulative_simulated_steps" \
  "0,1.0,-0.5,1.0,10,10" "1,0.5,-0.4,1.0,10,20" > "$tmp/p1/exploitability.csv"
echo '{"iteration": 2, "exploitability": 0.9, "gain_ego": 0.5, "gain_opp": 0.4, "restarts": 4, "epochs": 200}' \
  > "$tmp/p1/exploit_final.json"
echo '{"iteration": 1, "exploitability": 0.3, "gain_ego": 0.2, "gain_opp": 0.1, "restarts": 4, "epochs": 200,
  "train_semantics": [{"semantics": "lse", "temperature": 10.0}, {"semantics": "hard", "temperature": 1.0}]}' \
  > "$tmp/p1/exploit_1_t.json"
if ! "$py" -c 'import sys; sys.path.insert(0, sys.argv[1]); import plot_exploitability as p
run = sys.argv[2]
assert p.summarize("m", [run], 2, "exploit_final.json") == [0.9]
assert p.summarize("m", [run], 1, "exploit_final.json") == []
assert p.summarize("m", [run], 1, "exploit_1_t.json") == [0.3]
assert p.drawn_length("m", [run, run], None) == 2 and p.drawn_length("m", [run], 1) == 1
import json
kind = p.check_kind(json.load(open(run + "/exploit_1_t.json")))
assert kind.endswith("each restart under LSE k = 10 and hard"), kind' "$src/benchmarks" "$tmp/p1" \
     > "$tmp/out" 2>&1; then
  echo "FAIL plot_exploitability summarize at an iteration:"; cat "$tmp/out"; fail=1
fi
expect_error exploitability_table_missing "exploit_final.json does not exist" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/empty"
# A check left from before the run was extended (iteration 1 of a 2-iteration run).
mkdir -p "$tmp/stale"
printf '%s\n' "iteration,exploitability,average_value,wall_seconds,cumulative_simulated_steps" \
  "0,1.0,-0.5,1.0,10" "1,0.5,-0.4,1.0,20" > "$tmp/stale/exploitability.csv"
echo '{"iteration": 1, "exploitability": 0.9, "gain_ego": 0.5, "gain_opp": 0.4}' \
  > "$tmp/stale/exploit_final.json"
expect_error exploitability_table_stale_check "checked iteration 1, but the run has 2" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale"
echo '{"iteration": 2, "exploitability": 0.9, "gain_ego": 0.5, "gain_opp": 0.4}' \
  > "$tmp/stale/exploit_final.json"
mkdir -p "$tmp/big"
printf '%s\n' "iteration,exploitability,cumulative_simulated_steps" "0,2.0,500" > "$tmp/big/exploitability.csv"
if ! "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" > "$tmp/out" 2>&1 ||
   ! grep -qF "| 0.900 (0.500, 0.400) |" "$tmp/out" ||
   ! grep -qF "| pair | E_0 | E at mid-run | E_last |" "$tmp/out"; then
  echo "FAIL exploitability_table_current_check:"; cat "$tmp/out"; fail=1
fi
# --check a path within each run folder: a refine folder's check (exploit --refined)
mkdir -p "$tmp/stale/refined_2"
echo '{"iteration": 2, "exploitability": 0.7, "gain_ego": 0.3, "gain_opp": 0.4, "refined": "x"}' \
  > "$tmp/stale/refined_2/exploit.json"
if ! "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --check refined_2/exploit.json \
     > "$tmp/out" 2>&1 || ! grep -qF "| 0.700 (0.300, 0.400) |" "$tmp/out"; then
  echo "FAIL exploitability_table_check_within:"; cat "$tmp/out"; fail=1
fi
expect_error exploitability_table_check_refined_mix "checked different mixtures" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --check refined_2/exploit.json \
  --check exploit_final.json
# --check of `exploit --best-of 2`: iteration 1 (logged 0.5 against 1.0) is the one it must
# have checked, and the cell says so; a best-of check of iteration 0 is refused
echo '{"iteration": 1, "exploitability": 0.6, "gain_ego": 0.2, "gain_opp": 0.4, "best_of": 2}' \
  > "$tmp/stale/exploit_best.json"
if ! "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --check exploit_best.json \
     > "$tmp/out" 2>&1 || ! grep -qF "| 0.600 (0.200, 0.400) at 1 |" "$tmp/out"; then
  echo "FAIL exploitability_table_check_best_of:"; cat "$tmp/out"; fail=1
fi
echo '{"iteration": 0, "exploitability": 0.6, "gain_ego": 0.2, "gain_opp": 0.4, "best_of": 2}' \
  > "$tmp/stale/exploit_best.json"
expect_error exploitability_table_check_best_of_wrong "the lowest logged of the run's last 2 is 1" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --check exploit_best.json
# --windows: the mean E per window (iterations 0-1 of a 2-iteration run: 1.0 and 0.5).
if ! "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --windows 2 > "$tmp/out" 2>&1 ||
   ! grep -qF "| $tmp/stale | 0.750 |" "$tmp/out" || ! grep -qF "| mean | 0.750 |" "$tmp/out"; then
  echo "FAIL exploitability_table --windows 2:"; cat "$tmp/out"; fail=1
fi
if ! "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --windows 3 > "$tmp/out" 2>&1 ||
   ! grep -qF "| $tmp/stale | 0.750 (2) |" "$tmp/out" || ! grep -qF "| mean |  |" "$tmp/out"; then
  echo "FAIL exploitability_table --windows 3 (a partial window):"; cat "$tmp/out"; fail=1
fi
expect_error exploitability_table_windows_zero "--windows must be at least 1, not 0" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --windows 0
# --check NAME: another check file of the same folder (here one that finds more).
echo '{"iteration": 2, "exploitability": 1.2, "gain_ego": 0.7, "gain_opp": 0.5}' \
  > "$tmp/stale/exploit_temps.json"
if ! "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --check exploit_temps.json \
     > "$tmp/out" 2>&1 || ! grep -qF "| 1.200 (0.700, 0.500) |" "$tmp/out"; then
  echo "FAIL exploitability_table --check:"; cat "$tmp/out"; fail=1
fi
# Two checks: each gain is its best over them (ego 0.7 from the first, opp 0.8 from the
# second), so the sides are taken apart.
echo '{"iteration": 2, "exploitability": 0.9, "gain_ego": 0.1, "gain_opp": 0.8}' \
  > "$tmp/stale/exploit_other.json"
if ! "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --check exploit_temps.json \
     --check exploit_other.json > "$tmp/out" 2>&1 || ! grep -qF "| 1.500 (0.700, 0.800) |" "$tmp/out"; then
  echo "FAIL exploitability_table with two --check:"; cat "$tmp/out"; fail=1
fi
# A check of another mixture (exploit --tail 2) cannot join the run's own checks.
echo '{"iteration": 2, "exploitability": 0.3, "gain_ego": 0.1, "gain_opp": 0.2, "tail": 2, "weights": null}' \
  > "$tmp/stale/exploit_tail.json"
expect_error exploitability_table_check_mixtures "checked different mixtures" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --check exploit_temps.json \
  --check exploit_tail.json
expect_error exploitability_table_check_missing "exploit_none.json does not exist" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --check exploit_none.json
expect_error exploitability_table_check_path "--check names a file in each run folder" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --check ../x.json
# --checks-over PATTERN: the checks of earlier iterations, one row per iteration every run
# has (1 here: the second run has no check at 3), the mean +- population std over the runs.
mkdir -p "$tmp/second"
cp "$tmp/stale/exploitability.csv" "$tmp/stale/exploit_final.json" "$tmp/second/"
echo '{"iteration": 1, "exploitability": 0.3, "gain_ego": 0.2, "gain_opp": 0.1}' \
  > "$tmp/stale/exploit_1_t.json"
echo '{"iteration": 1, "exploitability": 0.5, "gain_ego": 0.4, "gain_opp": 0.1}' \
  > "$tmp/second/exploit_1_t.json"
echo '{"iteration": 3, "exploitability": 0.9, "gain_ego": 0.4, "gain_opp": 0.5}' \
  > "$tmp/stale/exploit_3_t.json"
# Not of the pattern: '.' is no wildcard, and k has no leading zeros.
for d in stale second; do
  echo '{"iteration": 2, "exploitability": 0.9, "gain_ego": 0.4, "gain_opp": 0.5}' \
    > "$tmp/$d/exploit_2_tXjson"
  echo '{"iteration": 2, "exploitability": 0.9, "gain_ego": 0.4, "gain_opp": 0.5}' \
    > "$tmp/$d/exploit_02_t.json"
done
if ! "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" "$tmp/second" \
     --checks-over 'exploit_{k}_t.json' > "$tmp/out" 2>&1 ||
   ! grep -qF "| 1 | 0.300 (0.200, 0.100) | 0.500 (0.400, 0.100) | 0.400 +- 0.100 |" "$tmp/out" ||
   grep -qF "| 3 |" "$tmp/out" || grep -qF "| 2 |" "$tmp/out"; then
  echo "FAIL exploitability_table --checks-over:"; cat "$tmp/out"; fail=1
fi
# --iterations K: a run read as it was at K (the first K rows, a check of iteration K);
# one that is shorter, or a check of another iteration, is refused.
if ! "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --iterations 1 \
     --check exploit_1_t.json > "$tmp/out" 2>&1 ||
   ! grep -qF "| 1.000 | 1.000 | 0.300 (0.200, 0.100) | -0.500 |" "$tmp/out"; then
  echo "FAIL exploitability_table --iterations 1:"; cat "$tmp/out"; fail=1
fi
expect_error exploitability_table_iterations_short "has 2 iterations, fewer than --iterations 3" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --iterations 3
expect_error exploitability_table_iterations_check "checked iteration 2, not the --iterations 1" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --iterations 1
expect_error exploitability_table_iterations_zero "--iterations must be at least 1, not 0" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --iterations 0
# ... and --checks-over then lists the iterations up to K only (1, not 3).
if ! "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --iterations 1 \
     --check exploit_1_t.json --checks-over 'exploit_{k}_t.json' > "$tmp/out" 2>&1 ||
   ! grep -qF "| 1 | 0.300 (0.200, 0.100) | 0.300 +- 0.000 |" "$tmp/out" || grep -qF "| 3 |" "$tmp/out"; then
  echo "FAIL exploitability_table --iterations 1 --checks-over:"; cat "$tmp/out"; fail=1
fi
# A run that went on past K: its support is of later averages (state.json), so it is left
# out, and its steps and wall are those of its first K rows.
mkdir -p "$tmp/long"
cp "$tmp/stale/exploitability.csv" "$tmp/stale/exploit_1_t.json" "$tmp/stale/exploit_final.json" "$tmp/long/"
echo '{"ego_weights": [0.5, 0.5], "opp_weights": [1.0, 0.0]}' > "$tmp/long/state.json"
if ! "$py" "$src/benchmarks/exploitability_table.py" "$tmp/long" --iterations 1 \
     --check exploit_1_t.json > "$tmp/out" 2>&1 || ! grep -qF "| -0.500 | - | 10 | 1 s |" "$tmp/out" ||
   ! "$py" "$src/benchmarks/exploitability_table.py" "$tmp/long" > "$tmp/out" 2>&1 ||
   ! grep -qF "| -0.400 | 2 / 1 | 20 | 2 s |" "$tmp/out"; then
  echo "FAIL exploitability_table --iterations 1 on a longer run:"; cat "$tmp/out"; fail=1
fi
# Refusals name the problem and print no table.
expect_error exploitability_table_checks_over_none "no iteration has a check exploit_{k}_u.json" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --checks-over 'exploit_{k}_u.json'
rm "$tmp/second/exploit_1_t.json"
echo '{"iteration": 4, "exploitability": 0.9, "gain_ego": 0.4, "gain_opp": 0.5}' \
  > "$tmp/second/exploit_4_t.json"
expect_error exploitability_table_checks_over_disjoint "no iteration has a check exploit_{k}_t.json" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" "$tmp/second" \
  --checks-over 'exploit_{k}_t.json'
[ -s "$tmp/out" ] && { echo "FAIL exploitability_table_checks_over_disjoint printed:"; cat "$tmp/out"; fail=1; }
expect_error exploitability_table_checks_over_k "--checks-over names a file in each run folder with one {k}" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --checks-over exploit_temps.json
expect_error exploitability_table_checks_over_path "--checks-over names a file in each run folder" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/stale" --checks-over '../exploit_{k}.json'
echo '{"iteration": 2, "exploitability": 0.3, "gain_ego": 0.2, "gain_opp": 0.1}' \
  > "$tmp/second/exploit_1_t.json"
expect_error exploitability_table_checks_over_iteration "checked iteration 2, not the 1 of its name" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/second" --checks-over 'exploit_{k}_t.json'
echo '{"iteration": 1, "exploitability": 0.3' > "$tmp/second/exploit_1_t.json"
expect_error exploitability_table_checks_over_json "$tmp/second/exploit_1_t.json is not a check's JSON" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/second" --checks-over 'exploit_{k}_t.json'
echo '{"iteration": 1, "exploitability": 0.3}' > "$tmp/second/exploit_1_t.json"
expect_error exploitability_table_checks_over_keys "exploit_1_t.json is not a check's JSON: it lacks gain_ego, gain_opp" \
  "$py" "$src/benchmarks/exploitability_table.py" "$tmp/second" --checks-over 'exploit_{k}_t.json'
# trajectory_ranges.py: min, max and the share outside a bound, per player; bad bounds and
# unknown columns are named.
printf '%s\n' "sample,opponent,ego_component,opp_component,rho,t,player,x,delta,a0" \
  "0,0,0,0,0.1,0,ego,1.0,0.0,0.5" "0,0,0,0,0.1,1,ego,2.0,0.5,0.5" \
  "0,0,0,0,0.1,2,ego,3.0,0.41890001,0.5" "0,0,0,0,0.1,3,ego,4.0,-0.6,0.5" \
  "0,0,0,0,0.1,0,opp,0.0,0.1,0.5" > "$tmp/traj.csv"
if ! "$py" "$src/scripts/trajectory_ranges.py" "$tmp/traj.csv" --bound delta=-0.4189,0.4189 \
     > "$tmp/out" 2>&1 || ! grep -qF "| ego | delta | -0.6000 | 0.5000 | 50.0% |" "$tmp/out" ||
   ! grep -qF "| ego | x | 1.0000 | 4.0000 |  |" "$tmp/out" ||
   ! grep -qF "| opp | delta | 0.1000 | 0.1000 | 0.0% |" "$tmp/out" || grep -qF "a0" "$tmp/out"; then
  echo "FAIL trajectory_ranges:"; cat "$tmp/out"; fail=1
fi
expect_error trajectory_ranges_bound "--bound wants NAME=LO,HI, not 'delta'" \
  "$py" "$src/scripts/trajectory_ranges.py" "$tmp/traj.csv" --bound delta
expect_error trajectory_ranges_column "--bound names psi, not a state column" \
  "$py" "$src/scripts/trajectory_ranges.py" "$tmp/traj.csv" --bound psi=0,1
expect_error trajectory_ranges_missing "$tmp/none.csv does not exist" \
  "$py" "$src/scripts/trajectory_ranges.py" "$tmp/none.csv"
# compare_at_steps.py: a run that never reaches the other's budget is named.
expect_error compare_at_steps_short "never reaches" \
  "$py" "$src/benchmarks/compare_at_steps.py" "$tmp/stale" "$tmp/big"
if ! "$py" "$src/benchmarks/compare_at_steps.py" "$tmp/big" "$tmp/stale" > "$tmp/out" 2>&1 ||
   ! grep -qF "reaches it at iteration 0; mean E over iterations 0..0: 2.000" "$tmp/out"; then
  echo "FAIL compare_at_steps:"; cat "$tmp/out"; fail=1
fi
# --budget: a run judged at a given budget (15 steps: iteration 1, mean of 1.0 and 0.5)
if ! "$py" "$src/benchmarks/compare_at_steps.py" "$tmp/stale" --budget 15 > "$tmp/out" 2>&1 ||
   ! grep -qF "reaches it at iteration 1; mean E over iterations 0..1: 0.750" "$tmp/out"; then
  echo "FAIL compare_at_steps --budget:"; cat "$tmp/out"; fail=1
fi
expect_error compare_at_steps_both "give RUN_B or --budget STEPS, not both or neither" \
  "$py" "$src/benchmarks/compare_at_steps.py" "$tmp/stale" "$tmp/big" --budget 15
expect_error compare_at_steps_neither "give RUN_B or --budget STEPS, not both or neither" \
  "$py" "$src/benchmarks/compare_at_steps.py" "$tmp/stale"
expect_error table1_game "invalid choice: 'chess'" \
  "$py" "$src/benchmarks/table1.py" chess "$tmp" 5 "$tmp" "$tmp"
expect_error table1_missing "nash_seen.json does not exist" \
  "$py" "$src/benchmarks/table1.py" drones "$tmp" 5 "$tmp" "$tmp"
# table1.py names the runs' settings from their config.yaml, refuses two runs whose
# settings differ in anything but the seed, and names the BR's extra flags (--br-flags=).
mkdir -p "$tmp/t1/r0" "$tmp/t1/r1"
for cell in nash_seen nash_unseen br_seen br_unseen; do
  echo '{"rho_mean": 0.1, "rho_std": 0.2, "satisfaction_rate": 0.5, "opp": [{"policy": "p",
        "episodes": 50, "rho_mean": 0.1, "rho_std": 0.1, "satisfaction_rate": 0.5}]}' \
    >"$tmp/t1/$cell.json"
done
echo "BR line" >"$tmp/t1/br.log"
echo "fsp_seed0 1 s" >"$tmp/t1/times.txt"
for r in r0 r1; do
  echo '{"iterations_done": 3, "final": {"exploitability": 0.1, "average_value": 0.2}}' \
    >"$tmp/t1/$r/summary.json"
  printf 'seed: %s\naveraging: nash\nrestarts: 8\ntemperature: [10, 30]\n' "${r#r}" \
    >"$tmp/t1/$r/config.yaml"
done
if ! "$py" "$src/benchmarks/table1.py" drones "$tmp/t1" 3 "$tmp/t1/r0" "$tmp/t1/r1" \
     --br-flags="--epochs 400" >"$tmp/out" 2>&1 ||
   ! grep -qF -- "config.yaml: averaging nash, restarts 8, temperature [10, 30]." "$tmp/out" ||
   ! grep -qF -- "--against brs=1-1 --seed 1 --epochs 400\`: BR line" "$tmp/out"; then
  echo "FAIL table1 settings, --br-flags:"; cat "$tmp/out"; fail=1
fi
echo "restarts: 4" >>"$tmp/t1/r1/config.yaml"
expect_error table1_runs_differ "differ in restarts (their config.yaml)" \
  "$py" "$src/benchmarks/table1.py" drones "$tmp/t1" 3 "$tmp/t1/r0" "$tmp/t1/r1"
expect_error plot_eval_missing "$tmp/nope.csv does not exist" \
  "$py" "$src/scripts/plot_eval.py" --scenario "$src/configs/vehicles.yaml" --out "$tmp/p.png" \
  "$tmp/nope.csv"
expect_error plot_run_missing "exploitability.csv does not exist" \
  "$py" "$src/scripts/plot_run.py" "$tmp/nope"
expect_error make_pursuer_missing "cannot read $tmp/nope.yaml" \
  "$py" "$src/scripts/make_pursuer.py" "$tmp/nope.yaml" "$tmp/out.pt"
[ -e "$tmp/out.pt" ] && { echo "FAIL make_pursuer: wrote $tmp/out.pt on bad input"; fail=1; }

# exploitability_experiment.sh with a stand-in binary (STLGAME) that records what it is
# asked: a run extended from 2 to 4 iterations is checked again, the check of 2 is kept
# beside the new one, and PLOT=0 ends before the figure.
mkdir -p "$tmp/exp/benchmarks" "$tmp/exp/scripts"
cp "$src/benchmarks/exploitability_experiment.sh" "$tmp/exp/benchmarks/"
cp "$src/scripts/help.sh" "$tmp/exp/scripts/"
cat > "$tmp/exp/fake_stlgame" <<'FAKE'
#!/usr/bin/env bash
cmd=$1; shift
while [ $# -gt 0 ]; do
  case $1 in
    --out) out=$2; shift ;;
    --resume|--run) dir=$2; shift ;;
    --iterations) iters=$2; shift ;;
    --population-members) members=$2; shift ;;
  esac
  shift
done
if [ "$cmd" = fsp ]; then
  dir=${dir:-$out}
  mkdir -p "$dir"; touch "$dir/config.yaml"; echo "$iters" > "$dir/iters"
else
  printf '{"iteration": %s, "from_population": true, "population_members": %s}\n' \
    "$(cat "$dir/iters")" "$members" > "$out"
fi
echo "$cmd" >> "$(dirname "$0")/calls"
FAKE
chmod +x "$tmp/exp/fake_stlgame"
for n in 2 4 4; do
  if ! STLGAME="$tmp/exp/fake_stlgame" INITS=0 TAG=t PLOT=0 \
       bash "$tmp/exp/benchmarks/exploitability_experiment.sh" vehicles "$n" > "$tmp/out" 2>&1; then
    echo "FAIL exploitability_experiment at $n iterations:"; cat "$tmp/out"; fail=1
  fi
done
# Re-checked at 4 with 2 seeded members, then 1, then 2 again: the last re-check replaces
# a 1-member check whose kept name (_4_m1) is taken, so the older copy gets a suffix.
for m in 2 1 2; do
  STLGAME="$tmp/exp/fake_stlgame" INITS=0 TAG=t PLOT=0 EXPLOIT_MEMBERS=$m \
    bash "$tmp/exp/benchmarks/exploitability_experiment.sh" vehicles 4 > "$tmp/out" 2>&1 ||
    { echo "FAIL exploitability_experiment with $m members:"; cat "$tmp/out"; fail=1; }
done
run="$tmp/exp/runs/exp-vehicles-grad-t-init0"
for kept in exploit_final_4_m1.json exploit_final_4_m1.json.~1~ exploit_final_4_m2.json; do
  [ -f "$run/$kept" ] || { echo "FAIL exploitability_experiment did not keep $kept:"; ls "$run"; fail=1; }
done
grep -qF '"population_members": 2' "$run/exploit_final.json" ||
  { echo "FAIL exploitability_experiment: the last check is not the 2-member one"; fail=1; }
expect_error exploitability_experiment_plot "PLOT must be 0 or 1, got 'no'" \
  env STLGAME="$tmp/exp/fake_stlgame" PLOT=no bash "$tmp/exp/benchmarks/exploitability_experiment.sh" vehicles 4
if [ "$(tr '\n' ' ' < "$tmp/exp/calls")" != "fsp exploit fsp exploit fsp fsp exploit fsp exploit fsp exploit " ] ||
   ! grep -qF '"iteration": 4' "$run/exploit_final.json" ||
   ! grep -qF '"iteration": 2' "$run/exploit_final_2_m1.json" ||
   [ -e "$tmp/exp/docs" ]; then
  echo "FAIL exploitability_experiment keeps earlier checks, skips the plot with PLOT=0:"
  cat "$tmp/exp/calls"; ls "$run" "$tmp/exp"; fail=1
fi

[ "$fail" -eq 0 ] && echo "all script command-line checks passed"
exit "$fail"
