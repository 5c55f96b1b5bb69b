//! report.json's `regression_rates` and report.md's table of them (issue 26 item 3): per
//! (e, φ, mode) the regression growth rate at every size, stable sizes included, beside the
//! theory's s(k) with each set of inputs, and the rate's zero crossing in L
//! ([`crate::scan::regression_sizes`]). Absent (no key, no table) where no line holds amplitudes,
//! so the report of an older folder is unchanged.

use serde::Serialize;

use super::markdown::rate_cell;
use super::theory_length;
use crate::scan::brackets::Mode;
use crate::scan::regression_sizes::{RegressionCrossing, RegressionPoint, SizeRegression};
use crate::theory::Sonine;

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
    pub sizes: Vec<SizeRegression>,
    /// The rates' zero crossing in L (`null` where the window rule finds no fit).
    pub zero_crossing: Option<RegressionCrossing>,
}

impl From<&RegressionPoint> for ReportRegressionPoint {
    fn from(p: &RegressionPoint) -> Self {
        ReportRegressionPoint {
            e: p.e,
            phi: p.phi,
            mode: p.mode,
            sizes: p.sizes.clone(),
            zero_crossing: p.crossing.clone(),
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
                "| {} | {} | {} | {} | {} | {} | {} {} | {} | {:.4} | {:.4} | {} | {} | {} |\n",
                p.e,
                p.phi,
                p.mode.name(),
                z.l_over_d,
                z.replicas,
                z.unstable,
                rate_cell(&r.estimate, r.window.from_cpp, r.window.to_cpp),
                r.window.tau,
                if meets_target(r.estimate.rate, r.estimate.ci95) {
                    "yes"
                } else {
                    "no"
                },
                z.theory.standard,
                z.theory.modified,
                f(z.theory_measured_zeta.map(|t| t.standard)),
                f(z.theory_measured_zeta.map(|t| t.modified)),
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
                    format!(
                        "{} [{}, {}]",
                        l(Some(z.at.l_zero)),
                        l(z.at.lower95),
                        l(z.at.upper95)
                    ),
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
