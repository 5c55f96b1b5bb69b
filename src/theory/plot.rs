//! The figure of the critical lengths L_vortex/d and L_cluster/d against φ for each e and Sonine
//! variant (the theory curves of the paper's Figs. 3–4), as SVG or PNG through plotters, the
//! legend right of the axes.
//!
//! Text is laid out with the bundled DejaVu Sans (assets/fonts/, Bitstream Vera licence), so the
//! figure needs neither system fonts nor fontconfig on a bare machine.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{evaluate, Sonine};
use crate::error::InputError;
use crate::plot::audit::Audit;
use crate::plot::axes::{draw_mesh, AxisText, Scale};
use crate::plot::font::FAMILY;
use crate::plot::legend::{self, Entry, Key};
use crate::plot::symbol::{self, Shape, Symbol};
use crate::plot::{e2s, legend_strip, render, DrawResult, Figure, ImageFormat};

/// Points per curve: smooth at the figure's width.
const CURVE_POINTS: usize = 201;

/// A failure while drawing or writing the figure.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Drawing or writing the file failed (or the bundled font could not be registered).
    #[error("{0}")]
    Draw(String),
}

/// The format of `path` by its extension (case-insensitive), or an input error for `option`.
pub fn check_extension(option: &str, path: &Path) -> Result<ImageFormat, InputError> {
    ImageFormat::of(path).ok_or_else(|| {
        InputError::new(
            option,
            format!(
                "'{}' must end in .svg or .png (the figure's format)",
                path.display()
            ),
        )
    })
}

/// One curve of the figure.
struct Curve {
    label: String,
    color: RGBColor,
    dashed: bool,
    points: Vec<(f64, f64)>,
    markers: Vec<(f64, f64)>,
}

/// Vortex curves in blues and purples, cluster curves in reds and oranges; one shade per e.
const VORTEX_COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(148, 103, 189),
    RGBColor(23, 150, 170),
    RGBColor(60, 60, 60),
];
const CLUSTER_COLORS: [RGBColor; 4] = [
    RGBColor(214, 39, 40),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

fn curves(es: &[f64], phis: &[f64], variants: &[Sonine]) -> (Vec<Curve>, (f64, f64)) {
    let lo = phis.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = phis.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // A single φ gives a window around it, so there is still a curve to see.
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else {
        ((0.5 * lo).max(1e-3), (1.5 * hi).min(0.49))
    };
    let grid: Vec<f64> = (0..CURVE_POINTS)
        .map(|i| lo + (hi - lo) * i as f64 / (CURVE_POINTS - 1) as f64)
        .collect();
    let mut out = Vec::new();
    for (ie, &e) in es.iter().enumerate() {
        for &s in variants {
            for (mode, colors) in [("vortex", VORTEX_COLORS), ("cluster", CLUSTER_COLORS)] {
                let pick = |phi: f64| {
                    let c = evaluate(e, phi, s);
                    let l = if mode == "vortex" {
                        c.l_vortex
                    } else {
                        c.l_cluster
                    };
                    l.map(|l| (phi, l))
                };
                out.push(Curve {
                    label: format!("L_{mode}/d, e = {e}, {}", s.name()),
                    color: colors[ie % colors.len()],
                    dashed: s == Sonine::Standard,
                    points: grid.iter().filter_map(|&p| pick(p)).collect(),
                    markers: phis.iter().filter_map(|&p| pick(p)).collect(),
                });
            }
        }
    }
    (out, (lo, hi))
}

/// Draw L_vortex/d and L_cluster/d against φ ∈ [min φ, max φ] for every e and variant into
/// `path` (`.svg` or `.png`): solid lines modified, dashed standard (as in the paper), markers at
/// the listed φ.
pub fn plot_critical_lengths(
    path: &Path,
    es: &[f64],
    phis: &[f64],
    variants: &[Sonine],
) -> Result<(), PlotError> {
    check_extension("--plot", path).map_err(|e| PlotError::Draw(e.to_string()))?;
    render(path, &CriticalLengths { es, phis, variants }).map_err(PlotError::Draw)
}

/// The theory figure's inputs.
struct CriticalLengths<'a> {
    es: &'a [f64],
    phis: &'a [f64],
    variants: &'a [Sonine],
}

/// The legend's text size, px.
const LEGEND_TEXT: u32 = 15;
/// The chart's size left of the legend, px.
const CHART: (u32, u32) = (960, 700);

/// A curve's key: its colour, dashed for standard Sonine, a dot at the listed φ.
fn key(c: &Curve) -> Key {
    Key::Line {
        color: c.color,
        dashed: c.dashed,
        marker: Some(Symbol {
            size: 4,
            ..Symbol::filled(Shape::Circle, c.color)
        }),
    }
}

impl CriticalLengths<'_> {
    fn entries(&self) -> Vec<Entry> {
        curves(self.es, self.phis, self.variants)
            .0
            .iter()
            .map(|c| Entry::new(c.label.clone(), key(c)))
            .collect()
    }
}

impl Figure for CriticalLengths<'_> {
    fn size(&self) -> (u32, u32) {
        let (w, h) = legend::extent(&self.entries(), LEGEND_TEXT);
        (CHART.0 + w as u32 + 32, CHART.1.max(h as u32 + 100))
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, audit: &Audit) -> DrawResult {
        let f = self;
        let (curves, (lo, hi)) = curves(f.es, f.phis, f.variants);
        let entries = f.entries();
        let (body, strip) = legend_strip(root, &entries, LEGEND_TEXT, 32)?;
        let ymax = curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.1))
            .filter(|y| y.is_finite())
            .fold(0.0f64, f64::max);
        let ymax = if ymax > 0.0 { 1.08 * ymax } else { 1.0 };
        let mut chart = ChartBuilder::on(&body)
            .caption(
                "Critical lengths of the HCS (Enskog, Navier–Stokes order; Garzó 2005)",
                (FAMILY, 24),
            )
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(72)
            .build_cartesian_2d(lo..hi, 0.0..ymax)
            .map_err(e2s)?;
        draw_mesh(
            &mut chart,
            ("solids fraction φ (dimensionless)", Scale::Linear),
            (
                "critical box length L/d (particle diameters)",
                Scale::Linear,
            ),
            AxisText {
                desc: 20,
                labels: 16,
            },
            audit,
        )?;
        for c in &curves {
            let style = c.color.stroke_width(2);
            let k = key(c);
            for p in c.points.iter().chain(&c.markers) {
                audit.mark(chart.backend_coord(p), k);
            }
            if c.dashed {
                chart
                    .draw_series(DashedLineSeries::new(c.points.clone(), 10, 6, style))
                    .map_err(e2s)?;
            } else {
                chart
                    .draw_series(LineSeries::new(c.points.clone(), style))
                    .map_err(e2s)?;
            }
            let Key::Line {
                marker: Some(m), ..
            } = k
            else {
                continue;
            };
            for p in &c.markers {
                symbol::draw(root, chart.backend_coord(p), m)?;
            }
        }
        let top = chart.plotting_area().get_pixel_range().1.start;
        legend::draw(&strip, (12, top), &entries, LEGEND_TEXT, audit)
    }
}
