#!/usr/bin/env python3
"""The kinetic/collisional split of η* at the lowest k of transport.json boxes measured with
`granhcs-gpu transport --flux-split` (docs/finite-k.md §3.5; VALIDATION.md candidate (f)).
Formatting only: every number is a key of the files (the theory's beside it).

    python3 scripts/finite-k-flux.py FILE.json ...
"""
import argparse
import json


def ci(x):
    if x is None:
        return "–"
    lo, hi = x["ci95"] if x.get("ci95") else (None, None)
    return f"{x['value']:.3f} [{lo:.3f}, {hi:.3f}]" if lo is not None else f"{x['value']:.3f}"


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
    main(parser.parse_args().files)
