//! `report.md`: the Markdown of a scan's report (also what `scan` and `merge` print): the
//! brackets beside both theories, the bisection's saved runs, the four threshold estimates with
//! the measured cooling rates, and the growth rates beside theory.

use super::{fit_summary, Built, Point};
use crate::scan::growth::GrowthPoint;
use crate::scan::growth_pooled::RateCi;
use crate::scan::line::json_number;

/// The whole of `report.md`.
pub fn report_md(built: &Built) -> String {
    let mut t = String::new();
    // `--hold-shear` makes another experiment (docs/run.md "Holding the shear modes down"): the
    // report says so before its thresholds, which are not the paper's protocol's.
    let mut held: Vec<u32> = built
        .lines
        .iter()
        .filter_map(|l| l.scene.as_ref().and_then(|s| s.hold_shear))
        .collect();
    held.sort_unstable();
    held.dedup();
    if !held.is_empty() {
        let k2: Vec<String> = held.iter().map(u32::to_string).collect();
        t.push_str(&format!(
            "Shear modes held down (`--hold-shear {}`): the transverse currents of every wave vector with 1 ≤ |n|² ≤ K2 were taken out at every rescaling, so these thresholds are those of a gas without vortices there, not the paper's protocol's.\n\n",
            k2.join(", ")
        ));
    }
    t.push_str(&table(&built.points));
    // A point still short of its plan (a shard, a scan killed or extended): its bracket may still
    // move, which the table alone does not show (report.json says it as `complete: false`).
    let incomplete: Vec<String> = built
        .report
        .points
        .iter()
        .filter(|p| !p.complete)
        .map(|p| {
            format!(
                "e = {}, phi = {}, {}",
                json_number(p.bounds.e),
                json_number(p.bounds.phi),
                p.bounds.mode.name()
            )
        })
        .collect();
    if !incomplete.is_empty() {
        t.push_str(&format!(
            "\nIncomplete (not every planned size holds its planned replicas yet; the bracket may still move): {}.\n",
            incomplete.join("; ")
        ));
    }
    if let Some(b) = &built.report.bisection {
        t.push_str(&format!(
            "\nBisection: {} replica runs against {} for the full grid at the tolerance's spacing ({} saved).\n",
            b.runs, b.full_grid_runs, b.saved
        ));
        for p in &b.points {
            if p.modes.len() < 2 {
                let names: Vec<&str> = p.modes.iter().map(|m| m.name()).collect();
                t.push_str(&format!(
                    "At e = {}, phi = {} only {} steered the bisection: the other mode's bracket is not narrowed to the tolerance.\n",
                    json_number(p.e),
                    json_number(p.phi),
                    names.join(", ")
                ));
            }
        }
    }
    t.push_str(&thresholds_table(&built.points));
    t.push_str(&growth_table(&built.growth));
    t.push_str(&super::regression::regression_table(&built.regression));
    t
}

fn opt(v: Option<f64>) -> String {
    v.map_or("–".into(), |x| format!("{x:.2}"))
}

/// The Markdown table of the points (brackets beside both theories; which variant agrees).
pub fn table(points: &[Point]) -> String {
    let mut s = String::from(
        "| e | phi | mode | R | lower | upper | critical | status | L std | L mod | agrees |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for p in points {
        let b = &p.bracket;
        let agrees = match (p.agrees(p.standard), p.agrees(p.modified)) {
            (Some(true), Some(true)) => "both",
            (Some(true), _) => "standard",
            (_, Some(true)) => "modified",
            (Some(false), _) | (_, Some(false)) => "neither",
            _ => "–",
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            b.bounds.e,
            b.bounds.phi,
            b.bounds.mode.name(),
            b.replicas,
            opt(b.bounds.lower),
            opt(b.bounds.upper),
            opt(b.bounds.critical),
            b.status.name(),
            opt(p.standard),
            opt(p.modified),
            agrees
        ));
    }
    s
}

/// The Markdown table of the four threshold estimates per point (issue 17): the paper's
/// bracket, the logistic fit's L½ with its 95% interval and 10–90% width, the bracket R = 50
/// would most likely have drawn, both theories plain and with the measured cooling rate, and the
/// zero crossing of the growth rates; then the measured cooling rates per size.
pub fn thresholds_table(points: &[Point]) -> String {
    let f = |v: Option<f64>| v.map_or("–".into(), |x| format!("{x:.2}"));
    let mut s = String::from(
        "\nThresholds: paper bracket, logistic fit L½ [95%] (10–90% width), the bracket R = 50 would most likely draw, theory (plain and measured ζ) and the zero crossing of the growth rates [95%]:\n\n\
         | e | phi | mode | bracket | L½ [95%] | width | R = 50 bracket (p) | L std | L mod | L std, ζ meas | L mod, ζ meas | zero crossing [95%] |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for p in points {
        let b = &p.bracket;
        let (fit, likely) = fit_summary(p);
        let half = fit.map_or("–".to_string(), |fit| {
            format!(
                "{} [{}, {}]",
                f(Some(fit.l_half)),
                f(fit.l_half_lower95),
                f(fit.l_half_upper95)
            )
        });
        let likely = likely.map_or("–".to_string(), |likely| {
            format!(
                "[{}, {}] ({:.2})",
                f(likely.lower),
                f(Some(likely.upper)),
                likely.probability
            )
        });
        let zero = p.zero_crossing.map_or("–".to_string(), |z| {
            format!(
                "{} [{}, {}]",
                f(Some(z.at.l_zero)),
                f(z.at.lower95),
                f(z.at.upper95)
            )
        });
        s.push_str(&format!(
            "| {} | {} | {} | [{}, {}] | {half} | {} | {likely} | {} | {} | {} | {} | {zero} |\n",
            b.bounds.e,
            b.bounds.phi,
            b.bounds.mode.name(),
            f(b.bounds.lower),
            f(b.bounds.upper),
            f(fit.map(|fit| fit.width)),
            f(p.standard),
            f(p.modified),
            f(p.measured_zeta.0),
            f(p.measured_zeta.1),
        ));
    }
    let mut seen: Vec<(f64, f64)> = Vec::new();
    let mut rates = String::new();
    for p in points {
        let (e, phi) = (p.bracket.bounds.e, p.bracket.bounds.phi);
        if seen.contains(&(e, phi)) || p.cooling.is_empty() {
            continue;
        }
        seen.push((e, phi));
        let sizes: Vec<String> = p
            .cooling
            .iter()
            .map(|r| {
                let sem = r.sem.map_or(String::new(), |x| format!(" ± {x:.4}"));
                format!("L/d = {}: {:.4}{sem} ({})", r.l_over_d, r.mean, r.replicas)
            })
            .collect();
        rates.push_str(&format!(
            "- e = {e}, φ = {phi} (Haff {:.4}): {}\n",
            crate::theory::haff::haff_rate(e),
            sizes.join("; ")
        ));
    }
    if !rates.is_empty() {
        s.push_str("\nCooling rate −d ln T/d cpp of the stable replicas per size (mean ± standard error, replicas):\n\n");
        s.push_str(&rates);
    }
    s
}

/// A rate's cell in the growth tables: `rate ± ci95 [from, to]`, the window in cpp or τ.
pub fn rate_cell(e: &RateCi, from: f64, to: f64) -> String {
    let ci = e.ci95.map_or("–".into(), |x| format!("{x:.4}"));
    format!("{:.4} ± {ci} [{from}, {to}]", e.rate)
}

/// The Markdown table of the growth rates beside theory: the per-replica fits (mean, std), the
/// pooled rate with its 95% CI ([`crate::scan::growth_pooled`]) and the theory, plain and with
/// the measured cooling rate.
pub fn growth_table(growth: &[GrowthPoint]) -> String {
    if growth.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "\nGrowth rates of unstable replicas (amplitude per cpp, ½ d ln X(1)/d cpp over the exponential window) beside theory s(k = 2π/L)/ω \
         (pooled: the replicas' mean curve of ln X(1) over the window rule's window on it [cpp], ± the 95% jackknife CI; aligned: the same with each replica shifted to cross its own floor + ½ rise at τ = 0 [window in τ, cpp]; regression: ln λ/τ of the propagator of the shell-1 amplitudes over every replica of the size [origins, cpp] τ, ± the 95% jackknife CI; ζ meas: theory with the stable replicas' cooling rate):\n\n\
         | e | phi | L/d | mode | unstable | fitted | mean | std | pooled ± 95% [window] | aligned ± 95% [τ window] | regression ± 95% [origins] τ | s std | s mod | s std, ζ meas | s mod, ζ meas |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let f = |v: Option<f64>| v.map_or("–".into(), |x| format!("{x:.4}"));
    for g in growth {
        let pooled = g.pooled.map_or("–".into(), |p| {
            let cell = rate_cell(&p.estimate, p.from_cpp, p.to_cpp);
            format!("{cell} ({})", p.replicas)
        });
        let aligned = g.pooled_aligned.map_or("–".into(), |p| {
            let cell = rate_cell(&p.estimate, p.from_tau, p.to_tau);
            format!("{cell} ({})", p.replicas)
        });
        let regression = g.regression.as_ref().map_or("–".into(), |r| {
            let w = r.window;
            let cell = rate_cell(&r.estimate, w.from_cpp, w.to_cpp);
            format!("{cell} {} ({})", w.tau, r.replicas)
        });
        let zeta = g.theory_measured_zeta;
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.4} | {:.4} | {} | {} |\n",
            g.e,
            g.phi,
            g.l_over_d,
            g.mode.name(),
            g.unstable,
            g.rates.len(),
            f(g.mean()),
            f(g.std()),
            pooled,
            aligned,
            regression,
            g.theory.0,
            g.theory.1,
            f(zeta.map(|z| z.0)),
            f(zeta.map(|z| z.1)),
        ));
    }
    s
}
