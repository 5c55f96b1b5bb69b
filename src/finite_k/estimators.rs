//! The estimators of the decay rates (docs/finite-k.md §3), each on a normalised correlation
//! r(t) = C(t)/C(0) sampled at t = ℓΔ:
//!
//! - [`exponential_rate`]: the least-squares slope of ln r(t) against t over the window
//!   `from ≤ t` and r(t) above `floor` (up to the first lag that falls to the floor): the rate Γ
//!   of r ∝ e^{−Γt}. The intercept is free, so a non-exponential start before `from` (the
//!   kinetic, free-streaming part at kλ ≈ 1) does not bias it.
//! - [`integral_rate`]: 1/∫₀^∞ r(t) dt, the trapezoid sum up to the first lag below `floor`
//!   plus the tail r(t_c)/Γ_tail of an exponential beyond it. For the transverse current this
//!   is the zero-frequency memory-function route: with C̃(k, z) = C(k, 0)/(z + k²ν(k, z)) the
//!   Laplace transform at z = 0 gives ν(k, 0) = C(k, 0)/(k² ∫₀^∞ C dt). It equals the
//!   exponential rate where the decay is a single exponential (small k) and differs where it is
//!   not: the two must agree at small k.
//! - [`longitudinal_modes`]: the matrix route for the coupled (ρ, ε, i j∥) block: G(t) =
//!   C(t)·C(0)⁻¹ = exp(M t) for linear hydrodynamics with any choice of variables, so its
//!   eigenvalues are e^{λ t} for the eigenvalues λ of the hydrodynamic matrix M(k): one real (the
//!   heat mode) and a complex pair (the sound modes, e^{(−Γ_s ± iω_s)t}). Their logarithms are
//!   fitted against t as above.

use std::f64::consts::PI;

use glam::DMat3;

use super::correlator::Block;
use crate::theory::eigen::eigenvalues_3x3;

/// Where a rate is fitted: from `from` (time units of Δ) while r(t) stays above `floor`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// The first time fitted.
    pub from: f64,
    /// The fit ends before the first lag whose r(t) is at or below this (0 < floor < 1).
    pub floor: f64,
}

/// One fitted rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateFit {
    /// Γ (per unit of t).
    pub rate: f64,
    /// The fit's own standard error of Γ (from the scatter about the line; the lags are
    /// correlated, so the CI of a result comes from independent replicas instead).
    pub stderr: f64,
    /// First and last time fitted.
    pub from: f64,
    /// Last time fitted.
    pub to: f64,
    /// Points fitted.
    pub points: usize,
}

/// Fit −slope of `y` against `t` for the (t, y) points given; `None` below 3 points.
fn fit_decay(points: &[(f64, f64)]) -> Option<RateFit> {
    let t: Vec<f64> = points.iter().map(|p| p.0).collect();
    let y: Vec<f64> = points.iter().map(|p| p.1).collect();
    let (slope, stderr) = crate::growth_fit::slope(&t, &y)?;
    Some(RateFit {
        rate: -slope,
        stderr,
        from: *t.first()?,
        to: *t.last()?,
        points: t.len(),
    })
}

/// The exponential estimator on `c` sampled every `dt` (module documentation); `None` with
/// fewer than 3 points in the window or C(0) ≤ 0.
pub fn exponential_rate(dt: f64, c: &[f64], window: Window) -> Option<RateFit> {
    let c0 = *c.first()?;
    if c0 <= 0.0 {
        return None;
    }
    let points: Vec<(f64, f64)> = c
        .iter()
        .enumerate()
        .map(|(l, &v)| (l as f64 * dt, v / c0))
        .take_while(|&(_, r)| r > window.floor)
        .filter(|&(t, _)| t >= window.from - 1e-12 * dt)
        .map(|(t, r)| (t, r.ln()))
        .collect();
    fit_decay(&points)
}

/// The integral estimator on `c` sampled every `dt`: 1/(∫₀^{t_c} r dt + r(t_c)/`tail_rate`),
/// t_c the last lag before r first falls to `floor` (module documentation). `None` where C(0)
/// ≤ 0, r never falls to the floor within the lags (the integral is not converged), or the tail
/// rate is not positive.
pub fn integral_rate(dt: f64, c: &[f64], floor: f64, tail_rate: f64) -> Option<f64> {
    let c0 = *c.first()?;
    if c0 <= 0.0 || tail_rate.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let r: Vec<f64> = c.iter().map(|v| v / c0).collect();
    let end = r.iter().position(|&x| x <= floor)?.checked_sub(1)?;
    let trapezoid: f64 = r[..=end].windows(2).map(|w| 0.5 * (w[0] + w[1]) * dt).sum();
    Some(1.0 / (trapezoid + r[end] / tail_rate))
}

/// The heat and sound modes of a longitudinal block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LongitudinalFit {
    /// The heat mode's decay rate Γ_h (the real eigenvalue of M is −Γ_h).
    pub heat: Option<RateFit>,
    /// The sound modes' damping Γ_s (their eigenvalues are −Γ_s ± iω_s).
    pub sound_damping: Option<RateFit>,
    /// The sound frequency ω_s (a fit of the phase of the complex pair against t; `rate` holds
    /// ω_s, with the sign of a decay flipped).
    pub sound_frequency: Option<RateFit>,
}

/// A row-major block as glam's column-major matrix.
fn mat(b: &Block) -> DMat3 {
    DMat3::from_cols_array_2d(b).transpose()
}

/// The eigenvalues of G(t) = C(t)·C(0)⁻¹ at each lag (`None` where C(0) is singular).
pub fn propagator_eigenvalues(blocks: &[Block]) -> Option<Vec<[crate::theory::Complex; 3]>> {
    let c0 = mat(blocks.first()?);
    if c0.determinant().abs() <= 1e-300 {
        return None;
    }
    let inv = c0.inverse();
    Some(
        blocks
            .iter()
            .map(|b| {
                let g = (mat(b) * inv).transpose().to_cols_array_2d();
                eigenvalues_3x3(&g)
            })
            .collect(),
    )
}

/// The matrix estimator of the heat and sound modes on blocks sampled every `dt` (module
/// documentation). The heat fit takes the lags where the heat eigenvalue can be named (below)
/// while it stays above `window.floor`; the sound fits run while G(t) has a complex pair whose
/// modulus stays above the floor and whose phase still rises (past half a period the pair meets
/// the real axis and the phase can no longer be followed).
pub fn longitudinal_modes(dt: f64, blocks: &[Block], window: Window) -> LongitudinalFit {
    let none = LongitudinalFit {
        heat: None,
        sound_damping: None,
        sound_frequency: None,
    };
    let Some(eigen) = propagator_eigenvalues(blocks) else {
        return none;
    };
    let (mut heat, mut modulus, mut phase) = (Vec::new(), Vec::new(), Vec::new());
    let (mut heat_open, mut sound_open) = (true, true);
    let mut last_phase = 0.0;
    for (l, z) in eigen.iter().enumerate().skip(1) {
        let t = l as f64 * dt;
        let real: Vec<f64> = z.iter().filter(|z| z.im == 0.0).map(|z| z.re).collect();
        let pair = z.iter().find(|z| z.im > 0.0);
        // The heat mode: the real eigenvalue beside a complex pair, or, where all three are
        // real (the sound pair near half a period, both members near −|z|, split by noise), the
        // only positive one. Elsewhere it cannot be named at this lag, which is skipped.
        let positive: Vec<f64> = real.iter().copied().filter(|&x| x > 0.0).collect();
        let heat_now = match (real.len(), positive.len()) {
            (1, _) => Some(real[0]),
            (3, 1) => Some(positive[0]),
            _ => None,
        };
        if let Some(h) = heat_now {
            heat_open &= h > window.floor;
            if heat_open && t >= window.from - 1e-12 * dt {
                heat.push((t, h.ln()));
            }
        }
        // The sound pair: its phase rises to π at half a period, then falls (the members have
        // crossed the real axis): its fits stop before 0.9π (near π the upper member's phase is
        // 2π − ωt, which still rises for a lag or two), or where the pair is gone.
        match (pair, real.len()) {
            (Some(p), 1) => {
                let theta = p.im.atan2(p.re);
                sound_open &= p.abs() > window.floor && theta > last_phase && theta < 0.9 * PI;
                last_phase = theta;
                if sound_open && t >= window.from - 1e-12 * dt {
                    modulus.push((t, p.abs().ln()));
                    phase.push((t, -theta));
                }
            }
            _ => sound_open &= t < window.from,
        }
    }
    LongitudinalFit {
        heat: fit_decay(&heat),
        sound_damping: fit_decay(&modulus),
        sound_frequency: fit_decay(&phase),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pure_exponential_gives_its_rate_by_both_routes() {
        let dt = 0.25;
        let c: Vec<f64> = (0..200)
            .map(|l| 3.0 * (-0.4 * l as f64 * dt).exp())
            .collect();
        let w = Window {
            from: 1.0,
            floor: 0.1,
        };
        let fit = exponential_rate(dt, &c, w).unwrap();
        assert!((fit.rate - 0.4).abs() < 1e-12, "{fit:?}");
        // The trapezoid overestimates ∫e^{−Γt} by Γ²Δ²/12 relative: 0.08% at ΓΔ = 0.1.
        let g = integral_rate(dt, &c, 0.05, fit.rate).unwrap();
        assert!((g / 0.4 - 1.0).abs() < 1e-3, "{g}");
    }

    #[test]
    fn a_known_hydrodynamic_matrix_is_recovered_from_its_propagator() {
        // C(t) = exp(Mt)·C(0) for M with a real eigenvalue −0.3 and a pair −0.2 ± 0.9i, built
        // as M = P·D·P⁻¹ in a real basis, and C(0) symmetric positive definite.
        let p = DMat3::from_cols_array_2d(&[[1.0, 0.2, 0.1], [0.3, 1.0, -0.2], [0.0, 0.4, 1.0]]);
        let c0 = DMat3::from_cols_array_2d(&[[1.0, 0.2, 0.0], [0.2, 1.5, 0.1], [0.0, 0.1, 1.0]]);
        let dt = 0.1;
        let blocks: Vec<Block> = (0..60)
            .map(|l| {
                let t = l as f64 * dt;
                // exp(Dt) in closed form: e^{−0.3t} and a damped rotation.
                let (c, s) = ((0.9 * t).cos(), (0.9 * t).sin());
                let e = (-0.2 * t).exp();
                let expd = DMat3::from_cols_array_2d(&[
                    [(-0.3 * t).exp(), 0.0, 0.0],
                    [0.0, e * c, e * s],
                    [0.0, -e * s, e * c],
                ]);
                (p * expd * p.inverse() * c0).transpose().to_cols_array_2d()
            })
            .collect();
        let fit = longitudinal_modes(
            dt,
            &blocks,
            Window {
                from: 0.5,
                floor: 0.05,
            },
        );
        let close = |f: Option<RateFit>, v: f64| (f.unwrap().rate - v).abs() < 1e-9;
        assert!(close(fit.heat, 0.3), "{fit:?}");
        assert!(close(fit.sound_damping, 0.2), "{fit:?}");
        assert!(close(fit.sound_frequency, 0.9), "{fit:?}");
    }
}
