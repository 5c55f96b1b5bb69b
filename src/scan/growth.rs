//! Measured growth rates of the unstable modes (issue 7, item 7): in an unstable replica, the
//! exponential growth of P(1) (vortex) or R(1) (cluster) against cpp, fitted over the window
//! where it is exponential, beside the theory's s(k = 2π/L) per cpp of both Sonine variants.
//!
//! **Convention.** A squared amplitude grows at twice the amplitude's rate (docs/theory.md, "Growth
//! rates"), so the stored `rate` is half the fitted slope of ln X(1) against cpp: directly the
//! s(k)/ω of [`crate::theory::Hydro`] (amplitude growth per collision per particle).
//!
//! **Window rule** (one rule for both fields, on y = ln X(1) at the samples):
//! - the floor is the first sample (cpp 0, the melted equilibrium state): the thermal level
//!   before anything has grown (a median of the first samples is biased upwards where the growth
//!   is fast enough to show within them, as at L = 18, e = 0.25, φ = 0.1);
//! - the first saturation is where the running maximum of y, once [`MIN_RISE`] above the floor,
//!   has not grown for [`STALL`] = 3 samples and at least [`STALL_CPP`] = 5 cpp; only the
//!   samples up to that maximum are used (after the fast exponential rise an unstable box often drifts up slowly for hundreds of cpp: at
//!   e = 0.25, φ = 0.05, L = 35, ln P(1) rises 3.8 in 40 cpp, then 2.4 more over 360 cpp, and a
//!   window cut from the whole rise lands on that drift, at a tenth of the rate); a rise that
//!   turns into a drift without such a pause is fitted over its whole rise, drift included;
//! - the rise Δ = max y − floor up to there must be at least [`MIN_RISE`] (ln 20: a twentyfold
//!   growth), else there is no exponential stretch to fit and the rate is `null`;
//! - the window starts at the first sample from which y stays above floor + 0.3Δ for three
//!   consecutive samples (a sustained rise out of the noise, as the detector's three samples) and
//!   ends at the first later sample with y ≥ floor + 0.7Δ (before saturation bends the curve);
//! - the rate is the least-squares slope over the window (at least three samples), halved, with
//!   its standard error.
//!
//! Sampling: the scan's default of a sample every 10 cpp (the paper's) leaves only one or two
//! samples in the window where growth is fast (issue 17: fitted rates 2.5–4× too low). Scans
//! therefore fit the dense samples of [`crate::protocol::growth_sampling`] (every cpp while a
//! field grows, `growth.dense = true` in the replica line); the regular columns remain the
//! fallback (dem-gpu batches, older lines).
//!
//! The 30–70% cut keeps out both the noisy floor and the nonlinear top: on a logistic curve
//! X = F(1 + G/(1 + G/S)), G = exp(2sc), S = 10⁴, the local slope inside the window is within 6%
//! of 2s at both ends (the test derives its tolerance from this).

use serde::Serialize;
use serde_json::Value;

use super::brackets::Mode;
use super::cooling::size_rates;
use super::growth_pooled::{self, AlignedGrowth, PooledGrowth};
use super::growth_regression::{self, RegressionGrowth};
use super::line::{LineFit, LineGrowth, StoredLine};
use crate::growth_fit::fit;
use crate::protocol::RunRecord;
use crate::stats::student_t95;
use crate::theory::measured::{evaluate_measured, interpolate, ZetaScope};
use crate::theory::{evaluate, Coefficients, Hydro, Sonine};

/// The column `name` of a record's rows with their cpp (`None` when it was not sampled).
fn column(record: &RunRecord, name: &str) -> Option<(Vec<f64>, Vec<f64>)> {
    let k = record.columns.iter().position(|c| c == name)?;
    let (c, v) = record
        .rows
        .iter()
        .filter_map(|r| r.extra.get(k).map(|&x| (r.cpp, x)))
        .unzip();
    Some((c, v))
}

/// The replica line's `growth`: per mode the fit or `None`, fitted only where the detector found
/// the mode unstable (P(1) for vortices, R(1) for clusters), and `dense`: the fits of the dense
/// sampler ([`crate::protocol::growth_sampling`], its `growth_dense` observer value) when it ran,
/// else the regular samples' columns (`dense: false`).
pub fn record_growth(
    record: &RunRecord,
    dense: Option<&Value>,
    vortex: bool,
    cluster: bool,
) -> LineGrowth {
    let one = |unstable: bool, mode: Mode, col: &str| -> Option<LineFit> {
        if !unstable {
            return None;
        }
        match dense {
            // An observer's value: the open key set of the protocol, read at its boundary.
            Some(d) => serde_json::from_value(d[mode.name()].clone()).ok(),
            None => column(record, col)
                .and_then(|(c, v)| fit(&c, &v))
                .map(|f| LineFit {
                    rate: Some(f.rate),
                    stderr: Some(f.stderr),
                    from_cpp: Some(f.from_cpp),
                    to_cpp: Some(f.to_cpp),
                    samples: f.samples,
                }),
        }
    };
    LineGrowth {
        vortex: one(vortex, Mode::Vortex, "P1"),
        cluster: one(cluster, Mode::Cluster, "R1"),
        dense: dense.is_some(),
    }
}

/// The theory's amplitude growth rate per cpp of `mode` at k = 2π/L (L in d): s⊥(k)/ω for
/// vortices, the largest real longitudinal eigenvalue over ω for clusters (ζ_U = 0, see
/// [`crate::theory::stability::ZETA_U`]).
pub fn theory_rate(e: f64, phi: f64, l_over_d: f64, mode: Mode, sonine: Sonine) -> f64 {
    rate_of(&evaluate(e, phi, sonine), l_over_d, mode)
}

/// [`theory_rate`] with the measured cooling rate `cooling` (−d ln T/d cpp of the stable
/// replicas, [`super::cooling`]) in place of Haff's ([`evaluate_measured`], the default scope).
pub fn theory_rate_measured_zeta(
    e: f64,
    phi: f64,
    l_over_d: f64,
    mode: Mode,
    sonine: Sonine,
    cooling: f64,
) -> f64 {
    let c = evaluate_measured(e, phi, sonine, cooling, ZetaScope::default());
    rate_of(&c, l_over_d, mode)
}

/// The growth rate of `mode` per cpp at k = 2π/L of the theory `c` (any inputs: plain,
/// measured ζ, measured transport).
pub fn rate_of(c: &Coefficients, l_over_d: f64, mode: Mode) -> f64 {
    let h: Hydro = c.hydro();
    let k = 2.0 * std::f64::consts::PI / l_over_d;
    match mode {
        Mode::Vortex => h.s_transverse_per_cpp(k),
        Mode::Cluster => h.s_longitudinal_per_cpp(k)[0].re,
    }
}

/// The growth rates of one (e, φ, L/d, mode) over its replicas.
#[derive(Debug, Clone, PartialEq)]
pub struct GrowthPoint {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// Grid L/d.
    pub l_over_d: f64,
    /// Mean actual box side of the replicas (what k = 2π/L uses).
    pub l_actual: f64,
    /// The mode.
    pub mode: Mode,
    /// Replicas found unstable in this mode.
    pub unstable: usize,
    /// Their fitted rates.
    pub rates: Vec<f64>,
    /// Theory (standard, modified) at k = 2π/l_actual.
    pub theory: (f64, f64),
    /// The pooled rate and its CI ([`growth_pooled`]; `None` without series or a window).
    pub pooled: Option<PooledGrowth>,
    /// The pooled rate of the replicas aligned at their half-rise crossings, and its CI
    /// ([`growth_pooled::aligned`]; `None` without series or a window).
    pub pooled_aligned: Option<AlignedGrowth>,
    /// The regression rate of every replica of the size (stable ones included) and its CI
    /// ([`growth_regression`]; `None` without amplitudes).
    pub regression: Option<RegressionGrowth>,
    /// Theory (standard, modified) with the stable replicas' measured cooling rate at this size
    /// (interpolated between the measured sizes, constant beyond: [`super::cooling`]); `None`
    /// where the point has no stable replica at any size.
    pub theory_measured_zeta: Option<(f64, f64)>,
}

impl GrowthPoint {
    /// Mean of the fitted rates.
    pub fn mean(&self) -> Option<f64> {
        (!self.rates.is_empty()).then(|| self.rates.iter().sum::<f64>() / self.rates.len() as f64)
    }

    /// Sample standard deviation (`None` below 2 fits).
    pub fn std(&self) -> Option<f64> {
        let m = self.mean()?;
        let n = self.rates.len();
        (n >= 2).then(|| {
            (self.rates.iter().map(|r| (r - m) * (r - m)).sum::<f64>() / (n - 1) as f64).sqrt()
        })
    }
}

/// The distinct (e, φ, L/d) of a scan's lines, in ascending order.
pub fn size_keys(lines: &[StoredLine]) -> Vec<(f64, f64, f64)> {
    let mut keys: Vec<(f64, f64, f64)> = lines.iter().map(|v| (v.e, v.phi, v.l_over_d)).collect();
    keys.sort_by(|a, b| {
        a.0.total_cmp(&b.0)
            .then(a.1.total_cmp(&b.1))
            .then(a.2.total_cmp(&b.2))
    });
    keys.dedup();
    keys
}

/// The growth points of a scan's lines: every (e, φ, L/d) with at least one unstable replica,
/// per mode, in ascending order.
pub fn points(lines: &[StoredLine]) -> Vec<GrowthPoint> {
    let keys = size_keys(lines);
    let mut out = Vec::new();
    for mode in Mode::BOTH {
        for &(e, phi, l) in &keys {
            let here: Vec<&StoredLine> = lines
                .iter()
                .filter(|v| v.at(e, phi) && v.l_over_d == l && v.unstable(mode) == Some(true))
                .collect();
            if here.is_empty() {
                continue;
            }
            // Summed in a fixed order (by value), whatever order the lines came in, so that
            // the mean, std and sem are the same bits for the same set of lines.
            let mut rates: Vec<f64> = here.iter().filter_map(|v| v.growth_rate(mode)).collect();
            rates.sort_by(f64::total_cmp);
            let l_actual = mean_box_side(&here, l);
            // The replicas in a fixed order (by seed, then replica), whatever order the lines
            // came in, so that the pooled sums are the same bits after a merge.
            let mut pooled_lines = here.clone();
            pooled_lines.sort_by_key(|v| (v.seed, v.replica));
            // The regression takes every replica of the size, in the same fixed order.
            let size_lines = size_lines(lines, e, phi, l);
            let pooled = growth_pooled::of_lines(&pooled_lines, mode);
            out.push(GrowthPoint {
                e,
                phi,
                l_over_d: l,
                l_actual,
                mode,
                unstable: here.len(),
                rates,
                theory: (
                    theory_rate(e, phi, l_actual, mode, Sonine::Standard),
                    theory_rate(e, phi, l_actual, mode, Sonine::Modified),
                ),
                regression: growth_regression::of_lines(&size_lines, mode, pooled.as_ref()),
                pooled,
                pooled_aligned: growth_pooled::aligned_of_lines(&pooled_lines, mode),
                theory_measured_zeta: theory_measured_zeta_at(lines, (e, phi, l), l_actual, mode),
            });
        }
    }
    out
}

/// The mean actual box side of a size's lines (`l`, the asked one, where a line does not say),
/// summed in a fixed order (by value), so that it is the same bits for the same set of lines.
pub fn mean_box_side(here: &[&StoredLine], l: f64) -> f64 {
    let mut ls: Vec<f64> = here
        .iter()
        .map(|v| v.l_over_d_actual.unwrap_or(l))
        .collect();
    ls.sort_by(f64::total_cmp);
    ls.iter().sum::<f64>() / ls.len() as f64
}

/// Every replica line of the size (e, φ, L/d), in the fixed order (seed, replica) that makes a
/// pooled sum the same bits after a merge.
pub fn size_lines(lines: &[StoredLine], e: f64, phi: f64, l: f64) -> Vec<&StoredLine> {
    let mut here: Vec<&StoredLine> = lines
        .iter()
        .filter(|v| v.at(e, phi) && v.l_over_d == l)
        .collect();
    here.sort_by_key(|v| (v.seed, v.replica));
    here
}

/// The theory's rate of `mode` (standard, modified) at the box `l_actual` with the stable
/// replicas' measured cooling rate at the grid size `l` of point (e, φ) (interpolated between
/// the measured sizes, constant beyond: [`super::cooling`]); `None` where the point has no stable
/// replica at any size.
pub fn theory_measured_zeta_at(
    lines: &[StoredLine],
    (e, phi, l): (f64, f64, f64),
    l_actual: f64,
    mode: Mode,
) -> Option<(f64, f64)> {
    let cooling: Vec<(f64, f64)> = size_rates(lines, e, phi)
        .iter()
        .map(|r| (r.l_over_d, r.mean))
        .collect();
    let zeta = |sonine| {
        interpolate(&cooling, l)
            .map(|c| theory_rate_measured_zeta(e, phi, l_actual, mode, sonine, c))
    };
    zeta(Sonine::Standard).zip(zeta(Sonine::Modified))
}

/// An L/d where fitted growth rates cross zero, with the ends of its 95% interval (`None`: that
/// end unbounded): what this module's crossing of the per-replica rates and the regression rates'
/// crossing ([`super::regression_sizes::RegressionCrossing`]) share, serialized as their keys
/// `l_zero`, `l_zero_lower95`, `l_zero_upper95`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LZero {
    /// L/d where the fitted rate is zero.
    pub l_zero: f64,
    /// Lower end of its 95% interval.
    #[serde(rename = "l_zero_lower95")]
    pub lower95: Option<f64>,
    /// Upper end.
    #[serde(rename = "l_zero_upper95")]
    pub upper95: Option<f64>,
}

/// The zero crossing of the measured growth rates of one (e, φ, mode) in L: a fourth threshold
/// estimate (issue 17, item 4). Both theories give a rate linear in x = 1/L² near the
/// threshold (s⊥ = ζ/2 − (η/n)(2π)²x exactly; the longitudinal branch to first order), so the
/// fitted rates of the unstable replicas, one point each at their box's x, are fitted by least
/// squares s = a + b·x, and the crossing is x₀ = −a/b, L₀ = x₀^(−1/2). Its 95% interval is
/// Fieller's for the ratio −a/b with Student's t at n − 2 degrees of freedom (mapped to L); an
/// end is `None` when the slope is not significantly negative (the interval is unbounded).
///
/// Serialized as a report.json point's `zero_crossing` (docs/output-contract.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ZeroCrossing {
    /// L₀ and its 95% interval: the keys `l_zero`, `l_zero_lower95`, `l_zero_upper95`.
    #[serde(flatten)]
    pub at: LZero,
    /// Fitted rates used.
    pub rates: usize,
    /// Distinct sizes among them.
    pub sizes: usize,
}

/// The zero crossing of rates `(L, rate)` (module documentation of [`ZeroCrossing`]); `None`
/// below 3 rates or 2 sizes, or where the fitted slope in 1/L² is not negative.
pub fn zero_crossing(points: &[(f64, f64)]) -> Option<ZeroCrossing> {
    let n = points.len();
    let ls = crate::stats::distinct(points.iter().map(|p| p.0).collect());
    if n < 3 || ls.len() < 2 {
        return None;
    }
    let x: Vec<f64> = points.iter().map(|p| 1.0 / (p.0 * p.0)).collect();
    let y: Vec<f64> = points.iter().map(|p| p.1).collect();
    let nf = n as f64;
    let mx = x.iter().sum::<f64>() / nf;
    let my = y.iter().sum::<f64>() / nf;
    let sxx: f64 = x.iter().map(|v| (v - mx) * (v - mx)).sum();
    let sxy: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let b = sxy / sxx;
    let a = my - b * mx;
    if b >= 0.0 || a <= 0.0 {
        return None;
    }
    let ssr: f64 = x.iter().zip(&y).map(|(u, v)| (v - a - b * u).powi(2)).sum();
    let s2 = ssr / (nf - 2.0);
    // Covariance of (a, b).
    let (vbb, vab, vaa) = (s2 / sxx, -mx * s2 / sxx, s2 * (1.0 / nf + mx * mx / sxx));
    let x0 = -a / b;
    let t2 = student_t95(n - 2).powi(2);
    // Fieller: the x with (a + b x)² ≤ t² Var(a + b x), a quadratic in x.
    let qa = b * b - t2 * vbb;
    let qb = 2.0 * (a * b - t2 * vab);
    let qc = a * a - t2 * vaa;
    let (lower, upper) = if qa > 0.0 && qb * qb - 4.0 * qa * qc >= 0.0 {
        let r = (qb * qb - 4.0 * qa * qc).sqrt();
        let (x1, x2) = ((-qb - r) / (2.0 * qa), (-qb + r) / (2.0 * qa));
        // Larger x is the smaller L; an x ≤ 0 is no box at all (unbounded L).
        let l_of = |x: f64| (x > 0.0).then(|| 1.0 / x.sqrt());
        (l_of(x2.max(x1)), l_of(x1.min(x2)))
    } else {
        (None, None)
    };
    Some(ZeroCrossing {
        at: LZero {
            l_zero: 1.0 / x0.sqrt(),
            lower95: lower,
            upper95: upper,
        },
        rates: n,
        sizes: ls.len(),
    })
}

/// A zero crossing with its point: (e, φ, mode, crossing).
pub type PointCrossing = (f64, f64, Mode, ZeroCrossing);

/// The zero crossings of a scan's lines per (e, φ, mode) with at least one.
pub fn zero_crossings(lines: &[StoredLine]) -> Vec<PointCrossing> {
    let mut out = Vec::new();
    let mut eps: Vec<(f64, f64)> = lines.iter().map(|v| (v.e, v.phi)).collect();
    eps.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    eps.dedup();
    for mode in Mode::BOTH {
        for &(e, phi) in &eps {
            let mut pts: Vec<(f64, f64)> = lines
                .iter()
                .filter(|v| v.at(e, phi) && v.unstable(mode) == Some(true))
                .filter_map(|v| {
                    let l = v.l_over_d_actual.unwrap_or(v.l_over_d);
                    Some((l, v.growth_rate(mode)?))
                })
                .collect();
            // A fixed order, so that a merge of shards (other line order) gives the same sums.
            pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
            if let Some(z) = zero_crossing(&pts) {
                out.push((e, phi, mode, z));
            }
        }
    }
    out
}
