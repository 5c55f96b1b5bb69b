//! report.json's `regression_rates` and report.md's table of them (issue 26 item 3): per
//! (e, φ, mode) the regression growth rate at every size, stable sizes included, beside the
//! theory's s(k) with each set of inputs, and the rate's zero crossing in L
//! ([`crate::scan::regression_sizes`]). Absent (no key, no table) where no line holds amplitudes,
//! so the report of an older folder is unchanged.

use serde::Serialize;

use super::{theory_length, ReportRegression, Variants};
use crate::scan::brackets::Mode;
use crate::scan::growth_regression::RegressionGrowth;
use crate::scan::regression_sizes::{RegressionCrossing, RegressionPoint, SizeRegression};
use crate::theory::Sonine;

impl From<&RegressionGrowth> for ReportRegression {
    fn from(r: &RegressionGrowth) -> Self {
        ReportRegression {
            rate: r.rate,
            ci95: r.ci95,
            stderr: r.stderr,
            from_cpp: r.window.from_cpp,
            to_cpp: r.window.to_cpp,
            tau: r.window.tau,
            replicas: r.replicas,
            pairs: r.pairs,
            lag_rates: r.lag_rates.clone(),
            eigenvalues: r.eigenvalues.clone(),
        }
    }
}

/// One (e, φ, mode) of `regression_rates`.
#[derive(Debug, Clone, Serialize)]
pub struct ReportRegressionPoint {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// The mode.
    pub mode: Mode,
    /// Every size with a regression rate, ascending.
    pub sizes: Vec<ReportRegressionSize>,
    /// The rates' zero crossing in L (`null` where the window rule finds no fit).
    pub zero_crossing: Option<ReportRegressionCrossing>,
}

/// One size of a `regression_rates` point.
#[derive(Debug, Clone, Serialize)]
pub struct ReportRegressionSize {
    /// Grid size.
    pub l_over_d: f64,
    /// Mean actual box side.
    pub l_over_d_actual: f64,
    /// Replica lines at the size.
    pub replicas: usize,
    /// Those unstable in the mode.
    pub unstable: usize,
    /// The regression rate with its CI, as `growth[].regression`.
    pub regression: ReportRegression,
    /// s(2π/L) per cpp, plain.
    pub theory: Variants<f64>,
    /// s(2π/L) per cpp with the stable replicas' measured cooling rate (`null` without one).
    pub theory_measured_zeta: Option<Variants<f64>>,
    /// s(2π/L) per cpp of the modified theory with the kept transport boxes' cooling rate, η*
    /// and κ*C_p − μ* (`null` without boxes: `merge --transport`).
    pub theory_measured_transport: Option<f64>,
}

/// A `regression_rates` point's `zero_crossing`.
#[derive(Debug, Clone, Serialize)]
pub struct ReportRegressionCrossing {
    /// L/d where the fitted rate is zero.
    pub l_zero: f64,
    /// Lower end of its 95% interval.
    pub l_zero_lower95: Option<f64>,
    /// Upper end (`null`: unbounded).
    pub l_zero_upper95: Option<f64>,
    /// The fitted sizes' mean box sides.
    pub sizes_fitted: Vec<f64>,
    /// No sign change among the sizes (the crossing lies outside them).
    pub extrapolated: bool,
    /// χ² of the weighted residuals.
    pub chi2: f64,
    /// Its degrees of freedom.
    pub dof: usize,
}

impl From<&SizeRegression> for ReportRegressionSize {
    fn from(s: &SizeRegression) -> Self {
        ReportRegressionSize {
            l_over_d: s.l_over_d,
            l_over_d_actual: s.l_actual,
            replicas: s.replicas,
            unstable: s.unstable,
            regression: (&s.regression).into(),
            theory: Variants {
                standard: s.theory.0,
                modified: s.theory.1,
            },
            theory_measured_zeta: s
                .theory_measured_zeta
                .map(|(standard, modified)| Variants { standard, modified }),
            theory_measured_transport: s.theory_measured_transport,
        }
    }
}

impl From<&RegressionCrossing> for ReportRegressionCrossing {
    fn from(z: &RegressionCrossing) -> Self {
        ReportRegressionCrossing {
            l_zero: z.l_zero,
            l_zero_lower95: z.lower95,
            l_zero_upper95: z.upper95,
            sizes_fitted: z.sizes.clone(),
            extrapolated: z.extrapolated,
            chi2: z.chi2,
            dof: z.dof,
        }
    }
}

impl From<&RegressionPoint> for ReportRegressionPoint {
    fn from(p: &RegressionPoint) -> Self {
        ReportRegressionPoint {
            e: p.e,
            phi: p.phi,
            mode: p.mode,
            sizes: p.sizes.iter().map(Into::into).collect(),
            zero_crossing: p.crossing.as_ref().map(Into::into),
        }
    }
}

/// Whether a 95% half-width meets issue 26 item 3's target: ≤ max(10% of |rate|, 0.005 per cpp).
pub fn meets_target(rate: f64, ci95: Option<f64>) -> bool {
    ci95.is_some_and(|h| h <= (0.1 * rate.abs()).max(0.005))
}

/// report.md's table of the regression rates at every size beside the theory with each set of
/// inputs, then the zero crossings beside the theory's critical lengths (empty without points).
pub fn regression_table(points: &[RegressionPoint]) -> String {
    if points.is_empty() {
        return String::new();
    }
    let f = |v: Option<f64>| v.map_or("–".into(), |x| format!("{x:.4}"));
    let mut s = String::from(
        "\nRegression growth rates at every size, stable sizes included (ln λ/τ per cpp of the propagator of the shell-1 amplitudes over every replica of the size [origins, cpp] τ, ± the 95% jackknife CI; met: half-width ≤ max(10%, 0.005)) beside theory s(k = 2π/L)/ω: plain, with the stable replicas' cooling rate (ζ meas), and modified with the kept transport boxes' cooling rate, η* and κ*C_p − μ* (transport meas, `merge --transport`):\n\n\
         | e | phi | mode | L/d | replicas | unstable | regression ± 95% [origins] τ | met | s std | s mod | s std, ζ meas | s mod, ζ meas | s mod, transport meas |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for p in points {
        for z in &p.sizes {
            let r = &z.regression;
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {:.4} ± {} [{}, {}] {} | {} | {:.4} | {:.4} | {} | {} | {} |\n",
                p.e,
                p.phi,
                p.mode.name(),
                z.l_over_d,
                z.replicas,
                z.unstable,
                r.rate,
                f(r.ci95),
                r.window.from_cpp,
                r.window.to_cpp,
                r.window.tau,
                if meets_target(r.rate, r.ci95) { "yes" } else { "no" },
                z.theory.0,
                z.theory.1,
                f(z.theory_measured_zeta.map(|t| t.0)),
                f(z.theory_measured_zeta.map(|t| t.1)),
                f(z.theory_measured_transport),
            ));
        }
    }
    s.push_str(
        "\nZero crossing of the regression rates in L (s = a + b/L² weighted by 1/se² over the two sizes on each side of the first sign change, or the three nearest it where there is none: extrapolated; 95% interval from the jackknife over replicas within each size) beside the theory's critical lengths:\n\n\
         | e | phi | mode | L₀ [95%] | sizes fitted | χ² (dof) | extrapolated | L std | L mod |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    let l = |v: Option<f64>| v.map_or("–".into(), |x| format!("{x:.2}"));
    for p in points {
        let (std, modified) = (
            theory_length(p.e, p.phi, p.mode, Sonine::Standard),
            theory_length(p.e, p.phi, p.mode, Sonine::Modified),
        );
        let (zero, sizes, chi, ext) = p.crossing.as_ref().map_or(
            ("–".to_string(), "–".to_string(), "–".to_string(), "–"),
            |z| {
                let sizes: Vec<String> = z.sizes.iter().map(|x| format!("{x:.2}")).collect();
                (
                    format!("{} [{}, {}]", l(Some(z.l_zero)), l(z.lower95), l(z.upper95)),
                    sizes.join(", "),
                    format!("{:.2} ({})", z.chi2, z.dof),
                    if z.extrapolated { "yes" } else { "no" },
                )
            },
        );
        s.push_str(&format!(
            "| {} | {} | {} | {zero} | {sizes} | {chi} | {ext} | {} | {} |\n",
            p.e,
            p.phi,
            p.mode.name(),
            l(std),
            l(modified),
        ));
    }
    s
}
