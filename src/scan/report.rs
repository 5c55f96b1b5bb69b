//! `report.json` (docs/output-contract.md), the Markdown table and the figures of a scan, all rebuilt from
//! replicas.jsonl alone (so `merge` gives the same report as an unsharded scan): the critical
//! sizes per mode (the paper's Figs. 3–4) and the measured growth rates beside theory, each as
//! SVG and PNG, plus `critical.svg` with both modes; report.json adds `growth` (per (e, φ, L/d,
//! mode)) and `bisection` (runs against the full grid; `null` for a grid scan).
//!
//! Per (e, φ, mode): the bracket of [`super::brackets`], both Sonine variants' critical length,
//! and `agrees` per variant: the theory value lies inside [lower, upper] widened by one grid step
//! on each side (the step is the smallest spacing of that point's sizes; `null` unless bracketed).

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::{json, Value};

use super::bisect;
use super::brackets::{bracket, Bracket, Mode, Replica, Status};
use super::cooling::{self, SizeRate};
use super::fit::{self, Fit, PAPER_REPLICAS};
use super::growth::{self, theory_rate, GrowthPoint, PointCrossing, ZeroCrossing};
use crate::plot::axes::{draw_mesh, AxisText, Scale};
use crate::plot::font::FAMILY;
use crate::plot::marks::{draw_bound, legend_entries, Bound, Drawn};
use crate::plot::{render, DrawResult, Figure};
use crate::theory::{evaluate, Sonine};

/// One row of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// The bracket.
    pub bracket: Bracket,
    /// Standard-Sonine critical length (None: stable at every L).
    pub standard: Option<f64>,
    /// Modified-Sonine critical length.
    pub modified: Option<f64>,
    /// Smallest spacing of the sizes (the widening of `agrees`).
    pub step: Option<f64>,
    /// The R-independent threshold: the logistic fit of the unstable fraction ([`fit`]).
    pub fit: Option<Fit>,
    /// The stable replicas' cooling rate per size ([`cooling`]; filled by [`add_measured`]).
    pub cooling: Vec<SizeRate>,
    /// The measured-ζ theory's self-consistent critical length (standard, modified).
    pub measured_zeta: (Option<f64>, Option<f64>),
    /// The zero crossing of the fitted growth rates in L ([`growth::zero_crossing`]).
    pub zero_crossing: Option<ZeroCrossing>,
}

impl Point {
    /// Whether `theory` lies in the bracket widened by one grid step (None unless bracketed).
    pub fn agrees(&self, theory: Option<f64>) -> Option<bool> {
        let b = &self.bracket;
        if b.status != Status::Bracketed {
            return None;
        }
        let (lo, up, t) = (b.lower?, b.upper?, theory?);
        let w = self.step.unwrap_or(0.0);
        Some(t >= lo - w && t <= up + w)
    }
}

fn theory_length(e: f64, phi: f64, mode: Mode, sonine: Sonine) -> Option<f64> {
    let c = evaluate(e, phi, sonine);
    match mode {
        Mode::Vortex => c.l_vortex,
        Mode::Cluster => c.l_cluster,
    }
}

/// The points of a set of replicas: every (e, φ) in ascending order, vortex then cluster.
pub fn points(records: &[Replica]) -> Vec<Point> {
    let mut eps: Vec<(f64, f64)> = records.iter().map(|r| (r.e, r.phi)).collect();
    eps.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    eps.dedup();
    let mut out = Vec::new();
    for (e, phi) in eps {
        let here: Vec<&Replica> = records
            .iter()
            .filter(|r| r.e == e && r.phi == phi)
            .collect();
        let mut sizes: Vec<f64> = here.iter().map(|r| r.l_over_d).collect();
        sizes.sort_by(f64::total_cmp);
        sizes.dedup();
        let step = sizes
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.min(d))));
        for mode in Mode::BOTH {
            let bracket = bracket(e, phi, mode, &here);
            out.push(Point {
                fit: fit_of(&bracket),
                bracket,
                standard: theory_length(e, phi, mode, Sonine::Standard),
                modified: theory_length(e, phi, mode, Sonine::Modified),
                step,
                cooling: Vec::new(),
                measured_zeta: (None, None),
                zero_crossing: None,
            });
        }
    }
    out
}

/// The logistic fit of a bracket's counted sizes (those that pass the 85% rule).
fn fit_of(b: &Bracket) -> Option<Fit> {
    let counts: Vec<fit::Count> = b
        .fractions
        .iter()
        .filter(|f| !f.excluded)
        .map(|f| fit::Count {
            l: f.l_over_d,
            unstable: f.unstable,
            of: f.of,
        })
        .collect();
    fit::fit(&counts)
}

/// Fill each point's measured cooling rates, measured-ζ theory and growth-rate zero crossing
/// from the scan's lines.
pub fn add_measured(points: &mut [Point], lines: &[Value]) {
    let crossings = growth::zero_crossings(lines);
    for p in points.iter_mut() {
        p.zero_crossing = crossings
            .iter()
            .find(|c| (c.0, c.1, c.2) == (p.bracket.e, p.bracket.phi, p.bracket.mode))
            .map(|c| c.3);
        let (e, phi, mode) = (p.bracket.e, p.bracket.phi, p.bracket.mode);
        p.cooling = cooling::size_rates(lines, e, phi);
        let scope = crate::theory::measured::ZetaScope::default();
        let sc = |s| cooling::self_consistent(e, phi, mode, s, &p.cooling, scope);
        p.measured_zeta = (sc(Sonine::Standard), sc(Sonine::Modified));
    }
}

/// The grid a paper-protocol scan of this point would run: from its smallest to its largest
/// size in steps of its smallest spacing.
fn paper_grid(p: &Point) -> Vec<f64> {
    let sizes: Vec<f64> = p.bracket.fractions.iter().map(|f| f.l_over_d).collect();
    let (Some(&lo), Some(&hi), Some(step)) = (sizes.first(), sizes.last(), p.step) else {
        return sizes;
    };
    let k = ((hi - lo) / step).round() as usize;
    (0..=k).map(|i| lo + step * i as f64).collect()
}

/// The `fit` object of a point (`null` without a fit) and the bracket R = 50 would most likely
/// have drawn on [`paper_grid`].
fn fit_json(p: &Point) -> (Value, Value) {
    let Some(f) = p.fit else {
        return (Value::Null, Value::Null);
    };
    let fit = json!({
        "l_half": f.l_half,
        "l_half_lower95": f.lower95,
        "l_half_upper95": f.upper95,
        "width": f.width(),
    });
    let likely = fit::likely_bracket(&f, &paper_grid(p), PAPER_REPLICAS).map_or(
        Value::Null,
        |(lower, upper, prob)| {
            json!({"replicas": PAPER_REPLICAS, "lower": lower, "upper": upper, "probability": prob})
        },
    );
    (fit, likely)
}

/// `report.json`: `{"engine", "cpp", "points": [...]}` with the keys of docs/output-contract.md per point;
/// `excluded` lists the sizes that fail the 85% rule.
pub fn report_json(points: &[Point], engine: &str, cpp: Option<f64>) -> Value {
    let pts: Vec<Value> = points
        .iter()
        .map(|p| {
            let b = &p.bracket;
            let (fit, likely) = fit_json(p);
            json!({
                "e": b.e,
                "phi": b.phi,
                "mode": b.mode.name(),
                "lower": b.lower,
                "upper": b.upper,
                "critical": b.critical,
                "status": b.status.name(),
                "fractions": b.fractions.iter().map(|f| json!({
                    "l_over_d": f.l_over_d,
                    "unstable": f.unstable,
                    "of": f.of,
                    "ci95": [f.ci95.0, f.ci95.1],
                    "runs": f.runs,
                    "excluded": f.excluded,
                    "complete": f.complete,
                })).collect::<Vec<_>>(),
                "theory": {
                    "standard": p.standard,
                    "modified": p.modified,
                    "measured_zeta": {"standard": p.measured_zeta.0, "modified": p.measured_zeta.1},
                },
                "agrees": {"standard": p.agrees(p.standard), "modified": p.agrees(p.modified)},
                "fit": fit,
                "paper_bracket_r50": likely,
                "cooling": cooling::rates_json(&p.cooling),
                "zero_crossing": p.zero_crossing.map_or(Value::Null, ZeroCrossing::to_json),
                "grid_step": p.step,
                "replicas": b.replicas,
                "runs": b.runs,
                "excluded": b.fractions.iter().filter(|f| f.excluded).map(|f| f.l_over_d).collect::<Vec<_>>(),
            })
        })
        .collect();
    json!({
        "engine": engine,
        "cpp": cpp,
        "version": crate::protocol::output::VERSION,
        "git_rev": crate::protocol::output::git_rev(),
        "points": pts,
    })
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
            b.e,
            b.phi,
            b.mode.name(),
            b.replicas,
            opt(b.lower),
            opt(b.upper),
            opt(b.critical),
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
        let (fit, likely) = fit_json(p);
        let half = if fit.is_null() {
            "–".to_string()
        } else {
            format!(
                "{} [{}, {}]",
                f(fit["l_half"].as_f64()),
                f(fit["l_half_lower95"].as_f64()),
                f(fit["l_half_upper95"].as_f64())
            )
        };
        let likely = if likely.is_null() {
            "–".to_string()
        } else {
            format!(
                "[{}, {}] ({:.2})",
                f(likely["lower"].as_f64()),
                f(likely["upper"].as_f64()),
                likely["probability"].as_f64().unwrap_or(0.0)
            )
        };
        let zero = p.zero_crossing.map_or("–".to_string(), |z| {
            format!("{} [{}, {}]", f(Some(z.l_zero)), f(z.lower95), f(z.upper95))
        });
        s.push_str(&format!(
            "| {} | {} | {} | [{}, {}] | {half} | {} | {likely} | {} | {} | {} | {} | {zero} |\n",
            b.e,
            b.phi,
            b.mode.name(),
            f(b.lower),
            f(b.upper),
            f(fit["width"].as_f64()),
            f(p.standard),
            f(p.modified),
            f(p.measured_zeta.0),
            f(p.measured_zeta.1),
        ));
    }
    let mut seen: Vec<(f64, f64)> = Vec::new();
    let mut rates = String::new();
    for p in points {
        let (e, phi) = (p.bracket.e, p.bracket.phi);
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

/// Line colours, one per e (and mode in the combined figure).
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(60, 60, 60),
];

/// What the captions say about the runs.
#[derive(Debug, Clone)]
pub struct Caption {
    /// Engine name (with softness for dem).
    pub engine: String,
    /// Replicas per size (the most at any size).
    pub replicas: usize,
    /// Final cpp.
    pub cpp: Option<f64>,
}

impl Caption {
    fn text(&self) -> String {
        let cpp = self.cpp.map_or(String::new(), |c| format!(", {c} cpp"));
        format!("{}, R = {}{cpp}", self.engine, self.replicas)
    }
}

/// The critical-size figure of some modes.
struct CriticalFigure<'a> {
    points: &'a [Point],
    modes: &'a [Mode],
    caption: &'a Caption,
}

impl Figure for CriticalFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 700)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        draw_critical(root, self.points, self.modes, self.caption)
    }
}

/// The growth-rate figure of one mode.
struct GrowthFigure<'a> {
    growth: &'a [GrowthPoint],
    crossings: &'a [PointCrossing],
    pairs: &'a [(f64, f64)],
    sizes: (f64, f64),
    mode: Mode,
    caption: &'a Caption,
}

impl Figure for GrowthFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 700)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        draw_growth(
            root,
            self.growth,
            self.crossings,
            self.pairs,
            self.sizes,
            self.mode,
            self.caption,
        )
    }
}

/// What a bracket says of its critical size, as the shared marks draw it.
fn bound_of(b: &Bracket) -> Option<Bound> {
    match (b.status, b.lower, b.upper) {
        (Status::Inconsistent, Some(lower), Some(upper)) => {
            Some(Bound::Inconsistent { lower, upper })
        }
        (_, Some(lower), Some(upper)) => Some(Bound::Between {
            lower,
            upper,
            critical: b.critical,
        }),
        (_, Some(lower), None) => Some(Bound::Above(lower)),
        (_, None, Some(upper)) => Some(Bound::Below(upper)),
        (_, None, None) => None,
    }
}

/// Draw critical L/d against φ for `modes` (the paper's Figs. 3–4): both theory curves per
/// (e, mode), solid modified and dashed standard as in the paper, and the MD brackets as bars
/// from lower to upper with a dot at the critical value.
fn draw_critical<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    points: &[Point],
    modes: &[Mode],
    caption: &Caption,
) -> DrawResult {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let points: Vec<&Point> = points
        .iter()
        .filter(|p| modes.contains(&p.bracket.mode))
        .collect();
    let mut es: Vec<f64> = points.iter().map(|p| p.bracket.e).collect();
    es.sort_by(f64::total_cmp);
    es.dedup();
    let phi_max = points.iter().map(|p| p.bracket.phi).fold(0.0, f64::max);
    let phi_min = points
        .iter()
        .map(|p| p.bracket.phi)
        .fold(f64::INFINITY, f64::min);
    let x0 = if phi_min.is_finite() {
        (0.5 * phi_min).max(0.005)
    } else {
        0.005
    };
    let x1 = (phi_max * 1.25).max(x0 + 0.05);
    let curve = |e: f64, mode: Mode, s: Sonine| -> Vec<(f64, f64)> {
        (0..=100)
            .map(|i| x0 + (x1 - x0) * i as f64 / 100.0)
            .filter_map(|phi| theory_length(e, phi, mode, s).map(|l| (phi, l)))
            .filter(|p| p.1.is_finite())
            .collect()
    };
    let ymax: f64 = points
        .iter()
        .flat_map(|p| [p.bracket.upper, p.bracket.lower, p.standard, p.modified])
        .flatten()
        .fold(0.0, f64::max);
    let ymax = if ymax > 0.0 { ymax * 1.5 } else { 10.0 };
    // Curve points above the frame are dropped (plotters would draw them along its top edge).
    let curve = |e: f64, mode: Mode, s: Sonine| -> Vec<(f64, f64)> {
        curve(e, mode, s)
            .into_iter()
            .filter(|p| p.1 <= ymax)
            .collect()
    };
    let what = match modes {
        [Mode::Vortex] => "L_vortex/d",
        [Mode::Cluster] => "L_cluster/d",
        _ => "Critical L/d",
    };
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("{what}: MD brackets ({}) and theory", caption.text()),
            (FAMILY, 22),
        )
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, 0.0..ymax)
        .map_err(err)?;
    draw_mesh(
        &mut chart,
        ("solids fraction φ", Scale::Linear),
        ("critical L/d (particle diameters)", Scale::Linear),
        AxisText {
            desc: 20,
            labels: 16,
        },
    )?;
    let mut drawn = Drawn::default();
    let mut k = 0;
    for &e in &es {
        for &mode in modes {
            let color = PALETTE[k % PALETTE.len()];
            k += 1;
            for (s, dashed) in [(Sonine::Standard, true), (Sonine::Modified, false)] {
                let pts = curve(e, mode, s);
                let label = format!("{} e = {e}, {} Sonine", mode.name(), s.name());
                if dashed {
                    chart
                        .draw_series(DashedLineSeries::new(pts, 8, 5, color.stroke_width(2)))
                        .map_err(err)?
                        .label(label)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 8, y)], color.stroke_width(2))
                        });
                } else {
                    chart
                        .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                        .map_err(err)?
                        .label(label)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 21, y)], color.stroke_width(2))
                        });
                }
            }
            // Vortex bars left of φ, cluster bars right of it, so both fit in the combined plot.
            let dx = match (modes.len(), mode) {
                (1, _) => 0.0,
                (_, Mode::Vortex) => -0.002,
                _ => 0.002,
            };
            for p in points
                .iter()
                .filter(|p| p.bracket.e == e && p.bracket.mode == mode)
            {
                if let Some(bound) = bound_of(&p.bracket) {
                    draw_bound(&mut chart, p.bracket.phi + dx, bound, color, &mut drawn)?;
                }
            }
            draw_fit_markers(&mut chart, &points, e, mode, color, dx)?;
        }
    }
    legend_entries(&mut chart, drawn)?;
    crate::plot::font::draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 14, 0.85)?;
    Ok(())
}

/// The fit and measured-ζ markers of one (e, mode) on a critical-size chart, beside the
/// bracket bar at φ + `dx`: the logistic fit's L½ as a cross with its 95% interval as a thin
/// bar, and the measured-ζ lengths as triangles (modified Sonine filled, standard hollow).
fn draw_fit_markers<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    points: &[&Point],
    e: f64,
    mode: Mode,
    color: RGBColor,
    dx: f64,
) -> DrawResult {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let here: Vec<&&Point> = points
        .iter()
        .filter(|p| p.bracket.e == e && p.bracket.mode == mode)
        .collect();
    // One legend entry per marker kind (an empty series carries the label).
    if here.iter().any(|p| p.fit.is_some()) {
        chart
            .draw_series(std::iter::empty::<Cross<(f64, f64), i32>>())
            .map_err(err)?
            .label(format!(
                "{} e = {e}, L½ of the logistic fit (95%)",
                mode.name()
            ))
            .legend(move |(x, y)| Cross::new((x + 10, y), 5, color.stroke_width(2)));
    }
    if here.iter().any(|p| p.measured_zeta.1.is_some()) {
        chart
            .draw_series(std::iter::empty::<TriangleMarker<(f64, f64), i32>>())
            .map_err(err)?
            .label(format!(
                "{} e = {e}, modified Sonine with measured ζ",
                mode.name()
            ))
            .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 5, color.filled()));
    }
    if here.iter().any(|p| p.measured_zeta.0.is_some()) {
        chart
            .draw_series(std::iter::empty::<TriangleMarker<(f64, f64), i32>>())
            .map_err(err)?
            .label(format!(
                "{} e = {e}, standard Sonine with measured ζ",
                mode.name()
            ))
            .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 5, color.stroke_width(1)));
    }
    for p in here {
        let x = p.bracket.phi + dx + if dx < 0.0 { -0.001 } else { 0.001 };
        if let Some(f) = p.fit {
            if let (Some(lo), Some(up)) = (f.lower95, f.upper95) {
                chart
                    .draw_series([PathElement::new(
                        vec![(x, lo), (x, up)],
                        color.stroke_width(1),
                    )])
                    .map_err(err)?;
            }
            chart
                .draw_series([Cross::new((x, f.l_half), 5, color.stroke_width(2))])
                .map_err(err)?;
        }
        if let Some(l) = p.measured_zeta.1 {
            chart
                .draw_series([TriangleMarker::new((x, l), 5, color.filled())])
                .map_err(err)?;
        }
        if let Some(l) = p.measured_zeta.0 {
            chart
                .draw_series([TriangleMarker::new((x, l), 5, color.stroke_width(1))])
                .map_err(err)?;
        }
    }
    Ok(())
}

/// Draw the critical-size figure of `modes` into `path` (`.svg` or `.png`).
pub fn plot(path: &Path, points: &[Point], modes: &[Mode], caption: &Caption) -> DrawResult {
    render(
        path,
        &CriticalFigure {
            points,
            modes,
            caption,
        },
    )
}

/// Draw the measured growth rates of `mode` against L/d (mean ± standard deviation over the
/// fitted replicas of each size) beside the theory's s(2π/L)/ω of both variants per (e, φ).
fn draw_growth<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    growth: &[GrowthPoint],
    crossings: &[PointCrossing],
    pairs: &[(f64, f64)],
    sizes: (f64, f64),
    mode: Mode,
    caption: &Caption,
) -> DrawResult {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let here: Vec<&GrowthPoint> = growth.iter().filter(|g| g.mode == mode).collect();
    let (x0, x1) = (0.8 * sizes.0, 1.2 * sizes.1);
    let curve = |e: f64, phi: f64, s: Sonine| -> Vec<(f64, f64)> {
        (0..=120)
            .map(|i| x0 + (x1 - x0) * i as f64 / 120.0)
            .map(|l| (l, theory_rate(e, phi, l, mode, s)))
            .filter(|p| p.1.is_finite())
            .collect()
    };
    let mut ys: Vec<f64> = Vec::new();
    for &(e, phi) in pairs {
        ys.extend(curve(e, phi, Sonine::Modified).iter().map(|p| p.1));
        ys.extend(curve(e, phi, Sonine::Standard).iter().map(|p| p.1));
    }
    for g in &here {
        if let Some(m) = g.mean() {
            let sd = g.std().unwrap_or(0.0);
            ys.extend([m - sd, m + sd]);
        }
    }
    let ymax = ys.iter().copied().fold(0.01f64, f64::max) * 1.2;
    let ymin = ys.iter().copied().fold(0.0f64, f64::min).max(-ymax);
    // Curve points outside the frame are dropped (plotters would draw them along its edge).
    let curve = |e: f64, phi: f64, s: Sonine| -> Vec<(f64, f64)> {
        curve(e, phi, s)
            .into_iter()
            .filter(|p| p.1 >= ymin && p.1 <= ymax)
            .collect()
    };
    let fitted: usize = here.iter().map(|g| g.rates.len()).sum();
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "{} growth rate: {fitted} fitted unstable replicas ({}) and theory",
                mode.name(),
                caption.text()
            ),
            (FAMILY, 22),
        )
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, ymin..ymax)
        .map_err(err)?;
    let field = if mode == Mode::Vortex { "P(1)" } else { "R(1)" };
    draw_mesh(
        &mut chart,
        ("box size L/d (particle diameters)", Scale::Linear),
        (
            &format!("amplitude growth per cpp, ½ d ln {field}/d cpp"),
            Scale::Linear,
        ),
        AxisText {
            desc: 18,
            labels: 16,
        },
    )?;
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(x0, 0.0), (x1, 0.0)],
            BLACK.stroke_width(1),
        )))
        .map_err(err)?;
    for (k, &(e, phi)) in pairs.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(
                curve(e, phi, Sonine::Modified),
                color.stroke_width(2),
            ))
            .map_err(err)?
            .label(format!("e = {e}, φ = {phi}, modified Sonine"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 21, y)], color.stroke_width(2))
            });
        chart
            .draw_series(DashedLineSeries::new(
                curve(e, phi, Sonine::Standard),
                8,
                5,
                color.stroke_width(2),
            ))
            .map_err(err)?
            .label(format!("e = {e}, φ = {phi}, standard Sonine"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 8, y)], color.stroke_width(2))
            });
        for g in here.iter().filter(|g| g.e == e && g.phi == phi) {
            let Some(m) = g.mean() else { continue };
            let sd = g.std().unwrap_or(0.0);
            let x = g.l_actual;
            chart
                .draw_series([PathElement::new(
                    vec![(x, m - sd), (x, m + sd)],
                    color.stroke_width(2),
                )])
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Circle::new((x, m), 4, color.filled())))
                .map_err(err)?;
        }
    }
    draw_zero_crossings(&mut chart, crossings, pairs, mode, (x0, x1))?;
    crate::plot::font::draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, 14, 0.85)?;
    Ok(())
}

/// The zero crossings of the fitted growth rates of `mode` on the growth chart: a diamond at
/// (L₀, 0) with its 95% interval as a horizontal bar (clipped to the frame [x0, x1]).
fn draw_zero_crossings<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    crossings: &[PointCrossing],
    pairs: &[(f64, f64)],
    mode: Mode,
    (x0, x1): (f64, f64),
) -> DrawResult {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    for (k, &(e, phi)) in pairs.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        for c in crossings
            .iter()
            .filter(|c| c.0 == e && c.1 == phi && c.2 == mode)
        {
            let z = c.3;
            let lo = z.lower95.unwrap_or(x0).max(x0);
            let up = z.upper95.unwrap_or(x1).min(x1);
            if lo < up {
                chart
                    .draw_series([PathElement::new(
                        vec![(lo, 0.0), (up, 0.0)],
                        color.stroke_width(3),
                    )])
                    .map_err(err)?;
            }
            if z.l_zero >= x0 && z.l_zero <= x1 {
                chart
                    .draw_series([EmptyElement::at((z.l_zero, 0.0))
                        + Polygon::new(vec![(0, -7), (7, 0), (0, 7), (-7, 0)], color.filled())])
                    .map_err(err)?;
            }
        }
    }
    Ok(())
}

/// Draw the growth-rate figure of `mode` into `path` (`.svg` or `.png`).
pub fn plot_growth(
    path: &Path,
    (growth, crossings): (&[GrowthPoint], &[PointCrossing]),
    pairs: &[(f64, f64)],
    sizes: (f64, f64),
    mode: Mode,
    caption: &Caption,
) -> DrawResult {
    render(
        path,
        &GrowthFigure {
            growth,
            crossings,
            pairs,
            sizes,
            mode,
            caption,
        },
    )
}

/// The bisection summary of `report.json` (`null` for a full grid): per point the sizes visited,
/// the runs, and the runs of the full grid at the tolerance's spacing between the same ends
/// ([`bisect::full_grid_runs`]), with the totals.
pub fn bisection_json(lines: &[Value]) -> Value {
    let mut pts: Vec<(f64, f64, Value)> = Vec::new();
    for v in lines {
        let plan = &v["plan"];
        if plan["kind"] != "bisect" {
            continue;
        }
        let (Some(e), Some(phi)) = (v["e"].as_f64(), v["phi"].as_f64()) else {
            continue;
        };
        if !pts.iter().any(|p| p.0 == e && p.1 == phi) {
            pts.push((e, phi, plan.clone()));
        }
    }
    if pts.is_empty() {
        return Value::Null;
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let (mut runs_all, mut full_all) = (0usize, 0usize);
    let mut out = Vec::new();
    for (e, phi, plan) in pts {
        let here: Vec<&Value> = lines
            .iter()
            .filter(|v| v["e"].as_f64() == Some(e) && v["phi"].as_f64() == Some(phi))
            .collect();
        let mut sizes: Vec<f64> = here.iter().filter_map(|v| v["l_over_d"].as_f64()).collect();
        sizes.sort_by(f64::total_cmp);
        sizes.dedup();
        let ends = (
            plan["lo"].as_f64().unwrap_or(0.0),
            plan["hi"].as_f64().unwrap_or(0.0),
        );
        let tol = bisect::Tolerance::parse(plan["tolerance"].as_str().unwrap_or("1"))
            .unwrap_or(bisect::Tolerance::Absolute(1.0));
        let r = plan["replicas"].as_u64().unwrap_or(0) as usize;
        let full = bisect::full_grid_runs(ends, tol, r);
        runs_all += here.len();
        full_all += full;
        out.push(json!({
            "e": e,
            "phi": phi,
            "lo": ends.0,
            "hi": ends.1,
            "tolerance": tol.text(),
            "early_stop": plan["early_stop"],
            // The modes that steered (plans before `--modes` had both).
            "modes": if plan["modes"].is_array() { plan["modes"].clone() } else { json!(["vortex", "cluster"]) },
            "replicas": r,
            "sizes": sizes,
            "runs": here.len(),
            "full_grid_runs": full,
            "saved": full as i64 - here.len() as i64,
        }));
    }
    json!({
        "points": out,
        "runs": runs_all,
        "full_grid_runs": full_all,
        "saved": full_all as i64 - runs_all as i64,
    })
}

/// The Markdown table of the growth rates beside theory.
pub fn growth_table(growth: &[GrowthPoint]) -> String {
    if growth.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "\nGrowth rates of unstable replicas (amplitude per cpp, ½ d ln X(1)/d cpp over the exponential window) beside theory s(k = 2π/L)/ω:\n\n\
         | e | phi | L/d | mode | unstable | fitted | mean | std | s std | s mod |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    let f = |v: Option<f64>| v.map_or("–".into(), |x| format!("{x:.4}"));
    for g in growth {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.4} | {:.4} |\n",
            g.e,
            g.phi,
            g.l_over_d,
            g.mode.name(),
            g.unstable,
            g.rates.len(),
            f(g.mean()),
            f(g.std()),
            g.theory.0,
            g.theory.1
        ));
    }
    s
}

/// The figures a scan folder gets.
pub const FIGURES: [&str; 7] = [
    "critical.svg",
    "critical-vortex.svg",
    "critical-vortex.png",
    "critical-cluster.svg",
    "critical-cluster.png",
    "growth-vortex.svg",
    "growth-cluster.svg",
];

/// Rebuild `report.json`, `report.md` and the figures (`critical.svg` with both modes,
/// `critical-vortex.svg/.png`, `critical-cluster.svg/.png`, `growth-vortex.svg/.png`,
/// `growth-cluster.svg/.png`) in `dir` from `lines`; returns the Markdown.
pub fn write_all(dir: &Path, lines: &[Value]) -> Result<String, super::ScanError> {
    let records: Vec<Replica> = lines
        .iter()
        .filter_map(|v| Replica::from_json(v).ok())
        .collect();
    let first = lines.first();
    let engine = first
        .and_then(|v| v["engine"].as_str())
        .unwrap_or("edmd")
        .to_string();
    let engine_words = match first.and_then(|v| v["softness"].as_f64()) {
        Some(eps) if engine != "edmd" => format!(
            "{engine}, ε = {eps}, S = {}, {}",
            first.map_or(Value::Null, |v| v["steps_per_contact"].clone()),
            first.and_then(|v| v["precision"].as_str()).unwrap_or("?")
        ),
        _ => engine.clone(),
    };
    let cpp = records.first().map(|r| r.cpp_target);
    let mut pts = points(&records);
    add_measured(&mut pts, lines);
    let growth = growth::points(lines);
    let crossings = growth::zero_crossings(lines);
    let io = |p: &Path| {
        let p = p.display().to_string();
        move |source| super::ScanError::Io { path: p, source }
    };
    let mut report = report_json(&pts, &engine, cpp);
    let bisection = bisection_json(lines);
    if let Value::Object(m) = &mut report {
        m.insert(
            "growth".into(),
            Value::Array(growth.iter().map(GrowthPoint::to_json).collect()),
        );
        m.insert("bisection".into(), bisection.clone());
    }
    let path = dir.join("report.json");
    let text = serde_json::to_string_pretty(&report).unwrap_or_default() + "\n";
    std::fs::write(&path, text).map_err(io(&path))?;
    let mut t = table(&pts);
    if !bisection.is_null() {
        t.push_str(&format!(
            "\nBisection: {} replica runs against {} for the full grid at the tolerance's spacing ({} saved).\n",
            bisection["runs"], bisection["full_grid_runs"], bisection["saved"]
        ));
        for p in bisection["points"].as_array().into_iter().flatten() {
            let modes: Vec<&str> = p["modes"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(Value::as_str)
                .collect();
            if modes.len() < 2 {
                t.push_str(&format!(
                    "At e = {}, phi = {} only {} steered the bisection: the other mode's bracket is not narrowed to the tolerance.\n",
                    p["e"],
                    p["phi"],
                    modes.join(", ")
                ));
            }
        }
    }
    t.push_str(&thresholds_table(&pts));
    t.push_str(&growth_table(&growth));
    let path = dir.join("report.md");
    std::fs::write(&path, &t).map_err(io(&path))?;
    let caption = Caption {
        engine: engine_words,
        replicas: pts.iter().map(|p| p.bracket.replicas).max().unwrap_or(0),
        cpp,
    };
    let fig = |name: &str, r: DrawResult| {
        r.map_err(|m| super::ScanError::Io {
            path: dir.join(name).display().to_string(),
            source: std::io::Error::other(m),
        })
    };
    fig(
        "critical.svg",
        plot(&dir.join("critical.svg"), &pts, &Mode::BOTH, &caption),
    )?;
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
            fig(&name, plot(&dir.join(&name), &pts, &[mode], &caption))?;
            let name = format!("growth-{}.{ext}", mode.name());
            fig(
                &name,
                plot_growth(
                    &dir.join(&name),
                    (&growth, &crossings),
                    &pairs,
                    sizes,
                    mode,
                    &caption,
                ),
            )?;
        }
    }
    Ok(t)
}
