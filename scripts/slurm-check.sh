#!/usr/bin/env bash
# Validation of scripts/slurm-scan.sh against a real Slurm: install slurm-wlm and munge (Debian),
# start a one-node cluster on localhost (the steps are in docs/slurm.md), run a small scan as a
# 3-shard job array, merge it, and check that the merged report.json equals an unsharded scan's.
# Stops the daemons it started (by their process ids). Needs root. Exit 0 when they agree.
#
# Usage: scripts/slurm-check.sh   (as root, no arguments)
set -euo pipefail
case "${1:-}" in -h | --help) sed -n '2,/^set -[eu]*o pipefail/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;; esac
cd "$(dirname "$0")/.."
BIN=$PWD/target/release/granhcs-gpu
[ -x "$BIN" ] || cargo build --release --no-default-features
if ! command -v sbatch >/dev/null; then
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi
H=$(hostname -s)
mkdir -p /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge
chown munge:munge /run/munge
[ -f /etc/munge/munge.key ] || /usr/sbin/mungekey -c
chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key
cat > /etc/slurm/slurm.conf <<CONF
ClusterName=local
SlurmctldHost=$H
SlurmUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
ReturnToService=2
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
NodeName=$H CPUs=$(nproc) RealMemory=2000 State=UNKNOWN
PartitionName=main Nodes=$H Default=YES MaxTime=INFINITE State=UP
CONF
PIDS=()
cleanup() { for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT
/usr/sbin/munged --force 2>/dev/null
PIDS+=("$(cat /run/munge/munged.pid 2>/dev/null)")
/usr/sbin/slurmctld -c
sleep 1
PIDS+=("$(cat /run/slurmctld.pid)")
/usr/sbin/slurmd
sleep 3
PIDS+=("$(cat /run/slurmd.pid)")
sinfo
W=$(mktemp -d)
GRID=(--e 0.25 --phi 0.1,0.15 --l-over-d 5,6,7 --replicas 4 --cpp 50 --jobs 1 --seed 5)
SCAN_WAIT=1 BIN=$BIN scripts/slurm-scan.sh "$W/slurm" 3 "${GRID[@]}"
"$BIN" scan "${GRID[@]}" --out "$W/plain" >/dev/null
python3 - "$W" <<'PY'
import json, sys
w = sys.argv[1]
# The whole reports, byte for byte: a report is a function of the set of replica lines, whatever
# order the shards finished and were merged in (issue 24 item 11, docs/scan.md).
for name in ("report.json", "report.md"):
    a = open(f"{w}/slurm/merged/{name}", "rb").read()
    b = open(f"{w}/plain/{name}", "rb").read()
    assert a == b, f"merged {name} differs from the unsharded scan's"
points = json.load(open(f"{w}/plain/report.json"))["points"]
n = sum(1 for _ in open(f"{w}/slurm/merged/replicas.jsonl"))
assert n == 2 * 3 * 4, n
print(f"slurm-check: OK: {len(points)} points, {n} replicas, merged report.json and report.md equal the unsharded scan's byte for byte")
PY
