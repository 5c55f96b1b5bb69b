#!/usr/bin/env python3
"""The table of issue 26 item 5 (VALIDATION.md, "Why MD and theory differ: the table").

Formatting only: every number is computed by the program. L½ [95%], L_mod and the measured-ζ
modified theory come from the R = 50 scans' report.json (`scan`, docs/scan.md); the thresholds
with the transport boxes' own cooling and with their k-dependent η* and κ*C_p − μ* from
`granhcs-gpu transport --thresholds DIR` (docs/finite-k.md §5). A script rather than a flag of
the program because it joins two commands' outputs and prints markdown; it computes nothing.

    python3 scripts/finite-k-table.py THRESHOLDS.json REPORT.json [REPORT.json ...]
"""
import json
import sys


def fmt(x, nd=2):
    return "–" if x is None else f"{x:.{nd}f}"


def main():
    if len(sys.argv) < 3 or sys.argv[1] in ("-h", "--help"):
        print(__doc__.strip().replace("    python3", "usage: python3", 1))
        sys.exit(0 if len(sys.argv) > 1 and sys.argv[1] in ("-h", "--help") else 2)
    th = json.load(open(sys.argv[1]))
    points = {}
    for p in th["points"]:
        points[(round(p["e"], 4), round(p["phi"], 4))] = p
    rows = []
    for f in sys.argv[2:]:
        for p in json.load(open(f))["points"]:
            rows.append(p)
    seen = set()
    out = []
    out.append(
        "| e | φ | mode | L½ [95%] | L mod | L mod, ζ meas (scan) | L mod, ζ of these boxes "
        "| ζ + k-dependent transport [inputs' 95%] | residual (CI half-widths) | input at threshold "
        "(theory's) | boxes |"
    )
    out.append("|---|---|---|---|---|---|---|---|---|---|---|")
    agree = total = 0
    agree04 = total04 = 0
    for p in sorted(rows, key=lambda p: (p["e"], p["mode"] != "vortex", p["phi"])):
        key = (round(p["e"], 4), round(p["phi"], 4), p["mode"])
        if key in seen:
            continue
        seen.add(key)
        fit = p.get("fit") or {}
        lh, lo, hi = fit.get("l_half"), fit.get("l_half_lower95"), fit.get("l_half_upper95")
        t = points.get(key[:2])
        mz = p["theory"]["measured_zeta"]["modified"]
        cells = [
            f"{p['e']}",
            f"{p['phi']:.2f}",
            p["mode"],
            f"{fmt(lh)} [{fmt(lo)}, {fmt(hi)}]",
            fmt(p["theory"]["modified"]),
            fmt(mz),
        ]
        if t is None:
            cells += ["not measured"] * 3 + ["–", "–"]
        else:
            m = t[p["mode"]]
            both = m["measured_zeta_and_transport"]
            v = both["value"]
            cells.append(fmt(m["measured_zeta"]["modified"]["value"]))
            cells.append(f"{fmt(v)} [{fmt(both['lo'])}, {fmt(both['hi'])}]")
            res = "–"
            if v is not None and lh is not None:
                half = hi if v > lh else lo
                half = None if half is None else abs(half - lh)
                if half:
                    r = (v - lh) / half
                    res = f"{r:+.2f}"
                inside = (lo is None or v >= lo) and (hi is None or v <= hi)
                if p["e"] in (0.25, 0.3):
                    total += 1
                    agree += inside
                else:
                    total04 += 1
                    agree04 += inside
                res += " (inside)" if inside else ""
            cells.append(res)
            if p["mode"] == "vortex":
                inp, plain = m["eta_star_at_threshold"], t["plain"]["modified"]["eta_star"]
            else:
                inp = m["heat_combination_at_threshold"]
                plain = t["plain"]["modified"]["heat_combination"]
            cells.append(f"{fmt(inp, 3)} ({fmt(plain, 3)})")
            boxes = sorted(b["l_over_d"] for b in t["boxes"])
            cells.append(", ".join(fmt(b) for b in boxes))
        out.append("| " + " | ".join(cells) + " |")
    print("\n".join(out))
    print(f"\ninside L½'s 95% interval at e = 0.25 and 0.3: {agree} of {total}")
    if total04:
        print(f"inside L½'s 95% interval at the other e (0.4): {agree04} of {total04}")


if __name__ == "__main__":
    main()
