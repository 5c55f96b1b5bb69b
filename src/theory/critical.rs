//! Closed-form critical lengths of G05 (the paper's Eqs. 7–8) in units of d:
//! L_vortex = (5π/4)√π λ_B √(η*/ζ₀*) and
//! L_cluster = (5π/4)√(5π/2) λ_B √((κ*C_p − μ*)/(ζ₀*(2g − C_p))), with λ_B/d = 1/(6√2 φ)
//! (the paper's χλ₀, λ₀ being the Enskog mean free path λ_B/χ).

use std::f64::consts::PI;

/// Boltzmann mean free path in units of d: λ_B = 1/(√2 π n d²) = 1/(6√2 φ).
pub fn lambda_b(phi: f64) -> f64 {
    1.0 / (6.0 * std::f64::consts::SQRT_2 * phi)
}

/// `prefactor · √arg`, or `None` where the mode is stable at every L (arg ≤ 0, or not finite,
/// e.g. ζ₀* = 0 at α = 1).
fn length(prefactor: f64, arg: f64) -> Option<f64> {
    (arg.is_finite() && arg > 0.0).then(|| prefactor * arg.sqrt())
}

/// L_vortex/d from η* and ζ₀* at solids fraction `phi`.
pub fn l_vortex(phi: f64, eta: f64, zeta0: f64) -> Option<f64> {
    length(1.25 * PI * PI.sqrt() * lambda_b(phi), eta / zeta0)
}

/// L_cluster/d from κ*, μ*, ζ₀*, C_p and g at solids fraction `phi`.
pub fn l_cluster(phi: f64, kappa: f64, mu: f64, zeta0: f64, cp: f64, g: f64) -> Option<f64> {
    length(
        1.25 * PI * (2.5 * PI).sqrt() * lambda_b(phi),
        (kappa * cp - mu) / (zeta0 * (2.0 * g - cp)),
    )
}
