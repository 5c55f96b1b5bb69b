#!/usr/bin/env python3
"""The LAMMPS gran/hooke parameters of the dem-cpu comparison (docs/peers/lammps.md).

Reduced units d = m = T0 = 1. The contact lasts t_c = tau_mf/50 (tau_mf = 1/(sqrt(2) pi n), the
mean free time at T0) and is integrated with dt = t_c/50. gran/hooke's normal force is
k_n delta - m_eff gamma_n v_n with m_eff = m/2, so a contact that ends when the overlap returns
to zero has t_c = pi/sqrt(k_n/m_eff - gamma_n^2/4) and e = exp(-gamma_n t_c/2); solved for the
spring and the damping:
    gamma_n = -2 ln(e)/t_c,    k_n = m_eff (pi^2 + ln(e)^2)/t_c^2.
granhcs-gpu's softness is eps = t_c/t_E = t_c * omega_E with the Enskog collision frequency
omega_E = 4 sqrt(pi) n chi sqrt(T0), chi = (1 - phi/2)/(1 - phi)^3 (Carnahan-Starling).

Usage: python3 params.py [PHI ...]   (prints one line of key=value per phi; default 0.05 0.15)
"""
import math
import sys


def params(phi, e=0.4):
    n = 6.0 * phi / math.pi
    tmf = 1.0 / (math.sqrt(2.0) * math.pi * n)
    tc = tmf / 50.0
    ln_e = math.log(e)
    m_eff = 0.5
    chi = (1.0 - phi / 2.0) / (1.0 - phi) ** 3
    omega_e = 4.0 * math.sqrt(math.pi) * n * chi
    return {
        "phi": phi,
        "e": e,
        "n": n,
        "tmf": tmf,
        "tc": tc,
        "dt": tc / 50.0,
        "kn": m_eff * (math.pi ** 2 + ln_e ** 2) / tc ** 2,
        "gn": -2.0 * ln_e / tc,
        "omegaE": omega_e,
        "softness": tc * omega_e,
    }


if __name__ == "__main__":
    for phi in [float(a) for a in sys.argv[1:]] or [0.05, 0.15]:
        print(" ".join(f"{k}={v!r}" for k, v in params(phi).items()))
