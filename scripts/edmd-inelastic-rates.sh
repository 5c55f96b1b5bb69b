#!/usr/bin/env bash
# edmd's collision rate at e < 1 (the paper's rescaling, with and without the TC model) against
# e = 1 at the same N and φ (issue 25 item 1: within 10%), every configuration of a round run
# one after another and the rounds repeated, so that the host's load falls on all alike.
set -euo pipefail

usage() {
  cat <<'USAGE'
Usage: [BIN=…] [N=10976] [PHIS="0.05 0.15"] [ES="1 0.4 0.25"] [CPP=20] [REPS=3] \
  scripts/edmd-inelastic-rates.sh OUTDIR

Per round, per φ, per e (and for e < 1 once more with --tc, the TC model at its default 1e-4):
`BIN bench --engines edmd --n N --phi φ --e e [--tc] --cpp CPP --repeats 1 --format json`,
its JSON kept in OUTDIR. Prints one line per run (collisions per CPU second =
collisions_per_s / cpu_per_wall, the window's cpp, collapses, load average) and then, per
configuration, the best of the REPS rounds and its ratio to e = 1 at the same φ.
BIN defaults to target/release/granhcs-gpu ($CARGO_TARGET_DIR's where set). Needs python3.
USAGE
}
if [[ $# -ne 1 || "$1" == -h || "$1" == --help ]]; then usage; [[ $# -eq 1 ]] && exit 0; exit 2; fi
out=$1
bin=${BIN:-${CARGO_TARGET_DIR:-target}/release/granhcs-gpu}
n=${N:-10976}; phis=${PHIS:-"0.05 0.15"}; es=${ES:-"1 0.4 0.25"}; cpp=${CPP:-20}; reps=${REPS:-3}
mkdir -p "$out"

echo "rep n phi e tc coll_per_cpu_s window_cpp collapses load"
for rep in $(seq "$reps"); do
  for phi in $phis; do
    for e in $es; do
      tcs="off"
      if [[ "$e" != 1 && "$e" != 1.0 ]]; then tcs="off on"; fi
      for tc in $tcs; do
        flag=()
        if [[ $tc == on ]]; then flag=(--tc); fi
        file="$out/r$rep-n$n-phi$phi-e$e-tc$tc.json"
        "$bin" bench --engines edmd --n "$n" --phi "$phi" --e "$e" "${flag[@]}" --cpp "$cpp" \
          --repeats 1 --format json >"$file"
        python3 - "$file" "$rep" "$tc" <<'PY'
import json, sys
row = json.load(open(sys.argv[1]))[0]
rate = row["collisions_per_s"] / row["cpu_per_wall"]
print(sys.argv[2], row["n"], row["phi"], row["e"], sys.argv[3], f"{rate:.4g}",
      row["window_cpp"], row["collapses"], row["load_average"])
PY
      done
    done
  done
done | tee "$out/runs.txt"

python3 - "$out/runs.txt" <<'PY'
import sys
best = {}
for line in open(sys.argv[1]).read().split("\n")[1:]:
    if not line.strip():
        continue
    rep, n, phi, e, tc, rate, *_ = line.split()
    key = (n, phi, e, tc)
    best[key] = max(best.get(key, 0.0), float(rate))
print()
print("| N | φ | e | TC | collisions per CPU s (best) | / e = 1 |")
print("|---|---|---|---|---|---|")
for (n, phi, e, tc), rate in best.items():
    ref = best.get((n, phi, "1", "off")) or best.get((n, phi, "1.0", "off"))
    ratio = f"{rate / ref:.2f}" if ref else "–"
    print(f"| {n} | {phi} | {e} | {tc} | {rate:.3g} | {ratio} |")
PY
