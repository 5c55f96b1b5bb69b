//! The Pareto plot of a speed–accuracy trade (`bench --trade`, `crate::bench::trade`): error (%)
//! against cost (log), error bars of one standard error, the front joined by a line, the exact
//! reference's cost as a vertical line, the legend right of the axes. It takes plain numbers and labels ([`ParetoPlot`]), so
//! that plot/ knows nothing of the engines it draws.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::audit::Audit;
use super::axes::{draw_mesh, log_axis, log_extent, AxisText, Scale};
use super::font::FAMILY;
use super::legend::{self, Entry, Key};
use super::symbol::{self, Shape, Symbol};
use super::{e2s, legend_strip, DrawResult, Figure, PALETTE};

/// How a series' points are marked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    /// A filled circle.
    FilledCircle,
    /// A triangle outline.
    Triangle,
    /// A filled square.
    FilledSquare,
    /// A cross.
    Cross,
}

/// One series: the points of one engine at one precision.
#[derive(Debug, Clone, PartialEq)]
pub struct ParetoSeries {
    /// The legend's line, e.g. "dem-cpu f64".
    pub label: String,
    /// Its marker.
    pub marker: Marker,
}

/// One point of the trade.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParetoPoint {
    /// Cost: CPU seconds per 100 cpp.
    pub cost: f64,
    /// Error (%).
    pub error_pct: f64,
    /// Its standard error (%).
    pub se_pct: f64,
    /// Softness ε (the point's label).
    pub softness: f64,
    /// Steps per contact S (its colour).
    pub steps_per_contact: f64,
    /// Index of its series in [`ParetoPlot::series`].
    pub series: usize,
    /// Whether it is on the Pareto front.
    pub pareto: bool,
}

/// The whole figure.
#[derive(Debug, Clone, PartialEq)]
pub struct ParetoPlot {
    /// The caption.
    pub title: String,
    /// The exact reference's cost (its error is 0).
    pub reference_cost: f64,
    /// The reference's legend line.
    pub reference_label: String,
    /// Every S of the plan, in order (colour k is the k-th).
    pub steps_per_contact: Vec<f64>,
    /// The series, in the order they are drawn and listed.
    pub series: Vec<ParetoSeries>,
    /// The points.
    pub points: Vec<ParetoPoint>,
}

impl Marker {
    /// The symbol it draws in `color`.
    fn symbol(self, color: RGBColor) -> Symbol {
        match self {
            Marker::FilledCircle => Symbol::filled(Shape::Circle, color),
            Marker::Triangle => Symbol::hollow(Shape::TriangleUp, color),
            Marker::FilledSquare => Symbol::filled(Shape::Square, color),
            Marker::Cross => Symbol::filled(Shape::Cross, color),
        }
    }
}

/// The legend's text size, px, and the chart's size left of it.
const LEGEND_TEXT: u32 = 14;
const CHART: (u32, u32) = (1000, 700);
/// The reference's line colour.
const GRAY: RGBColor = RGBColor(90, 90, 90);

impl ParetoPlot {
    /// The legend: the reference, the front, one line per S drawn (its colour) and one per
    /// series drawn (its marker, in black), not one per combination, so that it stays short.
    fn entries(&self) -> Vec<Entry> {
        let line = |color| Key::Line {
            color,
            dashed: false,
            marker: None,
        };
        let mut out = vec![
            Entry::new(self.reference_label.clone(), line(GRAY)),
            Entry::new("Pareto front", line(BLACK)),
        ];
        for (k, &s) in self.steps_per_contact.iter().enumerate() {
            if self.points.iter().any(|q| q.steps_per_contact == s) {
                out.push(Entry::new(
                    format!("S = {s}"),
                    Key::Swatch(PALETTE[k % PALETTE.len()]),
                ));
            }
        }
        for (i, series) in self.series.iter().enumerate() {
            if self.points.iter().any(|q| q.series == i) {
                out.push(Entry::new(
                    series.label.clone(),
                    Key::Mark(series.marker.symbol(BLACK)),
                ));
            }
        }
        out
    }
}

impl Figure for ParetoPlot {
    fn size(&self) -> (u32, u32) {
        let (w, _) = legend::extent(&self.entries(), LEGEND_TEXT);
        (CHART.0 + w as u32 + 32, CHART.1)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, audit: &Audit) -> DrawResult {
        let plot = self;
        let entries = plot.entries();
        let (body, strip) = legend_strip(root, &entries, LEGEND_TEXT, 32)?;
        let costs = plot
            .points
            .iter()
            .map(|p| p.cost)
            .chain([plot.reference_cost]);
        let ymax = plot
            .points
            .iter()
            .map(|p| p.error_pct + p.se_pct)
            .fold(1.0f64, f64::max)
            * 1.1;
        let mut chart = ChartBuilder::on(&body)
            .caption(&plot.title, (FAMILY, 22))
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(72)
            .build_cartesian_2d(log_axis(log_extent(costs, 1.5)), 0.0..ymax)
            .map_err(e2s)?;
        draw_mesh(
            &mut chart,
            (
                "cost: CPU seconds per 100 collisions per particle (log)",
                Scale::Log,
            ),
            (
                "error: max(|Haff rate|, |ν/√T|) against edmd (%)",
                Scale::Linear,
            ),
            AxisText {
                desc: 18,
                labels: 15,
            },
            audit,
        )?;
        // The reference: exact, at its cost.
        let reference = [(plot.reference_cost, 0.0), (plot.reference_cost, ymax)];
        for p in &reference {
            audit.mark(chart.backend_coord(p), entries[0].key);
        }
        chart
            .draw_series(LineSeries::new(reference, GRAY.stroke_width(2)))
            .map_err(e2s)?;
        // The front.
        let mut front: Vec<(f64, f64)> = plot
            .points
            .iter()
            .filter(|q| q.pareto)
            .map(|q| (q.cost, q.error_pct))
            .collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        for p in &front {
            audit.mark(chart.backend_coord(p), entries[1].key);
        }
        chart
            .draw_series(LineSeries::new(front, BLACK.stroke_width(1)))
            .map_err(e2s)?;
        // Colour by S, marker by series.
        for (k, &s) in plot.steps_per_contact.iter().enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            for (i, series) in plot.series.iter().enumerate() {
                for q in plot
                    .points
                    .iter()
                    .filter(|q| q.series == i && q.steps_per_contact == s)
                {
                    let (x, y, se) = (q.cost, q.error_pct, q.se_pct);
                    chart
                        .draw_series(LineSeries::new(
                            [(x, (y - se).max(0.0)), (x, y + se)],
                            color.mix(0.5).stroke_width(1),
                        ))
                        .map_err(e2s)?;
                    chart
                        .draw_series([Text::new(
                            format!("ε={}", q.softness),
                            (x * 1.04, y),
                            (FAMILY, 12).into_font().color(&color),
                        )])
                        .map_err(e2s)?;
                    let at = chart.backend_coord(&(x, y));
                    let mark = series.marker.symbol(color);
                    symbol::draw(root, at, mark)?;
                    audit.mark(at, Key::Mark(mark));
                }
            }
        }
        let top = chart.plotting_area().get_pixel_range().1.start;
        legend::draw(&strip, (12, top), &entries, LEGEND_TEXT, audit)
    }
}
