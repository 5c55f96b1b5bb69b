//! Reduced Navier–Stokes transport coefficients of the Enskog equation (docs/theory.md items 1–7):
//! η_k*, γ*, η*, κ_k*, κ*, μ_k*, μ*. The formulas are the same for both variants; the variant
//! enters through ν_η* and ν_κ* only.

use std::f64::consts::PI;

use super::chi::{a2, chi, dlnchi_dphi, zeta0_star};
use super::sonine::Sonine;

/// The reduced transport coefficients at one (e, φ, variant). All contain χ already.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transport {
    /// Kinetic part of the shear viscosity, η_k*.
    pub eta_k: f64,
    /// Bulk viscosity γ* (collisional only).
    pub gamma: f64,
    /// Shear viscosity η* = η/η₀.
    pub eta: f64,
    /// Kinetic part of the thermal conductivity, κ_k*.
    pub kappa_k: f64,
    /// Thermal conductivity κ* = κ/κ₀.
    pub kappa: f64,
    /// Kinetic part of the diffusive heat conductivity, μ_k*.
    pub mu_k: f64,
    /// Diffusive heat conductivity μ* = nμ/(Tκ₀) (heat flux q = −κ∇T − μ∇n).
    pub mu: f64,
}

/// The transport coefficients at restitution `e`, solids fraction `phi`, in variant `sonine`.
pub fn transport(e: f64, phi: f64, sonine: Sonine) -> Transport {
    transport_with_zeta0(e, phi, sonine, zeta0_star(e, phi))
}

/// The transport coefficients with the reduced cooling rate ζ₀* given instead of the theory's
/// (items 1, 4 and 6 contain it; [`super::measured`] passes a measured one).
pub fn transport_with_zeta0(e: f64, phi: f64, sonine: Sonine, z: f64) -> Transport {
    let x = chi(phi);
    let a = a2(e);
    let dl = dlnchi_dphi(phi);
    let nu_eta = sonine.nu_eta(e, phi);
    let nu_kappa = sonine.nu_kappa(e, phi);
    let px = phi * x;

    let eta_k = (1.0 - 0.4 * (1.0 + e) * (1.0 - 3.0 * e) * px) / (nu_eta - 0.5 * z);
    let gamma = 128.0 / (5.0 * PI) * phi * px * (1.0 + e) * (1.0 - a / 16.0);
    let eta = eta_k * (1.0 + 0.8 * px * (1.0 + e)) + 0.6 * gamma;

    let kappa_k = 2.0 / 3.0
        * (1.0 + 2.0 * a + 0.6 * px * (1.0 + e).powi(2) * (2.0 * e - 1.0 + a * (1.0 + e)))
        / (nu_kappa - 2.0 * z);
    let kappa = kappa_k * (1.0 + 1.2 * px * (1.0 + e))
        + 256.0 / (25.0 * PI) * phi * px * (1.0 + e) * (1.0 + 7.0 * a / 16.0);

    let mu_k = 2.0
        * ((1.0 + phi * dl) * z * kappa_k
            + 2.0 / 3.0 * a
            + 0.8
                * px
                * (1.0 + e)
                * (1.0 + 0.5 * phi * dl)
                * (e * (e - 1.0) + a / 6.0 * (16.0 - 3.0 * e + 3.0 * e * e)))
        / (2.0 * nu_kappa - 3.0 * z);
    let mu = mu_k * (1.0 + 1.2 * px * (1.0 + e));

    Transport {
        eta_k,
        gamma,
        eta,
        kappa_k,
        kappa,
        mu_k,
        mu,
    }
}
