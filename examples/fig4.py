"""The paper's Fig. 4 redrawn in matplotlib from a scan folder, notebook style (docs/python.md).

    granhcs-gpu scan --preset paper-fig4 --replicas 20 --out fig4     # or granhcs.scan(...)
    python examples/fig4.py fig4 fig4.png

Fig. 4 is the critical box size L/d (in particle diameters d) of vortices and of clusters at
e = 0.25 against the solids fraction φ: the scan's brackets (the largest stable and the smallest
unstable size; a marker at the logistic fit's L½ with its 95% interval where there is one) beside
kinetic theory's L_vortex/d and L_cluster/d in the standard and the modified Sonine
approximation. Without matplotlib the same numbers are printed as a table.
"""

import sys

import numpy as np

import granhcs

# %% The scan folder: one row per (e, φ, mode) with its bracket and fit, in d.
folder = sys.argv[1] if len(sys.argv) > 1 else "fig4"
figure = sys.argv[2] if len(sys.argv) > 2 else "fig4.png"
scan = granhcs.load_scan(folder, frames=False)
points = scan.points
e = 0.25 if 0.25 in set(points["e"]) else float(points["e"][0])

# %% Kinetic theory along φ at the same e, both Sonine variants.
phis = np.round(np.arange(0.02, 0.2001, 0.005), 4)
theory = {s: granhcs.theory(e, phis, sonine=s) for s in ("standard", "modified")}

# %% The table (what the figure shows).
print(f"e = {e}: critical L/d per mode (bracket, fit L½, theory standard / modified)")
for row in points:
    if row.e != e:
        continue
    fit = "" if row.fit_l_half is None else f", L½ = {row.fit_l_half:.2f}"
    print(
        f"  phi = {row.phi:<5} {row.mode:<8} ({row.lower}, {row.upper}]{fit}; "
        f"theory {row.theory_standard} / {row.theory_modified}"
    )

# %% The figure.
try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib is not installed: the table above is the figure's content")
    sys.exit(0)

fig, ax = plt.subplots(figsize=(6, 4.5))
colours = {"vortex": "tab:blue", "cluster": "tab:red"}
for mode, colour in colours.items():
    key = "l_vortex" if mode == "vortex" else "l_cluster"
    ax.plot(phis, theory["standard"][key], "--", color=colour, label=f"{mode}, standard Sonine")
    ax.plot(phis, theory["modified"][key], "-", color=colour, label=f"{mode}, modified Sonine")
    sel = (points["e"] == e) & (points["mode"] == mode)
    phi, lo, hi = points["phi"][sel], points["lower"][sel], points["upper"][sel]
    mid = np.where(np.isnan(lo), hi, (lo + hi) / 2)
    ax.errorbar(phi, mid, yerr=[mid - np.nan_to_num(lo, nan=mid), hi - mid], fmt="o", color=colour,
                capsize=4, label=f"{mode}, scan bracket")
    half = points["fit_l_half"][sel]
    ok = ~np.isnan(half)
    ax.plot(phi[ok], half[ok], "x", color=colour, ms=8)
ax.set_xlabel("solids fraction φ")
ax.set_ylabel("critical L/d")
ax.set_title(f"Fig. 4: e = {e}")
ax.set_ylim(0, None)
ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(figure, dpi=150)
print(f"wrote: {figure}")
