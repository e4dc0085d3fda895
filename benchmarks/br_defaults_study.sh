#!/usr/bin/env bash
# Which training semantics and how many restarts make good gradient BRs? For each setting,
# one FSP iteration (BR_ego and BR_opp against the random initial policies, 200 epochs)
# on every initial pair of a game; prints a markdown table of the mean BR values (the ego's
# E[rho] for BR_ego, the opponent's E[-rho] for BR_opp; higher is a better response).
# Usage: benchmarks/br_defaults_study.sh [GAME] > table.md
set -euo pipefail
source "$(dirname "$0")/../scripts/help.sh" "$@"
cd "$(dirname "$0")/.."
game=${1:-vehicles}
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
      build/stlgame fsp --scenario "configs/$game.yaml" --init "$init" --iterations 1 \
        --train-semantics "$sem" --temperature "$temp" --restarts "$restarts" --seed 0 \
        --out "$out" --no-plots --plot-samples 0 >/dev/null 2>&1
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
