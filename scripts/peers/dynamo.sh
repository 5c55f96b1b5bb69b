#!/usr/bin/env bash
# Side by side: DynamO's dynarun (github dynamomd/DynamO, GPL, not part of this repository; build
# steps in docs/peers/dynamo.md) against edmd, on the same freely cooling hard-sphere systems,
# interleaved, CPU seconds of each process (user + system).
#
# Usage: scripts/peers/dynamo.sh DYNAMO_BIN OUT
#   DYNAMO_BIN  the folder holding DynamO's built `dynamod` and `dynarun`
#   OUT         a scratch folder (DynamO's XML files and logs)
# Env: NCELLS (fcc cells per side C, N = 4C³; "8 14"), PHIS ("0.05 0.15"), ES ("1.0 0.4"),
#      EPP (timed collisions per particle, 100), EQ_EPP (untimed elastic melt, 10), REPS (2),
#      BIN (granhcs-gpu, default target/release/granhcs-gpu).
# Prints one line per repetition and program: rep program N phi e collisions cpu_s coll_per_cpu_s.
#   dynamo:      dynarun with every output plugin off (-E) on the melted state, `-c` pair collisions;
#   edmd-bench:  `granhcs-gpu bench --engines edmd`, its collisions_per_s / cpu_per_wall (the same
#                10-cpp elastic melt untimed, then the collisions timed).
# Compare runs without inelastic collapse only (docs/peers/dynamo.md says why).
set -euo pipefail
case "${1:-}" in -h | --help) sed -n '2,/^set -[eu]*o pipefail/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;; esac
dyn=${1:?usage: dynamo.sh DYNAMO_BIN OUT}; out=${2:?usage: dynamo.sh DYNAMO_BIN OUT}
NCELLS=${NCELLS:-"8 14"}; PHIS=${PHIS:-"0.05 0.15"}; ES=${ES:-"1.0 0.4"}
EPP=${EPP:-100}; EQ_EPP=${EQ_EPP:-10}; REPS=${REPS:-2}
BIN=${BIN:-$(cd "$(dirname "$0")/../.." && pwd)/target/release/granhcs-gpu}
for tool in "$dyn/dynamod" "$dyn/dynarun" "$BIN"; do
  [ -x "$tool" ] || { echo "dynamo.sh: $tool is not an executable (see --help)" >&2; exit 2; }
done
mkdir -p "$out"
cd "$out"
for c in $NCELLS; do
  n=$((4 * c * c * c))
  for phi in $PHIS; do
    # Number density of spheres of diameter 1 at solids fraction φ: 6φ/π.
    density=$(python3 -c "import math; print(6 * $phi / math.pi)")
    "$dyn/dynamod" -m 0 -C "$c" -d "$density" -s 1 -o "init-$c-$phi.xml" >/dev/null
    "$dyn/dynarun" "init-$c-$phi.xml" -E -s 1 -c $((EQ_EPP * n)) -o "eq-$c-$phi.xml" \
      --out-data-file /dev/null >/dev/null
    for e in $ES; do
      sed "s/<Interaction Type=\"HardSphere\" /<Interaction Type=\"HardSphere\" Elasticity=\"$e\" /" \
        "eq-$c-$phi.xml" >"run-$c-$phi-$e.xml"
      for rep in $(seq 1 "$REPS"); do
        t=$( { /usr/bin/time -f "%U %S" "$dyn/dynarun" "run-$c-$phi-$e.xml" -E -s 1 \
          -c $((EPP * n)) -o "end-$c-$phi-$e.xml" --out-data-file "out-$c-$phi-$e.xml" \
          >/dev/null; } 2>&1 | tail -1)
        cpu=$(echo "$t" | awk '{print $1 + $2}')
        echo "$rep dynamo $n $phi $e $((EPP * n)) $cpu $(awk -v k=$((EPP * n)) -v s="$cpu" 'BEGIN{printf "%.4g", k / s}')"
        "$BIN" bench --engines edmd --n "$n" --phi "$phi" --e "$e" --format json 2>/dev/null |
          python3 -c "
import json, sys
for r in json.load(sys.stdin):
    if r['engine'] == 'edmd':
        rate = r['collisions_per_s'] / r['cpu_per_wall']
        collisions = r['window_cpp'] * r['n'] / 2
        print('$rep edmd-bench $n $phi $e %.0f %.4g %.4g' % (collisions, collisions / rate, rate))
"
      done
    done
  done
done
