//! The figures of a scan's report, from plain data (what the scan measured and a function for
//! the theory curves; plot/ knows no scan type): the critical sizes against φ per mode (the
//! paper's Figs. 3–4, [`Critical`]) and the measured growth rates against L/d beside theory
//! ([`Growth`]). Both draw one panel per e, as the paper's Fig. 3 a/b does, so that the marks of
//! two e's never share a vertical line, and the marks of one φ side by side a few pixels apart;
//! the legend stands right of the panels, outside the axes.

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::audit::Audit;
use super::axes::{draw_mesh, tick_label, AxisText, Scale};
use super::font::FAMILY;
use super::legend::{self, Entry, Key};
use super::marks::{draw_bound, legend_entries, Bound, Drawn};
use super::symbol::{self, Shape, Symbol};
use super::{e2s, legend_strip, render, DrawResult, Figure, PALETTE};
use crate::stats::distinct;

/// The measured marks' shapes, one per round of the palette.
const GROWTH_SHAPES: [Shape; 3] = [Shape::Circle, Shape::Square, Shape::TriangleUp];

/// Vortex in blue and cluster in red, in every critical-size figure.
fn mode_color(mode: &str) -> RGBColor {
    if mode == "vortex" {
        RGBColor(31, 119, 180)
    } else {
        RGBColor(214, 39, 40)
    }
}

/// A panel's width and the figure's height, px; the legend's text size.
const PANEL_W: u32 = 540;
const FIGURE_H: u32 = 680;
const LEGEND_TEXT: u32 = 14;
/// The title's height, px.
const TITLE_H: u32 = 40;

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
        let cpp = self
            .cpp
            .map_or(String::new(), |c| format!(", {} cpp", tick_label(c)));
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

/// A critical-size figure: L/d against φ for `modes` (the paper's Figs. 3–4), one panel per e.
pub struct Critical<'a> {
    /// The points (those of other modes are left out).
    pub points: &'a [CriticalPoint],
    /// The modes drawn, by name; in a figure of two, the first's marks left of φ.
    pub modes: &'a [&'static str],
    /// The theory curves.
    pub theory: CriticalTheory<'a>,
    /// The caption's words.
    pub caption: &'a Caption,
}

/// A panel's caption: "(a) e = 0.25".
fn panel_caption(i: usize, e: f64) -> String {
    let letter = (b'a' + (i % 26) as u8) as char;
    format!("({letter}) e = {e}")
}

/// The figure's size for `panels` panels and a legend of `entries`.
fn figure_size(panels: usize, entries: &[Entry]) -> (u32, u32) {
    let (w, h) = legend::extent(entries, LEGEND_TEXT);
    let height = FIGURE_H.max(h as u32 + TITLE_H + 40);
    (PANEL_W * panels.max(1) as u32 + w as u32 + 32, height)
}

/// The pixel offsets of a φ's marks beside it: the bracket, the fit, the measured-ζ modified and
/// standard lengths, side by side, the group of the first of two modes left of φ, the second's
/// right.
fn slots(mode_index: usize, modes: usize) -> [i32; 4] {
    // 8 px apart alone (±12 px about φ), 6 px in a figure of two modes (whose groups are 4 px
    // further apart, ±23 px): near enough that each reads as its φ's, far enough apart to see.
    let (n, step, group) = match (modes, mode_index) {
        (1, _) => (4, 8, 0),
        (_, 0) => (8, 6, -2),
        _ => (8, 6, 2),
    };
    [0, 1, 2, 3].map(|j| {
        let idx = 4 * mode_index as i32 + j;
        (2 * idx - (n - 1)) * step / 2 + group
    })
}

/// The fit's mark (its 95% interval as a thin bar through it) and the measured-ζ marks: modified
/// Sonine a filled ▲, standard a hollow ▼ (two shapes, so they never read as one).
fn fit_symbol(c: RGBColor) -> Symbol {
    Symbol::hollow(Shape::Diamond, c)
}
fn zeta_symbol(v: Variant, c: RGBColor) -> Symbol {
    match v {
        Variant::Modified => Symbol::filled(Shape::TriangleUp, c),
        Variant::Standard => Symbol::hollow(Shape::TriangleDown, c),
    }
}

/// The theory curves' key: modified solid, standard dashed (as in the paper).
fn theory_key(color: RGBColor, v: Variant) -> Key {
    Key::Line {
        color,
        dashed: v == Variant::Standard,
        marker: None,
    }
}

impl Critical<'_> {
    fn here(&self) -> Vec<&CriticalPoint> {
        self.points
            .iter()
            .filter(|p| self.modes.contains(&p.mode))
            .collect()
    }

    fn es(&self) -> Vec<f64> {
        distinct(self.here().iter().map(|p| p.e).collect())
    }

    /// The legend: both theories per mode in its colour, then each kind of MD mark drawn, in
    /// black.
    fn entries(&self) -> Vec<Entry> {
        let here = self.here();
        let mut out = Vec::new();
        for &mode in self.modes {
            for v in [Variant::Modified, Variant::Standard] {
                out.push(Entry::new(
                    format!("{mode}: theory, {} Sonine", v.name()),
                    theory_key(mode_color(mode), v),
                ));
            }
        }
        let mut drawn = Drawn::default();
        for b in here.iter().filter_map(|p| p.bound) {
            drawn.add(&b);
        }
        out.extend(legend_entries(drawn));
        if here.iter().any(|p| p.fit.is_some()) {
            out.push(Entry::new(
                "L½ of the logistic fit, its 95% interval",
                Key::VerticalBar(fit_symbol(BLACK)),
            ));
        }
        for (v, i) in [(Variant::Modified, 1), (Variant::Standard, 0)] {
            let has = here.iter().any(|p| {
                if i == 1 {
                    p.measured_zeta.1.is_some()
                } else {
                    p.measured_zeta.0.is_some()
                }
            });
            if has {
                out.push(Entry::new(
                    format!("{} Sonine with measured ζ", v.name()),
                    Key::Mark(zeta_symbol(v, BLACK)),
                ));
            }
        }
        out
    }
}

impl Figure for Critical<'_> {
    fn size(&self) -> (u32, u32) {
        figure_size(self.es().len(), &self.entries())
    }

    /// Draw critical L/d against φ for `modes` (the paper's Figs. 3–4): one panel per e with both
    /// theory curves per mode, solid modified and dashed standard as in the paper, and per φ the MD
    /// bracket, the fit's L½ and the measured-ζ lengths side by side.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, audit: &Audit) -> DrawResult {
        let c = self;
        let (modes, caption) = (c.modes, c.caption);
        let points = c.here();
        let es = c.es();
        let phi_max = points.iter().map(|p| p.phi).fold(0.0, f64::max);
        let phi_min = points.iter().map(|p| p.phi).fold(f64::INFINITY, f64::min);
        let x0 = if phi_min.is_finite() {
            (0.5 * phi_min).max(0.005)
        } else {
            0.005
        };
        let x1 = (phi_max * 1.25).max(x0 + 0.05);
        let ymax: f64 = points
            .iter()
            .flat_map(|p| p.extent)
            .flatten()
            .fold(0.0, f64::max);
        let ymax = if ymax > 0.0 { ymax * 1.3 } else { 10.0 };
        // Curve points above the frame are dropped (plotters would draw them along its top edge).
        let curve = |e: f64, mode: &str, s: Variant| -> Vec<(f64, f64)> {
            (0..=100)
                .map(|i| x0 + (x1 - x0) * i as f64 / 100.0)
                .filter_map(|phi| (c.theory)(e, phi, mode, s).map(|l| (phi, l)))
                .filter(|p| p.1.is_finite() && p.1 <= ymax)
                .collect()
        };
        let what = match modes {
            [mode] => format!("L_{mode}/d"),
            _ => "Critical L/d".to_string(),
        };
        let entries = c.entries();
        let title = format!("{what}: MD brackets ({}) and theory", caption.text());
        let areas = frame(root, &title, es.len(), &entries, audit)?;
        for (i, (&e, area)) in es.iter().zip(&areas).enumerate() {
            let mut chart = panel_chart(
                area,
                &panel_caption(i, e),
                (x0, x1),
                (0.0, ymax),
                ("solids fraction φ", "critical L/d (particle diameters)"),
                audit,
            )?;
            for (m, &mode) in modes.iter().enumerate() {
                let color = mode_color(mode);
                for v in [Variant::Standard, Variant::Modified] {
                    draw_line(&mut chart, curve(e, mode, v), theory_key(color, v), audit)?;
                }
                let slot = slots(m, modes.len());
                for p in points.iter().filter(|p| p.e == e && p.mode == mode) {
                    let x = chart.backend_coord(&(p.phi, 0.0)).0;
                    let y_px = |l: f64| chart.backend_coord(&(p.phi, l)).1;
                    if let Some(bound) = p.bound {
                        draw_bound(root, x + slot[0], &y_px, bound, color, audit)?;
                    }
                    if let Some(f) = p.fit {
                        let fx = x + slot[1];
                        if let (Some(lo), Some(up)) = (f.lower95, f.upper95) {
                            let (lo, up) = (y_px(lo.min(ymax)), y_px(up.min(ymax)));
                            root.draw(&PathElement::new(vec![(fx, lo), (fx, up)], color))
                                .map_err(e2s)?;
                        }
                        let at = (fx, y_px(f.l_half));
                        symbol::draw(root, at, fit_symbol(color))?;
                        audit.mark(at, Key::VerticalBar(fit_symbol(color)));
                    }
                    for (v, l, o) in [
                        (Variant::Modified, p.measured_zeta.1, slot[2]),
                        (Variant::Standard, p.measured_zeta.0, slot[3]),
                    ] {
                        if let Some(l) = l {
                            let at = (x + o, y_px(l));
                            symbol::draw(root, at, zeta_symbol(v, color))?;
                            audit.mark(at, Key::Mark(zeta_symbol(v, color)));
                        }
                    }
                }
            }
        }
        Ok(())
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
    /// The pooled rate and its 95% half-width (issue 26 item 3; drawn hollow beside the mean).
    pub pooled: Option<(f64, Option<f64>)>,
    /// The modified theory's rate with the measured cooling rate (drawn as a ×).
    pub measured_zeta: Option<f64>,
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

/// The regression rate of one (e, φ, size) (issue 26 item 3): every size, stable ones included.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegressionMark {
    /// Restitution.
    pub e: f64,
    /// Solids fraction.
    pub phi: f64,
    /// Mean actual box side (the x of the mark).
    pub l_actual: f64,
    /// The rate per cpp.
    pub rate: f64,
    /// Its 95% half-width.
    pub ci95: Option<f64>,
}

/// The theory's growth rate per cpp at (e, φ, L/d) in a variant.
pub type GrowthTheory<'a> = &'a dyn Fn(f64, f64, f64, Variant) -> f64;

/// A growth-rate figure of one mode against L/d, one panel per e, one colour per φ.
pub struct Growth<'a> {
    /// The mode's name.
    pub mode: &'a str,
    /// The field whose growth is fitted (`P(1)`, `R(1)`).
    pub field: &'a str,
    /// The measured rates of this mode.
    pub marks: &'a [GrowthMark],
    /// The zero crossings of this mode.
    pub crossings: &'a [CrossingMark],
    /// The regression rates of this mode at every size (drawn as ◆ left of the means).
    pub regression: &'a [RegressionMark],
    /// The regression rates' zero crossings (drawn as ◇ on their 95% intervals).
    pub regression_crossings: &'a [CrossingMark],
    /// Every (e, φ) of the scan, ascending.
    pub pairs: &'a [(f64, f64)],
    /// The scan's smallest and largest L/d.
    pub sizes: (f64, f64),
    /// The theory curves.
    pub theory: GrowthTheory<'a>,
    /// The caption's words.
    pub caption: &'a Caption,
}

impl Growth<'_> {
    fn es(&self) -> Vec<f64> {
        distinct(self.pairs.iter().map(|p| p.0).collect())
    }

    fn phis(&self) -> Vec<f64> {
        distinct(self.pairs.iter().map(|p| p.1).collect())
    }

    /// The colour and measured-mark shape of the k-th φ.
    fn style(k: usize) -> (RGBColor, Shape) {
        (
            PALETTE[k % PALETTE.len()],
            GROWTH_SHAPES[(k / PALETTE.len()) % GROWTH_SHAPES.len()],
        )
    }

    /// The legend: one colour per φ, then the line styles and marks in black.
    fn entries(&self) -> Vec<Entry> {
        let mut out: Vec<Entry> = self
            .phis()
            .iter()
            .enumerate()
            .map(|(k, phi)| {
                let (c, shape) = Self::style(k);
                Entry::new(format!("φ = {phi}"), Key::Mark(Symbol::filled(shape, c)))
            })
            .collect();
        for v in [Variant::Modified, Variant::Standard] {
            out.push(Entry::new(
                format!("theory, {} Sonine", v.name()),
                theory_key(BLACK, v),
            ));
        }
        out.push(Entry::new(
            "measured: mean ± sd of the fitted replicas",
            Key::VerticalBar(Symbol::filled(Shape::Circle, BLACK)),
        ));
        if self.marks.iter().any(|m| m.pooled.is_some()) {
            out.push(Entry::new(
                "measured: pooled rate ± 95% CI (mean curve)",
                Key::VerticalBar(Symbol::hollow(Shape::Circle, BLACK)),
            ));
        }
        if self.marks.iter().any(|m| m.measured_zeta.is_some()) {
            out.push(Entry::new(
                "theory, modified Sonine, measured ζ",
                Key::Mark(Symbol::filled(Shape::Cross, BLACK)),
            ));
        }
        if !self.regression.is_empty() {
            out.push(Entry::new(
                "measured: regression rate ± 95% CI (every replica)",
                Key::VerticalBar(Symbol::filled(Shape::Diamond, BLACK)),
            ));
        }
        if !self.crossings.is_empty() {
            out.push(Entry::new(
                "zero crossing L₀ of the fits, its 95% interval",
                Key::HorizontalBar(Symbol::filled(Shape::Diamond, BLACK)),
            ));
        }
        if !self.regression_crossings.is_empty() {
            out.push(Entry::new(
                "zero crossing L₀ of the regression rates, 95%",
                Key::HorizontalBar(Symbol::hollow(Shape::Diamond, BLACK)),
            ));
        }
        out
    }
}

impl Figure for Growth<'_> {
    fn size(&self) -> (u32, u32) {
        figure_size(self.es().len(), &self.entries())
    }

    /// Draw the measured growth rates of `mode` against L/d (mean ± standard deviation over the
    /// fitted replicas of each size, the pooled rate ± 95% hollow to its right, the regression rate
    /// at every size ± 95% as ◆ to its left) beside the theory's s(2π/L)/ω of both variants, one
    /// panel per e and one colour per φ; each zero crossing as a ◆ (the fits') or ◇ (the regression
    /// rates') on its 95% interval, in a row of its own just below the zero line.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, audit: &Audit) -> DrawResult {
        let g = self;
        let (mode, caption) = (g.mode, g.caption);
        let (x0, x1) = (0.8 * g.sizes.0, 1.2 * g.sizes.1);
        let curve = |e: f64, phi: f64, s: Variant| -> Vec<(f64, f64)> {
            (0..=120)
                .map(|i| x0 + (x1 - x0) * i as f64 / 120.0)
                .map(|l| (l, (g.theory)(e, phi, l, s)))
                .filter(|p| p.1.is_finite())
                .collect()
        };
        let mut ys: Vec<f64> = Vec::new();
        for &(e, phi) in g.pairs {
            ys.extend(curve(e, phi, Variant::Modified).iter().map(|p| p.1));
            ys.extend(curve(e, phi, Variant::Standard).iter().map(|p| p.1));
        }
        for m in g.marks {
            if let Some(mean) = m.mean {
                let sd = m.std.unwrap_or(0.0);
                ys.extend([mean - sd, mean + sd]);
            }
            if let Some((rate, ci)) = m.pooled {
                let ci = ci.unwrap_or(0.0);
                ys.extend([rate - ci, rate + ci]);
            }
            ys.extend(m.measured_zeta);
        }
        for r in g.regression {
            let ci = r.ci95.unwrap_or(0.0);
            ys.extend([r.rate - ci, r.rate + ci]);
        }
        let ymax = ys.iter().copied().fold(0.01f64, f64::max) * 1.15;
        let ymin = ys.iter().copied().fold(0.0f64, f64::min).max(-ymax);
        let ymin = if ymin < 0.0 { ymin } else { -0.1 * ymax };
        let fitted: usize = g.marks.iter().map(|m| m.fitted).sum();
        let entries = g.entries();
        let title = format!(
            "{mode} growth rate: {fitted} fitted unstable replicas ({}) and theory",
            caption.text()
        );
        let es = g.es();
        let phis = g.phis();
        let areas = frame(root, &title, es.len(), &entries, audit)?;
        let y_desc = format!("amplitude growth per cpp, ½ d ln {}/d cpp", g.field);
        for (i, (&e, area)) in es.iter().zip(&areas).enumerate() {
            let mut chart = panel_chart(
                area,
                &panel_caption(i, e),
                (x0, x1),
                (ymin, ymax),
                ("box size L/d (particle diameters)", &y_desc),
                audit,
            )?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x0, 0.0), (x1, 0.0)],
                    BLACK.stroke_width(1),
                )))
                .map_err(e2s)?;
            let mut row = 0;
            for (k, &phi) in phis.iter().enumerate() {
                if !g.pairs.contains(&(e, phi)) {
                    continue;
                }
                let (color, shape) = Growth::style(k);
                for v in [Variant::Standard, Variant::Modified] {
                    let pts: Vec<(f64, f64)> = curve(e, phi, v)
                        .into_iter()
                        .filter(|p| p.1 >= ymin && p.1 <= ymax)
                        .collect();
                    draw_line(&mut chart, pts, theory_key(color, v), audit)?;
                }
                let mark = Symbol::filled(shape, color);
                for m in g.marks.iter().filter(|m| m.e == e && m.phi == phi) {
                    let Some(mean) = m.mean else { continue };
                    let sd = m.std.unwrap_or(0.0);
                    let (lo, up) = (
                        chart.backend_coord(&(m.l_actual, mean - sd)),
                        chart.backend_coord(&(m.l_actual, mean + sd)),
                    );
                    root.draw(&PathElement::new(vec![lo, up], color.stroke_width(1)))
                        .map_err(e2s)?;
                    let at = chart.backend_coord(&(m.l_actual, mean));
                    symbol::draw(root, at, Symbol { size: 4, ..mark })?;
                    audit.mark(at, Key::VerticalBar(mark));
                }
                // The pooled rates a little to the right of the means, so that both bars show.
                let hollow = Symbol::hollow(shape, color);
                let dx = 0.008 * (x1 - x0);
                for m in g.marks.iter().filter(|m| m.e == e && m.phi == phi) {
                    if let Some((rate, ci)) = m.pooled {
                        let ci = ci.unwrap_or(0.0);
                        let x = m.l_actual + dx;
                        let (lo, up) = (
                            chart.backend_coord(&(x, rate - ci)),
                            chart.backend_coord(&(x, rate + ci)),
                        );
                        root.draw(&PathElement::new(vec![lo, up], color.stroke_width(1)))
                            .map_err(e2s)?;
                        let at = chart.backend_coord(&(x, rate));
                        symbol::draw(root, at, Symbol { size: 4, ..hollow })?;
                        audit.mark(at, Key::VerticalBar(hollow));
                    }
                    if let Some(z) = m.measured_zeta {
                        let cross = Symbol::filled(Shape::Cross, color);
                        let at = chart.backend_coord(&(m.l_actual, z));
                        symbol::draw(root, at, Symbol { size: 4, ..cross })?;
                        audit.mark(at, Key::Mark(cross));
                    }
                }
                // The regression rates a little to the left of the means.
                let diamond = Symbol::filled(Shape::Diamond, color);
                for r in g.regression.iter().filter(|r| r.e == e && r.phi == phi) {
                    let ci = r.ci95.unwrap_or(0.0);
                    let x = r.l_actual - dx;
                    let (lo, up) = (
                        chart.backend_coord(&(x, (r.rate - ci).max(ymin))),
                        chart.backend_coord(&(x, (r.rate + ci).min(ymax))),
                    );
                    root.draw(&PathElement::new(vec![lo, up], color.stroke_width(1)))
                        .map_err(e2s)?;
                    if r.rate >= ymin && r.rate <= ymax {
                        let at = chart.backend_coord(&(x, r.rate));
                        symbol::draw(root, at, Symbol { size: 4, ..diamond })?;
                        audit.mark(at, Key::VerticalBar(diamond));
                    }
                }
                for z in g.crossings.iter().filter(|c| c.e == e && c.phi == phi) {
                    row += 1;
                    let mark = Symbol::filled(Shape::Diamond, color);
                    draw_crossing(root, &chart, z, (x0, x1), row, mark, audit)?;
                }
                for z in g
                    .regression_crossings
                    .iter()
                    .filter(|c| c.e == e && c.phi == phi)
                {
                    row += 1;
                    let mark = Symbol::hollow(Shape::Diamond, color);
                    draw_crossing(root, &chart, z, (x0, x1), row, mark, audit)?;
                }
            }
        }
        Ok(())
    }
}

/// A panel's chart over `x` × `y` with its caption and mesh.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Split `root` into the title, the panels and the legend strip; draw the title and the legend.
fn frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    panels: usize,
    entries: &[Entry],
    audit: &Audit,
) -> Result<Vec<DrawingArea<DB, Shift>>, String> {
    let (body, strip) = legend_strip(root, entries, LEGEND_TEXT, 32)?;
    let (title_area, panels_area) = body.split_vertically(TITLE_H);
    title_area
        .draw_text(
            title,
            &TextStyle::from((FAMILY, 20)).pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Center,
            )),
            (
                title_area.dim_in_pixel().0 as i32 / 2,
                TITLE_H as i32 / 2 + 4,
            ),
        )
        .map_err(e2s)?;
    legend::draw(
        &strip,
        (12, TITLE_H as i32 + 20),
        entries,
        LEGEND_TEXT,
        audit,
    )?;
    Ok(panels_area.split_evenly((1, panels.max(1))))
}

/// One panel's chart: its caption, axes and mesh.
fn panel_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: (f64, f64),
    y: (f64, f64),
    (x_desc, y_desc): (&str, &str),
    audit: &Audit,
) -> Result<Chart<'a, DB>, String> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FAMILY, 18))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(64)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(e2s)?;
    draw_mesh(
        &mut chart,
        (x_desc, Scale::Linear),
        (y_desc, Scale::Linear),
        AxisText {
            desc: 16,
            labels: 14,
        },
        audit,
    )?;
    Ok(chart)
}

/// Draw `pts` as a solid or dashed line in `key`'s colour, recording each vertex.
fn draw_line<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    pts: Vec<(f64, f64)>,
    key: Key,
    audit: &Audit,
) -> DrawResult {
    let Key::Line { color, dashed, .. } = key else {
        return Err("a line needs a line key".into());
    };
    for p in &pts {
        audit.mark(chart.backend_coord(p), key);
    }
    let style = color.stroke_width(2);
    if dashed {
        chart
            .draw_series(DashedLineSeries::new(pts, 8, 5, style))
            .map_err(e2s)?;
    } else {
        chart
            .draw_series(LineSeries::new(pts, style))
            .map_err(e2s)?;
    }
    Ok(())
}

/// Draw a critical-size figure into `path` (`.svg` or `.png`).
pub fn plot_critical(path: &Path, figure: &Critical) -> DrawResult {
    render(path, figure)
}

/// One zero crossing on a growth panel: `mark` (◆ for the fits', ◇ for the regression rates')
/// at L₀ on a bar over its 95% interval (clipped to the frame [x0, x1]) in the mark's colour, in
/// row `row` below the zero line (rows 7 px apart, so the crossings of several φ stand apart and
/// none is taken for the axis).
fn draw_crossing<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &Chart<'_, DB>,
    z: &CrossingMark,
    (x0, x1): (f64, f64),
    row: i32,
    mark: Symbol,
    audit: &Audit,
) -> DrawResult {
    let color = mark.color;
    let y = chart.backend_coord(&(x0, 0.0)).1 + 7 * row;
    let px = |l: f64| chart.backend_coord(&(l, 0.0)).0;
    let lo = z.lower95.unwrap_or(x0).max(x0);
    let up = z.upper95.unwrap_or(x1).min(x1);
    if lo < up {
        root.draw(&PathElement::new(
            vec![(px(lo), y), (px(up), y)],
            color.stroke_width(2),
        ))
        .map_err(e2s)?;
        for end in [lo, up] {
            root.draw(&PathElement::new(
                vec![(px(end), y - 3), (px(end), y + 3)],
                color.stroke_width(2),
            ))
            .map_err(e2s)?;
        }
    }
    if z.l_zero >= x0 && z.l_zero <= x1 {
        let at = (px(z.l_zero), y);
        symbol::draw(root, at, mark)?;
        audit.mark(at, Key::HorizontalBar(mark));
    }
    Ok(())
}

/// Draw a growth-rate figure into `path` (`.svg` or `.png`).
pub fn plot_growth(path: &Path, figure: &Growth) -> DrawResult {
    render(path, figure)
}
