//! Axes: tick labels as a person writes the numbers (`0.3`, not `0.30000000000000004`; `0`, not
//! `-0.0`), log axes with a labelled tick at every decade (below 1 too: `0.01`, `0.1`, `1`, `10`)
//! and unlabelled minor ticks between, and the mesh every figure draws with them.

use std::ops::Range;

use plotters::coord::combinators::WithKeyPoints;
use plotters::prelude::*;

use super::font::FAMILY;
use super::{DrawResult, F64Axis};

/// A linear axis tick: the shortest decimal of at most 10 significant digits (which removes the
/// round-off of the tick arithmetic), no `-0`, exponent form beyond 10⁶ or below 10⁻⁴.
pub fn tick_label(v: f64) -> String {
    tick_label_in(v, v.abs())
}

/// [`tick_label`] for a tick of an axis spanning `span`: a value below 10⁻⁹ of the span is the
/// round-off of a zero tick (`6.9e-18` between −0.1 and 0.2) and reads `0`.
pub fn tick_label_in(v: f64, span: f64) -> String {
    if !v.is_finite() {
        return v.to_string();
    }
    let rounded: f64 = format!("{v:.9e}").parse().unwrap_or(v);
    if rounded == 0.0 || rounded.abs() < 1e-9 * span {
        return "0".into();
    }
    let a = rounded.abs();
    if !(1e-4..1e6).contains(&a) {
        return exponent_label(rounded);
    }
    // Shortest round-trip form of the rounded value: "0.3", "12.5", "400".
    let s = format!("{rounded}");
    s.strip_suffix(".0").map(str::to_string).unwrap_or(s)
}

/// `1.5e-5` style, with the mantissa's round-off removed.
fn exponent_label(v: f64) -> String {
    let s = format!("{v:.9e}");
    let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
    let m = m.trim_end_matches('0').trim_end_matches('.');
    format!("{m}e{e}")
}

/// A log axis tick: decades labelled as plain decimals from 10⁻⁴ to 10⁵ and as `1e-5` beyond;
/// any other value (a minor tick) unlabelled.
pub fn log_tick_label(v: f64) -> String {
    let k = v.log10().round();
    if (v.log10() - k).abs() > 1e-9 {
        return String::new();
    }
    tick_label(10f64.powi(k as i32))
}

/// The decades 10^k within [lo, hi] (at least one: the nearest below lo when none lies inside).
pub fn decades(lo: f64, hi: f64) -> Vec<f64> {
    let (k0, k1) = (lo.log10().ceil() as i32, hi.log10().floor() as i32);
    if k1 < k0 {
        return vec![10f64.powi(k1)];
    }
    (k0..=k1).map(|k| 10f64.powi(k)).collect()
}

/// A log axis over `range` with bold (labelled) ticks at every decade and light ones at 2–9 × each.
pub fn log_axis(range: Range<f64>) -> WithKeyPoints<LogCoord<f64>> {
    let (lo, hi) = (range.start, range.end);
    let minor: Vec<f64> = (lo.log10().floor() as i32..=hi.log10().ceil() as i32)
        .flat_map(|k| (2..10).map(move |m| m as f64 * 10f64.powi(k)))
        .filter(|v| (lo..=hi).contains(v))
        .collect();
    range
        .log_scale()
        .with_key_points(decades(lo, hi))
        .with_light_points(minor)
}

/// Which kind of scale an axis has (it decides the tick labels).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Linear: [`tick_label`].
    Linear,
    /// Logarithmic: [`log_tick_label`], built with [`log_axis`].
    Log,
}

impl Scale {
    /// The label of tick `v` on an axis of this scale over `range`.
    fn label(self, v: f64, range: &Range<f64>) -> String {
        match self {
            Scale::Linear => tick_label_in(v, (range.end - range.start).abs()),
            Scale::Log => log_tick_label(v),
        }
    }
}

/// The text sizes of a figure's axes: descriptions and tick labels, in px.
#[derive(Debug, Clone, Copy)]
pub struct AxisText {
    /// Axis descriptions.
    pub desc: u32,
    /// Tick labels.
    pub labels: u32,
}

/// Draw the mesh of `chart` with descriptions, the shared tick labels for each axis's scale,
/// and light grey minor lines.
pub fn draw_mesh<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    (x_desc, x_scale): (&str, Scale),
    (y_desc, y_scale): (&str, Scale),
    text: AxisText,
) -> DrawResult
where
    DB: DrawingBackend + 'a,
    X: F64Axis,
    Y: F64Axis,
{
    let (xr, yr) = (chart.x_range(), chart.y_range());
    let x_label = move |v: &f64| x_scale.label(*v, &xr);
    let y_label = move |v: &f64| y_scale.label(*v, &yr);
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&x_label)
        .y_label_formatter(&y_label)
        .light_line_style(RGBColor(238, 238, 238))
        .axis_desc_style((FAMILY, text.desc))
        .label_style((FAMILY, text.labels))
        .draw()
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_read_as_written() {
        assert_eq!(tick_label(0.1 + 0.2), "0.3");
        assert_eq!(tick_label(-0.0), "0");
        assert_eq!(tick_label_in(-1e-17, 1.0), "0");
        assert_eq!(tick_label(400.0), "400");
        assert_eq!(tick_label(12.5), "12.5");
        assert_eq!(tick_label(-0.05), "-0.05");
        assert_eq!(tick_label(2.5e-5), "2.5e-5");
        assert_eq!(tick_label(3e7), "3e7");
        assert_eq!(tick_label_in(6.938893904e-18, 0.3), "0");
        assert_eq!(tick_label_in(2e-5, 1e-4), "2e-5");
    }

    #[test]
    fn log_axes_label_every_decade_below_one_too() {
        assert_eq!(decades(0.004, 30.0), vec![0.01, 0.1, 1.0, 10.0]);
        let labels: Vec<String> = decades(0.004, 30.0)
            .into_iter()
            .map(log_tick_label)
            .collect();
        assert_eq!(labels, ["0.01", "0.1", "1", "10"]);
        assert_eq!(log_tick_label(3.0), "");
        assert_eq!(log_tick_label(1e-6), "1e-6");
        assert_eq!(decades(2.0, 5.0), vec![1.0]);
    }
}
