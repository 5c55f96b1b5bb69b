#!/usr/bin/env bash
# A scan as a Slurm job array: array task i runs `scan --shard i/n` into its own folder, and a
# dependent job merges the shards into one report (docs/model.md §5, docs/scan.md; shards are
# over the (e, phi, L/d, replica) list, or over the (e, phi) points with --bisect; every replica's seed is
# derived from --seed and its point, so the merged report equals an unsharded scan's).
#
# Usage: (on the login node; BIN must be visible to the compute nodes)
#   scripts/slurm-scan.sh OUT N_SHARDS [scan options without --shard/--out...]
# e.g.
#   scripts/slurm-scan.sh /scratch/fig3 64 --e 0.25,0.4 --phi 0.05,0.1,0.15 \
#       --l-over-d 8:30:2 --replicas 50 --jobs 1
#   scripts/slurm-scan.sh /scratch/fig3b 6 --preset paper-fig3 --bisect --jobs 4  # a point a task
# writes OUT/shard-0 … OUT/shard-(N-1) and OUT/merged/{replicas.jsonl,report.json,report.md,
# critical*.svg/png, growth-*.svg/png}. A killed task resumes when resubmitted (`sbatch --array=i`): the shard folder's
# replicas.jsonl is read first. Set SBATCH_EXTRA for site flags (partition, account, time), and
# SCAN_WAIT=1 to block until the merge has finished (as scripts/slurm-check.sh does).
set -euo pipefail
case "${1:-}" in -h | --help) sed -n '2,/^set -[eu]*o pipefail/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;; esac
OUT=${1:?usage: slurm-scan.sh OUT N_SHARDS [scan options]}
N=${2:?usage: slurm-scan.sh OUT N_SHARDS [scan options]}
shift 2
BIN=${BIN:-$(cd "$(dirname "$0")/.." && pwd)/target/release/granhcs-gpu}
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
ARGS=$(printf ' %q' "$@")
WAIT=()
[ "${SCAN_WAIT:-0}" = 1 ] && WAIT=(--wait)
# shellcheck disable=SC2086
ARRAY=$(sbatch --parsable ${SBATCH_EXTRA:-} --array=0-$((N - 1)) --job-name=granhcs-scan \
  --output="$OUT/shard-%a.log" \
  --wrap="$(printf %q "$BIN") scan$ARGS --shard \$SLURM_ARRAY_TASK_ID/$N --out $(printf %q "$OUT")/shard-\$SLURM_ARRAY_TASK_ID")
SHARDS=""
for ((i = 0; i < N; i++)); do SHARDS+=" $(printf %q "$OUT/shard-$i")"; done
# --force: a resubmitted scan's merge replaces the earlier OUT/merged whole (merge refuses a
# folder that holds anything otherwise).
# shellcheck disable=SC2086
sbatch --parsable ${SBATCH_EXTRA:-} "${WAIT[@]}" --dependency=afterok:"$ARRAY" \
  --job-name=granhcs-merge --output="$OUT/merge.log" \
  --wrap="$(printf %q "$BIN") merge$SHARDS --force --out $(printf %q "$OUT/merged")"
echo "submitted array $ARRAY ($N shards) and its merge; the report will be $OUT/merged/report.json"
