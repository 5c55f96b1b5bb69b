//! The regression growth rate of one (e, φ, L/d, mode) (issue 26 item 3): the linear mode's rate
//! from how the amplitudes at the lowest wave vectors predict themselves a lag τ later (Onsager's
//! regression), pooled over replicas, wave vectors and time origins — not from the rise of R(1)
//! or P(1), which in the cluster field is a burst from cpp 0 barely ln 20 high under a noise of
//! sd 0.5 in ln (VALIDATION.md "Growth rates you can lean on").
//!
//! **Model.** At each of shell 1's three half-space wave vectors k (each stands for its −k) the
//! longitudinal amplitudes x = (ρ(k), ε(k), i j∥(k)) of [`crate::finite_k::fields`] (w = u/√T;
//! ε is (3/2)N times the theory's θ = δT/T, docs/finite-k.md §4.1) obey linear hydrodynamics with
//! a white forcing ξ: x(t + τ) = G(τ) x(t) + ξ(t, τ), ξ uncorrelated with x(t), G(τ) = e^{Mτ} with
//! M(k) the theory's real 3×3 longitudinal matrix (real with i j∥, since ∂ρ/∂t = i|k| j∥). Then
//! ⟨x(t + τ) x(t)†⟩ = G(τ) ⟨x(t) x(t)†⟩ whatever the forcing's strength and whether or not the
//! state is stationary, and the eigenvalues of G(τ) are e^{λτ} for the eigenvalues λ of M. The
//! cluster mode is M's real eigenvalue that crosses zero at the cluster threshold (docs/finite-k.md
//! §4.1 item 3): the **largest real eigenvalue** λ_c of G(τ), s = ln λ_c / τ. The vortex mode's
//! j⊥(k) (two polarisations per k) is a scalar problem: λ⊥ = ⟨j⊥(t + τ)·j⊥(t)*⟩/⟨|j⊥(t)|²⟩. A
//! transient growth of |ρ|² through a non-normal M, or a forcing that grows, does not move the
//! eigenvalues; a stable mode gives s < 0.
//!
//! **Estimator.** The least squares of that regression: per time origin t (a sample with a sample
//! at t + τ) the sums over replicas and wave vectors C₁(t) = Σ Re x(t + τ) x(t)†, C₀(t) = Σ Re
//! x(t) x(t)† (real and imaginary parts are two samples of the real process) over the n(t)
//! (replica, wave vector) pairs of that origin, each origin's pair weighted by w(t) = n(t)/tr C₀(t)
//! (the sums over the mean |x|² of their pairs, so that every pair counts alike at every amplitude;
//! unweighted, the last origins, where the amplitudes of a growing mode are largest, would hold
//! nearly all the weight; weighted by 1/tr C₀ alone, an origin that one replica reaches would
//! count as much as one that fifty reach), summed over the origins of the window:
//! G = [Σ_t w(t) C₁(t)]·[Σ_t w(t) C₀(t)]⁻¹.
//!
//! **Window and τ (the rule, [`default_window`]).** τ = 1 cpp, the dense sampler's cadence (the
//! most pairs). Origins from [`FROM_CPP`] = 5 cpp (the sampler's first sample after cpp 0; the
//! melt's equilibrium and the first cpp of cooling are left out) to the last amplitude sample
//! ([`crate::protocol::growth_sampling::AMPLITUDES_UNTIL_CPP`]; τ = 1 pairs exist while the
//! sampler is dense) for the cluster mode: its rate changes little with the window (the early
//! origins 5–19 cpp alone agree with the whole window within the joint 95% CI at 9 of 13 scan
//! folders, VALIDATION.md "The regression estimator") and the long window is what brings the CI
//! near ±0.005 per cpp at R = 50; for the vortex mode, whose P(1) bends from the start and saturates by
//! about 20 cpp (beyond it the linear regression of a saturated flow decays), the pooled rate's
//! window ([`super::growth_pooled`]) where it has one. The estimator takes every replica of the
//! size (the regression holds for stable and unstable replicas alike, so none is selected by the
//! detector's verdict). A caller may give the window, so that a rule chosen on one set of replicas
//! is tested on another. The rates at τ = 1..=[`LAG_RATES`] cpp over the same origins are reported
//! beside (`lag_rates`): where the dynamics at k is not a 3-variable Markov process, ln λ(τ)/τ
//! changes with τ, a systematic that the CI at τ does not contain.
//!
//! **CI.** The replicas are independent (one seed each): the delete-one jackknife over replicas,
//! se = √((n − 1)/n Σ(θ₋ᵢ − θ̄)²), the whole estimate (weights included) redone without each
//! replica; the 95% half-width is Student's t at n − 1 degrees of freedom times se (n ≥ 2).

use glam::DMat3;
use serde::Serialize;

use super::brackets::Mode;
use super::growth_pooled::{PooledGrowth, RateCi};
use super::line::{GrowthAmplitudes, StoredLine};
use crate::protocol::growth_sampling::{AMPLITUDES_UNTIL_CPP, DENSE_EVERY};
use crate::theory::eigen::eigenvalues_3x3;

/// The first origin of the default window (cpp).
pub const FROM_CPP: f64 = 5.0;

/// The default lag (cpp): the dense sampler's cadence.
pub const TAU_CPP: f64 = DENSE_EVERY;

/// `lag_rates` holds the rates at τ = 1..=LAG_RATES grid steps.
pub const LAG_RATES: usize = 5;

/// The origins and the lag of a regression.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Window {
    /// First origin (cpp).
    pub from_cpp: f64,
    /// The last time a pair may reach: origins t ≤ `to_cpp` − τ.
    pub to_cpp: f64,
    /// The lag (cpp; a multiple of the dense sampler's cadence).
    pub tau: f64,
}

/// The rule of the module documentation: τ = [`TAU_CPP`]; origins from [`FROM_CPP`] to the last
/// amplitude sample (clusters) or over the pooled vortex window (vortices, where there is one).
pub fn default_window(mode: Mode, pooled: Option<&PooledGrowth>) -> Window {
    let all = Window {
        from_cpp: FROM_CPP,
        to_cpp: AMPLITUDES_UNTIL_CPP,
        tau: TAU_CPP,
    };
    match (mode, pooled) {
        (Mode::Vortex, Some(p)) => Window {
            from_cpp: p.from_cpp.max(FROM_CPP),
            to_cpp: p.to_cpp,
            ..all
        },
        _ => all,
    }
}

/// The regression rate of one point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegressionGrowth {
    /// Amplitude growth rate per cpp, ln λ / τ (negative for a decaying mode), with its
    /// jackknife CI over replicas (`None` below 2): the keys `rate`, `ci95`, `stderr`.
    #[serde(flatten)]
    pub estimate: RateCi,
    /// The window and lag used: the keys `from_cpp`, `to_cpp`, `tau`.
    #[serde(flatten)]
    pub window: Window,
    /// Replicas pooled.
    pub replicas: usize,
    /// (origin, wave vector) pairs pooled.
    pub pairs: usize,
    /// The rates at τ = 1..=[`LAG_RATES`] grid steps over the same origins (`None` where λ ≤ 0 or
    /// no pair).
    pub lag_rates: Vec<Option<f64>>,
    /// The eigenvalues of G(τ) (re, im): the cluster mode and the sound pair; one for vortices.
    pub eigenvalues: Vec<[f64; 2]>,
    /// The delete-one rates θ₋ᵢ, one per replica pooled (in the callers' order; empty where a
    /// subset had no rate): what a function of several sizes' rates (the zero crossing in L,
    /// [`super::regression_sizes`]) is jackknifed with. Not in report.json.
    #[serde(skip)]
    pub jackknife: Vec<f64>,
}

/// One origin's sums of one replica: C₁ and C₀ (the vortex's scalars in `[0][0]`), and the
/// number of wave vectors summed.
#[derive(Debug, Clone, Copy, Default)]
struct OriginSums {
    c1: [[f64; 3]; 3],
    c0: [[f64; 3]; 3],
    count: usize,
}

impl OriginSums {
    /// Add `o` (`remove`: subtract it, for a jackknife subset).
    fn add(&mut self, o: &OriginSums, remove: bool) {
        let sign = if remove { -1.0 } else { 1.0 };
        for i in 0..3 {
            for j in 0..3 {
                self.c1[i][j] += sign * o.c1[i][j];
                self.c0[i][j] += sign * o.c0[i][j];
            }
        }
        self.count = if remove {
            self.count - o.count
        } else {
            self.count + o.count
        };
    }
}

/// Off-grid tolerance of a sample's cpp, in grid steps. edmd samples at the first whole
/// collision at or past the target, so with N odd a sample's cpp lies up to 2/N past it (5.00057
/// at N = 1769): the lag between two samples is τ to within 2/N, a relative error of the rate
/// below 0.1% for N ≥ 2000/τ.
pub const OFF_GRID: f64 = 0.05;

/// The sample's grid step (cpp / [`DENSE_EVERY`], nearest) where the cpp is within
/// [`OFF_GRID`] of it.
fn step(cpp: f64) -> Option<i64> {
    let k = (cpp / DENSE_EVERY).round();
    ((cpp / DENSE_EVERY - k).abs() < OFF_GRID).then_some(k as i64)
}

/// Complex number (re, im) `w` of row `row` (wave vector `m`, component `c` of `per` per vector).
fn z(row: &[f64], m: usize, c: usize, per: usize) -> (f64, f64) {
    let i = 2 * (m * per + c);
    (row[i], row[i + 1])
}

/// The longitudinal amplitudes (ρ, ε, i j∥) of wave vector `m` at sample `s`, as (re, im) each.
fn longitudinal(a: &GrowthAmplitudes, s: usize, m: usize) -> [(f64, f64); 3] {
    let (jr, ji) = z(&a.j_long[s], m, 0, 1);
    [z(&a.rho[s], m, 0, 1), z(&a.energy[s], m, 0, 1), (-ji, jr)]
}

/// Re(u v†) for complex 3-vectors given as (re, im).
fn outer_re(u: &[(f64, f64); 3], v: &[(f64, f64); 3]) -> [[f64; 3]; 3] {
    let mut o = [[0.0; 3]; 3];
    for (i, ui) in u.iter().enumerate() {
        for (j, vj) in v.iter().enumerate() {
            o[i][j] = ui.0 * vj.0 + ui.1 * vj.1;
        }
    }
    o
}

/// Re Σ u·v* over j⊥'s three components of wave vector `m` at samples `s` (u) and `r` (v).
fn perp_dot(a: &GrowthAmplitudes, s: usize, r: usize, m: usize) -> f64 {
    (0..3)
        .map(|c| {
            let (u, v) = (z(&a.j_perp[s], m, c, 3), z(&a.j_perp[r], m, c, 3));
            u.0 * v.0 + u.1 * v.1
        })
        .sum()
}

/// One replica's sums per origin step (origins t in the window with a sample at t + τ).
fn replica_sums(a: &GrowthAmplitudes, mode: Mode, w: Window) -> Vec<(i64, OriginSums)> {
    let Some(tau) = step(w.tau).filter(|&t| t > 0) else {
        return Vec::new();
    };
    let steps: Vec<Option<i64>> = a.cpp.iter().map(|&c| step(c)).collect();
    let at = |k: i64| steps.iter().position(|&s| s == Some(k));
    let modes = a.modes.len();
    let mut out = Vec::new();
    for (s, &k) in steps.iter().enumerate() {
        let Some(k) = k else { continue };
        // The window on the grid's cpp (the sample's own lies up to 2/N past it).
        let cpp = k as f64 * DENSE_EVERY;
        if cpp < w.from_cpp - 1e-9 || cpp + w.tau > w.to_cpp + 1e-9 {
            continue;
        }
        let Some(r) = at(k + tau) else { continue };
        let mut o = OriginSums::default();
        for m in 0..modes {
            match mode {
                Mode::Cluster => {
                    let (x0, x1) = (longitudinal(a, s, m), longitudinal(a, r, m));
                    let (p1, p0) = (outer_re(&x1, &x0), outer_re(&x0, &x0));
                    for i in 0..3 {
                        for j in 0..3 {
                            o.c1[i][j] += p1[i][j];
                            o.c0[i][j] += p0[i][j];
                        }
                    }
                }
                Mode::Vortex => {
                    o.c1[0][0] += perp_dot(a, r, s, m);
                    o.c0[0][0] += perp_dot(a, s, s, m);
                }
            }
            o.count += 1;
        }
        out.push((k, o));
    }
    out
}

/// The per-origin totals of `replicas`' sums (origins ascending).
fn totals(replicas: &[Vec<(i64, OriginSums)>]) -> Vec<(i64, OriginSums)> {
    let mut t: std::collections::BTreeMap<i64, OriginSums> = Default::default();
    for r in replicas {
        for (k, o) in r {
            t.entry(*k).or_default().add(o, false);
        }
    }
    t.into_iter().collect()
}

/// G(τ) from per-origin totals (each origin divided by tr C₀) and its eigenvalues; the mode's λ.
fn propagator(mode: Mode, origins: &[(i64, OriginSums)]) -> Option<(f64, Vec<[f64; 2]>)> {
    let (mut a1, mut a0) = ([[0.0; 3]; 3], [[0.0; 3]; 3]);
    for (_, o) in origins {
        // Each origin's sums over the mean |x|² of its pairs: every pair counts alike, at every
        // amplitude (an origin that few replicas reach counts for their pairs only).
        let tr = o.c0[0][0] + o.c0[1][1] + o.c0[2][2];
        if o.count == 0 || tr.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            continue;
        }
        let w = o.count as f64 / tr;
        for i in 0..3 {
            for j in 0..3 {
                a1[i][j] += o.c1[i][j] * w;
                a0[i][j] += o.c0[i][j] * w;
            }
        }
    }
    match mode {
        Mode::Vortex => {
            let l = a1[0][0] / a0[0][0];
            l.is_finite().then(|| (l, vec![[l, 0.0]]))
        }
        Mode::Cluster => {
            // Row-major blocks as glam's column-major matrices.
            let (m1, m0) = (
                DMat3::from_cols_array_2d(&a1).transpose(),
                DMat3::from_cols_array_2d(&a0).transpose(),
            );
            if m0.determinant().abs().partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                return None;
            }
            let g = (m1 * m0.inverse()).transpose().to_cols_array_2d();
            let ev = eigenvalues_3x3(&g);
            let l = ev
                .iter()
                .filter(|z| z.im == 0.0)
                .map(|z| z.re)
                .fold(f64::NEG_INFINITY, f64::max);
            Some((l, ev.iter().map(|z| [z.re, z.im]).collect()))
        }
    }
}

/// ln λ / τ of per-origin totals (`None` where λ ≤ 0 or there is nothing).
fn rate_of(mode: Mode, origins: &[(i64, OriginSums)], tau: f64) -> Option<f64> {
    let (l, _) = propagator(mode, origins)?;
    (l > 0.0 && l.is_finite()).then(|| l.ln() / tau)
}

/// The regression rate of `mode` from `replicas`' amplitudes over `window` (module
/// documentation); `None` where no pair falls in the window or λ ≤ 0.
pub fn regression(
    replicas: &[&GrowthAmplitudes],
    mode: Mode,
    window: Window,
) -> Option<RegressionGrowth> {
    let sums: Vec<Vec<(i64, OriginSums)>> = replicas
        .iter()
        .map(|a| replica_sums(a, mode, window))
        .collect();
    let all = totals(&sums);
    let pairs: usize = all.iter().map(|(_, o)| o.count).sum();
    if pairs == 0 {
        return None;
    }
    let (_, eigenvalues) = propagator(mode, &all)?;
    let rate = rate_of(mode, &all, window.tau)?;
    let used: Vec<&Vec<(i64, OriginSums)>> = sums.iter().filter(|s| !s.is_empty()).collect();
    let n = used.len();
    let jack: Vec<f64> = used
        .iter()
        .filter_map(|own| {
            let mut less = all.clone();
            for (k, o) in own.iter() {
                if let Some(t) = less.iter_mut().find(|(kk, _)| kk == k) {
                    t.1.add(o, true);
                }
            }
            rate_of(mode, &less, window.tau)
        })
        .collect();
    let stderr = (n >= 2 && jack.len() == n).then(|| {
        let m = jack.iter().sum::<f64>() / n as f64;
        let ss: f64 = jack.iter().map(|x| (x - m) * (x - m)).sum();
        ((n as f64 - 1.0) / n as f64 * ss).sqrt()
    });
    let lag_rates = (1..=LAG_RATES)
        .map(|l| {
            let tau = l as f64 * DENSE_EVERY;
            let w = Window { tau, ..window };
            let s: Vec<_> = replicas.iter().map(|a| replica_sums(a, mode, w)).collect();
            rate_of(mode, &totals(&s), tau)
        })
        .collect();
    Some(RegressionGrowth {
        estimate: RateCi::jackknife(rate, stderr, n),
        window,
        replicas: n,
        pairs,
        lag_rates,
        eigenvalues,
        jackknife: if jack.len() == n { jack } else { Vec::new() },
    })
}

/// The regression rate of `mode` over `lines` (every replica of one size, in the caller's fixed
/// order) with the default window ([`default_window`]); lines without amplitudes are left out.
pub fn of_lines(
    lines: &[&StoredLine],
    mode: Mode,
    pooled: Option<&PooledGrowth>,
) -> Option<RegressionGrowth> {
    let amps: Vec<&GrowthAmplitudes> = lines
        .iter()
        .filter_map(|v| v.growth_amplitudes.as_ref())
        .collect();
    regression(&amps, mode, default_window(mode, pooled))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Amplitudes of one wave vector with x(t) = λ^t x(0) exactly (no noise).
    fn exact(lambda: [f64; 3], perp: f64) -> GrowthAmplitudes {
        let cpp: Vec<f64> = (0..30).map(f64::from).collect();
        let row = |v: f64| vec![v, 0.5 * v];
        GrowthAmplitudes {
            modes: vec![[1, 0, 0]],
            rho: cpp.iter().map(|&t| row(lambda[0].powf(t))).collect(),
            energy: cpp.iter().map(|&t| row(2.0 * lambda[1].powf(t))).collect(),
            // i j∥ = λ^t·(1 + 0.5i) · 3: j∥ = 3λ^t (0.5 − i).
            j_long: cpp
                .iter()
                .map(|&t| vec![1.5 * lambda[2].powf(t), -3.0 * lambda[2].powf(t)])
                .collect(),
            j_perp: cpp
                .iter()
                .map(|&t| vec![0.0, 0.0, perp.powf(t), 0.0, 0.0, perp.powf(t)])
                .collect(),
            cpp,
        }
    }

    #[test]
    fn a_diagonal_propagator_without_noise_gives_its_eigenvalues() {
        // Three independent decaying/growing components and a two-vector noiseless sample: the
        // regression is exact. x(0) of the three components is not collinear over origins only
        // if there are several replicas with different starts; one wave vector whose components
        // evolve at different rates already spans 3 dimensions over the origins.
        let a = exact([1.05, 0.9, 0.8], 1.02);
        let w = Window {
            from_cpp: 0.0,
            to_cpp: 29.0,
            tau: 1.0,
        };
        let c = regression(&[&a, &a], Mode::Cluster, w).unwrap();
        assert!((c.estimate.rate - 1.05f64.ln()).abs() < 1e-9, "{c:?}");
        let v = regression(&[&a], Mode::Vortex, w).unwrap();
        assert!((v.estimate.rate - 1.02f64.ln()).abs() < 1e-12, "{v:?}");
        assert_eq!(v.replicas, 1);
        assert_eq!(v.estimate.ci95, None);
        // τ = 2 over the same origins: the same rate for an exact exponential.
        let c2 = regression(&[&a, &a], Mode::Cluster, Window { tau: 2.0, ..w }).unwrap();
        assert!((c2.estimate.rate - 1.05f64.ln()).abs() < 1e-9, "{c2:?}");
    }

    #[test]
    fn no_pair_in_the_window_gives_no_rate() {
        let a = exact([1.05, 0.9, 0.8], 1.02);
        let w = Window {
            from_cpp: 40.0,
            to_cpp: 60.0,
            tau: 1.0,
        };
        assert_eq!(regression(&[&a], Mode::Cluster, w), None);
    }
}
