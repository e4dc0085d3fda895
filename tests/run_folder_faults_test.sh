#!/usr/bin/env bash
# Faults around a run folder, each with a check that the last good checkpoint survives:
#   1. NaN guard: extreme but valid settings (--lr 1e38, --temperature 1e38) make the BRs
#      diverge; the run stops with exit 2 and one "error: ... diverged" line, and the folder
#      holds exactly the iterations finished before, complete.
#   2. A folder that cannot be created (a file in place of a parent folder).
#   3. A folder whose files cannot be written: a file-size limit of 0 (ulimit -f; works as
#      root and as any user; SIGXFSZ ignored so that write() fails with EFBIG).
#   4. A full disk: the run folder on a tiny tmpfs, filled up (only where `mount` works, as
#      root in CI; skipped with a note otherwise).
# In 3 and 4 the folder is unchanged by the failed attempt, and once space is back a
# --resume finishes the run with the same curve as a run that never failed.
# Usage: run_folder_faults_test.sh STLGAME SOURCE_DIR
set -u
bin=$1
src=$2
tmp=$(mktemp -d)
mnt=""
cleanup() {
  [ -n "$mnt" ] && umount "$mnt" 2>/dev/null
  rm -rf "$tmp"
}
trap cleanup EXIT
fail=0
checker=(/usr/bin/python3 "$src/tests/check_run_folder.py")
args=(--threads 1 fsp --scenario "$src/configs/vehicles.yaml" --init 0 --epochs 3 --restarts 1
      --hidden 4 --seed 2 --plot-samples 2 --no-plots)
fingerprint() { (cd "$1" && find . -type f ! -name filler -print0 | sort -z | xargs -0 -r sha256sum); }
curve() { cut -d, -f1-7,9- "$1/exploitability.csv"; }  # all but wall_seconds

# expect_error NAME FRAGMENT CMD...: exit code 2 and one stderr line "error: ...FRAGMENT...".
expect_error() {
  local name=$1 fragment=$2
  shift 2
  "$@" >"$tmp/out" 2>"$tmp/err"
  local rc=$? first
  first=$(grep -v '^\[fsp\]' "$tmp/err" | head -n 1)
  if [ $rc -ne 2 ]; then
    echo "FAIL $name: exit code $rc, expected 2"; sed 's/^/     | /' "$tmp/err" | tail -5; fail=1
  elif [[ "$first" != error:* ]] || ! grep -qF -- "$fragment" <<<"$first"; then
    echo "FAIL $name: expected 'error: ...$fragment...', got: $first"; fail=1
  elif [ "$(grep -vc '^\[fsp\]' "$tmp/err")" -ne 1 ]; then
    echo "FAIL $name: more than one error line"; sed 's/^/     | /' "$tmp/err" | tail -5; fail=1
  else
    echo "ok   $name: $first"
  fi
}

# Reference runs: 1 and 2 iterations, never interrupted.
"$bin" "${args[@]}" --iterations 1 --out "$tmp/good" >/dev/null 2>"$tmp/log" || { cat "$tmp/log"; exit 1; }
"$bin" "${args[@]}" --iterations 2 --out "$tmp/good2" >/dev/null 2>"$tmp/log" || { cat "$tmp/log"; exit 1; }

# --- 1. NaN guard ----------------------------------------------------------------------
expect_error "nan_guard_fresh" "diverged" "$bin" "${args[@]}" --iterations 2 --lr 1e38 \
  --temperature 1e38 --out "$tmp/nan_fresh"
grep -q "lower --lr or --temperature" "$tmp/err" || { echo "FAIL: the message names no remedy"; fail=1; }
/usr/bin/python3 - "$tmp/nan_fresh" <<'PY' || fail=1
import json, os, sys
run = sys.argv[1]
s = json.load(open(os.path.join(run, "state.json")))
assert s["history"] == [] and s["ego_weights"] == [1.0], s
assert sorted(os.listdir(os.path.join(run, "policies"))) == ["ego_000.pt", "opp_000.pt"]
print("ok   nan_guard_fresh: the folder holds the initial policies and no iteration")
PY
"${checker[@]}" "$tmp/nan_fresh" --no-tmp || fail=1

# The same after a good iteration: the config edited to extreme settings, resumed.
cp -a "$tmp/good" "$tmp/nan"
sed -i -e 's/^lr: .*/lr: 1e38/' -e 's/^temperature: .*/temperature: 1e38/' "$tmp/nan/config.yaml"
keep=$(cd "$tmp/nan" && sha256sum state.json exploitability.csv policies/ego_001.pt policies/opp_001.pt)
expect_error "nan_guard_resume" "diverged" "$bin" --threads 1 fsp --resume "$tmp/nan" --iterations 2 --no-plots
[ "$(cd "$tmp/nan" && sha256sum state.json exploitability.csv policies/ego_001.pt policies/opp_001.pt)" = "$keep" ] ||
  { echo "FAIL nan_guard_resume: the finished iteration changed"; fail=1; }
[ -e "$tmp/nan/policies/ego_002.pt" ] && { echo "FAIL nan_guard_resume: a diverged BR was saved"; fail=1; }
"${checker[@]}" "$tmp/nan" --no-tmp || fail=1

# --- 2. A folder that cannot be created --------------------------------------------------
: >"$tmp/a_file"
expect_error "out_under_a_file" "cannot create folder" "$bin" "${args[@]}" --iterations 1 --out "$tmp/a_file/run"
expect_error "out_is_a_file" "cannot create folder" "$bin" "${args[@]}" --iterations 1 --out "$tmp/a_file"
[ -s "$tmp/a_file" ] && { echo "FAIL: the file in the way was written"; fail=1; }

# resume_to_uninterrupted NAME DIR: once the fault is gone, resuming DIR must succeed and
# reach the uninterrupted run's curve.
resume_to_uninterrupted() {
  local name=$1 dir=$2
  if ! "$bin" --threads 1 fsp --resume "$dir" --iterations 2 --no-plots >/dev/null 2>"$tmp/log"; then
    echo "FAIL $name: the resume after the fault failed"; cat "$tmp/log"; fail=1
  elif [ "$(curve "$dir")" = "$(curve "$tmp/good2")" ]; then
    echo "ok   $name: resumed to the uninterrupted curve"
  else
    echo "FAIL $name: resumed curve differs"; fail=1
  fi
}

# --- 3. Files that cannot be written (file-size limit 0) ---------------------------------
cp -a "$tmp/good" "$tmp/limited"
before=$(fingerprint "$tmp/limited")
# The limit applies to every regular file the process writes, so its stderr goes through a
# pipe (a cat outside the limit writes it on).
expect_error "file_size_limit" "File too large" \
  bash -c 'set -o pipefail; trap "" XFSZ; (ulimit -f 0; exec "$@") 2>&1 >/dev/null | cat >&2' _ \
  "$bin" --threads 1 fsp --resume "$tmp/limited" --iterations 2 --no-plots
[ "$(fingerprint "$tmp/limited")" = "$before" ] || { echo "FAIL file_size_limit: the folder changed"; fail=1; }
resume_to_uninterrupted file_size_limit "$tmp/limited"

# --- 4. A full disk (tmpfs) ------------------------------------------------------------
mkdir -p "$tmp/mnt"
if mount -t tmpfs -o size=1m tmpfs "$tmp/mnt" 2>/dev/null; then
  mnt=$tmp/mnt
  cp -a "$tmp/good" "$mnt/run"
  dd if=/dev/zero of="$mnt/filler" bs=4k >/dev/null 2>&1  # until the disk is full
  before=$(fingerprint "$mnt/run")
  expect_error "disk_full" "No space left on device" "$bin" --threads 1 fsp --resume "$mnt/run" --iterations 2 --no-plots
  [ "$(fingerprint "$mnt/run")" = "$before" ] || { echo "FAIL disk_full: the folder changed"; fail=1; }
  "${checker[@]}" "$mnt/run" --no-tmp || fail=1
  rm -f "$mnt/filler"
  resume_to_uninterrupted disk_full "$mnt/run"
else
  echo "note: mount -t tmpfs is not permitted here; the full-disk case is skipped"
fi
exit $fail
