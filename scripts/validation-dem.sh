#!/usr/bin/env bash
# Validation (issue 7 item 6, VALIDATION.md): the paper's replica protocol with dem-cpu, driven
# size by size through `run --backend dem-cpu` (written before `scan` had the dem engines;
# `scan --backend dem-cpu` now runs the same protocol in one command).
# Each replica is its own `run` into OUT/L<size>/r<k>/ so that a killed run loses one replica at
# most: a replica whose result.json exists is not rerun. At the end the results are rewritten as
# scan records (grid L/d, replica index, cpp_target) into OUT/scan/replicas.jsonl and
# `granhcs-gpu merge` builds the same report.json / report.md as `scan` would.
#
# usage: scripts/validation-dem.sh OUT E PHI CPP R SIZE... [env: BIN, SOFTNESS (0.01), STEPS (the
#   engine's default steps per contact), SEED (7)]
#   e.g. nice scripts/validation-dem.sh /tmp/val/dem-p15-400 0.25 0.15 400 20 9 9.5 10 10.5
set -euo pipefail
case "${1:-}" in -h | --help) sed -n '2,/^set -[eu]*o pipefail/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;; esac
[ $# -ge 6 ] || { echo "usage: $0 OUT E PHI CPP R SIZE..." >&2; exit 2; }
out=$1 e=$2 phi=$3 cpp=$4 reps=$5
shift 5
bin=${BIN:-target/release/granhcs-gpu}
eps=${SOFTNESS:-0.01}
steps=()
[ -n "${STEPS:-}" ] && steps=(--steps-per-contact "$STEPS")
seed0=${SEED:-7}
# One core per replica: the host is shared (rayon would take every core).
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-1}
mkdir -p "$out"
t0=$(date +%s)
i=0
for l in "$@"; do
  for ((k = 0; k < reps; k++)); do
    d="$out/L$l/r$k"
    if [ ! -f "$d/result.json" ]; then
      rm -rf "$d"
      mkdir -p "$out/L$l"
      # Seeds distinct per (size index, replica); the same arguments give the same seeds.
      "$bin" run --backend dem-cpu --softness "$eps" --e "$e" --phi "$phi" --l-over-d "$l" \
        "${steps[@]}" --cpp "$cpp" --seed $((seed0 + 1000 * i + k)) --out "$d" > "$d.log" 2>&1
    fi
  done
  echo "validation-dem: L/d = $l done ($(($(date +%s) - t0)) s)"
  i=$((i + 1))
done
mkdir -p "$out/scan"
python3 - "$out" "$cpp" "$@" <<'PY'
import json, sys
out, cpp, sizes = sys.argv[1], float(sys.argv[2]), sys.argv[3:]
with open(f"{out}/scan/replicas.jsonl", "w") as f:
    for l in sizes:
        k = 0
        while True:
            try:
                r = json.load(open(f"{out}/L{l}/r{k}/result.json"))
            except FileNotFoundError:
                break
            r["l_over_d_actual"] = r["l_over_d"]
            r["l_over_d"] = float(l)
            r["replica"] = k
            r["cpp_target"] = cpp
            f.write(json.dumps(r) + "\n")
            k += 1
PY
# --force: a rerun's merge replaces the earlier report folder whole (merge refuses a folder that
# holds anything otherwise).
"$bin" merge "$out/scan" --force --out "$out/report"
echo "validation-dem: wall $(($(date +%s) - t0)) s"
