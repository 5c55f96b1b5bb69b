//! Homogeneous cooling (Haff's law) per collision per particle: the collision frequency ω in the
//! first Sonine approximation and d ln T/d(cpp) = −ζ/ω (docs/theory.md §7).

use std::f64::consts::PI;

use super::chi::{a2, chi};

/// Collision frequency per particle at T = m = d = 1: ω = ω_E(1 − a₂/16), with the Enskog
/// Maxwellian value ω_E = 4√π n d² χ √(T/m) and n = 6φ/π.
pub fn collision_frequency(e: f64, phi: f64) -> f64 {
    let n = 6.0 * phi / PI;
    4.0 * PI.sqrt() * n * chi(phi) * (1.0 - a2(e) / 16.0)
}

/// d ln T / d(cpp) = −ζ/ω = −(1/3)(1−α²)(1 + 3a₂/16)/(1 − a₂/16): negative, φ-independent.
pub fn dlnt_dcpp(e: f64) -> f64 {
    let a = a2(e);
    -(1.0 - e * e) * (1.0 + 3.0 * a / 16.0) / (3.0 * (1.0 - a / 16.0))
}

/// The contract's `haff_rate`: −d ln T/d(cpp) = ζ/ω ≥ 0 (docs/output-contract.md).
pub fn haff_rate(e: f64) -> f64 {
    -dlnt_dcpp(e)
}
