#!/usr/bin/env bash
# Markdown summary of one finished scan folder (VALIDATION.md): per L/d the particle number, the
# vortex and cluster unstable fractions with their 95% Clopper–Pearson intervals (from
# report.json), the collapsed replicas and whether the size counts (the 85% rule), the first
# unstable size and the size where the unstable fraction first reaches 1/2 per mode, then the
# brackets of report.md.
#
# usage: scripts/validation-summary.sh SCAN_DIR
set -euo pipefail
case "${1:-}" in -h | --help) sed -n '2,/^set -[eu]*o pipefail/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;; esac
[ $# -eq 1 ] || { echo "usage: $0 SCAN_DIR" >&2; exit 2; }
python3 - "$1" <<'PY'
import collections, json, sys
d = sys.argv[1]
rep = json.load(open(f"{d}/report.json"))
recs = [json.loads(l) for l in open(f"{d}/replicas.jsonl") if l.strip()]
n, coll, cpps = {}, collections.Counter(), collections.defaultdict(list)
for r in recs:
    key = (r["e"], r["phi"], r["l_over_d"])
    n[key] = r["n"]
    if r["collapsed"]:
        coll[key] += 1
        cpps[key].append(r["cpp_reached"])
by = collections.defaultdict(dict)
for p in rep["points"]:
    for f in p["fractions"]:
        by[(p["e"], p["phi"], f["l_over_d"])][p["mode"]] = f
print(f"engine {rep['engine']}, {rep['cpp']:g} cpp, {len(recs)} replica runs, "
      f"{sum(coll.values())} collapsed\n")
print("| e | φ | L/d | N | vortex | cluster | collapsed (at cpp) | counts |")
print("|---|---|---|---|---|---|---|---|")
fmt = lambda f: f"{f['unstable']}/{f['of']} [{f['ci95'][0]:.3f}, {f['ci95'][1]:.3f}]"
for key in sorted(by):
    v, c = by[key]["vortex"], by[key]["cluster"]
    at = ", ".join(f"{x:.0f}" for x in sorted(cpps[key]))
    print(f"| {key[0]:g} | {key[1]:g} | {key[2]:g} | {n[key]} | {fmt(v)} | {fmt(c)} | "
          f"{coll[key]}{' (' + at + ')' if at else ''} | {'no (85% rule)' if v['excluded'] else 'yes'} |")
print()
# Where the counted fractions first reach 1/2 (linear between neighbouring counted sizes): a
# threshold estimate that does not depend on R as the protocol's upper bound does.
print("| mode | first size with an unstable replica | L/d where the fraction first reaches 1/2 | theory std | theory mod |")
print("|---|---|---|---|---|")
for p in rep["points"]:
    fs = [f for f in p["fractions"] if not f["excluded"]]
    first = next((f["l_over_d"] for f in fs if f["unstable"] > 0), None)
    l50 = None
    for a, b in zip(fs, fs[1:]):
        fa, fb = a["unstable"] / a["of"], b["unstable"] / b["of"]
        if fa >= 0.5:
            l50 = a["l_over_d"]
            break
        if fb >= 0.5:
            l50 = a["l_over_d"] + (b["l_over_d"] - a["l_over_d"]) * (0.5 - fa) / (fb - fa)
            break
    show = lambda x: "–" if x is None else f"{x:.2f}"
    print(f"| {p['mode']} | {show(first)} | {show(l50)} | {p['theory']['standard']:.2f} | "
          f"{p['theory']['modified']:.2f} |")
print()
PY
cat "$1/report.md"
