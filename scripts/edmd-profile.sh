#!/usr/bin/env bash
# Where an edmd collision's instructions go (issue 25): callgrind on examples/edmd_rate.rs, the
# event loop (Edmd::step) split by source line into prediction, queue, crossing, collision, ...,
# and the rescaling (Edmd::scale_velocities, inclusive), for the cpp between two runs' ends.
set -euo pipefail

usage() {
  cat <<'USAGE'
Usage: scripts/edmd-profile.sh [--bin EDMD_RATE] N PHI EPP_A EPP_B [K] [CELL] [QUEUE]

Runs `EDMD_RATE N PHI 1.0 EPP queue rescale CELL off K` under valgrind --tool=callgrind four
times (EPP = EPP_A and EPP_B; collecting inside Edmd::step, then inside Edmd::scale_velocities)
and prints, per collision of the EPP_B - EPP_A timed cpp (elastic, rescaled to T = 1 every cpp
as `run` does; set-up and the melt cancel), the instructions by group and the events per
collision. K: at most K cells per particle (default 16); CELL: the least cell side in d
(default 1.0); QUEUE: calendar (run's default) or heap.

EDMD_RATE (default target/release/examples/edmd_rate, or $CARGO_TARGET_DIR's) must carry line
tables, so that inlined code is placed by its source line (addr2line -i):
  cargo rustc --release --example edmd_rate -- -C debuginfo=line-tables-only -C strip=none
Needs valgrind, addr2line (binutils) and python3. Scratch files go to a temporary folder.
USAGE
}

bin=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h | --help) usage; exit 0 ;;
    --bin) bin="$2"; shift 2 ;;
    *) break ;;
  esac
done
if [[ $# -lt 4 ]]; then usage >&2; exit 2; fi
n=$1; phi=$2; a=$3; b=$4; k=${5:-16}; cell=${6:-1.0}; q=${7:-calendar}
if [[ -z "$bin" ]]; then bin="${CARGO_TARGET_DIR:-target}/release/examples/edmd_rate"; fi
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

# group OUT: instructions per group of one callgrind file (--dump-instr=yes, uncompressed), each
# instruction placed at the innermost frame of its inline chain that lies in src/edmd/.
group() {
  python3 - "$1" "$bin" "$0" <<'PY'
import collections, json, subprocess, sys
path, binary, script = sys.argv[1], sys.argv[2], sys.argv[3]
cost = collections.Counter(); sym_of = {}
ob = fn = None; skip = False
for raw in open(path):
    line = raw.rstrip('\n')
    if not line: continue
    if skip: skip = False; continue
    if line.startswith('0x'):
        p = line.split()
        if len(p) >= 3 and ob and ob.endswith(binary.rsplit('/', 1)[-1]):
            a = int(p[0], 16); cost[a] += int(p[2]); sym_of[a] = fn
        elif len(p) >= 3:
            cost[('ext', fn)] += int(p[2])
        continue
    if line.startswith('ob='): ob = line[3:]
    elif line.startswith('fn='): fn = line[3:]
    elif line.startswith('calls='): skip = True
addrs = [a for a in cost if isinstance(a, int)]
res = subprocess.run(['addr2line', '-i', '-a', '-e', binary], input='\n'.join(hex(a) for a in addrs),
                     capture_output=True, text=True).stdout.split('\n')
chains = {}; cur = None
for l in res:
    if l.startswith('0x'): cur = int(l, 16); chains[cur] = []
    elif l and cur is not None: chains[cur].append(l.split(' (')[0])
# Each function of src/edmd/ found by its `fn` line in the sources this script sits beside (a
# function runs to the next `fn` line), and grouped by its name, so that the groups follow the
# sources as they move.
import os, re
src = os.path.join(os.path.dirname(os.path.abspath(script)), '..', 'src', 'edmd')
GROUPS = {
    'sim.rs': {'scan_list': 'prediction: pair times', 'scan_cells': 'prediction: pair times',
               'predict_full_record': 'prediction: pair times',
               'record_prediction': 'prediction: crossing time', 'push': 'queue',
               'step': 'dispatch (pop, stale)', 'run_collisions': 'dispatch (pop, stale)',
               'cross': 'crossing: move cell', 'unlink': 'crossing: move cell',
               'link': 'crossing: move cell', 'collide': 'collision: rule, collapse',
               'advance': 'streaming (advance)'},
    'cells.rs': {'is_interior': 'prediction: pair times', 'full_offsets': 'prediction: pair times',
                 'face_offsets': 'prediction: pair times', 'index': 'prediction: pair times',
                 'boundary_axes': 'prediction: pair times',
                 'boundary_neighbour': 'prediction: pair times', 'neighbour': 'prediction: pair times',
                 'full_mask': 'prediction: pair times', 'face_mask': 'prediction: pair times',
                 'row_bits': 'prediction: pair times', 'row_bit': 'prediction: pair times',
                 'around': 'prediction: pair times', 'mark': 'crossing: move cell',
                 'crossing': 'prediction: crossing time', 'face': 'crossing: move cell',
                 'coords': 'crossing: move cell', 'pack': 'crossing: move cell',
                 'unpack': 'crossing: move cell'},
    'dynamics.rs': {'pair_collision_time': 'prediction: pair times',
                    'collision_time': 'prediction: pair times',
                    'pair_collision_time_within': 'prediction: pair times'},
}
starts = {}
for f in GROUPS:
    rows = []
    for k, l in enumerate(open(os.path.join(src, f)), 1):
        m = re.match(r'\s*(?:pub(?:\([a-z]+\))? )?(?:const )?fn ([a-z_0-9]+)', l)
        if m: rows.append((k, m.group(1)))
    starts[f] = rows
def cat_line(f, ln):
    b = f.rsplit('/', 1)[-1]
    if b == 'queue.rs': return 'queue'
    if b == 'collision.rs': return 'collision: rule, collapse'
    if b not in starts: return None
    name = None
    for k, fn_name in starts[b]:
        if k > ln: break
        name = fn_name
    return GROUPS[b].get(name, 'streaming (advance)' if b == 'dynamics.rs' else 'other')
def cat(a):
    s = sym_of.get(a, '') or ''
    ch = chains.get(a, [])
    if any('binary_heap' in f for f in ch) or 'binary_heap' in s or 'MinEntry' in s or 'edmd::queue' in s:
        return 'queue'
    for fr in ch:
        f, _, ln = fr.rpartition(':')
        if '/edmd/' not in f: continue
        try: ln = int(ln.split()[0])
        except ValueError: ln = 0
        if ln == 0: continue
        g = cat_line(f, ln)
        if g == 'prediction: pair times':
            # predict_full_record: 27 cells, after a collision or a stale partner; else the 9
            # new cells of a crossing (scan_cells is inlined into both).
            g += ', 27 cells' if 'predict_full_record' in s else ', 9 cells'
        if g: return g
    if s in ('round', 'granhcs_gpu::state::minimum_image'): return 'collision: rule, collapse'
    return 'other'
groups = collections.Counter()
for a, ir in cost.items():
    groups['other' if isinstance(a, tuple) else cat(a)] += ir
json.dump(dict(groups), sys.stdout)
PY
}

profile() { # EPP PATTERN TAG
  valgrind --tool=callgrind --dump-instr=yes --compress-strings=no --compress-pos=no \
    --toggle-collect="$2" --callgrind-out-file="$tmp/$3.cg" \
    "$bin" "$n" "$phi" 1.0 "$1" "$q" rescale "$cell" off "$k" 2>/dev/null > "$tmp/$3.out"
  group "$tmp/$3.cg" > "$tmp/$3.json"
  rm -f "$tmp/$3.cg"
}
for e in "$a" "$b"; do
  profile "$e" '*Edmd<Q>::step' "step$e"
  profile "$e" '*Edmd<Q>::scale_velocities' "resc$e"
done
field() { grep -o " $1=[0-9]*" "$tmp/$2.out" | cut -d= -f2; }
coll=$(( $(field collisions "step$b") - $(field collisions "step$a") ))
events=$(( $(field events "step$b") - $(field events "step$a") ))
echo "N=$n phi=$phi K=$k CELL=$cell queue=$q, cpp $a..$b: $(grep -o 'cells/side=[0-9]*' "$tmp/step$b.out")"
python3 - "$tmp/step$a.json" "$tmp/step$b.json" "$tmp/resc$a.json" "$tmp/resc$b.json" "$coll" "$events" <<'PY'
import json, sys
sa, sb, ra, rb = (json.load(open(f)) for f in sys.argv[1:5])
coll, ev = float(sys.argv[5]), float(sys.argv[6])
d = {g: sb.get(g, 0) - sa.get(g, 0) for g in set(sa) | set(sb)}
resc = sum(rb.values()) - sum(ra.values())
loop = sum(d.values()); tot = loop + resc
print(f'Ir/collision {tot/coll:,.0f} (event loop {loop/coll:,.0f}, rescaling {resc/coll:,.0f}); '
      f'events/collision {ev/coll:.2f}; loop Ir/event {loop/ev:,.0f}')
for g, v in sorted(d.items(), key=lambda x: -x[1]) + [('rescaling (inclusive)', resc)]:
    if abs(v) / tot >= 0.0005: print(f'  {g:34s} {v/tot*100:6.1f}%  {v/coll:8,.0f} Ir/collision')
PY
