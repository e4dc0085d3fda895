#!/usr/bin/env bash
# Runs every file of the bad-input corpus (tests/bad_inputs/MANIFEST) through the command
# that reads it and checks the error contract: exit code 2 (no crash, no core dump), stderr
# exactly one line "error: ..." holding the expected fragment (a spec syntax error may add
# its two-line caret block), nothing on stdout, and the output folder unchanged (checksums
# of every file before and after).
#
# Usage: bad_inputs_test.sh STLGAME SOURCE_DIR [KIND...]
#   KIND filters the MANIFEST's command column (stl-spec stl-trace fsp-scenario run-config
#   run-state run-policy); default: all.
# Commands, per kind (RUN is a copy of a finished 1-iteration vehicles run, hidden 4):
#   stl-spec      stlgame stl --spec "$(cat FILE)" --trace GOOD.csv      (in an empty folder)
#   stl-trace     stlgame stl --spec "x > 0" --trace FILE                 (in an empty folder)
#   fsp-scenario  stlgame fsp --scenario FILE --out EMPTY/run ...         (EMPTY stays empty)
#   run-config    FILE -> RUN/config.yaml;        fsp --resume RUN, then exploit --run RUN
#   run-state     FILE -> RUN/state.json;         fsp --resume RUN, then exploit --run RUN
#   run-policy    FILE -> RUN/policies/ego_001.pt; fsp --resume RUN, then exploit --run RUN
#   eval-policy   stlgame eval --scenario vehicles.yaml --ego FILE --opp RUN:avg ...
#                 (in an empty folder; without an `eval` command, as run-policy instead)
# EXPECTED-FRAGMENT may list alternatives separated by " || ".
set -u
bin=$1
src=$2
shift 2
kinds=("$@")
corpus=$src/tests/bad_inputs
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0
checked=0
ulimit -c 0  # a crash must show as an exit code here, not as a core file somewhere

printf 'x,y\n0.5,1\n-0.25,2\n1,3\n' >"$tmp/good.csv"

wanted() {
  [ ${#kinds[@]} -eq 0 ] && return 0
  local k
  for k in "${kinds[@]}"; do [ "$k" = "$1" ] && return 0; done
  return 1
}

# Checksums of every file (names and contents) under a folder.
fingerprint() { (cd "$1" && find . -type f -print0 | sort -z | xargs -0 -r sha256sum; find . | sort); }

# fragment_in "A || B" LINE: LINE holds A or B.
fragment_in() {
  local rest=$1 alt
  while :; do
    alt=${rest%% || *}
    grep -qF -- "$alt" <<<"$2" && return 0
    [ "$alt" = "$rest" ] && return 1
    rest=${rest#* || }
  done
}

have_eval=0
"$bin" eval --help >/dev/null 2>&1 && have_eval=1

# check NAME FRAGMENT DIR CMD...: runs CMD in DIR and checks the error contract.
check() {
  local name=$1 fragment=$2 dir=$3
  shift 3
  local before after rc
  before=$(fingerprint "$dir")
  (cd "$dir" && "$@") >"$tmp/out" 2>"$tmp/err" </dev/null
  rc=$?
  after=$(fingerprint "$dir")
  checked=$((checked + 1))
  local lines first
  lines=$(wc -l <"$tmp/err")
  first=$(head -n 1 "$tmp/err")
  local why=""
  if [ "$rc" -ne 2 ]; then
    why="exit code $rc, expected 2"
  elif [[ "$first" != error:* ]]; then
    why="stderr does not start with 'error:'"
  elif ! fragment_in "$fragment" "$first"; then
    why="'$fragment' not in the error line"
  elif [ "$lines" -ne 1 ] && ! { [ "$lines" -eq 3 ] && [[ "$first" == "error: spec syntax error"* ]] &&
                                 sed -n 3p "$tmp/err" | grep -qE '^ *\^$'; }; then
    why="stderr has $lines lines"
  elif [ -s "$tmp/out" ]; then
    why="output on stdout"
  elif [ "$before" != "$after" ]; then
    why="the output folder changed: $(diff <(echo "$before") <(echo "$after") | head -4 | tr '\n' ' ')"
  fi
  if [ -n "$why" ]; then
    echo "FAIL $name: $why"
    head -c 600 "$tmp/err" | sed 's/^/     | /'
    fail=1
  else
    echo "ok   $name: $(head -c 160 <<<"$first")"
  fi
}

base=""
make_base() {
  [ -n "$base" ] && return 0
  base=$tmp/base
  "$bin" --threads 1 fsp --scenario "$src/configs/vehicles.yaml" --init 0 --iterations 1 --epochs 2 \
    --restarts 1 --hidden 4 --plot-samples 0 --no-plots --out "$base" >/dev/null 2>"$tmp/base.log" ||
    { echo "FAIL: the base run did not finish"; cat "$tmp/base.log"; exit 1; }
}

files=0
while IFS=$'\t' read -r rel kind fragment; do
  [[ -z "$rel" || "$rel" == \#* ]] && continue
  files=$((files + 1))
  wanted "$kind" || continue
  file=$corpus/$rel
  [ -f "$file" ] || { echo "FAIL $rel: listed in MANIFEST but missing"; fail=1; continue; }
  case $kind in
    stl-spec)
      mkdir -p "$tmp/empty"
      spec=$(cat "$file")
      check "$rel" "$fragment" "$tmp/empty" "$bin" --threads 1 stl --spec "$spec" --trace "$tmp/good.csv"
      ;;
    stl-trace)
      mkdir -p "$tmp/empty"
      check "$rel" "$fragment" "$tmp/empty" "$bin" --threads 1 stl --spec "x > 0" --trace "$file"
      ;;
    fsp-scenario)
      mkdir -p "$tmp/empty"
      check "$rel" "$fragment" "$tmp/empty" "$bin" --threads 1 fsp --scenario "$file" --out run \
        --iterations 1 --epochs 1 --restarts 1 --hidden 4 --no-plots
      ;;
    eval-policy)
      make_base
      mkdir -p "$tmp/empty"
      if [ $have_eval -eq 1 ]; then
        check "$rel (eval)" "$fragment" "$tmp/empty" "$bin" --threads 1 eval --scenario \
          "$src/configs/vehicles.yaml" --init 0 --ego "$file" --opp "$base:avg" --episodes 2
      else
        rm -rf "$tmp/run" && cp -a "$base" "$tmp/run" && cp "$file" "$tmp/run/policies/ego_001.pt"
        check "$rel (exploit, no eval command)" "cannot read policy checkpoint || does not hold" \
          "$tmp/run" "$bin" --threads 1 exploit --run . --epochs 1 --restarts 1
      fi
      ;;
    run-config | run-state | run-policy)
      make_base
      rm -rf "$tmp/run" && cp -a "$base" "$tmp/run"
      case $kind in
        run-config) cp "$file" "$tmp/run/config.yaml" ;;
        run-state) cp "$file" "$tmp/run/state.json" ;;
        run-policy) cp "$file" "$tmp/run/policies/ego_001.pt" ;;
      esac
      check "$rel (fsp --resume)" "$fragment" "$tmp/run" "$bin" --threads 1 fsp --resume . --no-plots
      check "$rel (exploit)" "$fragment" "$tmp/run" "$bin" --threads 1 exploit --run . --epochs 1 \
        --restarts 1
      ;;
    *)
      echo "FAIL $rel: unknown command '$kind' in MANIFEST"; fail=1 ;;
  esac
done <"$corpus/MANIFEST"

# Every file of the corpus is in the MANIFEST, and the corpus is as large as promised.
listed=$(grep -v '^#' "$corpus/MANIFEST" | cut -f1 | sort)
present=$(cd "$corpus" && find . -type f ! -name MANIFEST ! -name make_corpus.py | sed 's|^\./||' | sort)
if [ "$listed" != "$present" ]; then
  echo "FAIL: MANIFEST and the files differ:"; diff <(echo "$listed") <(echo "$present") | head; fail=1
fi
[ "$files" -ge 60 ] || { echo "FAIL: only $files bad inputs (at least 60)"; fail=1; }
echo "$checked checks of $files corpus files; $([ $fail -eq 0 ] && echo all passed || echo FAILURES)"
exit $fail
