//! The figures of a scan's report, drawn by [`crate::plot::scan_figures`] from this module's
//! plain data: `critical.svg` with both modes, and per mode `critical-MODE` and `growth-MODE` as
//! SVG and PNG.

use std::path::Path;

use super::{theory_length, Built, Point};
use crate::plot::marks::Bound;
use crate::plot::scan_figures::{
    plot_critical, plot_growth, Caption, Critical, CriticalPoint, CrossingMark, FitMark, Growth,
    GrowthMark, RegressionMark, Variant,
};
use crate::plot::DrawResult;
use crate::scan::brackets::{Bracket, Mode, Replica, Status};
use crate::scan::growth::{theory_rate, GrowthPoint, LZero, PointCrossing};
use crate::scan::line::StoredLine;
use crate::scan::regression_sizes::RegressionPoint;
use crate::theory::Sonine;

/// Draw every figure of the report `built` of `lines` into `dir`.
pub fn write_figures(
    dir: &Path,
    built: &Built,
    lines: &[StoredLine],
) -> Result<(), crate::scan::ScanError> {
    let pts = &built.points;
    let records: Vec<Replica> = lines.iter().map(Replica::of).collect();
    let caption = Caption {
        engine: built.engine_words.clone(),
        replicas: pts.iter().map(|p| p.bracket.replicas).max().unwrap_or(0),
        cpp: built.report.cpp,
    };
    // The message names the file already (crate::plot::render).
    let fig = |r: DrawResult| r.map_err(crate::scan::ScanError::Figure);
    fig(plot(&dir.join("critical.svg"), pts, &Mode::BOTH, &caption))?;
    let mut pairs: Vec<(f64, f64)> = records.iter().map(|r| (r.e, r.phi)).collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    pairs.dedup();
    let sizes = records.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), r| {
        (lo.min(r.l_over_d), hi.max(r.l_over_d))
    });
    let sizes = if sizes.0.is_finite() {
        sizes
    } else {
        (3.0, 30.0)
    };
    for mode in Mode::BOTH {
        for ext in ["svg", "png"] {
            let name = format!("critical-{}.{ext}", mode.name());
            fig(plot(&dir.join(&name), pts, &[mode], &caption))?;
            let name = format!("growth-{}.{ext}", mode.name());
            let marks = growth_marks(&built.growth, mode);
            let crossings = crossing_marks(&built.crossings, mode);
            let (regression, regression_crossings) = regression_marks(&built.regression, mode);
            let theory = |e, phi, l, v| theory_rate(e, phi, l, mode, sonine(v));
            let figure = Growth {
                mode: mode.name(),
                field: if mode == Mode::Vortex { "P(1)" } else { "R(1)" },
                marks: &marks,
                crossings: &crossings,
                regression: &regression,
                regression_crossings: &regression_crossings,
                pairs: &pairs,
                sizes,
                theory: &theory,
                caption: &caption,
            };
            fig(plot_growth(&dir.join(&name), &figure))?;
        }
    }
    Ok(())
}

/// The theory's variant of a figure's.
fn sonine(v: Variant) -> Sonine {
    match v {
        Variant::Standard => Sonine::Standard,
        Variant::Modified => Sonine::Modified,
    }
}

/// The mode of a figure's mode name.
fn mode_named(name: &str) -> Mode {
    if name == Mode::Vortex.name() {
        Mode::Vortex
    } else {
        Mode::Cluster
    }
}

/// What a bracket says of its critical size, as the shared marks draw it.
fn bound_of(b: &Bracket) -> Option<Bound> {
    match (b.status, b.bounds.lower, b.bounds.upper) {
        (Status::Inconsistent, Some(lower), Some(upper)) => {
            Some(Bound::Inconsistent { lower, upper })
        }
        (_, Some(lower), Some(upper)) => Some(Bound::Between {
            lower,
            upper,
            critical: b.bounds.critical,
        }),
        (_, Some(lower), None) => Some(Bound::Above(lower)),
        (_, None, Some(upper)) => Some(Bound::Below(upper)),
        (_, None, None) => None,
    }
}

/// Draw the critical-size figure of `modes` into `path` (`.svg` or `.png`): both theory curves
/// per (e, mode), the brackets as bars, the logistic fits and the measured-ζ lengths.
pub fn plot(path: &Path, points: &[Point], modes: &[Mode], caption: &Caption) -> DrawResult {
    let marks: Vec<CriticalPoint> = points
        .iter()
        .map(|p| {
            let b = &p.bracket;
            CriticalPoint {
                e: b.bounds.e,
                phi: b.bounds.phi,
                mode: b.bounds.mode.name(),
                bound: bound_of(b),
                extent: [b.bounds.upper, b.bounds.lower, p.standard, p.modified],
                fit: p.fit.map(|f| FitMark {
                    l_half: f.l_half,
                    lower95: f.lower95,
                    upper95: f.upper95,
                }),
                measured_zeta: p.measured_zeta,
            }
        })
        .collect();
    let names: Vec<&'static str> = modes.iter().map(|m| m.name()).collect();
    let theory = |e, phi, mode: &str, v| theory_length(e, phi, mode_named(mode), sonine(v));
    plot_critical(
        path,
        &Critical {
            points: &marks,
            modes: &names,
            theory: &theory,
            caption,
        },
    )
}

/// The growth figure's marks of `mode`.
fn growth_marks(growth: &[GrowthPoint], mode: Mode) -> Vec<GrowthMark> {
    growth
        .iter()
        .filter(|g| g.mode == mode)
        .map(|g| GrowthMark {
            e: g.e,
            phi: g.phi,
            l_actual: g.l_actual,
            mean: g.mean(),
            std: g.std(),
            fitted: g.rates.len(),
            pooled: g.pooled.map(|p| (p.estimate.rate, p.estimate.ci95)),
            measured_zeta: g.theory_measured_zeta.map(|z| z.1),
        })
        .collect()
}

/// The growth figure's zero crossings of `mode`.
fn crossing_marks(crossings: &[PointCrossing], mode: Mode) -> Vec<CrossingMark> {
    crossings
        .iter()
        .filter(|c| c.2 == mode)
        .map(|c| crossing_mark(c.0, c.1, c.3.at))
        .collect()
}

/// The mark of a zero crossing at (e, φ): L₀ and the ends of its 95% interval.
fn crossing_mark(e: f64, phi: f64, at: LZero) -> CrossingMark {
    CrossingMark {
        e,
        phi,
        l_zero: at.l_zero,
        lower95: at.lower95,
        upper95: at.upper95,
    }
}

/// The growth figure's regression rates of `mode` at every size and their zero crossings.
fn regression_marks(
    points: &[RegressionPoint],
    mode: Mode,
) -> (Vec<RegressionMark>, Vec<CrossingMark>) {
    let here = || points.iter().filter(move |p| p.mode == mode);
    let marks = here()
        .flat_map(|p| {
            p.sizes.iter().map(|s| RegressionMark {
                e: p.e,
                phi: p.phi,
                l_actual: s.l_actual,
                rate: s.regression.estimate.rate,
                ci95: s.regression.estimate.ci95,
            })
        })
        .collect();
    let crossings = here()
        .filter_map(|p| {
            let z = p.crossing.as_ref()?;
            Some(crossing_mark(p.e, p.phi, z.at))
        })
        .collect();
    (marks, crossings)
}
