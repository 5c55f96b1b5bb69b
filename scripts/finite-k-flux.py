#!/usr/bin/env python3
"""The kinetic/collisional split of η* at the lowest k of transport.json boxes measured with
`granhcs-gpu transport --flux-split` (docs/finite-k.md §3.5; VALIDATION.md candidate (f)), and
with `--convective` the streaming part's split into the resolved modes' convective stress and the
thermal remainder at every cutoff |n|² ≤ C (§3.6; candidate (g)). Formatting only: every number
is a key of the files (the theory's beside it) or a ratio or difference of two.

    python3 scripts/finite-k-flux.py FILE.json ...
    python3 scripts/finite-k-flux.py --convective FILE.json ...
    python3 scripts/finite-k-flux.py --convective --at-k 1.05 --cutoff-q 2.09 FILE.json ...

With --at-k K the parts at one k across boxes (linear in k between the two groups of a box that
bracket it), at the cutoff whose largest resolved wavenumber (2π/L)·√C is nearest --cutoff-q
(the same resolved scales in every box; without it the largest cutoff).
"""
import argparse
import json


def ci(x):
    if x is None:
        return "–"
    lo, hi = x["ci95"] if x.get("ci95") else (None, None)
    return f"{x['value']:.3f} [{lo:.3f}, {hi:.3f}]" if lo is not None else f"{x['value']:.3f}"


def convective(paths):
    """Per file and cutoff: η*_conv, η*_thermal, the thermal part over the theory's η_k*, the
    convective part's share of the kinetic excess η*_kin − η_k*, and the Gaussian mode coupling's
    η* where the file has it."""
    print("| box | C (\\|n\\|² ≤) | pairs | η*_kin | η*_conv [95%] | η*_thermal [95%] | thermal / η_k* "
          "| η*_conv / (η*_kin − η_k*) | mode coupling η* |")
    print("|---|---|---|---|---|---|---|---|---|")
    for p in paths:
        d = json.load(open(p))
        s = d["scene"]
        g = d["groups"][0]
        f = g.get("flux_split")
        if f is None or not f.get("convective"):
            print(f"| {p}: no convective split (no --flux-split, an older file, or C⊥ did not decay) |")
            continue
        eta_k = g["theory"]["modified"]["eta_star_kinetic"]
        kin = f["eta_star_kinetic"]["value"]
        for c in f["convective"]:
            if c["pairs"] == 0:
                continue
            conv, th = c["eta_star_convective"], c["eta_star_thermal"]
            mc = c.get("eta_star_mode_coupling")
            excess = kin - eta_k
            print(
                f"| e = {s['e']}, φ = {s['phi']}, L = {s['l_over_d']:.2f} | {c['cutoff_k2']} "
                f"| {c['pairs']:.0f} | {kin:.3f} | {ci(conv)} | {ci(th)} | {th['value'] / eta_k:.3f} "
                f"| {conv['value'] / excess:.2f} | {ci(mc) if mc else '–'} |"
            )


def at_k(paths, k, cutoff_q):
    """η*, η*_kin, η*_conv, η*_thermal and C⊥(0) at wavenumber k, per box."""
    import math
    print(f"| box | C (resolved to q) | η* at k = {k} | η*_kin | η*_conv | η*_thermal | C⊥(0) at k | C⊥(0) at k₁ |")
    print("|---|---|---|---|---|---|---|---|")
    for p in paths:
        d = json.load(open(p))
        s, gs = d["scene"], d["groups"]
        k1 = 2 * math.pi / s["l_over_d"]
        cuts = [c["cutoff_k2"] for c in (gs[0].get("flux_split") or {}).get("convective", [])]
        if not cuts:
            print(f"| {p}: no convective split |")
            continue
        c_at = cuts[-1] if cutoff_q is None else min(cuts, key=lambda c: abs(k1 * math.sqrt(c) - cutoff_q))

        def row(g):
            f = g.get("flux_split")
            if f is None:
                return None
            c = [x for x in f["convective"] if x["cutoff_k2"] == c_at][0]
            return [g["k"], g["eta_star"]["value"], f["eta_star_kinetic"]["value"],
                    c["eta_star_convective"]["value"], c["eta_star_thermal"]["value"],
                    g["c_perp0"]["value"]]

        rows = [r for r in map(row, gs) if r]
        for a, b in zip(rows, rows[1:]):
            if a[0] <= k <= b[0]:
                t = (k - a[0]) / (b[0] - a[0])
                r = [x + (y - x) * t for x, y in zip(a, b)]
                print(f"| e = {s['e']}, φ = {s['phi']}, L = {s['l_over_d']:.2f} | {c_at} "
                      f"({k1 * math.sqrt(c_at):.2f}) | {r[1]:.3f} | {r[2]:.3f} | {r[3]:.3f} | {r[4]:.3f} "
                      f"| {r[5]:.2f} | {rows[0][5]:.2f} |")
                break
        else:
            print(f"| {p}: k = {k} outside its groups |")


def main(paths):
    print("| box | kλ | η* [95%] | η*_kin [95%] | η*_coll [95%] | share coll (late; stress) "
          "| theory η_k*, η_c*, share | kin/theory | coll/theory | Γ_ζ/(−R/2) | η* window/η* |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for p in paths:
        d = json.load(open(p))
        s = d["scene"]
        g = d["groups"][0]
        f = g.get("flux_split")
        if f is None:
            print(f"| {p}: no flux_split (no --flux-split, or C⊥ did not decay) |")
            continue
        th = g["theory"]["modified"]
        eta_k, eta = th["eta_star_kinetic"], th["eta_star"]
        r = d["cooling_rate"]["value"]
        zeta = f["rate_cpp"]["zeta"]["value"]
        zr = f"{zeta / (-0.5 * r):.3f}" if r > 1e-9 else "–"
        print(
            f"| e = {s['e']}, φ = {s['phi']}, L = {s['l_over_d']:.2f} | {g['k_lambda']:.2f} "
            f"| {ci(g['eta_star'])} | {ci(f['eta_star_kinetic'])} | {ci(f['eta_star_collisional'])} "
            f"| {ci(f['collisional_share'])} ({f['collisional_share_late']['value']:.3f}; "
            f"{f['collisional_share_stress']['value']:.3f}) "
            f"| {eta_k:.3f}, {eta - eta_k:.3f}, {1 - eta_k / eta:.3f} "
            f"| {f['eta_star_kinetic']['value'] / eta_k:.3f} "
            f"| {f['eta_star_collisional']['value'] / (eta - eta_k):.3f} | {zr} "
            f"| {f['eta_star_window']['value'] / g['eta_star']['value']:.3f} |"
        )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("files", nargs="+", metavar="FILE.json",
                        help="transport.json files measured with --flux-split")
    parser.add_argument("--convective", action="store_true",
                        help="the streaming part's convective/thermal split per cutoff (§3.6)")
    parser.add_argument("--at-k", type=float, metavar="K",
                        help="with --convective: the parts at this k across boxes")
    parser.add_argument("--cutoff-q", type=float, metavar="Q",
                        help="with --at-k: the cutoff whose (2π/L)√C is nearest Q (1/d)")
    args = parser.parse_args()
    if args.at_k is not None:
        at_k(args.files, args.at_k, args.cutoff_q)
    else:
        (convective if args.convective else main)(args.files)
