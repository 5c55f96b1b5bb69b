#!/usr/bin/env python3
"""The table of VALIDATION.md "Clusters with the vortices held down" (issue 26 item 5): per scan
folder and size, the replicas that collapsed, the paper's detector's cluster and vortex verdicts
(of the replicas that did not collapse, with report.json's Clopper-Pearson 95% interval), the
cluster verdicts of the collapsed ones before their collapse, the median cluster onset, the shear
energy before the onset (mode_energy's transverse equipartition multiples at |n|^2 = 1, 2, 3,
median over replicas), and the regression cluster rate s(k1) with its 95% CI and the theory's
rates from report.json's growth points (formatting only: every number is the folder's).

usage: python3 scripts/hold-shear-table.py FOLDER ...
"""

import json
import statistics
import sys
from collections import defaultdict


def lines(folder):
    with open(f"{folder}/replicas.jsonl") as f:
        return [json.loads(line) for line in f if line.strip()]


def fmt(x, d=3):
    return "–" if x is None else f"{x:.{d}f}"


def main(folders):
    print("| folder | K2 | L/d | R | collapsed | cluster-unstable [95%] | of collapsed: cluster before | "
          "vortex-unstable | cluster onset (median) | shear energy before onset, |n|² = 1, 2, 3 | "
          "regression s ± 95% | s mod | s mod, ζ meas |")
    print("|" + "---|" * 13)
    for folder in folders:
        report = json.load(open(f"{folder}/report.json"))
        fractions = {}
        for p in report["points"]:
            for f in p["fractions"]:
                fractions[(p["mode"], f["l_over_d"])] = f
        growth = {g["l_over_d"]: g for g in report["growth"] if g["mode"] == "cluster"}
        by_size = defaultdict(list)
        for line in lines(folder):
            by_size[line["l_over_d"]].append(line)
        for l_over_d in sorted(by_size):
            reps = by_size[l_over_d]
            k2 = reps[0]["scene"].get("hold_shear")
            collapsed = [r for r in reps if r["collapsed"]]
            before = sum(1 for r in collapsed if r["cluster"].get("unstable"))
            c = fractions.get(("cluster", l_over_d))
            v = fractions.get(("vortex", l_over_d))
            onsets = [r["cluster"]["onset_cpp"] for r in reps
                      if r["cluster"].get("unstable") and r["cluster"].get("onset_cpp") is not None]
            shear = [[], [], []]
            for r in reps:
                me = r.get("mode_energy") or {}
                for i, x in enumerate(me.get("transverse_equipartition") or []):
                    if x is not None:
                        shear[i].append(x)
            g = growth.get(l_over_d, {})
            reg = g.get("regression") or {}
            tmz = g.get("theory_measured_zeta") or {}
            ci = c and c["ci95"]
            print(f"| {folder.rstrip('/').split('/')[-1]} | {k2 or 'off'} | {l_over_d:g} | {len(reps)} | "
                  f"{len(collapsed)} | {c['unstable']}/{c['of']} [{ci[0]:.2f}, {ci[1]:.2f}] | "
                  f"{before}/{len(collapsed)} | {v['unstable']}/{v['of']} | "
                  f"{statistics.median(onsets) if onsets else '–'} | "
                  f"{', '.join(fmt(statistics.median(s), 2) if s else '–' for s in shear)} | "
                  f"{fmt(reg.get('rate'), 4)} ± {fmt(reg.get('ci95'), 4)} | "
                  f"{fmt((g.get('theory') or {}).get('modified'), 4)} | {fmt(tmz.get('modified'), 4)} |")


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) >= 2 else 2)
    main(sys.argv[1:])
