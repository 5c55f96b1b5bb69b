#!/usr/bin/env python3
"""The kinetic/collisional split of η* at the lowest k of transport.json boxes measured with
`granhcs-gpu transport --flux-split` (docs/finite-k.md §3.5; VALIDATION.md candidate (f)), and
with `--convective` the streaming part's split into the resolved modes' convective stress and the
thermal remainder at every cutoff |n|² ≤ C (§3.6; candidate (g)). Formatting only: every number
is a key of the files (the theory's beside it) or a ratio or difference of two.

    python3 scripts/finite-k-flux.py FILE.json ...
    python3 scripts/finite-k-flux.py --convective FILE.json ...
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
    args = parser.parse_args()
    (convective if args.convective else main)(args.files)
