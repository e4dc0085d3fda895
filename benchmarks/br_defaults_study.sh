#!/usr/bin/env bash
# Which training semantics and how many restarts make good gradient BRs? For each setting,
# one FSP iteration (BR_ego and BR_opp against the random initial policies, 200 epochs)
# on every initial pair of a game; prints a markdown table of the mean BR values (the ego's
# E[rho] for BR_ego, the opponent's E[-rho] for BR_opp; higher is a better response).
# Usage: benchmarks/br_defaults_study.sh [GAME] > table.md
#   STLGAME=path of the binary (default build/stlgame, built by scripts/setup if missing).
set -euo pipefail
source "$(dirname "$0")/../scripts/help.sh" "$@"
cd "$(dirname "$0")/.."
game=${1:-vehicles}
stlgame=${STLGAME:-build/stlgame}
[ -x "$stlgame" ] || scripts/setup >&2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "| train semantics | restarts | mean BR_ego value | mean BR_opp value | worst BR_ego value |"
echo "|---|---|---|---|---|"
for setting in "hard 1" "lse 5" "lse 10" "lse 30"; do
  read -r sem temp <<<"$setting"
  for restarts in 1 4; do
    vals=()
    for init in 0 1 2 3 4; do
      out=$tmp/$sem-$temp-$restarts-$init
      # The run's log goes to a file; on failure it is shown with the setting that failed.
      if ! "$stlgame" fsp --scenario "configs/$game.yaml" --init "$init" --iterations 1 \
        --train-semantics "$sem" --temperature "$temp" --restarts "$restarts" --seed 0 \
        --out "$out" --no-plots --plot-samples 0 >"$tmp/log" 2>&1; then
        echo "br_defaults_study: fsp failed for $sem $temp, $restarts restarts, init $init:" >&2
        cat "$tmp/log" >&2
        exit 1
      fi
      vals+=("$(sed -n 2p "$out/exploitability.csv" | cut -d, -f5,6)")
    done
    printf '%s\n' "${vals[@]}" | /usr/bin/python3 -c "
import sys
rows = [tuple(map(float, l.split(','))) for l in sys.stdin if l.strip()]
ego = [r[0] for r in rows]; opp = [-r[1] for r in rows]
label = '$sem' if '$sem' == 'hard' else 'lse, k = $temp'
print(f'| {label} | $restarts | {sum(ego)/len(ego):.3f} | {sum(opp)/len(opp):.3f} | {min(ego):.3f} |')
"
  done
done
