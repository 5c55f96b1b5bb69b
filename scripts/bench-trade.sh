#!/usr/bin/env bash
# The speed/accuracy trade table (trade.csv, trade.md, pareto.svg, pareto.png) into OUT: dem-cpu and dem-gpu against
# edmd over softness ε, steps per contact S and precision at N = 2096, φ = 0.05, e = 0.4 (issue 8
# item 2). dem-cpu runs the whole grid ε ∈ {0.001, 0.003, 0.01, 0.03, 0.1} × S ∈ {10, 20, 50, 100}
# (S/ε up to 100 000 steps per cpp; MAX_STEPS_PER_CPP=20000 leaves out ε = 0.001 at S ≥ 50 and
# ε = 0.003 at S = 100, the costliest third of the run); dem-gpu, where an adapter opens,
# the smaller grid ε ∈ {0.01, 0.03, 0.1} × S ∈ {10, 20, 50} (on lavapipe a point costs several
# times dem-cpu's), f64 only where the adapter has SHADER_F64. About 15–20 CPU minutes in all on
# one core of a 2020s x86 (dem-cpu on 1 thread, lavapipe on all cores). Costs are CPU seconds, so
# a loaded machine slows the run but not the table; on a shared host run it as
# `nice -n 10 scripts/bench-trade.sh OUT`. Extra flags go to `granhcs-gpu bench --trade`.
#
# Usage: scripts/bench-trade.sh OUT [bench --trade flags...]
#   OUT  the folder to write; `docs/trade` regenerates the tracked table (nothing else is written
#        into the repository)
set -euo pipefail
case "${1:-}" in -h | --help) sed -n '2,/^set -[eu]*o pipefail/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;; esac
out=${1:?usage: scripts/bench-trade.sh OUT [flags] (see --help)}
shift
mkdir -p "$out"
out=$(cd "$out" && pwd)
cd "$(dirname "$0")/.."
cargo build --release
exec ./target/release/granhcs-gpu bench --trade --n 2096 --phi 0.05 --e 0.4 \
  --max-steps-per-cpp "${MAX_STEPS_PER_CPP:-100000}" --out "$out" "$@"
