//! The state-dependent ingredients shared by both Sonine variants: χ (Carnahan–Starling), ∂φ ln χ,
//! the HCS cumulant a₂, the reduced pressure p*, the cooling rate ζ₀*, and the factors g and C_p
//! of the linear stability analysis (docs/theory.md §2 and "Critical lengths").

/// Pair correlation at contact, Carnahan–Starling: χ = (1 − φ/2)/(1 − φ)³.
pub fn chi(phi: f64) -> f64 {
    (1.0 - 0.5 * phi) / (1.0 - phi).powi(3)
}

/// ∂φ ln χ = (5/2 − φ)/((1 − φ)(1 − φ/2)) (the logarithmic derivative, not ∂φ χ).
pub fn dlnchi_dphi(phi: f64) -> f64 {
    (2.5 - phi) / ((1.0 - phi) * (1.0 - 0.5 * phi))
}

/// Fourth cumulant of the HCS distribution in the first Sonine approximation (van Noije & Ernst):
/// a₂ = 16(1−α)(1−2α²)/(81 − 17α + 30α²(1−α)). GD99 writes c* = 2a₂.
pub fn a2(e: f64) -> f64 {
    16.0 * (1.0 - e) * (1.0 - 2.0 * e * e) / (81.0 - 17.0 * e + 30.0 * e * e * (1.0 - e))
}

/// Reduced pressure p = n T p*: p* = 1 + 2(1+α)φχ.
pub fn p_star(e: f64, phi: f64) -> f64 {
    1.0 + 2.0 * (1.0 + e) * phi * chi(phi)
}

/// Reduced zeroth-order cooling rate ζ₀* = ζ₀/ν₀ = (5/12)χ(1−α²)(1 + 3a₂/16), the same in both
/// variants (it is fixed by the HCS, not by the first-order distribution).
pub fn zeta0_star(e: f64, phi: f64) -> f64 {
    5.0 / 12.0 * chi(phi) * (1.0 - e * e) * (1.0 + 3.0 * a2(e) / 16.0)
}

/// g = 1 + φ ∂φ ln χ: how the cooling rate per particle grows with density (ζ ∝ nχ).
pub fn g_factor(phi: f64) -> f64 {
    1.0 + phi * dlnchi_dphi(phi)
}

/// C_p = 1 + φ ∂φ ln p* = 1 + 2(1+α)φχ g/p*: the isothermal compressibility factor,
/// ∂(n p*)/∂n = p* C_p.
pub fn c_p(e: f64, phi: f64) -> f64 {
    1.0 + 2.0 * (1.0 + e) * phi * chi(phi) * g_factor(phi) / p_star(e, phi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dlnchi_is_the_derivative_of_ln_chi() {
        // Central difference of ln χ; h = 1e-5 gives truncation ~h² and round-off ~1e-16/h.
        for phi in [0.01, 0.1, 0.3, 0.45] {
            let h = 1e-5;
            let fd = (chi(phi + h).ln() - chi(phi - h).ln()) / (2.0 * h);
            assert!((fd - dlnchi_dphi(phi)).abs() < 1e-8 * dlnchi_dphi(phi));
        }
    }

    #[test]
    fn c_p_is_one_plus_phi_dlnp() {
        for (e, phi) in [(0.25, 0.05), (0.9, 0.3)] {
            let h = 1e-5;
            let fd = (p_star(e, phi + h).ln() - p_star(e, phi - h).ln()) / (2.0 * h);
            assert!((1.0 + phi * fd - c_p(e, phi)).abs() < 1e-8);
        }
    }

    #[test]
    fn elastic_limits() {
        assert_eq!(a2(1.0), 0.0);
        assert_eq!(zeta0_star(1.0, 0.2), 0.0);
        // a₂ vanishes at α = 1/√2 and changes sign there.
        assert!(a2(std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-15);
    }
}
