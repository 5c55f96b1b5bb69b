#!/usr/bin/env bash
# dem-cpu against LAMMPS (pair_style gran/hooke), side by side on this machine (issue 5 item 6).
#
# The same system in both: fcc-sized N = 4k³ (2 048, 19 652, 202 612), φ = 0.05 and 0.15, e = 0.4,
# the k, γ and dt of docs/peers/lammps/params.py (t_c = τ_mf/50, dt = t_c/50; docs/peers/lammps.md). In
# granhcs-gpu's terms that is softness ε = t_c·ω_E (0.0363 at φ = 0.05, 0.0481 at 0.15) and
# S = 50; dem-cpu calibrates γ so that the phase-averaged e is 0.4 (LAMMPS realises 0.405), which
# does not change the work. Skins: LAMMPS 0.5 (φ = 0.05) and 0.3 (φ = 0.15), its fastest of
# 0.2–1.2 (docs/peers/lammps.md); dem-cpu its default auto_skin. Threads: 1 and 2 (LAMMPS: MPI ranks).
# Repeats are interleaved (LAMMPS, dem-cpu, LAMMPS, …) and the best of REPS is reported.
#
# Usage: scripts/peers/lammps.sh [OUT.csv]   (env: LMP (the LAMMPS binary; default lmp on PATH), LAMMPS_DIR, REPS=3, NS="2048 19652 202612",
#        PHIS="0.05 0.15", THREADS="1 2", BIN=target/release/granhcs-gpu)
# Output: one CSV line per run: engine,n,phi,threads,rep,particle_steps_per_s (wall),
#   particle_steps_per_cpu_s (per CPU second of all threads: LAMMPS from its "% CPU use" line,
#   dem-cpu from bench's cpu_per_wall; the fairer per-core figure on a shared machine), load1.
#   Then a summary: best of REPS per engine, and dem-cpu/LAMMPS ratios of both figures.
set -euo pipefail
case "${1:-}" in -h | --help) sed -n '2,/^set -[eu]*o pipefail/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;; esac
LAMMPS_DIR=${LAMMPS_DIR:-$(cd "$(dirname "$0")/../../docs/peers/lammps" && pwd)}
REPS=${REPS:-3}
NS=${NS:-"2048 19652 202612"}
PHIS=${PHIS:-"0.05 0.15"}
THREADS=${THREADS:-"1 2"}
BIN=${BIN:-target/release/granhcs-gpu}
OUT=${1:-$(mktemp --suffix=.csv)}
LMP=${LMP:-$(command -v lmp || command -v lmp_serial || true)}
[ -n "$LMP" ] || { echo "error: no lmp on PATH (apt-get install -y lammps)" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "engine,n,phi,threads,rep,particle_steps_per_s,particle_steps_per_cpu_s,load1" > "$OUT"
load1() { cut -d' ' -f1 /proc/loadavg; }
for n in $NS; do
  k=$(python3 -c "print(round(($n/4)**(1/3)))")
  # N·steps ≈ 1.2e8 for LAMMPS (a few seconds), a window of ≈ 1.5e8 particle-steps for dem-cpu.
  nrun=$(( 120000000 / n ))
  for phi in $PHIS; do
    read -r kn gn dt eps < <(python3 - "$phi" <<PY
import sys; sys.path.insert(0, "$LAMMPS_DIR")
from params import params
p = params(float(sys.argv[1]))
print(repr(p["kn"]), repr(p["gn"]), repr(p["dt"]), repr(p["tc"] * p["omegaE"]))
PY
)
    skin=$(python3 -c "print(0.5 if $phi < 0.1 else 0.3)")
    # dem-cpu window in cpp: S/ε steps per cpp, so 1.5e8 particle-steps is 1.5e8·ε/(50 N) cpp.
    cpp=$(python3 -c "print(max(0.05, 1.5e8 * $eps / (50 * $n)))")
    for t in $THREADS; do
      for rep in $(seq 1 "$REPS"); do
        mpi=()
        [ "$t" -gt 1 ] && mpi=(mpirun --allow-run-as-root --bind-to none --mca mpi_yield_when_idle 1 -np "$t")
        (cd "$work" && "${mpi[@]}" "$LMP" -nocite -screen none -log log.hcs -in "$LAMMPS_DIR/in.hcs" \
          -var phi "$phi" -var k "$k" -var kn "$kn" -var gn "$gn" -var dt "$dt" -var skin "$skin" \
          -var seed 4928459 -var nequil 1000 -var nrun "$nrun" -var nthermo "$nrun" > /dev/null)
        # The last "Loop time" is the timed dissipative run (the first is the elastic melt).
        loop=$(grep "^Loop time" "$work/log.hcs" | tail -1 | awk '{print $4}')
        natoms=$(grep "^Loop time" "$work/log.hcs" | tail -1 | awk '{print $(NF-1)}')
        cpu=$(grep "% CPU use" "$work/log.hcs" | tail -1 | awk '{print $1}' | tr -d '%')
        lps=$(python3 -c "print($natoms * $nrun / $loop)")
        lpc=$(python3 -c "print($lps / ($t * $cpu / 100))")
        echo "lammps,$natoms,$phi,$t,$rep,$lps,$lpc,$(load1)" >> "$OUT"
        read -r dps dpc < <("$BIN" bench --engines dem-cpu --n "$n" --phi "$phi" --e 0.4 --softness "$eps" \
          --steps-per-contact 50 --precision f64 --threads "$t" --cpp "$cpp" --warmup-cpp 0.05 \
          --repeats 1 --format json | python3 -c "import json,sys; r=json.load(sys.stdin)[0]; print(r['particle_steps_per_s'], r['particle_steps_per_s'] / r['cpu_per_wall'] * r['threads'])")
        echo "dem-cpu,$n,$phi,$t,$rep,$dps,$dpc,$(load1)" >> "$OUT"
      done
    done
  done
done
cat "$OUT"
python3 - "$OUT" <<'PY'
import csv, sys
best = {}
for r in csv.DictReader(open(sys.argv[1])):
    key = (r["engine"], int(r["n"]), r["phi"], int(r["threads"]))
    w, c = float(r["particle_steps_per_s"]), float(r["particle_steps_per_cpu_s"])
    b = best.get(key, (0, 0))
    best[key] = (max(b[0], w), max(b[1], c))
print("| N | φ | threads | LAMMPS wall | dem-cpu wall | ratio | LAMMPS per CPU s | dem-cpu per CPU s | ratio |")
print("|---|---|---|---|---|---|---|---|---|")
for (eng, n, phi, t), (w, c) in sorted(best.items()):
    if eng != "dem-cpu":
        continue
    lw, lc = best.get(("lammps", n, phi, t), (float("nan"), float("nan")))
    print(f"| {n} | {phi} | {t} | {lw:.3g} | {w:.3g} | {w/lw:.2f} | {lc:.3g} | {c:.3g} | {c/lc:.2f} |")
PY
