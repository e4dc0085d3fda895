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
expect_error fsp_br "--br 'ppo' is not available" fsp --scenario "$configs/vehicles.yaml" --br ppo --out "$tmp/run_br"
expect_error fsp_epochs "--epochs must be >= 1" fsp --scenario "$configs/vehicles.yaml" --epochs 0 --out "$tmp/run_ep"
expect_error fsp_resume "is not a run folder" fsp --resume "$tmp"
expect_error exploit_run "is not a run folder" exploit --run "$tmp"
for d in run_init run_dt run_type run_key run_sig run_missing run_br run_ep; do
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
exit $fail
