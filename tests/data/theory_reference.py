#!/usr/bin/env python3
"""Independent reference values for tests/all/theory.rs, written from docs/theory.md
(not from the Rust code), evaluated with mpmath at 40 significant digits.

Critical lengths are computed here through the dimensional derivation route
(k_perp^2 = rho*zeta/(2 eta), k_par^2 = (3/4) n zeta (2g - Cp)/(Cp kappa - n mu/T), L = 2 pi/k,
with m = T = d = 1) rather than through the paper's Eqs. 7-8, so that agreement also checks the
prefactors of the closed forms. Run: python3 tests/data/theory_reference.py
"""
from mpmath import mp, mpf, pi, sqrt

mp.dps = 40


def point(alpha, phi, variant):
    a, f = mpf(alpha), mpf(phi)
    chi = (1 - f / 2) / (1 - f) ** 3
    dlnchi = (mpf(5) / 2 - f) / ((1 - f) * (1 - f / 2))
    a2 = 16 * (1 - a) * (1 - 2 * a**2) / (81 - 17 * a + 30 * a**2 * (1 - a))
    pstar = 1 + 2 * (1 + a) * f * chi
    zeta = mpf(5) / 12 * chi * (1 - a**2) * (1 + 3 * a2 / 16)
    if variant == "standard":
        nu_eta = chi * (3 - a) * (1 + a) / 4 * (1 - a2 / 32)
        nu_kap = chi * (1 + a) / 3 * (1 + 33 * (1 - a) / 16 + (19 - 3 * a) * a2 / 512)
    else:
        nu_eta = chi * (3 - a) * (1 + a) / 4 * (1 + 7 * a2 / 16)
        nu_kap = chi * (1 + a) / 3 * (1 + 33 * (1 - a) / 16 + (947 - 579 * a) * a2 / 256)
    eta_k = (1 - mpf(2) / 5 * (1 + a) * (1 - 3 * a) * f * chi) / (nu_eta - zeta / 2)
    gam = 128 / (5 * pi) * f**2 * chi * (1 + a) * (1 - a2 / 16)
    eta = eta_k * (1 + mpf(4) / 5 * f * chi * (1 + a)) + mpf(3) / 5 * gam
    kap_k = mpf(2) / 3 * (1 + 2 * a2 + mpf(3) / 5 * f * chi * (1 + a) ** 2
                          * (2 * a - 1 + a2 * (1 + a))) / (nu_kap - 2 * zeta)
    kap = kap_k * (1 + mpf(6) / 5 * f * chi * (1 + a)) \
        + 256 / (25 * pi) * f**2 * chi * (1 + a) * (1 + 7 * a2 / 16)
    mu_k = 2 * ((1 + f * dlnchi) * zeta * kap_k + mpf(2) / 3 * a2
                + mpf(4) / 5 * f * chi * (1 + a) * (1 + f / 2 * dlnchi)
                * (a * (a - 1) + a2 / 6 * (16 - 3 * a + 3 * a**2))) / (2 * nu_kap - 3 * zeta)
    mu = mu_k * (1 + mpf(6) / 5 * f * chi * (1 + a))
    g = 1 + f * dlnchi
    cp = 1 + 2 * (1 + a) * f * chi * g / pstar
    # Dimensional route, m = T = d = 1.
    n = 6 * f / pi
    eta0 = 5 / (16 * sqrt(pi))
    nu0 = n / eta0
    kap0 = mpf(15) / 4 * eta0
    z_dim, eta_dim, kap_dim, mu_dim = zeta * nu0, eta * eta0, kap * kap0, mu * kap0 / n
    k_perp = sqrt(n * z_dim / (2 * eta_dim))
    k_par = sqrt(mpf(3) / 4 * n * z_dim * (2 * g - cp) / (cp * kap_dim - n * mu_dim))
    omega = 4 * sqrt(pi) * n * chi * (1 - a2 / 16)
    return dict(chi=chi, a2=a2, zeta0=zeta, eta=eta, kappa=kap, mu=mu, cp=cp, g=g,
                l_vortex=2 * pi / k_perp, l_cluster=2 * pi / k_par,
                haff_rate=z_dim / omega)


if __name__ == "__main__":
    keys = ["chi", "a2", "zeta0", "eta", "kappa", "mu", "cp", "g", "l_vortex", "l_cluster",
            "haff_rate"]
    for alpha, phi in [("0.25", "0.05"), ("0.25", "0.15"), ("0.4", "0.1"), ("0.8", "0.3")]:
        for variant in ["standard", "modified"]:
            p = point(alpha, phi, variant)
            print(f"// e = {alpha}, phi = {phi}, {variant}")
            print("[" + ", ".join(mp.nstr(p[k], 17) for k in keys) + "],")
