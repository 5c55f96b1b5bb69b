#!/usr/bin/env bash
# Re-measure the edmd rate table of `auto`'s cost model (src/engine/cost.rs,
# EDMD_COLLISIONS_PER_S) the way its comment defines each row, and print the table in the form
# cost.rs uses beside its current constants (issue 25: the cost model recalibrated to the new
# engine). Every size of a round runs one after another and the rounds are repeated, so that the
# host's load falls on all sizes alike; the best round of each size is the figure.
set -euo pipefail

usage() {
  cat <<'USAGE'
Usage: [BIN=…] [K=2] [NS="2000 10000 49000 100000"] [BIG=1000000] scripts/calibrate-cost.sh OUTDIR

The rows of EDMD_COLLISIONS_PER_S, as cost.rs's comment defines them:
- N in NS: `BIN bench --engines edmd --n N --phi 0.05 --e 0.4 --cpp 5 --repeats 3 --format json`
  (calendar queue, rescaled every cpp, the best of bench's three interleaved windows), the rate
  per CPU second = collisions_per_s / cpu_per_wall;
- N = BIG (empty: skipped): the whole process of `BIN run --backend edmd --n BIG --phi 0.05 --e 1
  --cpp 4 --sample-every 2 --melt-cpp 2 --no-spectra` under /usr/bin/time, its collisions
  (result.json's melt_collisions + collisions, 6 cpp) over its user + system seconds, set-up
  included.
K rounds; each run's JSON and time output stay in OUTDIR. Prints one line per run, then the best
rate of each N, the current constant (interpolated in cost.rs's way where N is not a row) and
measured / current, and the table as Rust. Update a constant only where the ratio is off by more
than 25%, and say in its comment the date, commit and load this prints.
BIN defaults to target/release/granhcs-gpu ($CARGO_TARGET_DIR's where set). Needs python3.
USAGE
}
if [[ $# -ne 1 || "$1" == -h || "$1" == --help ]]; then usage; [[ $# -eq 1 ]] && exit 0; exit 2; fi
out=$1
bin=${BIN:-${CARGO_TARGET_DIR:-target}/release/granhcs-gpu}
k=${K:-2}; ns=${NS:-"2000 10000 49000 100000"}; big=${BIG-1000000}
here=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$out"

{
  echo "# $(date -u '+%Y-%m-%d %H:%M UTC'), $("$bin" --version 2>/dev/null | head -1)," \
    "commit $(git -C "$here" rev-parse --short=12 HEAD 2>/dev/null || echo unknown)," \
    "load $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) cores"
  echo "round n rate_per_cpu_s how load"
  for round in $(seq "$k"); do
    for n in $ns; do
      file="$out/r$round-n$n.json"
      "$bin" bench --engines edmd --n "$n" --phi 0.05 --e 0.4 --cpp 5 --repeats 3 \
        --format json >"$file"
      python3 - "$file" "$round" <<'PY'
import json, sys
row = json.load(open(sys.argv[1]))[0]
rate = row["collisions_per_s"] / row["cpu_per_wall"]
print(sys.argv[2], row["n"], f"{rate:.4g}", "bench", row["load_average"])
PY
    done
    if [[ -n "$big" ]]; then
      dir="$out/r$round-n$big"
      rm -rf "$dir"
      /usr/bin/time -f "%U %S" -o "$dir.time" "$bin" run --backend edmd --n "$big" --phi 0.05 \
        --e 1 --cpp 4 --sample-every 2 --melt-cpp 2 --no-spectra --out "$dir" >"$dir.log" 2>&1
      python3 - "$dir" "$round" "$big" <<'PY'
import json, sys
d, rnd, n = sys.argv[1:4]
r = json.load(open(f"{d}/result.json"))
user, system = map(float, open(f"{d}.time").read().split()[-2:])
coll = r["collisions"] + r.get("melt_collisions", 0)
load = open("/proc/loadavg").read().split()[0]
print(rnd, n, f"{coll / (user + system):.4g}", "process", load)
PY
      rm -rf "$dir"
    fi
  done
} | tee "$out/runs.txt"

python3 - "$out/runs.txt" "$here/src/engine/cost.rs" <<'PY'
import math, re, sys
runs, cost = sys.argv[1:3]
best = {}
for line in open(runs):
    if line.startswith("#") or line.startswith("round"):
        continue
    _, n, rate, how, _ = line.split()
    best[int(n)] = max(best.get(int(n), 0.0), float(rate))
src = open(cost).read()
block = re.search(r"EDMD_COLLISIONS_PER_S: &\[\(f64, f64\)\] = &\[(.*?)\];", src, re.S).group(1)
table = [tuple(map(float, m)) for m in re.findall(r"\(([-0-9.e]+),\s*([-0-9.e]+)\)", block)]

def rate_at(n):
    # cost.rs's rate_at: piecewise linear in (ln N, ln rate), constant beyond the ends.
    if n <= table[0][0]:
        return table[0][1]
    if n >= table[-1][0]:
        return table[-1][1]
    for (n0, r0), (n1, r1) in zip(table, table[1:]):
        if n0 <= n <= n1:
            f = (math.log(n) - math.log(n0)) / (math.log(n1) - math.log(n0))
            return math.exp(math.log(r0) + f * (math.log(r1) - math.log(r0)))

print()
print("| N | measured (best) | cost.rs now | measured / now | off by > 25% |")
print("|---|---|---|---|---|")
for n in sorted(best):
    now = rate_at(n)
    ratio = best[n] / now
    print(f"| {n} | {best[n]:.3g} | {now:.3g} | {ratio:.2f} | {'yes' if abs(ratio - 1) > 0.25 else 'no'} |")
print()
print("pub const EDMD_COLLISIONS_PER_S: &[(f64, f64)] = &[")
for n in sorted(best):
    print(f"    ({n:.1e}, {best[n]:.2g}),".replace("e+0", "e"))
print("];")
PY
