#!/usr/bin/env bash
# Validation (issue 7 item 6 and its done-when, VALIDATION.md): the edmd replica scans at
# e = 0.25, phi = 0.10 and 0.15, 400 cpp (R = 30) and 800 cpp (R = 20), L/d step 0.25 bracketing both modes'
# standard and modified values, then `scan --preset paper-fig3 --replicas 10`. Each scan resumes
# from OUT/<name>/replicas.jsonl when rerun. Wall time and load go to OUT/progress.
#
# usage: scripts/validation-edmd.sh OUT [NAME...]   [env: BIN, JOBS (1)]
#   names: p15-400 p10-400 fig3 p15-800 p10-800 (default: all, in this order)
set -euo pipefail
case "${1:-}" in -h | --help) sed -n '2,/^set -[eu]*o pipefail/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;; esac
[ $# -ge 1 ] || { echo "usage: $0 OUT [NAME...]" >&2; exit 2; }
out=$1
shift
bin=${BIN:-target/release/granhcs-gpu}
jobs=${JOBS:-1}
names=("$@")
[ ${#names[@]} -gt 0 ] || names=(p15-400 p10-400 fig3 p15-800 p10-800)
mkdir -p "$out"
for name in "${names[@]}"; do
  case $name in
    p10-400) args=(--e 0.25 --phi 0.10 --l-over-d 10:21:0.25 --replicas 30 --cpp 400) ;;
    p15-400) args=(--e 0.25 --phi 0.15 --l-over-d 7:13:0.25 --replicas 30 --cpp 400) ;;
    # 800 cpp costs twice as much: R = 20, and at phi = 0.10 step 0.5 and no sizes below 12.5 (the coarse
    # 800-cpp scan had 0/10 unstable replicas of either mode below 14.5).
    p10-800) args=(--e 0.25 --phi 0.10 --l-over-d 12.5:20:0.5 --replicas 20 --cpp 800) ;;
    p15-800) args=(--e 0.25 --phi 0.15 --l-over-d 7:13:0.25 --replicas 20 --cpp 800) ;;
    fig3) args=(--preset paper-fig3 --replicas 10) ;;
    *) echo "error: unknown scan name '$name'" >&2; exit 2 ;;
  esac
  start=$(date +%s)
  load0=$(cut -d' ' -f1-3 /proc/loadavg)
  "$bin" scan "${args[@]}" --jobs "$jobs" --out "$out/$name" > "$out/$name.log" 2>&1
  echo "$name: $bin scan ${args[*]} --jobs $jobs: wall $(($(date +%s) - start)) s, load before $load0, after $(cut -d' ' -f1-3 /proc/loadavg), finished $(date -u +%H:%M)" >> "$out/progress"
done
