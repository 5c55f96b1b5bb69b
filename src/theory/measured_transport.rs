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

/// η* from a measured growth rate `s` (per unit time at T = m = d = 1; negative for a decay)
/// of the rescaled transverse current at wavenumber `k`, in the theory point `c`'s cooling:
/// s = ζ/2 − ηk²/(mn) ⇒ η* = (ζ/2 − s)·n/(k²η₀).
pub fn eta_from_shear_rate(c: &Coefficients, k: f64, s: f64) -> f64 {
    let h = Hydro::new(c);
    (0.5 * h.zeta - s) * h.n / (k * k * eta0())
}

/// The heat mode of the longitudinal matrix at `k`: its real eigenvalue where the other two are
/// a complex pair (propagating sound); `None` where all three are real (the modes cannot be
/// named by this rule).
pub fn heat_eigenvalue(h: &Hydro, k: f64) -> Option<f64> {
    let z = h.s_longitudinal(k);
    let real: Vec<f64> = z.iter().filter(|z| z.im == 0.0).map(|z| z.re).collect();
    (real.len() == 1).then(|| real[0])
}

/// κ*C_p − μ* from a measured heat-mode eigenvalue `s` (per unit time at T = 1; negative for a
/// decay) at `k`: the factor f on κ and μ of the theory point `c` for which the matrix's heat
/// eigenvalue is `s`, by bisection on ln f over [1/20, 20] (the eigenvalue falls as f grows),
/// times the theory's combination. `None` where no f in that range gives `s`, or the heat mode
/// is not defined at some f.
pub fn heat_from_rate(c: &Coefficients, k: f64, s: f64) -> Option<f64> {
    let h = Hydro::new(c);
    let at = |f: f64| {
        heat_eigenvalue(
            &Hydro {
                kappa: f * h.kappa,
                mu: f * h.mu,
                ..h
            },
            k,
        )
        .map(|v| v - s)
    };
    let (mut lo, mut hi) = ((0.05f64).ln(), 20f64.ln());
    let (flo, fhi) = (at(lo.exp())?, at(hi.exp())?);
    if flo < 0.0 || fhi > 0.0 {
        return None;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if at(mid.exp())? > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some((0.5 * (lo + hi)).exp() * heat_combination(c))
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
        let c = super::super::evaluate(0.25, 0.1, Sonine::Modified);
        let h = c.hydro();
        let k = 2.0 * PI / 12.0;
        let eta = eta_from_shear_rate(&c, k, h.s_transverse(k));
        assert!((eta / c.transport.eta - 1.0).abs() < 1e-12, "{eta}");
        let s = heat_eigenvalue(&h, k).unwrap();
        let heat = heat_from_rate(&c, k, s).unwrap();
        assert!((heat / heat_combination(&c) - 1.0).abs() < 1e-9, "{heat}");
    }
}
