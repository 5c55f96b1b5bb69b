//! The pooled growth rate of one (e, φ, L/d, mode) (issue 26 item 3): the replicas' curves of
//! ln X(1) averaged first, the one window rule's levels applied to the mean curve, and a CI from
//! the scatter of the replicas about it — in place of a mean of per-replica fits, each on a
//! window of its own.
//!
//! **Why.** Measured at e = 0.25, φ = 0.10, L/d = 16, 18, 20 (R = 50, two seeds; VALIDATION.md
//! "Growth rates you can lean on"): the per-replica fits of [`super::growth`] scatter 7–10× more
//! than their own standard errors say, and the scatter is the window rule's, not the replicas':
//! ln P(1) has no straight stretch at these sizes (the replica-mean local rate falls steadily from
//! about 0.11 per cpp over the first 5 cpp to 0.02 by 25 cpp, saturation setting in about e³·⁵
//! above the thermal level), so a replica's 30–70% window samples that concave curve wherever its
//! own floor and first stall put it, and the fitted rate follows the window's length (correlation
//! 0.8–0.9 with 1/length). The curves themselves differ little (ln P(1) spreads ±0.3 across
//! replicas at every cpp).
//!
//! **Estimator.** Each replica's dense series ([`super::line::GrowthSeries`]: every cpp while a
//! field grows, every 5 cpp before) is put on the common grid c = 0, 1, …, H cpp by linear
//! interpolation of y = ln X(1) (H: the shortest series' last cpp), and the replicas' mean curve
//! m(c) = ⟨y_i(c)⟩ is formed. The window has the window rule's levels ([`crate::growth_fit`]:
//! floor plus 30% and 70% of the rise, the rise at least ln 20) with the floor m(0) and the rise
//! the *median* of the replicas' own rises (each up to its first saturation,
//! [`crate::growth_fit::rise`]), found on m: from where m stays above the lower level for three
//! points to where it reaches the upper. (The mean curve's own first saturation is no good
//! measure of the rise: averaging smooths away the replicas' stalls, so it lies later and higher
//! and puts the window further up the concave curve — at e = 0.4, φ = 0.10, L/d = 21 a rate of
//! 0.042 against the per-replica 0.058 ± 0.004; with the median rise 0.060 ± 0.003.) A caller may
//! give the window instead, so that a window chosen on one set of replicas is tested on another.
//! The rate is half the least-squares slope of m over the window. The detector's unstable
//! replicas of the point enter (as for the per-replica rates), those whose line has a
//! `growth_series`.
//!
//! **CI.** The replicas are independent (one seed each), so the CI is the jackknife's over them
//! with the window held: the slope is linear in the curve, so the rate is the mean of the
//! replicas' own slopes θ_i over the common window, and the jackknife standard error is exactly
//! sd(θ_i)/√n ([`jackknife_control`] recomputes it by deleting one replica at a time, the slow
//! control the tests compare with). The 95% half-width is Student's t at n − 1 degrees of freedom
//! times it (n ≥ 2). It is the statistical error of the rate *at that window*: where the curve is
//! not straight, another window gives another rate, a systematic the CI does not contain
//! (VALIDATION.md gives its size: ±20–40% between the 10–50% and 40–80% windows at e = 0.25,
//! φ = 0.10).
//!
//! **Aligned variant** ([`aligned`]; issue 26 item 3, for the clusters). Each replica is shifted
//! in time so that it crosses its own level floor_i + ½Δ_i at a common time τ = 0 (floor_i =
//! y_i(0), Δ_i its own [`rise`]; t_i the first grid point at or above that level, up to its first
//! saturation; a replica with Δ_i below [`MIN_RISE`] has no level and is left out), and
//! measured from that level: z_i(τ) = y_i(t_i + τ) − (floor_i + ½Δ_i), on the τ range where
//! every replica is defined. The window is the window rule's on the aligned mean curve
//! M(τ) = ⟨z_i(τ)⟩ with the replicas' median rise Δ̃: from where M stays above −0.2Δ̃ for three
//! points to where it reaches +0.2Δ̃ (the 30% and 70% levels about the 50% crossing). The rate is
//! half M's least-squares slope over the window = the mean of the replicas' own half-slopes there
//! (a time shift per replica does not bias a slope; averaging unaligned curves whose rises start
//! at different times smears the mean curve and lowers its slope). **CI**: the jackknife over the
//! replicas with the window held, which is again exactly sd(θ_i)/√n, times Student's t at n − 1;
//! the alignment need not be redone inside a jackknife subset, since each replica's shift and
//! level are its own (they do not depend on the other replicas), so deleting a replica leaves the
//! others' aligned curves unchanged. The window is held as for [`pooled`].
//! Measured (VALIDATION.md "Growth rates you can lean on"): on a synthetic process with onsets
//! scattered by 27 cpp it recovers the known rate where the unaligned mean curve is 14–40% low
//! (tests/all/growth_rates.rs); on the scans it does not bring the clusters within the target
//! (0 of 9 rows, half-widths 13–20%), since their ln R(1) has no late onset to align (it rises
//! from cpp 0, barely ln 20, under a noise of sd 0.5), and it moves the vortex rates 2–35% up with
//! a wider CI (19 of 24 rows against the unaligned 22): [`pooled`] stays the rate of record.

use serde::Serialize;

use super::brackets::Mode;
use super::line::StoredLine;
use crate::growth_fit::{rise, slope, window_between, MIN_RISE};
use crate::stats::student_t95;

/// cpp between the points of the common grid: the dense sampler's cadence.
pub const GRID_CPP: f64 = crate::protocol::growth_sampling::DENSE_EVERY;

/// A growth rate per cpp with its 95% half-width and its jackknife standard error over the
/// replicas: what the pooled, the aligned and the regression rates share; serialized as their
/// first three keys `rate`, `ci95`, `stderr` (docs/output-contract.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RateCi {
    /// Amplitude growth rate per cpp.
    pub rate: f64,
    /// The 95% half-width, Student's t at n − 1 times `stderr` (`null` below 2 replicas).
    pub ci95: Option<f64>,
    /// The jackknife standard error over the replicas (`None` below 2 replicas).
    pub stderr: Option<f64>,
}

impl RateCi {
    /// `rate` with the standard error `stderr` of a jackknife over `n` replicas and the 95%
    /// half-width it gives (Student's t at n − 1).
    pub fn jackknife(rate: f64, stderr: Option<f64>, n: usize) -> Self {
        RateCi {
            rate,
            ci95: stderr.map(|s| student_t95(n - 1) * s),
            stderr,
        }
    }
}

/// The pooled rate of one point; serialized as a growth point's `pooled` in report.json
/// (docs/output-contract.md), its fields in the file's key order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PooledGrowth {
    /// Amplitude growth rate per cpp (half the slope of the mean curve of ln X(1) over the
    /// window) with its jackknife CI over the replicas: the keys `rate`, `ci95`, `stderr`.
    #[serde(flatten)]
    pub estimate: RateCi,
    /// cpp of the window's first grid point.
    pub from_cpp: f64,
    /// cpp of its last.
    pub to_cpp: f64,
    /// Replicas pooled.
    pub replicas: usize,
}

/// y = ln x of a series sampled at `cpp` (ascending, starting at 0), linearly interpolated at the
/// grid points 0, [`GRID_CPP`], …, `points − 1` of them; `None` where the series is shorter than
/// the grid or a value is not positive.
pub fn on_grid(cpp: &[f64], x: &[f64], points: usize) -> Option<Vec<f64>> {
    if cpp.len() != x.len() || cpp.is_empty() || x.iter().any(|v| v.is_nan() || *v <= 0.0) {
        return None;
    }
    let y: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let mut out = Vec::with_capacity(points);
    let mut j = 0;
    for g in 0..points {
        let c = g as f64 * GRID_CPP;
        while j + 1 < cpp.len() && cpp[j + 1] < c {
            j += 1;
        }
        if j + 1 >= cpp.len() {
            // Only the last sample itself may stand at c.
            (cpp[j] == c).then(|| out.push(y[j]))?;
            continue;
        }
        let (c0, c1) = (cpp[j], cpp[j + 1]);
        if c < c0 {
            return None;
        }
        let w = (c - c0) / (c1 - c0);
        out.push(y[j] + w * (y[j + 1] - y[j]));
    }
    Some(out)
}

/// The grid cpp of `points` points.
fn grid(points: usize) -> Vec<f64> {
    (0..points).map(|g| g as f64 * GRID_CPP).collect()
}

/// The replicas' mean curve (summed in the given order).
fn mean_curve(curves: &[Vec<f64>]) -> Vec<f64> {
    let n = curves.len() as f64;
    let points = curves.iter().map(Vec::len).min().unwrap_or(0);
    (0..points)
        .map(|g| curves.iter().map(|c| c[g]).sum::<f64>() / n)
        .collect()
}

/// The window on the mean curve `m` of `curves`: the window rule's levels, floor m(0) plus 30%
/// and 70% of the replicas' median own rise ([`rise`]: up to each one's first saturation), found
/// on m (`None` where that median is below [`MIN_RISE`] or m does not reach the levels).
fn mean_curve_window(curves: &[Vec<f64>], m: &[f64]) -> Option<(usize, usize)> {
    let c = grid(m.len());
    let mut rises: Vec<f64> = curves
        .iter()
        .filter_map(|y| rise(&c, &y[..m.len()]).map(|r| r.0))
        .collect();
    let median = median(&mut rises)?;
    if median < MIN_RISE {
        return None;
    }
    window_between(m, *m.first()?, median)
}

/// The pooled rate of `curves` (ln X(1) of each replica on the common grid, [`on_grid`]) over
/// `window_at` (grid indices of its first and last point), or over the window rule's window on
/// their mean curve ([`mean_curve_window`]) when it is `None`; `None` without replicas or a
/// window.
pub fn pooled(curves: &[Vec<f64>], window_at: Option<(usize, usize)>) -> Option<PooledGrowth> {
    if curves.is_empty() {
        return None;
    }
    let m = mean_curve(curves);
    let c = grid(m.len());
    let (a, b) = match window_at {
        Some(w) => w,
        None => mean_curve_window(curves, &m)?,
    };
    if b >= m.len() || b < a + 2 {
        return None;
    }
    let (estimate, n) = mean_of_replica_slopes(curves, &c, a, b)?;
    Some(PooledGrowth {
        estimate,
        from_cpp: c[a],
        to_cpp: c[b],
        replicas: n,
    })
}

/// Half of each replica's own least-squares slope of `curves` against `x` over the grid points
/// `a..=b`, and their mean: the mean curve's half-slope (a slope is linear in the data), with
/// its jackknife standard error over the replicas, t·sd/√n (the delete-one jackknife of a mean
/// is exactly that: [`delete_one_se`] does it literally) and the 95% half-width, and the number
/// of replicas. `None` where a slope cannot be fitted.
fn mean_of_replica_slopes(
    curves: &[Vec<f64>],
    x: &[f64],
    a: usize,
    b: usize,
) -> Option<(RateCi, usize)> {
    let theta: Vec<f64> = curves
        .iter()
        .map(|y| slope(&x[a..=b], &y[a..=b]).map(|(s, _)| 0.5 * s))
        .collect::<Option<_>>()?;
    let n = theta.len();
    let rate = theta.iter().sum::<f64>() / n as f64;
    let stderr = (n >= 2).then(|| {
        let var = theta.iter().map(|t| (t - rate).powi(2)).sum::<f64>() / (n - 1) as f64;
        (var / n as f64).sqrt()
    });
    Some((RateCi::jackknife(rate, stderr, n), n))
}

/// The delete-one jackknife's standard error of `fit` over `curves`, done literally: `fit` of
/// each set without one replica, √((n−1)/n Σ(θ_i − θ̄)²). `None` below 2 replicas or where a
/// fit fails.
fn delete_one_se(curves: &[Vec<f64>], fit: impl Fn(&[Vec<f64>]) -> Option<f64>) -> Option<f64> {
    let n = curves.len();
    if n < 2 {
        return None;
    }
    let deleted: Vec<f64> = (0..n)
        .map(|i| {
            let rest: Vec<Vec<f64>> = curves
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, c)| c.clone())
                .collect();
            fit(&rest)
        })
        .collect::<Option<_>>()?;
    let mean = deleted.iter().sum::<f64>() / n as f64;
    let var = deleted.iter().map(|d| (d - mean).powi(2)).sum::<f64>();
    Some(((n - 1) as f64 / n as f64 * var).sqrt())
}

/// The slow control of [`pooled`]'s rate and standard error: the mean curve's slope over
/// `window_at`, and the delete-one jackknife over the replicas done literally (n mean curves
/// without one replica each, each fitted). `None` below 2 replicas.
pub fn jackknife_control(curves: &[Vec<f64>], window_at: (usize, usize)) -> Option<(f64, f64)> {
    let (a, b) = window_at;
    let fit = |set: &[Vec<f64>]| -> Option<f64> {
        let m = mean_curve(set);
        let c = grid(m.len());
        slope(&c[a..=b], &m[a..=b]).map(|(s, _)| 0.5 * s)
    };
    let rate = fit(curves)?;
    Some((rate, delete_one_se(curves, fit)?))
}

/// The curves of `mode` of `lines` on their common grid (lines without a `growth_series` or
/// with a field that is not positive are left out), in the order given.
pub fn curves(lines: &[&StoredLine], mode: Mode) -> Vec<Vec<f64>> {
    let series: Vec<_> = lines
        .iter()
        .filter_map(|v| v.growth_series.as_ref())
        .collect();
    let Some(last) = series
        .iter()
        .filter_map(|s| s.cpp.last().copied())
        .min_by(f64::total_cmp)
    else {
        return Vec::new();
    };
    let points = (last / GRID_CPP).floor() as usize + 1;
    series
        .iter()
        .filter_map(|s| on_grid(&s.cpp, s.of(mode), points))
        .collect()
}

/// The pooled rate of `mode` over `lines` (one point's unstable replicas), the window by the
/// rule on their mean curve.
pub fn of_lines(lines: &[&StoredLine], mode: Mode) -> Option<PooledGrowth> {
    pooled(&curves(lines, mode), None)
}

/// The aligned pooled rate of one point ([`aligned`]); serialized as a growth point's
/// `pooled_aligned` in report.json (docs/output-contract.md), its fields in the file's key order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AlignedGrowth {
    /// Amplitude growth rate per cpp (half the slope of the aligned mean curve over the window)
    /// with its jackknife CI over the replicas: the keys `rate`, `ci95`, `stderr`.
    #[serde(flatten)]
    pub estimate: RateCi,
    /// The window's first point, cpp after the replicas' own half-rise crossing (negative: before).
    pub from_tau: f64,
    /// Its last.
    pub to_tau: f64,
    /// Replicas pooled (those with a rise of their own of at least [`MIN_RISE`]).
    pub replicas: usize,
    /// Standard deviation of the replicas' crossing cpp t_i: the onset scatter the alignment
    /// removed (`None` below 2 replicas).
    pub crossing_sd: Option<f64>,
}

/// The median of `v` (sorted in place; `None` when empty).
fn median(v: &mut [f64]) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    (n > 0).then(|| {
        if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        }
    })
}

/// The replicas' curves aligned at their own half-rise crossings (module documentation).
struct Alignment {
    /// τ of the first point.
    tau0: f64,
    /// The aligned curves z_i on the common τ range.
    z: Vec<Vec<f64>>,
    /// Their crossing cpp t_i.
    t: Vec<f64>,
    /// Their median rise.
    rise_median: f64,
}

/// The [`Alignment`] of `curves`; `None` without a replica that rises [`MIN_RISE`].
fn align(curves: &[Vec<f64>]) -> Option<Alignment> {
    let mut kept = Vec::new();
    for y in curves {
        let c = grid(y.len());
        let Some((d, last)) = rise(&c, y) else {
            continue;
        };
        if d < MIN_RISE {
            continue;
        }
        let level = y[0] + 0.5 * d;
        let t = (0..=last).find(|&i| y[i] >= level)?;
        kept.push((y, level, t, d));
    }
    let before = kept.iter().map(|k| k.2).min()?;
    let after = kept.iter().map(|k| k.0.len() - 1 - k.2).min()?;
    let z = kept
        .iter()
        .map(|(y, level, t, _)| (t - before..=t + after).map(|i| y[i] - level).collect())
        .collect();
    let t = kept.iter().map(|k| k.2 as f64 * GRID_CPP).collect();
    let mut rises: Vec<f64> = kept.iter().map(|k| k.3).collect();
    Some(Alignment {
        tau0: -(before as f64) * GRID_CPP,
        z,
        t,
        rise_median: median(&mut rises)?,
    })
}

/// The aligned pooled rate of `curves` (ln X(1) of each replica on the common grid, [`on_grid`]):
/// the module documentation's aligned variant; `None` without a replica that rises [`MIN_RISE`]
/// or a window on the aligned mean curve.
pub fn aligned(curves: &[Vec<f64>]) -> Option<AlignedGrowth> {
    let Alignment {
        tau0,
        z,
        t,
        rise_median,
    } = align(curves)?;
    let m = mean_curve(&z);
    // Levels −0.2Δ̃ and +0.2Δ̃: the window rule's 30% and 70% with the floor at −0.5Δ̃.
    let (a, b) = window_between(&m, -0.5 * rise_median, rise_median)?;
    if b < a + 2 {
        return None;
    }
    let tau: Vec<f64> = (0..m.len()).map(|g| tau0 + g as f64 * GRID_CPP).collect();
    let (estimate, n) = mean_of_replica_slopes(&z, &tau, a, b)?;
    let sd = |v: &[f64]| {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
    };
    Some(AlignedGrowth {
        estimate,
        from_tau: tau[a],
        to_tau: tau[b],
        replicas: n,
        crossing_sd: (n >= 2).then(|| sd(&t)),
    })
}

/// The slow control of [`aligned`]'s standard error: the delete-one jackknife done literally,
/// each subset aligned and averaged afresh, fitted over the full set's window (τ, held).
/// `None` below 2 aligned replicas.
pub fn aligned_jackknife_control(curves: &[Vec<f64>]) -> Option<f64> {
    let full = aligned(curves)?;
    let fit = |set: &[Vec<f64>]| -> Option<f64> {
        let Alignment { tau0, z, .. } = align(set)?;
        let m = mean_curve(&z);
        let (x, y): (Vec<f64>, Vec<f64>) = m
            .iter()
            .enumerate()
            .map(|(g, &v)| (tau0 + g as f64 * GRID_CPP, v))
            .filter(|(t, _)| *t >= full.from_tau - 1e-9 && *t <= full.to_tau + 1e-9)
            .unzip();
        slope(&x, &y).map(|(s, _)| 0.5 * s)
    };
    delete_one_se(curves, fit)
}

/// The aligned pooled rate of `mode` over `lines` (one point's unstable replicas).
pub fn aligned_of_lines(lines: &[&StoredLine], mode: Mode) -> Option<AlignedGrowth> {
    aligned(&curves(lines, mode))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_replicas_give_the_per_replica_rule_s_window_and_rate() {
        // ln X rising at 0.1 per cpp (rate 0.05) from 0 to 6 at cpp 60, then flat: the window
        // of the median rise on the mean curve is the per-replica rule's window on each.
        let cpp: Vec<f64> = (0..=100).map(f64::from).collect();
        let x: Vec<f64> = cpp.iter().map(|&c| (0.1 * c.min(60.0)).exp()).collect();
        let one = crate::growth_fit::fit(&cpp, &x).unwrap();
        let curves = vec![on_grid(&cpp, &x, 101).unwrap(); 3];
        let p = pooled(&curves, None).unwrap();
        assert_eq!((p.from_cpp, p.to_cpp), (one.from_cpp, one.to_cpp));
        assert!(
            (p.estimate.rate - one.rate).abs() < 1e-12 && (p.estimate.rate - 0.05).abs() < 1e-12
        );
        // Identical replicas: no scatter.
        assert!(p.estimate.stderr.unwrap() < 1e-12);
    }

    #[test]
    fn a_series_is_interpolated_in_ln_onto_the_grid() {
        let cpp = [0.0, 5.0, 6.0];
        let x = [1.0, 32.0_f64.exp(), 33.0_f64.exp()];
        let y = on_grid(&cpp, &x, 7).unwrap();
        // ln x: 0 at 0, 32 at 5 (6.4 per cpp between), 33 at 6.
        for (g, want) in [0.0, 6.4, 12.8, 19.2, 25.6, 32.0, 33.0].iter().enumerate() {
            assert!((y[g] - want).abs() < 1e-12, "{g}: {} against {want}", y[g]);
        }
        // A grid longer than the series is refused.
        assert_eq!(on_grid(&cpp, &x, 8), None);
    }
}
