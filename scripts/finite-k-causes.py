#!/usr/bin/env python3
"""The candidates of issue 26 item 5 (VALIDATION.md, "Why the cooling state's viscosity exceeds
Enskog's"): one markdown row per transport.json of `granhcs-gpu transport`.

Formatting and ratios only: every measured number is the program's (transport.json: η* and its
jackknife interval, the halves of the origin splits, g(d⁺), ω, R, C⊥(0), C∥(0)); the theory's
values are the program's too (`granhcs-gpu theory --format json`: haff_rate; transport.json's
theory.modified.eta_star, omega_theory, contact_value_carnahan_starling). The ratios are:

  η*/η*_mod         the measured η* at k₁ over the modified theory's
  R/R_Haff          the measured cooling rate per cpp over the theory's (haff_rate)
  ω/ω_th            the measured collision frequency (cpp per unit of τ = ∫√(T/T0)dt) over the
                    theory's 4√π n χ (1 − a₂/16) (files with omega_theory only)
  g/χ               the measured contact value over Carnahan–Starling's
  η* (R_Haff)       η* had the theory's cooling rate been used in ν = (Γ⊥ + R/2)/k²:
                    η*·(Γ⊥ + R_Haff/2)/(Γ⊥ + R/2)
  E_coll            the energy the measured shells' collective modes hold above equipartition,
                    Σ_g modes_g·[2(C⊥ − 1) + (C∥ − 1)]/(3N/2), a share of the total 3NT/2
                    (files with c_long0 only)
  own / others      η* at k₁ over the origins at or below (small) and above (large) the running
                    mean of the mode's own, or the other shells', shear energy (docs/finite-k.md
                    §3.4; files with split only)

    python3 scripts/finite-k-causes.py [--bin BIN] [--shells | --at-k K] FILE.json [FILE.json ...]

--shells prints instead one row per file and |n|²: k, kλ, C⊥(0), Γ⊥, η* [95%] (for comparing
one k across boxes). --at-k K prints per file η* at the wavenumber K, linear in k between the two
shells of the box around it, with its interval likewise ("–" where K is outside the box's shells:
no extrapolation), beside the box's C⊥(k₁, 0) and N: the same k in boxes of different size and
excitation.
"""
import json
import subprocess
import sys


def fmt(x, nd=3):
    return "–" if x is None else f"{x:.{nd}f}"


def val(o):
    return None if o is None else o.get("value")


def ci(o, nd=3):
    if o is None or o.get("value") is None:
        return "–"
    c = o.get("ci95")
    if not c:
        return fmt(o["value"], nd)
    return f"{o['value']:.{nd}f} [{c[0]:.{nd}f}, {c[1]:.{nd}f}]"


def haff_rate(binary, e):
    if e >= 1.0:
        return 0.0
    out = subprocess.run(
        [binary, "theory", "--e", str(e), "--phi", "0.1", "--sonine", "modified", "--format", "json"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return json.loads(out)[0]["haff_rate"]


def name(f):
    return f.rsplit("/", 1)[-1].removesuffix(".json")


def shells(files):
    print("| box | N | \\|n\\|² | k | kλ | C⊥(0) | Γ⊥ per cpp [95%] | η* [95%] | η*/η*_mod |")
    print("|---|---|---|---|---|---|---|---|---|")
    for f in files:
        v = json.load(open(f))
        for g in v["groups"]:
            eta, th = val(g.get("eta_star")), g["theory"]["modified"]["eta_star"]
            print(
                f"| {name(f)} | {v['scene']['n']} | {g['k2']} | {g['k']:.4f} | {g['k_lambda']:.2f} "
                f"| {fmt(val(g['c_perp0']), 2)} | {ci(g['shear_rate_cpp'], 4)} | {ci(g.get('eta_star'))} "
                f"| {fmt(None if eta is None else eta / th)} |"
            )


def at_k(files, k):
    print(f"| box | N | C⊥(k₁, 0) | η* at k = {k} [95%] |")
    print("|---|---|---|---|")
    for f in files:
        v = json.load(open(f))
        gs = [g for g in v["groups"] if g.get("eta_star")]
        cell = "–"
        for a, b in zip(gs, gs[1:]):
            if a["k"] <= k <= b["k"]:
                w = (k - a["k"]) / (b["k"] - a["k"])
                mix = lambda x, y: (1 - w) * x + w * y
                ea, eb = a["eta_star"], b["eta_star"]
                cell = (f"{mix(ea['value'], eb['value']):.3f} [{mix(ea['ci95'][0], eb['ci95'][0]):.3f}, "
                        f"{mix(ea['ci95'][1], eb['ci95'][1]):.3f}]")
        print(f"| {name(f)} | {v['scene']['n']} | {val(v['groups'][0]['c_perp0']):.1f} | {cell} |")


def rows(files, binary):
    print(
        "| box | N | kλ | C⊥(0) | η* [95%] | η*/η*_mod | R/R_Haff | ω/ω_th | g/χ | η* (R_Haff) "
        "| E_coll | own small, large | others small, large |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    haff = {}
    for f in files:
        v = json.load(open(f))
        s, g = v["scene"], v["groups"][0]
        e = s["e"]
        if e not in haff:
            haff[e] = haff_rate(binary, e)
        r, rh = val(v["cooling_rate"]), haff[e]
        eta, gam = val(g.get("eta_star")), val(g.get("shear_rate_cpp"))
        th = g["theory"]["modified"]["eta_star"]
        # ω/ω_th and g/χ where the file has them (transport.json of issue 26 item 5 on).
        w_th, contact = v.get("omega_theory"), val(v.get("contact_value"))
        chi = v.get("contact_value_carnahan_starling")
        alt = None
        if eta is not None and gam is not None and e < 1.0:
            alt = eta * (gam + rh / 2) / (gam + r / 2)
        coll = None
        if all(x.get("c_long0") for x in v["groups"]):
            coll = sum(
                x["modes"] * (2 * (val(x["c_perp0"]) - 1) + (val(x["c_long0"]) - 1)) for x in v["groups"]
            ) / (1.5 * s["n"])

        def split(which):
            sp = (g.get("split") or {}).get(which)
            if not sp:
                return "–"
            return f"{fmt(val(sp['small']['eta_star']))}, {fmt(val(sp['large']['eta_star']))}"

        cells = [
            name(f),
            str(s["n"]),
            f"{g['k_lambda']:.2f}",
            fmt(val(g["c_perp0"]), 1),
            ci(g.get("eta_star")),
            fmt(None if eta is None else eta / th),
            fmt(r / rh if rh else None),
            fmt(None if w_th is None else val(v["omega"]) / w_th),
            fmt(None if contact is None or chi is None else contact / chi),
            fmt(alt),
            fmt(coll),
            split("own"),
            split("others"),
        ]
        print("| " + " | ".join(cells) + " |")


def main():
    args = sys.argv[1:]
    if not args or args[0] in ("-h", "--help"):
        print(__doc__.strip().replace("    python3", "usage: python3", 1))
        sys.exit(0 if args else 2)
    binary = "target/release/granhcs-gpu"
    if args[0] == "--bin":
        binary, args = args[1], args[2:]
    if args and args[0] == "--shells":
        shells(args[1:])
    elif args and args[0] == "--at-k":
        at_k(args[2:], float(args[1]))
    else:
        rows(args, binary)


if __name__ == "__main__":
    main()
