//! The regression growth rate ([`super::growth_regression`]) at every size of a point, stable
//! sizes included, beside the theory's s(k = 2π/L) with each set of inputs, and the rate's zero
//! crossing in L: the linear threshold measured directly (issue 26 item 3).
//!
//! **Why every size.** The report's `growth` points exist only where some replica is unstable
//! (the per-replica and pooled fits need a rise); the regression holds for stable and unstable
//! replicas alike and needs none, and the stable sizes are where the linear mode's sign is seen
//! (e = 0.25, φ = 0.10, clusters: −0.099 ± 0.006 per cpp at L 12, −0.053 ± 0.005 at L 16). At a
//! size with a growth point its rate is that point's (the vortex window is then the pooled rate's,
//! [`super::growth_regression::default_window`]); elsewhere the default window without a pooled
//! rate (origins 5 cpp to the last amplitude sample, τ = 1 cpp) for both modes.
//!
//! **Theory beside it, per input set**, at the size's mean box side: plain standard and modified
//! Sonine; both with the stable replicas' measured cooling rate ([`super::growth::
//! theory_measured_zeta_at`]); and, where kept `transport` boxes of the point are given
//! ([`crate::engine::transport_inputs`]), the modified theory with the boxes' cooling rate, η* and
//! κ*C_p − μ* ([`crate::theory::measured_transport::evaluate_measured_transport`]), interpolated
//! as `transport --thresholds` does ([`crate::theory::measured_transport::thresholds_with_measured`]:
//! the cooling rate in the box side L between the boxes, η* and κ*C_p − μ* in the wavelength 2π/k
//! between all shells of all boxes, linear inside and the nearest measured value beyond). The
//! vortex rate s⊥ = ζ/2 − νk² holds only ζ and η, so at a box's own size it is −Γ, that box's
//! measured shear decay; the cluster rate holds κ* and μ* apart, which the heat mode does not
//! give (both scaled by one factor: the crossing is exact, s(k) away from it a choice).
//!
//! **The zero crossing** ([`zero_crossing`]). Model: s = a + b·x with x = 1/L² (L the mean box
//! side), exact for s⊥ = ζ/2 − νk² at constant ζ and ν and the longitudinal branch's first order
//! near its crossing (the model of [`super::growth::zero_crossing`]), fitted by weighted least
//! squares (weights 1/se², se the jackknife standard error of each size's rate); x₀ = −a/b,
//! L₀ = x₀^(−1/2). Window: the sizes with a rate and a standard error, ascending in L; at the
//! first sign change from s < 0 to s ≥ 0 between neighbours, the two sizes on each side of it (up
//! to four, fewer at the ends of the grid); without one, the three sizes nearest to it (the
//! largest where every rate is negative, the smallest where every rate is positive), and the
//! crossing is flagged `extrapolated`. A fit needs two sizes and a rate rising with L (b < 0)
//! that crosses zero at a real box (x₀ > 0). CI: the delete-one jackknife over replicas within
//! each size, the sizes' replicas being independent (each size its own seeds): every replica of
//! every fitted size left out in turn (its size's rate replaced by that replica's delete-one rate,
//! the weights held), x₀ refitted, Var(x₀) = Σ_sizes (n − 1)/n Σ_i (x₀,₋ᵢ − mean)²; the 95%
//! half-width h is Student's t at (the fewest replicas of a size − 1) times √Var, taken in x
//! (where the model is linear) and mapped to L: [1/√(x₀ + h), 1/√(x₀ − h)], the upper end `None`
//! where x₀ ≤ h (no finite box bounds it). The CI holds the statistics at that window; the
//! model's misfit over it is reported beside (χ² of the weighted residuals and its degrees of
//! freedom), not folded in.

use serde::Serialize;

use super::brackets::Mode;
use super::growth::{
    rate_of, size_lines, theory_measured_zeta_at, theory_rate, GrowthPoint, LZero,
};
use super::growth_regression::{self, RegressionGrowth};
use super::line::StoredLine;
use super::report::Variants;
use crate::engine::transport_inputs::PointBoxes;
use crate::stats::student_t95;
use crate::theory::measured::{interpolate, ZetaScope};
use crate::theory::measured_transport::{
    evaluate_measured_transport, BoxTransport, MeasuredInputs,
};
use crate::theory::Sonine;

/// The regression rate of one size with the theory beside it; serialized as a
/// `regression_rates` point's `sizes[]` in report.json (docs/output-contract.md), its fields in
/// the file's key order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SizeRegression {
    /// Grid L/d.
    pub l_over_d: f64,
    /// Mean actual box side of the size's replicas (what k = 2π/L and x = 1/L² use).
    #[serde(rename = "l_over_d_actual")]
    pub l_actual: f64,
    /// Replica lines at the size.
    pub replicas: usize,
    /// Those the detector found unstable in the mode.
    pub unstable: usize,
    /// The regression rate and its CI, as `growth[].regression`.
    pub regression: RegressionGrowth,
    /// Theory s(2π/l_actual) per cpp, both variants.
    pub theory: Variants<f64>,
    /// Both with the stable replicas' measured cooling rate (`None` without stable replicas at
    /// the point).
    pub theory_measured_zeta: Option<Variants<f64>>,
    /// The modified theory with the kept transport boxes' cooling rate, η* and κ*C_p − μ*
    /// (`None` without boxes at the point).
    pub theory_measured_transport: Option<f64>,
}

/// The zero crossing in L of a point's regression rates (module documentation); serialized as a
/// `regression_rates` point's `zero_crossing` in report.json (docs/output-contract.md), its
/// fields in the file's key order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegressionCrossing {
    /// L/d where the fitted rate is zero and its 95% interval (upper end `None`: unbounded).
    #[serde(flatten)]
    pub at: LZero,
    /// The fitted sizes' mean box sides, ascending.
    #[serde(rename = "sizes_fitted")]
    pub sizes: Vec<f64>,
    /// No sign change among the sizes: the crossing lies outside them.
    pub extrapolated: bool,
    /// Σ (s − a − b x)²/se² over the fitted sizes.
    pub chi2: f64,
    /// Its degrees of freedom (sizes − 2).
    pub dof: usize,
}

/// One (e, φ, mode): its sizes with a regression rate, ascending, and their zero crossing.
#[derive(Debug, Clone, PartialEq)]
pub struct RegressionPoint {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// The mode.
    pub mode: Mode,
    /// The sizes.
    pub sizes: Vec<SizeRegression>,
    /// The zero crossing (`None` where the window rule finds no fit).
    pub crossing: Option<RegressionCrossing>,
}

/// The regression points of `lines` (every (e, φ, mode) with a regression rate at some size, in
/// ascending order, vortex first); `growth` is the report's growth points of the same lines
/// (their regression is taken as it is), `transport` the kept boxes (empty: none).
pub fn points(
    lines: &[StoredLine],
    growth: &[GrowthPoint],
    transport: &[PointBoxes],
) -> Vec<RegressionPoint> {
    let keys = super::growth::size_keys(lines);
    let mut eps: Vec<(f64, f64)> = keys.iter().map(|k| (k.0, k.1)).collect();
    eps.dedup();
    let mut out = Vec::new();
    for mode in Mode::BOTH {
        for &(e, phi) in &eps {
            let boxes: Vec<BoxTransport> = transport
                .iter()
                .filter(|p| p.e == e && p.phi == phi)
                .flat_map(|p| p.boxes.iter().map(|(_, b)| b.clone()))
                .collect();
            let sizes: Vec<SizeRegression> = keys
                .iter()
                .filter(|k| (k.0, k.1) == (e, phi))
                .filter_map(|&(_, _, l)| size(lines, growth, &boxes, (e, phi, l), mode))
                .collect();
            if sizes.is_empty() {
                continue;
            }
            let fitted: Vec<(f64, &RegressionGrowth)> =
                sizes.iter().map(|s| (s.l_actual, &s.regression)).collect();
            out.push(RegressionPoint {
                e,
                phi,
                mode,
                crossing: zero_crossing(&fitted),
                sizes,
            });
        }
    }
    out
}

/// The regression rate of `mode` at the size (e, φ, l) with the theory beside it (`None` where
/// no replica there holds amplitudes).
fn size(
    lines: &[StoredLine],
    growth: &[GrowthPoint],
    boxes: &[BoxTransport],
    (e, phi, l): (f64, f64, f64),
    mode: Mode,
) -> Option<SizeRegression> {
    let here = size_lines(lines, e, phi, l);
    let point = growth
        .iter()
        .find(|g| g.mode == mode && (g.e, g.phi, g.l_over_d) == (e, phi, l));
    let regression = match point {
        Some(g) => g.regression.clone(),
        None => growth_regression::of_lines(&here, mode, None),
    }?;
    let l_actual = super::growth::mean_box_side(&here, l);
    Some(SizeRegression {
        l_over_d: l,
        l_actual,
        replicas: here.len(),
        unstable: here
            .iter()
            .filter(|v| v.unstable(mode) == Some(true))
            .count(),
        regression,
        theory: Variants {
            standard: theory_rate(e, phi, l_actual, mode, Sonine::Standard),
            modified: theory_rate(e, phi, l_actual, mode, Sonine::Modified),
        },
        theory_measured_zeta: theory_measured_zeta_at(lines, (e, phi, l), l_actual, mode)
            .map(Into::into),
        theory_measured_transport: theory_measured_transport(e, phi, l_actual, mode, boxes),
    })
}

/// The modified theory's rate of `mode` at the box `l` (d) with the cooling rate, η* and
/// κ*C_p − μ* of `boxes` (module documentation); `None` without boxes, or without the input the
/// mode's rate needs (η* for vortices, κ*C_p − μ* for clusters).
pub fn theory_measured_transport(
    e: f64,
    phi: f64,
    l: f64,
    mode: Mode,
    boxes: &[BoxTransport],
) -> Option<f64> {
    let sorted = |mut v: Vec<(f64, f64)>| {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let rates = sorted(boxes.iter().map(|b| (b.l, b.cooling_rate.value)).collect());
    let shells =
        |pick: &dyn Fn(&crate::theory::measured_transport::ShellTransport) -> Option<f64>| {
            sorted(
                boxes
                    .iter()
                    .flat_map(|b| b.shells.iter())
                    .filter_map(|s| Some((2.0 * std::f64::consts::PI / s.k, pick(s)?)))
                    .collect(),
            )
        };
    let inputs = MeasuredInputs {
        cooling_rate: interpolate(&rates, l),
        eta: interpolate(&shells(&|s| s.eta.map(|m| m.value)), l),
        heat: interpolate(&shells(&|s| s.heat.map(|m| m.value)), l),
    };
    let needed = match mode {
        Mode::Vortex => inputs.eta,
        Mode::Cluster => inputs.heat,
    };
    inputs.cooling_rate.and(needed)?;
    let c = evaluate_measured_transport(e, phi, Sonine::Modified, inputs, ZetaScope::Everywhere);
    Some(rate_of(&c, l, mode))
}

/// Weighted least squares of y = a + b·x: (a, b), or `None` where the x do not differ.
fn wls(x: &[f64], y: &[f64], w: &[f64]) -> Option<(f64, f64)> {
    let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for ((&x, &y), &w) in x.iter().zip(y).zip(w) {
        sw += w;
        sx += w * x;
        sy += w * y;
        sxx += w * x * x;
        sxy += w * x * y;
    }
    let d = sw * sxx - sx * sx;
    if d.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let b = (sw * sxy - sx * sy) / d;
    Some(((sy - b * sx) / sw, b))
}

/// The window rule of the module documentation: indices into `rates` (ascending L) and whether
/// the crossing is extrapolated.
fn window(rates: &[f64]) -> (Vec<usize>, bool) {
    let n = rates.len();
    if let Some(i) = (1..n).find(|&i| rates[i - 1] < 0.0 && rates[i] >= 0.0) {
        return ((i.saturating_sub(2)..(i + 2).min(n)).collect(), false);
    }
    let take = 3.min(n);
    if rates.last().is_some_and(|&s| s < 0.0) {
        ((n - take..n).collect(), true)
    } else {
        ((0..take).collect(), true)
    }
}

/// The zero crossing in L of regression rates `(mean box side, rate)` (module documentation);
/// `None` below two usable sizes, or where the fit does not cross zero at a real box.
pub fn zero_crossing(sizes: &[(f64, &RegressionGrowth)]) -> Option<RegressionCrossing> {
    // Usable: a standard error and the delete-one rates it came from.
    let mut usable: Vec<&(f64, &RegressionGrowth)> = sizes
        .iter()
        .filter(|(_, r)| r.estimate.stderr.is_some_and(|s| s > 0.0) && !r.jackknife.is_empty())
        .collect();
    usable.sort_by(|a, b| a.0.total_cmp(&b.0));
    let rates: Vec<f64> = usable.iter().map(|(_, r)| r.estimate.rate).collect();
    let (idx, extrapolated) = window(&rates);
    if idx.len() < 2 {
        return None;
    }
    let fit: Vec<&(f64, &RegressionGrowth)> = idx.iter().map(|&i| usable[i]).collect();
    let x: Vec<f64> = fit.iter().map(|(l, _)| 1.0 / (l * l)).collect();
    let y: Vec<f64> = fit.iter().map(|(_, r)| r.estimate.rate).collect();
    let w: Vec<f64> = fit
        .iter()
        .map(|(_, r)| r.estimate.stderr.map_or(0.0, |s| 1.0 / (s * s)))
        .collect();
    let (a, b) = wls(&x, &y, &w)?;
    let x0 = -a / b;
    if b >= 0.0 || !(x0 > 0.0 && x0.is_finite()) {
        return None;
    }
    // The stratified jackknife: one replica of one size left out at a time.
    let mut var = 0.0;
    let mut fewest = usize::MAX;
    for (j, (_, r)) in fit.iter().enumerate() {
        let n = r.jackknife.len();
        fewest = fewest.min(n);
        let refits: Vec<f64> = r
            .jackknife
            .iter()
            .map(|&theta| {
                let mut yj = y.clone();
                yj[j] = theta;
                wls(&x, &yj, &w).map_or(f64::NAN, |(a, b)| -a / b)
            })
            .collect();
        let m = refits.iter().sum::<f64>() / n as f64;
        var += (n as f64 - 1.0) / n as f64 * refits.iter().map(|v| (v - m) * (v - m)).sum::<f64>();
    }
    let (lower95, upper95) = if var.is_finite() && fewest >= 2 {
        let h = student_t95(fewest - 1) * var.sqrt();
        (
            Some(1.0 / (x0 + h).sqrt()),
            (x0 > h).then(|| 1.0 / (x0 - h).sqrt()),
        )
    } else {
        (None, None)
    };
    let chi2 = x
        .iter()
        .zip(&y)
        .zip(&w)
        .map(|((&x, &y), &w)| w * (y - a - b * x).powi(2))
        .sum();
    Some(RegressionCrossing {
        at: LZero {
            l_zero: 1.0 / x0.sqrt(),
            lower95,
            upper95,
        },
        sizes: fit.iter().map(|(l, _)| *l).collect(),
        extrapolated,
        chi2,
        dof: fit.len() - 2,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan::growth_pooled::RateCi;
    use crate::scan::growth_regression::Window;

    /// A size's rate with a given standard error and delete-one rates spread to give it.
    fn rate(s: f64, se: f64) -> RegressionGrowth {
        // n delete-one values ±d about s: se = √((n−1)/n · n d²) = d√(n − 1).
        let n = 10;
        let d = se / ((n - 1) as f64).sqrt();
        RegressionGrowth {
            estimate: RateCi {
                rate: s,
                ci95: Some(2.0 * se),
                stderr: Some(se),
            },
            window: Window {
                from_cpp: 5.0,
                to_cpp: 100.0,
                tau: 1.0,
            },
            replicas: n,
            pairs: 100,
            lag_rates: Vec::new(),
            eigenvalues: Vec::new(),
            jackknife: (0..n)
                .map(|i| s + if i % 2 == 0 { d } else { -d })
                .collect(),
        }
    }

    #[test]
    fn exact_rates_on_the_model_give_its_crossing_and_the_window_brackets_it() {
        // s = 0.05 − 0.05·(20/L)²: zero at L = 20 exactly.
        let s = |l: f64| 0.05 * (1.0 - (20.0f64 / l).powi(2));
        let ls = [12.0, 14.0, 16.0, 18.0, 22.0, 26.0, 30.0];
        let r: Vec<RegressionGrowth> = ls.iter().map(|&l| rate(s(l), 0.004)).collect();
        let sizes: Vec<(f64, &RegressionGrowth)> = ls.iter().copied().zip(r.iter()).collect();
        let z = zero_crossing(&sizes).unwrap();
        assert!((z.at.l_zero - 20.0).abs() < 1e-9, "{z:?}");
        assert_eq!(z.sizes, vec![16.0, 18.0, 22.0, 26.0]);
        assert!(!z.extrapolated && z.dof == 2 && z.chi2 < 1e-20);
        let (lo, up) = (z.at.lower95.unwrap(), z.at.upper95.unwrap());
        assert!(lo < 20.0 && up > 20.0, "{z:?}");
        // Every rate negative: the three largest sizes, extrapolated upwards.
        let neg: Vec<(f64, &RegressionGrowth)> = sizes[..4].to_vec();
        let z = zero_crossing(&neg).unwrap();
        assert!(z.extrapolated && z.sizes == vec![14.0, 16.0, 18.0]);
        assert!((z.at.l_zero - 20.0).abs() < 1e-9, "{z:?}");
        // A rate falling with L has no crossing; one size is not a fit.
        let falling: Vec<(f64, &RegressionGrowth)> =
            sizes.iter().rev().map(|&(l, r)| (40.0 - l, r)).collect();
        assert_eq!(zero_crossing(&falling), None);
        assert_eq!(zero_crossing(&sizes[..1]), None);
    }

    #[test]
    fn the_jackknife_of_the_crossing_is_the_delta_method_for_two_sizes() {
        // Two sizes: the line through them is exact, x₀ = (s₂x₁ − s₁x₂)/(s₂ − s₁), and its
        // variance by propagation is Σ (∂x₀/∂s_j)² se_j², which the jackknife of a linear
        // function of the delete-one values reproduces to first order in se.
        let (l1, l2) = (16.0f64, 24.0f64);
        let (x1, x2) = (1.0 / (l1 * l1), 1.0 / (l2 * l2));
        let (s1, s2, se) = (-0.03, 0.02, 1e-5);
        let (r1, r2) = (rate(s1, se), rate(s2, se));
        let z = zero_crossing(&[(l1, &r1), (l2, &r2)]).unwrap();
        let x0 = (s2 * x1 - s1 * x2) / (s2 - s1);
        assert!((z.at.l_zero - 1.0 / x0.sqrt()).abs() < 1e-9);
        let d1 = (x2 - x1) * s2 / (s2 - s1).powi(2);
        let d2 = (x1 - x2) * s1 / (s2 - s1).powi(2);
        let sd = ((d1 * se).powi(2) + (d2 * se).powi(2)).sqrt();
        let h = student_t95(9) * sd;
        let lo = 1.0 / (x0 + h).sqrt();
        assert!(
            (z.at.lower95.unwrap() / lo - 1.0).abs() < 1e-6,
            "{z:?} {lo}"
        );
    }
}
