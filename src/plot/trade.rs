//! The Pareto plot of a speed–accuracy trade (`bench --trade`, `crate::bench::trade`): error (%)
//! against cost (log), error bars of one standard error, the front joined by a line, the exact
//! reference's cost as a vertical line. It takes plain numbers and labels ([`ParetoPlot`]), so
//! that plot/ knows nothing of the engines it draws.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::axes::{draw_mesh, log_axis, AxisText, Scale};
use super::font::{draw_legend, FAMILY};
use super::{DrawResult, Figure};

/// Colours by S (one per listed S); markers by series (see [`Marker`]).
const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(60, 60, 60),
];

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

impl Figure for ParetoPlot {
    fn size(&self) -> (u32, u32) {
        (1000, 700)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        draw(root, self)
    }
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, plot: &ParetoPlot) -> DrawResult {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let costs = plot
        .points
        .iter()
        .map(|p| p.cost)
        .chain([plot.reference_cost]);
    let (lo, hi) = costs.fold((f64::INFINITY, 0.0f64), |(l, h), c| (l.min(c), h.max(c)));
    let (lo, hi) = (lo / 1.5, hi * 1.5);
    // Headroom above the data for the legend in the upper right (the reference, the front, one
    // line per S and per series), so that it covers no point: each line takes about 3% of the
    // plot's height.
    let mut s_seen: Vec<u64> = Vec::new();
    let mut kinds: Vec<usize> = Vec::new();
    for q in &plot.points {
        if !s_seen.contains(&q.steps_per_contact.to_bits()) {
            s_seen.push(q.steps_per_contact.to_bits());
        }
        if !kinds.contains(&q.series) {
            kinds.push(q.series);
        }
    }
    let legend_lines = (2 + s_seen.len() + kinds.len()) as f64;
    let ymax = plot
        .points
        .iter()
        .map(|p| p.error_pct + p.se_pct)
        .fold(1.0f64, f64::max)
        * 1.1
        / (1.0 - 0.032 * legend_lines).max(0.4);
    let mut chart = ChartBuilder::on(root)
        .caption(&plot.title, (FAMILY, 22))
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(72)
        .build_cartesian_2d(log_axis(lo..hi), 0.0..ymax)
        .map_err(err)?;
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
    )?;
    // The reference: exact, at its cost.
    let gray = RGBColor(90, 90, 90);
    chart
        .draw_series(LineSeries::new(
            [(plot.reference_cost, 0.0), (plot.reference_cost, ymax)],
            gray.stroke_width(2),
        ))
        .map_err(err)?
        .label(plot.reference_label.clone())
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], gray.stroke_width(2)));
    // The front.
    let mut front: Vec<(f64, f64)> = plot
        .points
        .iter()
        .filter(|q| q.pareto)
        .map(|q| (q.cost, q.error_pct))
        .collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    chart
        .draw_series(LineSeries::new(front, BLACK.stroke_width(1)))
        .map_err(err)?
        .label("Pareto front")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(1)));
    // Colour by S, marker by series.
    for (k, &s) in plot.steps_per_contact.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        for (i, series) in plot.series.iter().enumerate() {
            let pts: Vec<&ParetoPoint> = plot
                .points
                .iter()
                .filter(|q| q.series == i && q.steps_per_contact == s)
                .collect();
            if pts.is_empty() {
                continue;
            }
            for q in &pts {
                let (x, y, se) = (q.cost, q.error_pct, q.se_pct);
                chart
                    .draw_series(LineSeries::new(
                        [(x, (y - se).max(0.0)), (x, y + se)],
                        color.mix(0.5).stroke_width(1),
                    ))
                    .map_err(err)?;
                chart
                    .draw_series([Text::new(
                        format!("ε={}", q.softness),
                        (x * 1.04, y),
                        (FAMILY, 12).into_font().color(&color),
                    )])
                    .map_err(err)?;
            }
            let xy: Vec<(f64, f64)> = pts.iter().map(|q| (q.cost, q.error_pct)).collect();
            match series.marker {
                Marker::FilledSquare => chart
                    .draw_series(xy.iter().map(|&c| {
                        EmptyElement::at(c) + Rectangle::new([(-5, -5), (5, 5)], color.filled())
                    }))
                    .map(|_| ()),
                Marker::Cross => chart
                    .draw_series(xy.iter().map(|&c| Cross::new(c, 5, color.stroke_width(2))))
                    .map(|_| ()),
                Marker::FilledCircle => chart
                    .draw_series(xy.iter().map(|&c| Circle::new(c, 5, color.filled())))
                    .map(|_| ()),
                Marker::Triangle => chart
                    .draw_series(
                        xy.iter()
                            .map(|&c| TriangleMarker::new(c, 6, color.stroke_width(2))),
                    )
                    .map(|_| ()),
            }
            .map_err(err)?;
        }
    }
    // The legend: one line per S (its colour) and one per series drawn (its marker, in grey),
    // not one per combination, so that it stays short.
    for (k, &s) in plot.steps_per_contact.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        if !plot.points.iter().any(|q| q.steps_per_contact == s) {
            continue;
        }
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(err)?
            .label(format!("S = {s}"))
            .legend(move |(x, y)| {
                Rectangle::new([(x + 3, y - 4), (x + 17, y + 4)], color.filled())
            });
    }
    let grey = RGBColor(80, 80, 80);
    for (i, series) in plot.series.iter().enumerate() {
        if !plot.points.iter().any(|q| q.series == i) {
            continue;
        }
        let drawn = chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(err)?
            .label(series.label.clone());
        match series.marker {
            Marker::FilledSquare => drawn.legend(move |(x, y)| {
                Rectangle::new([(x + 5, y - 5), (x + 15, y + 5)], grey.filled())
            }),
            Marker::Cross => {
                drawn.legend(move |(x, y)| Cross::new((x + 10, y), 5, grey.stroke_width(2)))
            }
            Marker::FilledCircle => {
                drawn.legend(move |(x, y)| Circle::new((x + 10, y), 5, grey.filled()))
            }
            Marker::Triangle => drawn
                .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 6, grey.stroke_width(2))),
        };
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 14, 0.85)?;
    Ok(())
}
