//! The figures of a scan's report, from plain data (what the scan measured and a function for
//! the theory curves; plot/ knows no scan type): the critical sizes against φ per mode (the
//! paper's Figs. 3–4, [`Critical`]) and the measured growth rates against L/d beside theory
//! ([`Growth`]).

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::axes::{draw_mesh, AxisText, Scale};
use super::font::FAMILY;
use super::marks::{draw_bound, legend_entries, Bound, Drawn};
use super::{render, DrawResult, Figure};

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
    /// The caption's words: engine, R, cpp.
    pub fn text(&self) -> String {
        let cpp = self.cpp.map_or(String::new(), |c| format!(", {c} cpp"));
        format!("{}, R = {}{cpp}", self.engine, self.replicas)
    }
}

/// A Sonine variant of the theory, as the figures draw it: modified solid, standard dashed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// Standard Sonine (dashed).
    Standard,
    /// Modified Sonine (solid).
    Modified,
}

impl Variant {
    /// The legend's name.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Standard => "standard",
            Variant::Modified => "modified",
        }
    }
}

/// The logistic fit's L½ with its 95% interval (d).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitMark {
    /// L½.
    pub l_half: f64,
    /// Lower end of the interval (`None`: unbounded).
    pub lower95: Option<f64>,
    /// Upper end.
    pub upper95: Option<f64>,
}

/// One (e, φ, mode) of a critical-size figure.
#[derive(Debug, Clone, PartialEq)]
pub struct CriticalPoint {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// The mode's name (one of the figure's `modes`).
    pub mode: &'static str,
    /// What the replicas say of the critical size.
    pub bound: Option<Bound>,
    /// The bracket's ends and both theories' lengths: what the frame must show.
    pub extent: [Option<f64>; 4],
    /// The logistic fit.
    pub fit: Option<FitMark>,
    /// The measured-ζ lengths (standard, modified).
    pub measured_zeta: (Option<f64>, Option<f64>),
}

/// The theory's critical length at (e, φ) of a mode in a variant (`None`: stable at every L).
pub type CriticalTheory<'a> = &'a dyn Fn(f64, f64, &str, Variant) -> Option<f64>;

/// A critical-size figure: L/d against φ for `modes` (the paper's Figs. 3–4).
pub struct Critical<'a> {
    /// The points (those of other modes are left out).
    pub points: &'a [CriticalPoint],
    /// The modes drawn, by name; in a figure of two, the first's bars left of φ.
    pub modes: &'a [&'static str],
    /// The theory curves.
    pub theory: CriticalTheory<'a>,
    /// The caption's words.
    pub caption: &'a Caption,
}

impl Figure for Critical<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 700)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        draw_critical(root, self)
    }
}

/// The measured growth rates of one (e, φ, L/d) of a growth figure's mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrowthMark {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// Mean actual box side (the x of the mark).
    pub l_actual: f64,
    /// Mean fitted rate (`None`: none fitted).
    pub mean: Option<f64>,
    /// Their standard deviation.
    pub std: Option<f64>,
    /// Rates fitted.
    pub fitted: usize,
}

/// The zero crossing of one (e, φ)'s fitted rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrossingMark {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// L/d of the crossing.
    pub l_zero: f64,
    /// Its 95% interval's lower end.
    pub lower95: Option<f64>,
    /// Its upper end.
    pub upper95: Option<f64>,
}

/// The theory's growth rate per cpp at (e, φ, L/d) in a variant.
pub type GrowthTheory<'a> = &'a dyn Fn(f64, f64, f64, Variant) -> f64;

/// A growth-rate figure of one mode against L/d.
pub struct Growth<'a> {
    /// The mode's name.
    pub mode: &'a str,
    /// The field whose growth is fitted (`P(1)`, `R(1)`).
    pub field: &'a str,
    /// The measured rates of this mode.
    pub marks: &'a [GrowthMark],
    /// The zero crossings of this mode.
    pub crossings: &'a [CrossingMark],
    /// Every (e, φ) of the scan, ascending: one colour each.
    pub pairs: &'a [(f64, f64)],
    /// The scan's smallest and largest L/d.
    pub sizes: (f64, f64),
    /// The theory curves.
    pub theory: GrowthTheory<'a>,
    /// The caption's words.
    pub caption: &'a Caption,
}

impl Figure for Growth<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 700)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        draw_growth(root, self)
    }
}

/// Draw critical L/d against φ for `modes` (the paper's Figs. 3–4): both theory curves per
/// (e, mode), solid modified and dashed standard as in the paper, and the MD brackets as bars
/// from lower to upper with a dot at the critical value.
fn draw_critical<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Critical) -> DrawResult {
    let (modes, caption) = (c.modes, c.caption);
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let points: Vec<&CriticalPoint> = c
        .points
        .iter()
        .filter(|p| modes.contains(&p.mode))
        .collect();
    let mut es: Vec<f64> = points.iter().map(|p| p.e).collect();
    es.sort_by(f64::total_cmp);
    es.dedup();
    let phi_max = points.iter().map(|p| p.phi).fold(0.0, f64::max);
    let phi_min = points.iter().map(|p| p.phi).fold(f64::INFINITY, f64::min);
    let x0 = if phi_min.is_finite() {
        (0.5 * phi_min).max(0.005)
    } else {
        0.005
    };
    let x1 = (phi_max * 1.25).max(x0 + 0.05);
    let curve = |e: f64, mode: &str, s: Variant| -> Vec<(f64, f64)> {
        (0..=100)
            .map(|i| x0 + (x1 - x0) * i as f64 / 100.0)
            .filter_map(|phi| (c.theory)(e, phi, mode, s).map(|l| (phi, l)))
            .filter(|p| p.1.is_finite())
            .collect()
    };
    let ymax: f64 = points
        .iter()
        .flat_map(|p| p.extent)
        .flatten()
        .fold(0.0, f64::max);
    let ymax = if ymax > 0.0 { ymax * 1.5 } else { 10.0 };
    // Curve points above the frame are dropped (plotters would draw them along its top edge).
    let curve = |e: f64, mode: &str, s: Variant| -> Vec<(f64, f64)> {
        curve(e, mode, s)
            .into_iter()
            .filter(|p| p.1 <= ymax)
            .collect()
    };
    let what = match modes {
        [mode] => format!("L_{mode}/d"),
        _ => "Critical L/d".to_string(),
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
        for (m, &mode) in modes.iter().enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            k += 1;
            for (s, dashed) in [(Variant::Standard, true), (Variant::Modified, false)] {
                let pts = curve(e, mode, s);
                let label = format!("{mode} e = {e}, {} Sonine", s.name());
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
            // The first mode's bars (vortices) left of φ, the second's right of it, so both fit
            // in the combined plot.
            let dx = match (modes.len(), m) {
                (1, _) => 0.0,
                (_, 0) => -0.002,
                _ => 0.002,
            };
            for p in points.iter().filter(|p| p.e == e && p.mode == mode) {
                if let Some(bound) = p.bound {
                    draw_bound(&mut chart, p.phi + dx, bound, color, &mut drawn)?;
                }
            }
            draw_fit_markers(&mut chart, &points, e, mode, color, dx)?;
        }
    }
    legend_entries(&mut chart, drawn)?;
    super::font::draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 14, 0.85)?;
    Ok(())
}

/// The fit and measured-ζ markers of one (e, mode) on a critical-size chart, beside the
/// bracket bar at φ + `dx`: the logistic fit's L½ as a cross with its 95% interval as a thin
/// bar, and the measured-ζ lengths as triangles (modified Sonine filled, standard hollow).
fn draw_fit_markers<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    points: &[&CriticalPoint],
    e: f64,
    mode: &str,
    color: RGBColor,
    dx: f64,
) -> DrawResult {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let here: Vec<&&CriticalPoint> = points
        .iter()
        .filter(|p| p.e == e && p.mode == mode)
        .collect();
    // One legend entry per marker kind (an empty series carries the label).
    if here.iter().any(|p| p.fit.is_some()) {
        chart
            .draw_series(std::iter::empty::<Cross<(f64, f64), i32>>())
            .map_err(err)?
            .label(format!("{} e = {e}, L½ of the logistic fit (95%)", mode))
            .legend(move |(x, y)| Cross::new((x + 10, y), 5, color.stroke_width(2)));
    }
    if here.iter().any(|p| p.measured_zeta.1.is_some()) {
        chart
            .draw_series(std::iter::empty::<TriangleMarker<(f64, f64), i32>>())
            .map_err(err)?
            .label(format!("{} e = {e}, modified Sonine with measured ζ", mode))
            .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 5, color.filled()));
    }
    if here.iter().any(|p| p.measured_zeta.0.is_some()) {
        chart
            .draw_series(std::iter::empty::<TriangleMarker<(f64, f64), i32>>())
            .map_err(err)?
            .label(format!("{} e = {e}, standard Sonine with measured ζ", mode))
            .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 5, color.stroke_width(1)));
    }
    for p in here {
        let x = p.phi + dx + if dx < 0.0 { -0.001 } else { 0.001 };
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

/// Draw a critical-size figure into `path` (`.svg` or `.png`).
pub fn plot_critical(path: &Path, figure: &Critical) -> DrawResult {
    render(path, figure)
}

/// Draw the measured growth rates of `mode` against L/d (mean ± standard deviation over the
/// fitted replicas of each size) beside the theory's s(2π/L)/ω of both variants per (e, φ).
fn draw_growth<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, g: &Growth) -> DrawResult {
    let (pairs, mode, caption) = (g.pairs, g.mode, g.caption);
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let here: Vec<&GrowthMark> = g.marks.iter().collect();
    let (x0, x1) = (0.8 * g.sizes.0, 1.2 * g.sizes.1);
    let curve = |e: f64, phi: f64, s: Variant| -> Vec<(f64, f64)> {
        (0..=120)
            .map(|i| x0 + (x1 - x0) * i as f64 / 120.0)
            .map(|l| (l, (g.theory)(e, phi, l, s)))
            .filter(|p| p.1.is_finite())
            .collect()
    };
    let mut ys: Vec<f64> = Vec::new();
    for &(e, phi) in pairs {
        ys.extend(curve(e, phi, Variant::Modified).iter().map(|p| p.1));
        ys.extend(curve(e, phi, Variant::Standard).iter().map(|p| p.1));
    }
    for g in &here {
        if let Some(m) = g.mean {
            let sd = g.std.unwrap_or(0.0);
            ys.extend([m - sd, m + sd]);
        }
    }
    let ymax = ys.iter().copied().fold(0.01f64, f64::max) * 1.2;
    let ymin = ys.iter().copied().fold(0.0f64, f64::min).max(-ymax);
    // Curve points outside the frame are dropped (plotters would draw them along its edge).
    let curve = |e: f64, phi: f64, s: Variant| -> Vec<(f64, f64)> {
        curve(e, phi, s)
            .into_iter()
            .filter(|p| p.1 >= ymin && p.1 <= ymax)
            .collect()
    };
    let fitted: usize = here.iter().map(|g| g.fitted).sum();
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "{mode} growth rate: {fitted} fitted unstable replicas ({}) and theory",
                caption.text()
            ),
            (FAMILY, 22),
        )
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, ymin..ymax)
        .map_err(err)?;
    let field = g.field;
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
                curve(e, phi, Variant::Modified),
                color.stroke_width(2),
            ))
            .map_err(err)?
            .label(format!("e = {e}, φ = {phi}, modified Sonine"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 21, y)], color.stroke_width(2))
            });
        chart
            .draw_series(DashedLineSeries::new(
                curve(e, phi, Variant::Standard),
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
            let Some(m) = g.mean else { continue };
            let sd = g.std.unwrap_or(0.0);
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
    draw_zero_crossings(&mut chart, g.crossings, pairs, (x0, x1))?;
    super::font::draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, 14, 0.85)?;
    Ok(())
}

/// The zero crossings of the fitted growth rates on the growth chart: a diamond at
/// (L₀, 0) with its 95% interval as a horizontal bar (clipped to the frame [x0, x1]).
fn draw_zero_crossings<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    crossings: &[CrossingMark],
    pairs: &[(f64, f64)],
    (x0, x1): (f64, f64),
) -> DrawResult {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    for (k, &(e, phi)) in pairs.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        for z in crossings.iter().filter(|c| c.e == e && c.phi == phi) {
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

/// Draw a growth-rate figure into `path` (`.svg` or `.png`).
pub fn plot_growth(path: &Path, figure: &Growth) -> DrawResult {
    render(path, figure)
}
