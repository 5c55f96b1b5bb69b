#!/usr/bin/env bash
# The table of issue 26 item 5 (VALIDATION.md, "Why MD and theory differ: the table"): measures
# transport at finite k in the rescaled cooling state in boxes below each vortex threshold
# (`granhcs-gpu transport`, edmd, 8 replicas of 4000 cpp; the first box kept was measured with 16), keeps each box's transport.json in
# docs/validation/finite-k/, then prints the thresholds with measured ζ and k-dependent
# transport (`granhcs-gpu transport --thresholds`) beside L½ of the R = 50 scans
# (scripts/finite-k-table.py).
#
# usage: scripts/finite-k-table.sh      (no arguments; settings by environment, below)
#
#   scripts/finite-k-table.sh            # measure the boxes not yet kept, then print the table
#   MEASURE=0 scripts/finite-k-table.sh  # print the table from the kept files only
#   OUT=/tmp/fk-table scripts/finite-k-table.sh   # where the big correlations.csv files go
#
# Boxes: 0.8 and 0.9 of the vortex L½ (VALIDATION.md), rounded to 0.25 d, below the vortex and
# the cluster thresholds, so stable at |n|² = 1 (their C⊥ decays); and at φ = 0.10, 0.15 a box at
# the vortex L½ itself, with longer lags, to see whether C⊥ still decays where the detector calls
# half the replicas unstable (a box whose C⊥ does not decay is reported so and left out of the
# thresholds). Cost on the shared 2-core machine: about 40 CPU minutes for e = 0.25 and 0.3, about 15 more
# for e = 0.4 (2026-12-25).
set -euo pipefail
case "${1:-}" in -h | --help) sed -n '2,/^set -[eu]*o pipefail/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;; esac
[ $# -eq 0 ] || { echo "usage: $0 (no arguments; MEASURE, OUT, BIN, REPLICAS, CPP, MAX_LAG from the environment)" >&2; exit 2; }
cd "$(dirname "$0")/.."
BIN=${BIN:-target/release/granhcs-gpu}
OUT=${OUT:-/tmp/finite-k-table}
KEEP=docs/validation/finite-k
MEASURE=${MEASURE:-1}
REPLICAS=${REPLICAS:-8}
CPP=${CPP:-4000}
MAX_LAG=${MAX_LAG:-80}
mkdir -p "$OUT" "$KEEP"
# e phi L/d [max-lag], in order of value (e = 0.25 first; the boxes at L½ before the last, largest box;
# e = 0.4 added for issue 26 item 5, the same fractions of its L½: 28.00, 14.96, 9.93).
BOXES="
0.25 0.10 10.5
0.25 0.10 11.75
0.25 0.15 8
0.25 0.15 9
0.25 0.05 20
0.25 0.05 22.5
0.3 0.10 11.5
0.3 0.10 13
0.3 0.15 8
0.3 0.15 9
0.3 0.05 21.5
0.25 0.10 13.05 120
0.25 0.15 10 120
0.3 0.10 14.5 120
0.3 0.15 9.9 120
0.3 0.05 24
0.4 0.15 8
0.4 0.15 9
0.4 0.10 12
0.4 0.10 13.5
0.4 0.15 9.93 120
0.4 0.10 14.96 120
0.4 0.05 22.5
0.4 0.05 25.25
"
if [ "$MEASURE" = 1 ]; then
  echo "$BOXES" | while read -r e phi l lag; do
    [ -z "$e" ] && continue
    name="e${e#0.}-p${phi#0.}-L${l}"
    if [ -f "$KEEP/$name.json" ]; then
      echo "kept: $KEEP/$name.json" >&2
      continue
    fi
    nice -n 10 "$BIN" transport --e "$e" --phi "$phi" --l-over-d "$l" --replicas "$REPLICAS" \
      --cpp "$CPP" --max-lag "${lag:-$MAX_LAG}" --out "$OUT/$name" --force >&2
    cp "$OUT/$name/transport.json" "$KEEP/$name.json"
  done
fi
"$BIN" transport --thresholds "$KEEP" > "$OUT/thresholds.json"
python3 scripts/finite-k-table.py "$OUT/thresholds.json" \
  docs/validation/figs-r50/report.json docs/validation/e03-r50/report.json
