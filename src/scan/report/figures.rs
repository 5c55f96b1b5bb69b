//! The figures of a scan's report: the critical sizes per mode (the paper's Figs. 3–4) and the
//! measured growth rates beside theory, each as SVG and PNG, plus `critical.svg` with both modes.

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{theory_length, Built, Point};
use crate::plot::axes::{draw_mesh, AxisText, Scale};
use crate::plot::font::FAMILY;
use crate::plot::marks::{draw_bound, legend_entries, Bound, Drawn};
use crate::plot::{render, DrawResult, Figure};
use crate::scan::brackets::{Bracket, Mode, Replica, Status};
use crate::scan::growth::{theory_rate, GrowthPoint, PointCrossing};
use crate::scan::line::StoredLine;
use crate::theory::Sonine;

/// Draw every figure of the report `built` of `lines` into `dir`.
pub fn write_figures(
    dir: &Path,
    built: &Built,
    lines: &[StoredLine],
) -> Result<(), crate::scan::ScanError> {
    let pts = &built.points;
    let (growth, crossings) = (&built.growth, &built.crossings);
    let records: Vec<Replica> = lines.iter().map(Replica::of).collect();
    let cpp = built.report.cpp;
    let caption = Caption {
        engine: built.engine_words.clone(),
        replicas: pts.iter().map(|p| p.bracket.replicas).max().unwrap_or(0),
        cpp,
    };
    let fig = |name: &str, r: DrawResult| {
        r.map_err(|m| crate::scan::ScanError::Io {
            path: dir.join(name).display().to_string(),
            source: std::io::Error::other(m),
        })
    };
    fig(
        "critical.svg",
        plot(&dir.join("critical.svg"), pts, &Mode::BOTH, &caption),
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
            fig(&name, plot(&dir.join(&name), pts, &[mode], &caption))?;
            let name = format!("growth-{}.{ext}", mode.name());
            fig(
                &name,
                plot_growth(
                    &dir.join(&name),
                    (growth, crossings),
                    &pairs,
                    sizes,
                    mode,
                    &caption,
                ),
            )?;
        }
    }
    Ok(())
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
