#!/usr/bin/env bash
# The paper's Table 1 and Figure 4: the Nash ego against seen and unseen opponents, and a
# best response to the seen ones against the same. For one game, initial pair 0:
#
#   1. FSP, ITERS iterations, the extra flags (or the defaults), seed 0
#      (runs/table1-GAME-seed0) and an independent run with seed 1
#      (runs/table1-GAME-seed1); resumed if they exist.
#   2. Seen opponents: the opponent BRs of the first half of run 0 (policies 1..ITERS/2).
#      Unseen: the later opponent BRs of run 0 (ITERS/2+1..ITERS), every opponent BR of
#      run 1 (1..ITERS), and a hand-written pursuer (scripts/make_pursuer.py, TorchScript
#      written in Python); `eval` splits the episodes evenly over these three groups.
#   3. BR: a plain gradient BR of the ego against the uniform average of the seen
#      opponents (`stlgame br`, the run's BR settings).
#   4. Nash (run 0's final ego average) and BR against seen and unseen: 150 episodes each,
#      opponent action noise U(-0.25, 0.25), seed 0.
#   5. The table (ours beside the paper's) and the Figure 4 analogue: the Nash ego against
#      run 0's Nash opponent and three unseen opponents.
#
# Usage: benchmarks/table1_experiment.sh GAME [ITERS] [extra fsp flags...]
#   GAME: vehicles | drones. ITERS defaults to the paper's (50 vehicles, 100 drones).
#   Extra flags go to both `stlgame fsp` runs (e.g. --epochs 5 for a smoke test); the table
#   names the runs' settings from their config.yaml. `br` takes its settings from run 0.
#   Environment: STLGAME (binary, default build/stlgame), TABLE1_RUNS (default runs),
#   TABLE1_DOCS (default docs), BR_FLAGS (extra `stlgame br` flags for the BR of step 3,
#   e.g. "--epochs 400 --temperature 10,30,100"; the table names them).
# Writes RUNS/table1-GAME-seed{0,1}/, RUNS/table1-GAME/ (policy files, eval JSONs, logs,
# times.txt) and DOCS/table1_GAME.md, DOCS/table1_GAME_fig4.png.
set -euo pipefail
source "$(dirname "$0")/../scripts/help.sh" "$@"
cd "$(dirname "$0")/.."
game=${1:?usage: table1_experiment.sh vehicles|drones [ITERS]}
default_iters=50
[ "$game" = drones ] && default_iters=100
iters=${2:-$default_iters}
[ $# -gt 1 ] && shift 2 || shift 1
[ "$iters" -ge 2 ] || { echo "error: ITERS must be >= 2" >&2; exit 2; }
bin=${STLGAME:-build/stlgame}
[ -x "$bin" ] || scripts/setup
scenario=configs/$game.yaml
runs=${TABLE1_RUNS:-runs}
docs=${TABLE1_DOCS:-docs}
out=$runs/table1-$game
mkdir -p "$out" "$docs"
times=$out/times.txt
: >"$times"
timed() {  # timed LABEL CMD...: runs CMD, appends its wall time to times.txt
  local label=$1 start
  shift
  start=$(date +%s.%N)
  "$@"
  echo "$label $(echo "$(date +%s.%N) - $start" | bc) s" >>"$times"
}

for seed in 0 1; do
  run=$runs/table1-$game-seed$seed
  if [ -f "$run/config.yaml" ]; then
    # The extra flags go along, so a resume whose flags disagree with the run is refused.
    timed "fsp_seed$seed(resume)" "$bin" fsp --resume "$run" --iterations "$iters" "$@"
  else
    timed "fsp_seed$seed" "$bin" fsp --scenario "$scenario" --init 0 --iterations "$iters" \
      --br grad --seed "$seed" --out "$run" "$@"
  fi
done
run0=$runs/table1-$game-seed0
run1=$runs/table1-$game-seed1
half=$((iters / 2))
seen="$run0:brs=1-$half"
unseen=(--opp "$run0:brs=$((half + 1))-$iters" --opp "$run1:brs=1-$iters" --opp "$out/pursuer.pt")

/usr/bin/python3 scripts/make_pursuer.py "$scenario" "$out/pursuer.pt"
read -r -a br_flags <<<"${BR_FLAGS:-}"
timed br "$bin" br --run "$run0" --role ego --against "brs=1-$half" --seed 1 "${br_flags[@]}" \
  --out "$out/br_ego_seen.pt" | tee "$out/br.log"
"$bin" export --run "$run0" --role ego --out "$out/nash_ego.pt"
"$bin" export --run "$run0" --role opp --out "$out/nash_opp.pt"

common=(--scenario "$scenario" --init 0 --episodes 150 --opp-noise 0.25 --seed 0)
for policy in nash br; do
  ego=$run0:avg
  [ $policy = br ] && ego=$out/br_ego_seen.pt
  timed "eval_${policy}_seen" "$bin" eval "${common[@]}" --ego "$ego" --opp "$seen" \
    --out "$out/${policy}_seen.json" | tee "$out/${policy}_seen.log"
  timed "eval_${policy}_unseen" "$bin" eval "${common[@]}" --ego "$ego" "${unseen[@]}" \
    --out "$out/${policy}_unseen.json" | tee "$out/${policy}_unseen.log"
done

# Figure 4: the Nash ego against the Nash opponent and three unseen opponents.
fig=("Nash opponent (seed-0 average)" "$run0:avg" "unseen 1: seed-0 opp BR $iters" "$run0:br=$iters"
     "unseen 2: seed-1 opp BR $iters" "$run1:br=$iters" "unseen 3: pursuer" "$out/pursuer.pt")
csvs=()
titles=()
for i in 0 2 4 6; do
  name=fig4_$i
  "$bin" eval "${common[@]}" --ego "$run0:avg" --opp "${fig[$((i + 1))]}" \
    --out "$out/$name.json" --trajectories "$out/$name.csv" --plot-samples 8 >/dev/null
  csvs+=("$out/$name.csv")
  titles+=("Nash ego vs ${fig[$i]}")
done
/usr/bin/python3 scripts/plot_eval.py --scenario "$scenario" --out "$docs/table1_${game}_fig4.png" \
  "${csvs[@]}" --titles "${titles[@]}"
# Into a temp file first: a failing table1.py leaves the previous table in place.
/usr/bin/python3 benchmarks/table1.py "$game" "$out" "$iters" "$run0" "$run1" --br-flags="${BR_FLAGS:-}" \
  >"$docs/table1_$game.md.tmp"
mv "$docs/table1_$game.md.tmp" "$docs/table1_$game.md"
cat "$docs/table1_$game.md"
cat "$times"
