#!/usr/bin/env bash
# Regenerate docs/trade/ (trade.csv, trade.md, pareto.svg, pareto.png): dem-cpu against edmd over
# softness ε, steps per contact S and precision at N = 2096, φ = 0.05, e = 0.4 (issue 8 item 2).
# About 10 CPU minutes with the default cap; raise --max-steps-per-cpp (e.g. 200000) for the whole
# grid ε ∈ {0.001 … 0.1} × S ∈ {10 … 100} (several CPU hours on one core).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release
exec ./target/release/granhcs-gpu bench --trade --n 2096 --phi 0.05 --e 0.4 \
  --max-steps-per-cpp "${MAX_STEPS_PER_CPP:-5000}" --out docs/trade "$@"
