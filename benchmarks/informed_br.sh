#!/usr/bin/env bash
# How much a best response gains from knowing which member of the other's average it
# meets. A run's averages mix deterministic closed-loop members; a BR sees the other's
# state and can learn during an episode which member it faces, so concealment is part of
# what a mixture is worth. This trains, with the same settings and seed:
#   - one BR of ROLE against the other's final average (the mixture), and
#   - one BR of ROLE against each member of that average's support (told the member),
# and reports the mixture BR's value beside the weighted mean of the per-member ones.
# The gap (informed minus mixture, in ROLE's favour) is what identifying the member at
# once would be worth to BRs of this budget; `stlgame meta-game` prints the same gap for
# members already in the population.
#
# Usage: benchmarks/informed_br.sh RUN ROLE [stlgame br flags...]
#   RUN: a run folder; ROLE: ego | opp (the player that trains). Flags go to every
#   `stlgame br` (e.g. --restarts 8 --epochs 200; default: the run's). STLGAME=path of
#   the binary (default build/stlgame).
# Writes RUN/informed_br_ROLE.csv (slot, weight, the BR's value; the mixture as slot "avg")
# and prints the summary. A value is ROLE's expected hard utility, as `stlgame br` prints
# it: rho for the ego, -rho for the opponent.
set -euo pipefail
source "$(dirname "$0")/../scripts/help.sh" "$@"
run=${1:?usage: informed_br.sh RUN ego|opp [br flags]}
role=${2:?usage: informed_br.sh RUN ego|opp [br flags]}
shift 2
case "$role" in ego | opp) ;; *) echo "error: ROLE must be ego or opp, got '$role'" >&2; exit 2 ;; esac
[ -f "$run/state.json" ] || { echo "error: '$run' is not a started run (no state.json)" >&2; exit 2; }
stlgame=${STLGAME:-$(dirname "$0")/../build/stlgame}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# One weights file per support member of the other's final average: ROLE's own weights
# unchanged (the BR does not read them), the other's all on that member.
/usr/bin/python3 - "$run" "$role" "$tmp" <<'PY'
import json, sys
run, role, tmp = sys.argv[1:]
s = json.load(open(f"{run}/state.json"))
own, other = ("ego_weights", "opp_weights") if role == "ego" else ("opp_weights", "ego_weights")
w_other = s[other]
with open(f"{tmp}/support.txt", "w") as out:
    for j, w in enumerate(w_other):
        if w <= 0:
            continue
        out.write(f"{j} {w!r}\n")
        with open(f"{tmp}/member_{j}.csv", "w") as f:
            f.write("slot,ego,opp\n")
            for i, mine in enumerate(s[own]):
                one = 1.0 if i == j else 0.0
                ego, opp = (mine, one) if role == "ego" else (one, mine)
                f.write(f"{i},{ego!r},{opp!r}\n")
PY
value() {  # the BR's expected hard utility (rho or -rho), from `stlgame br`'s summary line
  local log=$tmp/br.log
  "$stlgame" br --run "$run" --role "$role" --against "$1" --out "$tmp/br.pt" "${@:2}" >"$log" 2>&1 ||
    { cat "$log" >&2; exit 1; }
  grep -o 'expected hard -\{0,1\}rho [-0-9.e]*' "$log" | awk '{print $4}'
}
members=$(wc -l <"$tmp/support.txt")
echo "slot,weight,br_utility" >"$tmp/result.csv"
echo "[informed] $role BR against the other's final average ($members members)" >&2
mix=$(value avg "$@")
echo "avg,1,$mix" >>"$tmp/result.csv"
n=0
while read -r slot weight; do
  n=$((n + 1))
  echo "[informed] $role BR against member $n/$members (slot $slot)" >&2
  echo "$slot,$weight,$(value "weights=$tmp/member_$slot.csv" "$@")" >>"$tmp/result.csv"
done <"$tmp/support.txt"
cp "$tmp/result.csv" "$run/informed_br_$role.csv.tmp"
mv "$run/informed_br_$role.csv.tmp" "$run/informed_br_$role.csv"
/usr/bin/python3 - "$run/informed_br_$role.csv" "$role" <<'PY'
import csv, sys
path, role = sys.argv[1:]
rows = list(csv.DictReader(open(path)))
mix = float(rows[0]["br_utility"])
members = rows[1:]
total = sum(float(r["weight"]) for r in members)
informed = sum(float(r["weight"]) * float(r["br_utility"]) for r in members) / total
u = "rho" if role == "ego" else "-rho"
print(f"{role} BR against the mixture: {u} {mix:.4f}; told the member (weighted over "
      f"{len(members)}): {u} {informed:.4f}; informed advantage {informed - mix:.4f}")
print(f"written: {path}")
PY
