#!/usr/bin/env bash
# Where an edmd collision's instructions, mispredicted branches and cache misses go, by function
# (issue 25, the neighbour-list path): callgrind with the branch and cache simulators on
# examples/edmd_rate.rs, inside Edmd::step and Edmd::scale_velocities, for the cpp between two
# runs' ends, each instruction placed at the innermost src/edmd/ function of its inline chain.
# scripts/edmd-profile.sh groups the cell path's instructions into its named groups; this one
# keeps every function apart and every simulated event, which the list path needs (its
# renewals ran fewer instructions and more cycles than the cells: docs/benchmarks-log.md).
set -euo pipefail

usage() {
  cat <<'USAGE'
Usage: scripts/edmd-fn-profile.sh [--bin EDMD_RATE] N PHI EPP_A EPP_B [LISTS]

Runs `EDMD_RATE N PHI 1.0 EPP calendar rescale 1.0 off 16 LISTS` under valgrind
--tool=callgrind --branch-sim=yes --cache-sim=yes at EPP = EPP_A and EPP_B, collecting inside
Edmd::step and Edmd::scale_velocities, and prints per collision of the EPP_B - EPP_A timed cpp
(elastic, rescaled every cpp; set-up and melt cancel) each function's instructions (Ir),
mispredicted conditional and indirect branches (Bcm + Bim), D1 read + write misses (D1m) and
simulated L2 misses (DLm: the 1 MiB L2 as the last level), largest Ir first. LISTS: auto (default), off or a shell width.

EDMD_RATE must carry line tables (addr2line -i -f places inlined code):
  cargo rustc --release --example edmd_rate -- -C debuginfo=line-tables-only -C strip=none
USAGE
}

bin="${CARGO_TARGET_DIR:-target}/release/examples/edmd_rate"
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h | --help) usage; exit 0 ;;
    --bin) bin="$2"; shift 2 ;;
    *) break ;;
  esac
done
if [[ $# -lt 4 ]]; then usage >&2; exit 2; fi
n=$1; phi=$2; a=$3; b=$4; lists=${5:-auto}
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

for e in "$a" "$b"; do
  # The host's caches (/sys/devices/system/cpu/cpu0/cache: D1 48 KiB 12-way, L2 1 MiB 16-way
  # per core), L2 standing for the last level: valgrind would take the 32 MiB L3 shared by
  # every engineer on the host, which this event loop's working set (a few MB) never misses.
  valgrind --tool=callgrind --branch-sim=yes --cache-sim=yes --dump-instr=yes \
    --D1=49152,12,64 --LL=1048576,16,64 \
    --compress-strings=no --compress-pos=no \
    --toggle-collect='*Edmd<Q>::step' --toggle-collect='*Edmd<Q>::scale_velocities' \
    --callgrind-out-file="$tmp/$e.cg" \
    "$bin" "$n" "$phi" 1.0 "$e" calendar rescale 1.0 off 16 "$lists" 2>/dev/null >"$tmp/$e.out"
done

python3 - "$bin" "$tmp" "$a" "$b" <<'PY'
import collections, re, subprocess, sys
binary, tmp, a, b = sys.argv[1:5]
base = binary.rsplit('/', 1)[-1]

def load(path):
    """Cost vectors by address (own binary) or by symbol (elsewhere), and the event names."""
    cost = collections.defaultdict(lambda: None); names = None
    ob = fn = None; skip = False
    for raw in open(path):
        line = raw.rstrip('\n')
        if not line: continue
        if line.startswith('events:'): names = line.split()[1:]; continue
        if skip: skip = False; continue
        if line.startswith('0x'):
            p = line.split()
            v = [int(x) for x in p[2:]] if len(p) > 2 else []
            key = int(p[0], 16) if ob and ob.endswith(base) else ('ext', fn)
            old = cost[key] or [0] * len(names)
            cost[key] = [x + y for x, y in zip(old, v + [0] * (len(names) - len(v)))]
            continue
        if line.startswith('ob='): ob = line[3:]
        elif line.startswith('fn='): fn = line[3:]
        elif line.startswith('calls='): skip = True
    return cost, names

ca, names = load(f'{tmp}/{a}.cg'); cb, _ = load(f'{tmp}/{b}.cg')
addrs = sorted({k for k in list(ca) + list(cb) if isinstance(k, int)})
out = subprocess.run(['addr2line', '-i', '-f', '-C', '-a', '-e', binary],
                     input='\n'.join(hex(x) for x in addrs), capture_output=True, text=True).stdout
place = {}; cur = None; frames = []
def close():
    if cur is None: return
    # frames: (function, file:line), innermost first; the innermost in src/edmd/ names it.
    where = 'other'
    for f, loc in frames:
        if '/src/edmd/' in loc:
            short = re.sub(r'<[^<>]*>', '', f)
            while '<' in short: short = re.sub(r'<[^<>]*>', '', short)
            where = loc.split('/src/edmd/')[1].split(':')[0] + ' ' + short.split('::')[-1]
            break
    place[cur] = where
lines = out.split('\n'); k = 0
while k < len(lines):
    l = lines[k]
    if l.startswith('0x'):
        close(); cur = int(l, 16); frames = []; k += 1; continue
    if l and k + 1 < len(lines):
        frames.append((l, lines[k + 1])); k += 2; continue
    k += 1
close()

def field(name, tag):
    m = re.search(rf' {name}=([0-9]+)', open(f'{tmp}/{tag}.out').read())
    return int(m.group(1))
coll = field('collisions', b) - field('collisions', a)
events = field('events', b) - field('events', a)
idx = {n: i for i, n in enumerate(names)}
def pick(v):
    g = lambda n: v[idx[n]] if n in idx else 0
    return [g('Ir'), g('Bcm') + g('Bim'), g('D1mr') + g('D1mw'), g('DLmr') + g('DLmw')]
groups = collections.defaultdict(lambda: [0, 0, 0, 0])
for cost, sign in ((cb, 1), (ca, -1)):
    for key, v in cost.items():
        if v is None: continue
        g = place.get(key, 'other') if isinstance(key, int) else 'ext ' + str(key[1])[:40]
        for i, x in enumerate(pick(v)): groups[g][i] += sign * x
tot = [sum(g[i] for g in groups.values()) for i in range(4)]
print(f'N collisions {coll}, events {events} ({events / coll:.3f} per collision)')
print(f'{"per collision":44s} {"Ir":>8s} {"mispred":>8s} {"D1 miss":>8s} {"L2 miss":>8s}')
for g, v in sorted(groups.items(), key=lambda x: -x[1][0]):
    if abs(v[0]) / tot[0] < 0.002 and abs(v[1]) / max(tot[1], 1) < 0.01 and abs(v[2]) / max(tot[2], 1) < 0.01:
        continue
    print(f'  {g:42s} {v[0]/coll:8.0f} {v[1]/coll:8.2f} {v[2]/coll:8.2f} {v[3]/coll:8.3f}')
print(f'  {"total":42s} {tot[0]/coll:8.0f} {tot[1]/coll:8.2f} {tot[2]/coll:8.2f} {tot[3]/coll:8.3f}')
PY
