#!/usr/bin/env python3
"""Cooling slowdown against the excess energy in the lowest momentum modes, per size.

For the stable replicas of a scan folder (replicas.jsonl): the cooling slowdown 1 - R/Haff
(R = haff_rate_measured, -d ln T/d cpp; Haff = the Enskog rate of `granhcs-gpu theory`), beside
the kinetic-energy fraction the modes |n|^2 = 1, 2, 3 hold above their equipartition share
(transverse and longitudinal; the `mode_energy` keys of docs/output-contract.md), averaged over
the replicas of each size. Used by VALIDATION.md (issue 17 item 5).

usage: scripts/mode-energy-cooling.py DIR [DIR ...]
"""
import collections
import json
import math
import sys


def haff_rate(e):
    # Enskog cooling per collision per particle, (1 - e^2)/3 (1 + 3 a2/16)/(1 - a2/16) with the
    # Sonine a2 (docs/theory.md): the figure `granhcs-gpu theory` prints as haff_rate (0.32308
    # at e = 0.25, 0.28596 at e = 0.4).
    a2 = 16 * (1 - e) * (1 - 2 * e * e) / (81 - 17 * e + 30 * e * e * (1 - e))
    return (1 - e * e) / 3 * (1 + 3 * a2 / 16) / (1 - a2 / 16)


def main(dirs):
    rows = collections.defaultdict(list)
    for d in dirs:
        for line in open(f"{d}/replicas.jsonl"):
            r = json.loads(line)
            if r["collapsed"] or r["vortex"]["unstable"] or r["cluster"]["unstable"]:
                continue
            me, rate = r.get("mode_energy"), r.get("haff_rate_measured")
            if not me or rate is None:
                continue
            excess = lambda f, m: sum(x - x / k for x, k in zip(f, m) if k > 0)
            rows[(r["e"], r["phi"], r["l_over_d"])].append((
                1 - rate / haff_rate(r["e"]),
                excess(me["transverse_fraction"], me["transverse_equipartition"]),
                excess(me["longitudinal_fraction"], me["longitudinal_equipartition"]),
                me["transverse_equipartition"][0],
            ))
    print("| e | phi | L/d | stable replicas | slowdown 1 - R/Haff | excess, shear | excess, longitudinal | shear |n|^2 = 1 (x equipartition) |")
    print("|---|---|---|---|---|---|---|---|")
    for k in sorted(rows):
        v = rows[k]
        m = [sum(x[i] for x in v) / len(v) for i in range(4)]
        sd = math.sqrt(sum((x[0] - m[0]) ** 2 for x in v) / max(len(v) - 1, 1) / len(v))
        print(f"| {k[0]} | {k[1]} | {k[2]} | {len(v)} | {m[0]:.3f} ± {sd:.3f} | {m[1]:.3f} | {m[2]:.3f} | {m[3]:.1f} |")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        sys.exit(0)
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
