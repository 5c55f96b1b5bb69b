//! The linear stability of the HCS with measured transport (issue 26 item 2; docs/finite-k.md
//! §5): the theory of [`super::evaluate_with`] (a measured cooling rate, [`super::measured`])
//! with the shear viscosity η* and the heat mode's combination κ*C_p − μ* replaced by values
//! measured at k = 2π/L, the inversions that turn a measured decay rate into those values, and
//! the thresholds where the critical length equals the box whose transport was measured.
//!
//! Why these two inputs: the transverse rate s⊥(k) = ζ/2 − ηk²/(mn) holds η alone, and the
//! longitudinal zero crossing, k∥² = (3/4)nζ(2g − C_p)/(C_pκ − nμ), holds κ and μ only through
//! C_pκ − nμ = (κ₀)(κ*C_p − μ*): the same combination the heat mode's rate measures at small k
//! (−λ_h = k²(D_κC_p − D_μ)/(C_p + 2p*/3) + O(ζ), docs/finite-k.md §4). κ* and μ* apart are not
//! measured this way; a measured combination scales both by one factor, which leaves the
//! crossing (hence L_cluster) exact and s(k) away from it a choice, said where it is reported.

use std::f64::consts::PI;

use super::stability::Hydro;
use super::{critical, evaluate_with, measured, Coefficients, Sonine};

/// Measured inputs of the stability problem; `None`: the theory's own.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeasuredInputs {
    /// The cooling rate per cpp, −d ln T/d(cpp) ([`measured::zeta_scale`]).
    pub cooling_rate: Option<f64>,
    /// η* at the box's k (reduced as in GD99: η/η₀).
    pub eta: Option<f64>,
    /// κ*C_p − μ* at the box's k (reduced).
    pub heat: Option<f64>,
}

/// The dilute elastic shear viscosity η₀ = (5/(16d²))√(mT/π) at m = T = d = 1.
pub fn eta0() -> f64 {
    5.0 / (16.0 * PI.sqrt())
}

/// κ*C_p − μ* of a theory point: what the heat mode measures.
pub fn heat_combination(c: &Coefficients) -> f64 {
    c.transport.kappa * c.cp - c.transport.mu
}

/// The theory at (e, φ, variant) with `inputs` in place of its own (a measured cooling rate
/// entering where `scope` says). η* replaces the theory's; a measured κ*C_p − μ* scales κ* and
/// μ* by one factor f = measured/theory (kinetic parts too, so the coefficients stay
/// consistent). The critical lengths are recomputed from them; with every input equal to the
/// theory's own the result is the plain theory exactly.
pub fn evaluate_measured_transport(
    e: f64,
    phi: f64,
    sonine: Sonine,
    inputs: MeasuredInputs,
    scope: measured::ZetaScope,
) -> Coefficients {
    let scale = inputs
        .cooling_rate
        .map_or(1.0, |r| measured::zeta_scale(e, r));
    let mut c = evaluate_with(e, phi, sonine, scale, scope);
    if let Some(eta) = inputs.eta {
        c.transport.eta = eta;
    }
    if let Some(heat) = inputs.heat {
        let f = heat / heat_combination(&c);
        let t = &mut c.transport;
        (t.kappa, t.kappa_k, t.mu, t.mu_k) = (f * t.kappa, f * t.kappa_k, f * t.mu, f * t.mu_k);
    }
    c.l_vortex = critical::l_vortex(phi, c.transport.eta, c.zeta0);
    c.l_cluster = critical::l_cluster(phi, c.transport.kappa, c.transport.mu, c.zeta0, c.cp, c.g);
    c
}

/// η* from the measured decay rate `gamma_cpp` (per cpp) of the rescaled transverse current at
/// wavenumber `k` in a state cooling at `rate_cpp` (−d ln T/d cpp), for the theory point `c`
/// (its equation of state and density; its own ζ is not used). The rescaled current decays at
/// Γ = νk² − R/2 per cpp (docs/finite-k.md §2), so ν = (Γ + R/2)/k² per cpp, and η* is the
/// reduced viscosity that gives this per-cpp rate in the theory's clock (ω of [`Hydro`]):
/// η* = (Γ + R/2)·ω·n/(k²η₀). Per cpp, so that the theory with the measured cooling rate
/// ([`measured::zeta_scale`]: ζ = R·ω) and this η* has its zero crossing exactly where the
/// measured rate has it, whatever the measured collision frequency (docs/finite-k.md §4).
pub fn eta_from_shear_decay(c: &Coefficients, k: f64, gamma_cpp: f64, rate_cpp: f64) -> f64 {
    let h = Hydro::new(c);
    (gamma_cpp + 0.5 * rate_cpp) * h.omega * h.n / (k * k * eta0())
}

/// The heat mode of the longitudinal matrix at `k`: its real eigenvalue where the other two are
/// a complex pair (propagating sound); `None` where all three are real (the modes cannot be
/// named by this rule).
pub fn heat_eigenvalue(h: &Hydro, k: f64) -> Option<f64> {
    let z = h.s_longitudinal(k);
    let real: Vec<f64> = z.iter().filter(|z| z.im == 0.0).map(|z| z.re).collect();
    (real.len() == 1).then(|| real[0])
}

/// det M(k) of the longitudinal matrix (per unit time³), in closed form: expanding along its
/// first row (0, 0, −k), det M = k²p*[ζ(g − C_p/2) − k²(C_pD_κ − D_μ)] (docs/finite-k.md §4).
/// It holds the transport only through C_pD_κ − D_μ ∝ κ*C_p − μ*: neither η, the bulk
/// viscosity nor ζ_U enter (they sit in the third column's lower entries, which the expansion
/// never reaches), and it vanishes exactly at the cluster threshold.
pub fn longitudinal_determinant(h: &Hydro, k: f64) -> f64 {
    let k2 = k * k;
    let x = (2.0 / (3.0 * h.n)) * (h.cp * h.kappa - h.n * h.mu);
    k2 * h.p_star * (h.zeta * (h.g - 0.5 * h.cp) - k2 * x)
}

/// κ*C_p − μ* from a measured det M(k) = λ₁λ₂λ₃ per cpp³ (`det_cpp`, the product of the three
/// eigenvalues of G(t) = C(t)C(0)⁻¹'s generator), at wavenumber `k`, in a state cooling at
/// `rate_cpp` with `omega` collisions per particle per unit time at T0 = 1 (measured), for the
/// theory point `c`'s equation of state (p*, g, C_p; its transport is not used). Per cpp,
/// det_cpp = (k²p*/ω²)[R(g − C_p/2) − k²X], X = (C_pD_κ − D_μ)/ω (the pressure couples at k·p*
/// per unit time, hence ω²); X is then returned in the theory's clock, times 3n/(2κ₀), so that
/// [`evaluate_measured_transport`] with the measured cooling rate puts its cluster threshold
/// where the measured determinant changes sign.
pub fn heat_from_determinant(
    c: &Coefficients,
    k: f64,
    det_cpp: f64,
    omega: f64,
    rate_cpp: f64,
) -> f64 {
    let h = Hydro::new(c);
    let k2 = k * k;
    let x_cpp = (rate_cpp * (h.g - 0.5 * h.cp) - det_cpp * omega * omega / (k2 * h.p_star)) / k2;
    let kappa0 = 15.0 * eta0() / 4.0;
    x_cpp * h.omega * 3.0 * h.n / (2.0 * kappa0)
}

/// The box size at which a critical length computed with L-dependent measured input equals L:
/// [`measured::self_consistent_length`] over `(lo, hi)` with `input(L)` interpolated linearly
/// between the measured `(L, value)` points ([`measured::interpolate`]) and `critical(value)`
/// the critical length with that input.
pub fn threshold_with_measured(
    points: &[(f64, f64)],
    critical: &dyn Fn(f64) -> Option<f64>,
    range: (f64, f64),
) -> Option<f64> {
    let input = |l: f64| measured::interpolate(points, l).unwrap_or(f64::NAN);
    measured::self_consistent_length(&input, critical, range)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_inversions_return_the_theory_inputs_from_the_theory_rates() {
        for sonine in Sonine::ALL {
            for &(e, phi, l) in &[(0.25, 0.1, 12.0), (0.3, 0.05, 20.0), (0.25, 0.15, 7.0)] {
                let c = super::super::evaluate(e, phi, sonine);
                let h = c.hydro();
                let k = 2.0 * PI / l;
                let rate = h.zeta / h.omega;
                let gamma = -h.s_transverse_per_cpp(k);
                let eta = eta_from_shear_decay(&c, k, gamma, rate);
                assert!((eta / c.transport.eta - 1.0).abs() < 1e-12, "{eta}");
                // The closed-form determinant is the product of the three eigenvalues.
                let z = h.s_longitudinal(k);
                let prod = z[0] * z[1] * z[2];
                let det = longitudinal_determinant(&h, k);
                assert!((prod.re / det - 1.0).abs() < 1e-9 && prod.im.abs() < 1e-9 * det.abs());
                let w3 = h.omega.powi(3);
                let heat = heat_from_determinant(&c, k, det / w3, h.omega, rate);
                assert!((heat / heat_combination(&c) - 1.0).abs() < 1e-12, "{heat}");
                // Neither η nor the bulk viscosity moves it.
                let other = Hydro {
                    eta: 3.0 * h.eta,
                    bulk: 5.0 * h.bulk + 1.0,
                    ..h
                };
                let d2 = longitudinal_determinant(&other, k);
                let z2 = other.s_longitudinal(k);
                let p2 = z2[0] * z2[1] * z2[2];
                assert!((p2.re / d2 - 1.0).abs() < 1e-9 && (d2 / det - 1.0).abs() < 1e-15);
            }
        }
    }
}
