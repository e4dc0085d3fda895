#!/usr/bin/env bash
# The command-line contract for bad input: exit code 2, one line starting "error:" on
# stderr naming the problem, no stack trace. Usage: cli_errors_test.sh STLGAME DATA_DIR
set -u
bin=$1
data=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0

printf 'x,y\n0.5,1\n-0.25,2\n1,3\n' >"$tmp/good.csv"
printf 'x,y\n1,2\n3\n' >"$tmp/ragged.csv"
printf 'x,y\n1,abc\n' >"$tmp/nonnumeric.csv"
printf 'x,y\n' >"$tmp/empty_trace.csv"
: >"$tmp/empty_file.csv"

# expect_error NAME EXPECTED_FRAGMENT ARGS...
expect_error() {
  local name=$1 fragment=$2
  shift 2
  "$bin" "$@" >"$tmp/out" 2>"$tmp/err"
  local rc=$?
  local first
  first=$(head -n 1 "$tmp/err")
  if [ "$rc" -ne 2 ]; then
    echo "FAIL $name: exit code $rc, expected 2"; fail=1
  elif [[ "$first" != error:* ]]; then
    echo "FAIL $name: stderr does not start with 'error:': $first"; fail=1
  elif ! grep -qF -- "$fragment" <<<"$first"; then
    echo "FAIL $name: '$fragment' not in: $first"; fail=1
  elif grep -q -E "terminate called|Exception raised from|frame #" "$tmp/err"; then
    echo "FAIL $name: stack trace on stderr"; fail=1
  else
    echo "ok   $name: $first"
  fi
}

expect_error syntax "column 17" stl --spec "always[0,2](x > )" --trace "$tmp/good.csv"
"$bin" stl --spec "always[0,2](x > )" --trace "$tmp/good.csv" 2>&1 | grep -q '^  *\^$' \
  || { echo "FAIL syntax: no caret line"; fail=1; }
expect_error unknown_signal "signal 'z'" stl --spec "always(z > 0)" --trace "$tmp/good.csv"
expect_error interval_order "exceeds" stl --spec "always[5,2](x > 0)" --trace "$tmp/good.csv"
expect_error interval_negative "non-negative" stl --spec "always[-1,2](x > 0)" --trace "$tmp/good.csv"
expect_error ragged "row has 1 fields" stl --spec "x > 0" --trace "$tmp/ragged.csv"
expect_error nonnumeric "not a number" stl --spec "x > 0" --trace "$tmp/nonnumeric.csv"
expect_error empty_trace "no sample rows" stl --spec "x > 0" --trace "$tmp/empty_trace.csv"
expect_error empty_file "empty" stl --spec "x > 0" --trace "$tmp/empty_file.csv"
expect_error missing_file "cannot open" stl --spec "x > 0" --trace "$tmp/none.csv"
expect_error semantics "unknown semantics 'soft'" stl --spec "x > 0" --trace "$tmp/good.csv" --semantics soft
expect_error bad_flag "--bogus" stl --spec "x > 0" --trace "$tmp/good.csv" --bogus
STLGAME_THREADS=two expect_error threads_env "STLGAME_THREADS='two'" stl --spec "x > 0" --trace "$tmp/good.csv"
expect_error temperature "temperature" stl --spec "x > 0" --trace "$tmp/good.csv" --semantics lse --temperature -1

# fsp / exploit: a bad config is refused before any work starts, and nothing is written.
configs=$data/../../configs
sed 's/^dt: 0.1 .*/dt: -0.1/' "$configs/vehicles.yaml" >"$tmp/negdt.yaml"
sed 's/^horizon: 50 .*/horizon: many/' "$configs/vehicles.yaml" >"$tmp/badtype.yaml"
{ cat "$configs/vehicles.yaml"; echo "colour: blue"; } >"$tmp/unknown.yaml"
sed 's/ego_x - opp_x/ego_w - opp_x/' "$configs/vehicles.yaml" >"$tmp/badsignal.yaml"
expect_error fsp_init "initial condition 7 is out of range" fsp --scenario "$configs/vehicles.yaml" --init 7 --out "$tmp/run_init"
expect_error fsp_dt "'dt' must be > 0" fsp --scenario "$tmp/negdt.yaml" --out "$tmp/run_dt"
expect_error fsp_type "'horizon' must be an integer" fsp --scenario "$tmp/badtype.yaml" --out "$tmp/run_type"
expect_error fsp_unknown_key "unknown key 'colour'" fsp --scenario "$tmp/unknown.yaml" --out "$tmp/run_key"
expect_error fsp_signal "unknown signal 'ego_w'" fsp --scenario "$tmp/badsignal.yaml" --out "$tmp/run_sig"
expect_error fsp_missing "cannot open" fsp --scenario "$tmp/none.yaml" --out "$tmp/run_missing"
expect_error fsp_br "--br must be grad or ppo, got 'sgd'" fsp --scenario "$configs/vehicles.yaml" --br sgd --out "$tmp/run_br"
expect_error fsp_ppo_lr "--ppo-lr must be > 0" fsp --scenario "$configs/vehicles.yaml" --br ppo --ppo-lr 0 --out "$tmp/run_ppo"
expect_error fsp_ppo_minibatches "--ppo-minibatches must be in" fsp --scenario "$configs/vehicles.yaml" --br ppo --ppo-minibatches 64 --out "$tmp/run_ppo"
expect_error fsp_ppo_minibatches_divide "--ppo-minibatches must be in [1, --ppo-episodes-per-update] and divide it" fsp --scenario "$configs/vehicles.yaml" --br ppo --ppo-minibatches 5 --out "$tmp/run_ppo"
expect_error fsp_ppo_warm "--warm-start applies to --br grad only" fsp --scenario "$configs/vehicles.yaml" --br ppo --warm-start --out "$tmp/run_ppo_warm"
expect_error fsp_epochs "--epochs must be >= 1" fsp --scenario "$configs/vehicles.yaml" --epochs 0 --out "$tmp/run_ep"
expect_error fsp_warm_from "--warm-start-from must be previous or best, got 'last'" fsp --scenario "$configs/vehicles.yaml" --warm-start --warm-start-from last --out "$tmp/run_warm"
expect_error fsp_warm_from_alone "--warm-start-from best needs --warm-start" fsp --scenario "$configs/vehicles.yaml" --warm-start-from best --out "$tmp/run_warm"
expect_error fsp_warm_members_prev "--warm-start-members 2 needs --warm-start --warm-start-from best" fsp --scenario "$configs/vehicles.yaml" --warm-start --warm-start-members 2 --out "$tmp/run_warm"
expect_error fsp_keep_uniform "--keep-restarts 2 needs --averaging nash or robust: the 'uniform' rule weights one BR per iteration" fsp --scenario "$configs/vehicles.yaml" --keep-restarts 2 --out "$tmp/run_keep"
expect_error fsp_keep_many "--keep-restarts must be in [1, --restarts] (2), got 3" fsp --scenario "$configs/vehicles.yaml" --averaging nash --restarts 2 --keep-restarts 3 --out "$tmp/run_keep"
expect_error fsp_equilibria_uniform "--nash-equilibria 4 needs --averaging nash: the 'uniform' rule solves no game" fsp --scenario "$configs/vehicles.yaml" --nash-equilibria 4 --out "$tmp/run_keep"
expect_error fsp_equilibria_zero "--nash-equilibria must be >= 1" fsp --scenario "$configs/vehicles.yaml" --averaging nash --nash-equilibria 0 --out "$tmp/run_keep"
expect_error fsp_step_uniform "--nash-step below 1 needs --averaging nash: the 'uniform' rule solves no game" fsp --scenario "$configs/vehicles.yaml" --nash-step 0.5 --out "$tmp/run_keep"
expect_error fsp_step_zero "--nash-step must be in (0, 1]" fsp --scenario "$configs/vehicles.yaml" --averaging nash --nash-step 0 --out "$tmp/run_keep"
expect_error fsp_entropy_small "--nash-entropy-gap must be 0 (the LP's equilibrium) or at least 0.001 (smaller gaps take too many updates to solve)" fsp --scenario "$configs/vehicles.yaml" --averaging nash --nash-entropy-gap 0.0002 --out "$tmp/run_keep"
expect_error fsp_entropy_negative "--nash-entropy-gap must be 0 (the LP's equilibrium) or at least 0.001" fsp --scenario "$configs/vehicles.yaml" --averaging nash --nash-entropy-gap -0.1 --out "$tmp/run_keep"
expect_error fsp_entropy_uniform "--nash-entropy-gap needs --averaging nash: the 'uniform' rule solves no game" fsp --scenario "$configs/vehicles.yaml" --nash-entropy-gap 0.02 --out "$tmp/run_keep"
expect_error fsp_entropy_equilibria "--nash-entropy-gap and --nash-equilibria 4 exclude each other" fsp --scenario "$configs/vehicles.yaml" --averaging nash --nash-equilibria 4 --nash-entropy-gap 0.02 --out "$tmp/run_keep"
expect_error fsp_step_big "--nash-step must be in (0, 1]" fsp --scenario "$configs/vehicles.yaml" --averaging nash --nash-step 1.5 --out "$tmp/run_keep"
expect_error fsp_temperature "--temperature must be > 0" fsp --scenario "$configs/vehicles.yaml" --temperature 10,-3 --out "$tmp/run_keep"
expect_error fsp_temperatures_hard "--temperature with several values needs --train-semantics lse" fsp --scenario "$configs/vehicles.yaml" --train-semantics hard --temperature 10,30 --out "$tmp/run_keep"
expect_error fsp_select_exact "--select-every applies with --opponent-samples, --init-noise or --action-noise only" fsp --scenario "$configs/vehicles.yaml" --select-every 5 --out "$tmp/run_keep"
expect_error fsp_init_noise_negative "--init-noise must be >= 0 and finite" fsp --scenario "$configs/vehicles.yaml" --init-noise -0.1 --out "$tmp/run_keep"
expect_error fsp_init_noise_ppo "--init-noise applies to --br grad only" fsp --scenario "$configs/vehicles.yaml" --br ppo --init-noise 0.05 --out "$tmp/run_keep"
expect_error fsp_action_noise_negative "--action-noise must be >= 0 and finite" fsp --scenario "$configs/vehicles.yaml" --action-noise -0.2 --out "$tmp/run_keep"
expect_error fsp_action_noise_ppo "--action-noise applies to --br grad only" fsp --scenario "$configs/vehicles.yaml" --br ppo --action-noise 0.2 --out "$tmp/run_keep"
expect_error fsp_noise_samples_alone "--noise-samples applies with --action-noise only" fsp --scenario "$configs/vehicles.yaml" --noise-samples 4 --out "$tmp/run_keep"
expect_error fsp_noise_samples_zero "--noise-samples must be >= 1" fsp --scenario "$configs/vehicles.yaml" --action-noise 0.2 --noise-samples 0 --out "$tmp/run_keep"
expect_error fsp_robust_ppo "--averaging robust needs --br grad" fsp --scenario "$configs/vehicles.yaml" --br ppo --averaging robust --out "$tmp/run_keep"
expect_error fsp_robust_sampled "--averaging robust excludes --opponent-samples, --init-noise and --action-noise" fsp --scenario "$configs/vehicles.yaml" --averaging robust --opponent-samples 8 --out "$tmp/run_keep"
expect_error fsp_robust_noise "--averaging robust excludes" fsp --scenario "$configs/vehicles.yaml" --averaging robust --action-noise 0.2 --out "$tmp/run_keep"
expect_error fsp_robust_temperature_alone "--robust-temperature applies with --averaging robust only" fsp --scenario "$configs/vehicles.yaml" --averaging nash --robust-temperature 20 --out "$tmp/run_keep"
expect_error fsp_robust_temperature_zero "--robust-temperature must be > 0 and finite" fsp --scenario "$configs/vehicles.yaml" --averaging robust --robust-temperature 0 --out "$tmp/run_keep"
expect_error fsp_select_zero "--select-every must be >= 1" fsp --scenario "$configs/vehicles.yaml" --opponent-samples 4 --select-every 0 --out "$tmp/run_keep"
expect_error fsp_keep_ppo "--keep-restarts applies to --br grad only" fsp --scenario "$configs/vehicles.yaml" --br ppo --averaging nash --keep-restarts 2 --out "$tmp/run_keep"
expect_error fsp_warm_members_many "--warm-start-members must be in [1, --restarts] (4), got 5" fsp --scenario "$configs/vehicles.yaml" --warm-start --warm-start-from best --warm-start-members 5 --out "$tmp/run_warm"
expect_error fsp_averaging "unknown averaging rule 'mean'" fsp --scenario "$configs/vehicles.yaml" --averaging mean --out "$tmp/run_avg"
expect_error fsp_resume "is not a run folder" fsp --resume "$tmp"
# A flag the chosen trainer never reads is refused, not recorded in config.yaml.
expect_error fsp_ppo_grad_lr "--lr applies to --br grad only" fsp --scenario "$configs/vehicles.yaml" --br ppo --lr 0.5 --out "$tmp/run_flags"
expect_error fsp_ppo_semantics "--train-semantics applies to --br grad only" fsp --scenario "$configs/vehicles.yaml" --br ppo --train-semantics hard --out "$tmp/run_flags"
expect_error fsp_grad_ppo_flag "--ppo-clip applies to --br ppo only" fsp --scenario "$configs/vehicles.yaml" --ppo-clip 0.1 --out "$tmp/run_flags"
expect_error fsp_ppo_budget "--epochs sets the PPO budget only when --ppo-episodes is 0" fsp --scenario "$configs/vehicles.yaml" --br ppo --ppo-episodes 64 --epochs 5 --out "$tmp/run_flags"
expect_error exploit_run "is not a run folder" exploit --run "$tmp"
for d in run_init run_dt run_type run_key run_sig run_missing run_br run_ppo run_ppo_warm run_ep run_warm run_avg run_flags; do
  [ -e "$tmp/$d" ] && { echo "FAIL: $d was created by a refused run"; fail=1; }
done
"$bin" fsp --help | grep -q -- "--resume" || { echo "FAIL fsp --help"; fail=1; }
"$bin" exploit --help | grep -q -- "--iteration" || { echo "FAIL exploit --help"; fail=1; }

# Good input: values, and inf/-inf under --all.
out=$("$bin" stl --spec "eventually[1,1](x > 0)" --trace "$tmp/good.csv" --all)
expected=$'-0.25\n1\n-inf'
[ "$out" = "$expected" ] || { echo "FAIL --all: got $(echo $out)"; fail=1; }
out=$("$bin" stl --spec "always(x > -1) and F[0,1](y >= 2)" --trace "$tmp/good.csv")
[ "$out" = "0" ] || { echo "FAIL rho: got $out, expected 0"; fail=1; }
"$bin" stl --help | grep -q -- "--spec" || { echo "FAIL --help"; fail=1; }
# Named constants, as a scenario's d_min: the same spec with c = 1 spelled out.
out=$("$bin" stl --spec "always(x > c - 2) and F[0,1](y >= 2 * c)" --const c=1 --trace "$tmp/good.csv")
[ "$out" = "0" ] || { echo "FAIL --const: got $out, expected 0"; fail=1; }
out=$("$bin" stl --spec "F[0,1](y >= k^2)" --const k=2 --const c=1 --trace "$tmp/good.csv")
[ "$out" = "-2" ] || { echo "FAIL --const exponent: got $out, expected -2"; fail=1; }
expect_error const_form "must be NAME=VALUE" stl --spec "x > c" --const c --trace "$tmp/good.csv"
expect_error const_value "'abc' is not a finite number" stl --spec "x > c" --const c=abc --trace "$tmp/good.csv"
expect_error const_name "is not a name a spec can use" stl --spec "x > 0" --const not=1 --trace "$tmp/good.csv"
expect_error const_hides "would hide the signal 'x'" stl --spec "x > 0" --const x=1 --trace "$tmp/good.csv"
expect_error const_twice "given twice" stl --spec "x > c" --const c=1 --const c=2 --trace "$tmp/good.csv"
# export / eval / br (issue 5): refused clearly, nothing written.
"$bin" --threads 1 fsp --scenario "$configs/vehicles.yaml" --iterations 2 --epochs 1 --restarts 1 \
  --hidden 4 --plot-samples 0 --no-plots --out "$tmp/run1" >/dev/null 2>&1 || { echo "FAIL: tiny run"; fail=1; }
# Several temperatures: config.yaml holds the list (one stays a number), a resume must give
# the same list, and exploit's JSON names the semantics of its BRs.
"$bin" --threads 1 fsp --scenario "$configs/vehicles.yaml" --iterations 1 --epochs 1 --restarts 1 \
  --hidden 4 --plot-samples 0 --no-plots --temperature 10,30 --out "$tmp/run_temps" >/dev/null 2>&1 ||
  { echo "FAIL: run with two temperatures"; fail=1; }
grep -qx "temperature: \[10, 30\]" "$tmp/run_temps/config.yaml" || { echo "FAIL: temperature list not in config.yaml"; fail=1; }
grep -qx "temperature: 10" "$tmp/run1/config.yaml" || { echo "FAIL: one temperature is not a number"; fail=1; }
expect_error fsp_resume_temperature "--temperature 10 differs from the run's [10, 30]" fsp --resume "$tmp/run_temps" --temperature 10
"$bin" --threads 1 exploit --run "$tmp/run1" --epochs 1 --restarts 1 --temperature 5,50 --out "$tmp/temps.json" >/dev/null 2>&1 ||
  { echo "FAIL: exploit with two temperatures"; fail=1; }
/usr/bin/python3 -c 'import json,sys; j=json.load(open(sys.argv[1]))
assert [s["temperature"] for s in j["train_semantics"]] == [5, 50], j["train_semantics"]
assert j["best_semantics_ego"] in (0, 1) and j["best_semantics_opp"] in (0, 1)' "$tmp/temps.json" ||
  { echo "FAIL: exploit JSON does not name its two semantics"; fail=1; }
"$bin" export --run "$tmp/run1" --role opp --out "$tmp/opp.pt" >/dev/null || { echo "FAIL export"; fail=1; }
"$bin" export --run "$tmp/run1" --role ego --br 1 --out "$tmp/ego.pt" >/dev/null || { echo "FAIL export"; fail=1; }
expect_error export_run "is not a run folder" export --run "$tmp" --role ego --out "$tmp/x.pt"
# Stochastic components (--action-noise): exploit and meta-game play them with their noise
# (the check on a bank of its own size); the commands that would play their means refuse.
"$bin" --threads 1 fsp --scenario "$configs/vehicles.yaml" --iterations 1 --epochs 1 --restarts 1 \
  --hidden 4 --plot-samples 2 --no-plots --action-noise 0.2 --noise-samples 2 --out "$tmp/run_noisy" \
  >/dev/null 2>&1 || { echo "FAIL: run with --action-noise"; fail=1; }
"$bin" --threads 1 exploit --run "$tmp/run_noisy" --epochs 1 --restarts 1 --noise-samples 3 \
  --out "$tmp/noisy.json" >/dev/null 2>&1 || { echo "FAIL: exploit of a stochastic run"; fail=1; }
/usr/bin/python3 -c 'import json,sys; j=json.load(open(sys.argv[1]))
assert j["action_noise"] == 0.2 and j["noise_samples"] == 3, j' "$tmp/noisy.json" ||
  { echo "FAIL: exploit JSON does not name the noise"; fail=1; }
"$bin" --threads 1 meta-game --run "$tmp/run_noisy" --out "$tmp/noisy_game.csv" >/dev/null 2>&1 ||
  { echo "FAIL: meta-game of a stochastic run"; fail=1; }
stochastic="does not play stochastic components yet: the members of $tmp/run_noisy add action noise of std 0.2"
expect_error export_stochastic "stlgame export $stochastic" export --run "$tmp/run_noisy" --role ego --out "$tmp/noisy.pt"
expect_error eval_stochastic "stlgame eval $stochastic" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run_noisy:avg" --opp "$tmp/run1:avg" --out "$tmp/noisy_eval.json"
expect_error br_stochastic "stlgame br $stochastic" br --run "$tmp/run_noisy" --role ego --against avg --out "$tmp/noisy.pt"
expect_error refine_stochastic "stlgame refine $stochastic" refine --run "$tmp/run_noisy" --out "$tmp/noisy_ref"
for f in noisy.pt noisy_eval.json noisy_ref; do
  [ ! -e "$tmp/$f" ] || { echo "FAIL: a refused command wrote $f"; fail=1; }
done
expect_error exploit_noise_samples "--noise-samples applies to runs with --action-noise only" exploit --run "$tmp/run1" --noise-samples 4
# A bad key in either YAML file of a run names that file.
cp -r "$tmp/run1" "$tmp/badcfg" && echo "colour: blue" >>"$tmp/badcfg/config.yaml"
expect_error run_config_names_file "$tmp/badcfg/config.yaml: unknown key 'colour'" export --run "$tmp/badcfg" --role ego --out "$tmp/x.pt"
cp -r "$tmp/run1" "$tmp/badscn" && echo "colour: blue" >>"$tmp/badscn/scenario.yaml"
expect_error run_scenario_names_file "$tmp/badscn/scenario.yaml: unknown key 'colour'" export --run "$tmp/badscn" --role ego --out "$tmp/x.pt"
expect_error export_iteration "--iteration: iteration 5 is out of range" export --run "$tmp/run1" --role ego --iteration 5 --out "$tmp/x.pt"
expect_error export_br "--br: BR 7 is out of range" export --run "$tmp/run1" --role ego --br 7 --out "$tmp/x.pt"
expect_error export_role "--role must be ego or opp" export --run "$tmp/run1" --role both --out "$tmp/x.pt"
expect_error export_out "cannot write into folder" export --run "$tmp/run1" --role ego --out "$tmp/none/x.pt"
expect_error export_out_dir "is a folder" export --run "$tmp/run1" --role ego --out "$tmp"
expect_error export_both "excludes" export --run "$tmp/run1" --role ego --iteration 1 --br 1 --out "$tmp/x.pt"
expect_error export_br_negative "--br" export --run "$tmp/run1" --role ego --br -2 --out "$tmp/x.pt"
expect_error export_iteration_negative "--iteration" export --run "$tmp/run1" --role ego --iteration -1 --out "$tmp/x.pt"
expect_error exploit_iteration_negative "--iteration" exploit --run "$tmp/run1" --iteration -7
expect_error exploit_out "cannot write into folder" exploit --run "$tmp/run1" --epochs 1 --restarts 1 --out "$tmp/none/e.json"
expect_error exploit_samples "--opponent-samples must be >= 0" exploit --run "$tmp/run1" --opponent-samples -2
expect_error exploit_temperature "--temperature must be > 0" exploit --run "$tmp/run1" --temperature 30,0
# --resume --iterations can only extend a run; the finished run and its files stay as they were.
cp "$tmp/run1/state.json" "$tmp/state_before.json"
expect_error fsp_resume_shrink "--iterations 1 is below the run's 2" fsp --resume "$tmp/run1" --iterations 1
cmp -s "$tmp/run1/state.json" "$tmp/state_before.json" || { echo "FAIL fsp_resume_shrink: state.json changed"; fail=1; }
[ -e "$tmp/x.pt" ] && { echo "FAIL: a refused export wrote x.pt"; fail=1; }
expect_error eval_run_scenario "the run plays scenario 'vehicles'" eval --scenario "$configs/drones.yaml" --ego "$tmp/run1:avg" --opp "$tmp/run1:avg"
# The same scenario with squashed observations: the run's policies read other inputs.
sed '/^observation_scale:/a observation_squash: true' "$configs/vehicles.yaml" >"$tmp/vehicles_tanh.yaml"
expect_error eval_run_squash "the run's scenario has other action bounds, observation_scale or observation_squash than 'vehicles'" eval --scenario "$tmp/vehicles_tanh.yaml" --ego "$tmp/run1:avg" --opp "$tmp/run1:avg"
expect_error eval_file_scenario "is a policy for scenario 'vehicles', not for 'drones'" eval --scenario "$configs/drones.yaml" --ego "$tmp/ego.pt" --opp "$tmp/opp.pt"
expect_error eval_role "is a policy for the opp, used as the ego" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/opp.pt" --opp "$tmp/run1:avg"
expect_error eval_not_torchscript "is not a TorchScript file" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/good.csv" --opp "$tmp/run1:avg"
expect_error eval_no_file "cannot open policy file" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/none.pt" --opp "$tmp/run1:avg"
expect_error eval_not_run "is not a run folder" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/none:avg" --opp "$tmp/run1:avg"
expect_error eval_range "--ego: BR 9 is out of range" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:br=9" --opp "$tmp/run1:avg"
expect_error eval_brs "I must be <= J" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:brs=1-0" --opp "$tmp/run1:avg"
expect_error eval_episodes "--episodes must be >= 1" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:avg" --opp "$tmp/run1:avg" --episodes 0
expect_error eval_noise "--opp-noise must be >= 0" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:avg" --opp "$tmp/run1:avg" --opp-noise -1
expect_error eval_init_noise "--init-noise must be >= 0" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:avg" --opp "$tmp/run1:avg" --init-noise -0.5
expect_error eval_init "initial condition 9 is out of range" eval --scenario "$configs/vehicles.yaml" --init 9 --ego "$tmp/run1:avg" --opp "$tmp/run1:avg"
expect_error eval_too_few_episodes "--episodes 2 is fewer than the 3 opponents" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:avg" --opp "$tmp/run1:avg" --opp "$tmp/opp.pt" --opp "$tmp/run1:br=0" --episodes 2
expect_error eval_plot_nothing "--plot-samples 0 leaves nothing" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:avg" --opp "$tmp/run1:avg" --plot "$tmp/p.png" --plot-samples 0
# Every output path is checked before the episodes run: no JSON without its plot.
expect_error eval_plot_folder "--plot '$tmp/none/p.png': cannot write into folder" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:avg" --opp "$tmp/run1:avg" --out "$tmp/eval.json" --plot "$tmp/none/p.png"
[ -e "$tmp/eval.json" ] && { echo "FAIL eval_plot_folder: wrote eval.json"; fail=1; }
expect_error br_against "expected avg, avg=K, avg=I-J, br=K, brs=I-J, weights=FILE or refined=DIR" br --run "$tmp/run1" --role ego --against best --out "$tmp/x.pt"
expect_error br_temperature "--temperature must be > 0" br --run "$tmp/run1" --role ego --against avg --temperature 10,0 --out "$tmp/x.pt"
[ -e "$tmp/x.pt" ] && { echo "FAIL br_temperature: wrote x.pt"; fail=1; }
# br --temperature trains every initialisation under each temperature and says so.
"$bin" --threads 1 br --run "$tmp/run1" --role opp --against avg --epochs 1 --restarts 1 --temperature 5,50 \
  --out "$tmp/br_temps.pt" >/dev/null 2>"$tmp/br_temps.log" || { echo "FAIL: br with two temperatures"; fail=1; }
grep -q "1 restarts x 1 epochs, each under 2 training semantics" "$tmp/br_temps.log" && [ -s "$tmp/br_temps.pt" ] ||
  { echo "FAIL: br --temperature 5,50 did not train under 2 semantics"; cat "$tmp/br_temps.log"; fail=1; }
expect_error meta_game_run "is not a run folder" meta-game --run "$tmp"
expect_error meta_game_iteration "--iteration 3 is out of range: the run has 2 finished iterations" meta-game --run "$tmp/run1" --iteration 3
expect_error meta_game_out "cannot write into folder" meta-game --run "$tmp/run1" --out "$tmp/none/g.csv"
[ -e "$tmp/run1/meta_game_2.csv" ] && { echo "FAIL: a refused meta-game wrote a CSV"; fail=1; }
expect_error meta_game_equilibria "--nash-equilibria" meta-game --run "$tmp/run1" --nash-equilibria 0
expect_error meta_game_entropy_gap "--entropy-gap must be 0 (the LP's equilibrium) or at least 0.001" meta-game --run "$tmp/run1" --entropy-gap -0.5
expect_error meta_game_entropy_small "--entropy-gap must be 0 (the LP's equilibrium) or at least 0.001" meta-game --run "$tmp/run1" --entropy-gap 0.0005
expect_error meta_game_entropy_sentinel "--entropy-gap must be 0 (the LP's equilibrium) or at least 0.001" meta-game --run "$tmp/run1" --entropy-gap -1
expect_error meta_game_weights_out "--weights-out '$tmp/none/w.csv': cannot write into folder" meta-game --run "$tmp/run1" --weights-out "$tmp/none/w.csv"
[ -e "$tmp/run1/meta_game_2.csv" ] && { echo "FAIL: a refused meta-game wrote a CSV"; fail=1; }
# exploit --weights: mixtures of the final populations (3 slots), checked before any BR trains
printf 'a,b\n' >"$tmp/w_header.csv"
printf 'slot,ego,opp\n0,0.5,0.5\n1,0.5,0.5\n' >"$tmp/w_count.csv"
printf 'slot,ego,opp\n0,0.5,0.5\n2,0.5,0.5\n1,0,0\n' >"$tmp/w_slot.csv"
printf 'slot,ego,opp\n0,0.5,0.5\n1,0.4,0.5\n2,0,0\n' >"$tmp/w_sum.csv"
printf 'slot,ego,opp\n0,0.5,0.5\n1,0.5,-0.5\n2,0,1\n' >"$tmp/w_negative.csv"
printf 'slot,ego,opp\n0,1,1\n1,0,0,0\n2,0,0\n' >"$tmp/w_fields.csv"
expect_error exploit_weights_file "$tmp/none.csv" exploit --run "$tmp/run1" --epochs 1 --restarts 1 --weights "$tmp/none.csv"
expect_error exploit_weights_header "line 1: expected the header 'slot,ego,opp'" exploit --run "$tmp/run1" --epochs 1 --restarts 1 --weights "$tmp/w_header.csv"
expect_error exploit_weights_count "2 slots, but the populations of iteration 2 have 3" exploit --run "$tmp/run1" --epochs 1 --restarts 1 --weights "$tmp/w_count.csv"
expect_error exploit_weights_slot "line 3: expected slot 1" exploit --run "$tmp/run1" --epochs 1 --restarts 1 --weights "$tmp/w_slot.csv"
expect_error exploit_weights_sum "the ego weights sum to 0.900000, not 1" exploit --run "$tmp/run1" --epochs 1 --restarts 1 --weights "$tmp/w_sum.csv"
expect_error exploit_weights_negative "line 3: '-0.5' is not a weight >= 0" exploit --run "$tmp/run1" --epochs 1 --restarts 1 --weights "$tmp/w_negative.csv"
expect_error exploit_weights_fields "line 3: expected three fields" exploit --run "$tmp/run1" --epochs 1 --restarts 1 --weights "$tmp/w_fields.csv"
# --tail W: the mean of the averages of iterations k-W+1..k, so 1 <= W <= k + 1
expect_error exploit_tail_zero "--tail 0 must be in 1..3: the averages of iterations 0..2 end at iteration 2" exploit --run "$tmp/run1" --epochs 1 --restarts 1 --tail 0
expect_error exploit_tail_long "--tail 3 must be in 1..2" exploit --run "$tmp/run1" --epochs 1 --restarts 1 --iteration 1 --tail 3
expect_error exploit_tail_weights "excludes" exploit --run "$tmp/run1" --epochs 1 --restarts 1 --tail 2 --weights "$tmp/w_count.csv"
ls "$tmp/run1"/exploit_*.json >/dev/null 2>&1 && { echo "FAIL: a refused exploit wrote a result"; fail=1; }
printf 'slot,ego,opp\n0,0.5,0.5\n1,0,0\n2,0,0\n3,0.5,0.5\n' >"$tmp/w_many.csv"
expect_error export_weights_many "--weights: $tmp/w_many.csv weights 4 members, but the run '$tmp/run1' has 3" export --run "$tmp/run1" --role ego --weights "$tmp/w_many.csv" --out "$tmp/x.pt"
expect_error export_weights_and_iteration "--iteration excludes --weights" export --run "$tmp/run1" --role ego --weights "$tmp/w_many.csv" --iteration 1 --out "$tmp/x.pt"
expect_error eval_weights_sum "the ego weights sum to 0.900000" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:weights=$tmp/w_sum.csv" --opp "$tmp/run1:avg"
expect_error eval_weights_empty "expected avg, avg=K, avg=I-J, br=K, brs=I-J, weights=FILE or refined=DIR" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:weights=" --opp "$tmp/run1:avg"
expect_error export_tail_long "--tail 4 must be in 1..3" export --run "$tmp/run1" --role ego --tail 4 --out "$tmp/x.pt"
expect_error export_tail_iteration "--iteration 5 is out of range" export --run "$tmp/run1" --role ego --iteration 5 --tail 2 --out "$tmp/x.pt"
expect_error export_tail_br "excludes" export --run "$tmp/run1" --role ego --br 1 --tail 2 --out "$tmp/x.pt"
expect_error eval_mean_open "'avg=1-': expected avg=I-J with two non-negative integers" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:avg=1-" --opp "$tmp/run1:avg"
expect_error eval_mean_negative "'avg=-1': expected avg=I-J with two non-negative integers" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:avg=-1" --opp "$tmp/run1:avg"
expect_error eval_mean_order "'avg=2-1': I must be <= J in avg=I-J" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:avg=2-1" --opp "$tmp/run1:avg"
expect_error eval_mean_range "iteration 3 is out of range" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:avg=1-3" --opp "$tmp/run1:avg"
[ -e "$tmp/x.pt" ] && { echo "FAIL: a refused export --weights or --tail wrote x.pt"; fail=1; }
# refine / exploit --refined: refused before any work, nothing written
expect_error refine_objective "--objective must be value or exploitability, not 'both'" refine --run "$tmp/run1" --objective both --out "$tmp/ref_bad"
expect_error refine_epochs "--epochs must be >= 1" refine --run "$tmp/run1" --epochs 0 --out "$tmp/ref_bad"
expect_error refine_steps "--exploiter-steps must be >= 0" refine --run "$tmp/run1" --objective exploitability --exploiter-steps -1 --out "$tmp/ref_bad"
expect_error refine_temperature "--temperature must be > 0" refine --run "$tmp/run1" --temperature 0 --out "$tmp/ref_bad"
expect_error refine_out_exists "--out $tmp/run1 exists" refine --run "$tmp/run1" --out "$tmp/run1"
expect_error refine_out_parent "cannot write into folder" refine --run "$tmp/run1" --out "$tmp/none/ref"
expect_error refine_weights_count "2 slots, but the populations of iteration 2 have 3" refine --run "$tmp/run1" --weights "$tmp/w_count.csv" --out "$tmp/ref_bad"
[ -e "$tmp/ref_bad" ] || [ -e "$tmp/ref_bad.partial" ] && { echo "FAIL: a refused refine wrote a folder"; fail=1; }
"$bin" --threads 1 refine --run "$tmp/run1" --epochs 1 --out "$tmp/ref1" >/dev/null 2>&1 || { echo "FAIL: refine"; fail=1; }
expect_error exploit_refined_missing "--refined $tmp: no refine.json (not a refine folder)" exploit --run "$tmp/run1" --refined "$tmp"
expect_error exploit_refined_iteration "--iteration 1, but $tmp/ref1 refines iteration 2" exploit --run "$tmp/run1" --refined "$tmp/ref1" --iteration 1
expect_error exploit_refined_tail "--tail and --refined exclude each other" exploit --run "$tmp/run1" --refined "$tmp/ref1" --tail 2
expect_error exploit_refined_run "$tmp/ref1 refines iteration 2, but $tmp/run_temps has 1 finished iterations: another run?" exploit --run "$tmp/run_temps" --refined "$tmp/ref1"
printf 'slot,ego,opp\n0,0.5,0.5\n1,0.5,0.5\n2,0,0\n' >"$tmp/w_good3.csv"
expect_error exploit_refined_weights "3 slots, but the populations of iteration 2 and the refined components have" exploit --run "$tmp/run1" --refined "$tmp/ref1" --weights "$tmp/w_good3.csv"
ls "$tmp/ref1"/exploit*.json >/dev/null 2>&1 && { echo "FAIL: a refused exploit --refined wrote a result"; fail=1; }
# --best-of W: the final averages have no logged exploitability; W within the logged ones
expect_error exploit_best_of_final "--best-of: iteration 2 has no logged exploitability (its averages are the run's final ones" exploit --run "$tmp/run1" --best-of 1 --iteration 2 --out "$tmp/best_x.json"
expect_error exploit_best_of_window "--best-of 3 must be in 1..2 (the logged iterations 0..1)" exploit --run "$tmp/run1" --best-of 3 --out "$tmp/best_x.json"
expect_error exploit_best_of_zero "--best-of -1 must be in 1..2" exploit --run "$tmp/run1" --best-of -1 --out "$tmp/best_x.json"
expect_error export_best_of_br "excludes" export --run "$tmp/run1" --role ego --best-of 2 --br 1 --out "$tmp/best_x.pt"
[ -e "$tmp/best_x.json" ] || [ -e "$tmp/best_x.pt" ] && { echo "FAIL: a refused --best-of wrote a file"; fail=1; }
# export --refined / eval DIR:refined=R: the same folder checks, nothing written
expect_error export_refined_missing "--refined $tmp: no refine.json (not a refine folder)" export --run "$tmp/run1" --role ego --refined "$tmp" --out "$tmp/ref_x.pt"
expect_error export_refined_run "$tmp/ref1 refines iteration 2, but $tmp/run_temps has 1 finished iterations: another run?" export --run "$tmp/run_temps" --role ego --refined "$tmp/ref1" --out "$tmp/ref_x.pt"
expect_error export_refined_and_tail "--tail excludes --refined" export --run "$tmp/run1" --role ego --refined "$tmp/ref1" --tail 2 --out "$tmp/ref_x.pt"
[ -e "$tmp/ref_x.pt" ] && { echo "FAIL: a refused export --refined wrote a file"; fail=1; }
expect_error eval_refined_missing "--ego $tmp: no refine.json (not a refine folder)" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:refined=$tmp" --opp "$tmp/run1:avg"
expect_error eval_refined_run "$tmp/ref1 refines iteration 2, but $tmp/run_temps has 1 finished iterations" eval --scenario "$configs/vehicles.yaml" --ego "$tmp/run1:avg" --opp "$tmp/run_temps:refined=$tmp/ref1"
for c in export eval br meta-game refine; do
  "$bin" $c --help | grep -q -- "--out" || { echo "FAIL $c --help"; fail=1; }
done
exit $fail
