#!/usr/bin/env bash
# Side by side: Smallenburg's EDMD (Single and Cell variants; github FSmallenburg/EDMD, MIT, not
# part of this repository) against edmd, elastic, same N and φ, interleaved, user CPU seconds.
#
# Usage: scripts/peers/smallenburg.sh SRC OUT
#   SRC  the extracted FSmallenburg/EDMD source (git archive of its mirror; see BENCHMARKS.md)
#   OUT  a scratch folder (his patched copies, binaries, logs)
# Env: POINTS ("N:phi ..."; default the issue's five), CPP (collisions per particle per run, 150),
#      REPS (2), BIN (granhcs-gpu, default target/release/granhcs-gpu), VARIANTS ("Single Cell"),
#      BASE (optional: an earlier granhcs-gpu, timed the same way as edmd-base-run/-bench).
# Prints one line per repetition and program: rep program N phi collisions user_s coll_per_cpu_s.
#   Single, Cell: his whole process (FCC set-up included), collisions from his last "Simtime" line.
#   edmd-run:     `granhcs-gpu run --backend edmd` as a whole process (initial state, 10-cpp melt,
#                 set-up included); collisions = melt + run (result.json).
#   edmd-bench:   `granhcs-gpu bench --engines edmd --cpp 20 --repeats 1`: collisions per CPU
#                 second of its timed window (collisions_per_s / cpu_per_wall).
# His simulated time is set per φ so that each run is about CPP collisions per particle: the
# Enskog collision rate per particle at T = 1 is 24 φ g(1) / √π (Carnahan–Starling g).
set -euo pipefail
case "${1:-}" in -h | --help) sed -n '2,/^set -[eu]*o pipefail/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;; esac
src=${1:?usage: smallenburg.sh SRC OUT}; out=${2:?usage: smallenburg.sh SRC OUT}
POINTS=${POINTS:-"2048:0.05 10976:0.05 10976:0.15 10976:0.30 10976:0.45"}
CPP=${CPP:-150}; REPS=${REPS:-2}; VARIANTS=${VARIANTS:-"Single Cell"}
BIN=$(realpath "${BIN:-target/release/granhcs-gpu}")
mkdir -p "$out"; out=$(realpath "$out")

# maxtime giving CPP collisions per particle: t = CPP / (24 φ g √(T/π)), g = (1 − φ/2)/(1 − φ)³.
maxtime() { awk -v p="$2" -v c="$CPP" 'BEGIN{g=(1-p/2)/(1-p)^3; printf "%.4g", c/(24*p*g/sqrt(3.14159265))}'; }

# His globals are edited with sed (FCC start, N, φ, no thermostat, no snapshots), one copy per
# point; each sed must match exactly once or the build stops (a changed upstream default).
build() { # variant N phi -> binary path
  local v=$1 n=$2 phi=$3 file c mt
  file=$(ls "$src/$v"/md*.c | head -1); mt=$(maxtime "$n" "$phi")
  c="$out/${v}_${n}_${phi}.c"
  sed -E -e "s/^int initialconfig = [0-9]+;/int initialconfig = 1;/" \
      -e "s/^double packfrac = [0-9.]+;/double packfrac = $phi;/" \
      -e "s/^int N = [0-9]+;/int N = $n;/" \
      -e "s/^const int usethermostat = [0-9]+;/const int usethermostat = 0;/" \
      -e "s/^int makesnapshots = [0-9]+;/int makesnapshots = 0;/" \
      -e "s/^double maxtime = [0-9.]+;/double maxtime = $mt;/" \
      -e "s/^double writeinterval = [0-9.]+;/double writeinterval = $(awk -v m="$mt" 'BEGIN{print m/4}');/" \
      "$file" > "$c"
  for k in "int initialconfig = 1;" "double packfrac = $phi;" "int N = $n;" "double maxtime = $mt;"; do
    grep -qF -- "$k" "$c" || { echo "smallenburg.sh: could not set '$k' in $file" >&2; exit 1; }
  done
  cp "$src/$v"/*.h "$src/$v"/mt19937ar.c "$out/" 2>/dev/null || true
  gcc -w -Ofast -funroll-loops -march=native "$c" -o "${c%.c}" -lm
  echo "${c%.c}"
}

utime() { /usr/bin/time -f "%U" -o "$1" "${@:2}"; }
rate() { awk -v c="$1" -v u="$2" 'BEGIN{printf "%.3g", c/u}'; }

echo "rep program N phi collisions user_s coll_per_cpu_s"
for pt in $POINTS; do
  n=${pt%:*}; phi=${pt#*:}; bins=()
  for v in $VARIANTS; do bins+=("$(build "$v" "$n" "$phi")"); done
  for rep in $(seq "$REPS"); do
    for b in "${bins[@]}"; do
      log="$b.rep$rep.log"
      (cd "$out" && utime "$log.time" "$b" > "$log")
      c=$(grep Simtime "$log" | tail -1 | sed 's/.*Collisions: \([0-9]*\).*/\1/'); u=$(cat "$log.time")
      echo "$rep $(basename "$b" | cut -d_ -f1) $n $phi $c $u $(rate "$c" "$u")"
    done
    for label in edmd ${BASE:+edmd-base}; do
      bin=$BIN; [ "$label" = edmd ] || bin=$(realpath "$BASE")
      r="$out/${label}_${n}_${phi}_$rep"; rm -rf "$r"
      utime "$r.time" "$bin" run --backend edmd --n "$n" --phi "$phi" --e 1 --cpp "$CPP" \
        --no-spectra --out "$r" > /dev/null 2>&1
      c=$(python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(d['collisions']+d['melt_collisions'])" "$r/result.json")
      u=$(cat "$r.time"); echo "$rep $label-run $n $phi $c $u $(rate "$c" "$u")"
      "$bin" bench --engines edmd --n "$n" --phi "$phi" --e 1 --cpp 20 --repeats 1 --format json \
        2> /dev/null | python3 -c "import json,sys; d=json.load(sys.stdin)[0]; print('$rep $label-bench $n $phi - - %.3g' % (d['collisions_per_s']/d['cpu_per_wall']))"
    done
  done
done
