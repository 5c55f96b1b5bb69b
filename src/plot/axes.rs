//! Axes: tick labels as a person writes the numbers (`0.3`, not `0.30000000000000004`; `0`, not
//! `-0.0`), log axes with a labelled tick at every decade (below 1 too: `0.01`, `0.1`, `1`, `10`)
//! — and at 2 and 5 times each, or every integer multiple, where the range holds fewer than two
//! decades (a four-shell spectrum spans less than one) — and unlabelled minor ticks between, the
//! mesh every figure draws with them, and numbers in titles at a chosen precision.

use std::ops::Range;

use plotters::coord::combinators::WithKeyPoints;
use plotters::prelude::*;

use super::audit::{Audit, Axis};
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

/// A log axis tick: m·10^k as a plain decimal from 10⁻⁴ to 10⁵ and as `1e-5` beyond, the
/// round-off of the power removed (`0.3`, not `0.30000000000000004`).
pub fn log_tick_label(v: f64) -> String {
    let k = v.log10().floor();
    let m = (v / 10f64.powf(k)).round();
    if (v / 10f64.powf(k) - m).abs() > 1e-6 {
        return tick_label(v);
    }
    tick_label(m * 10f64.powi(k as i32))
}

/// The range a log axis spans over `values`: their positive, finite ones from the least divided
/// by `pad` to the greatest times `pad`; 0.1 to 10 when there are none. A value of 0 or below
/// has no place on a log axis and must not set its range: a CPU cost read as 0 once gave an
/// axis from 0, whose decades 10^k for k from i32::MIN filled the memory until the kernel
/// killed the process. The caller draws such a value (or says it cannot).
pub fn log_extent(values: impl IntoIterator<Item = f64>, pad: f64) -> Range<f64> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(l, h), v| (l.min(v), h.max(v)));
    if lo.is_finite() {
        lo / pad..hi * pad
    } else {
        0.1..10.0
    }
}

/// The multiples m·10^k, m in `mantissas`, within [lo, hi]; none where [lo, hi] is not a
/// positive, finite range (no log axis has one: see [`log_extent`]).
fn multiples(lo: f64, hi: f64, mantissas: &[u32]) -> Vec<f64> {
    if !(lo > 0.0 && hi.is_finite() && hi >= lo) {
        return Vec::new();
    }
    (lo.log10().floor() as i32..=hi.log10().ceil() as i32)
        .flat_map(|k| mantissas.iter().map(move |&m| m as f64 * 10f64.powi(k)))
        .filter(|v| *v >= lo * (1.0 - 1e-12) && *v <= hi * (1.0 + 1e-12))
        .collect()
}

/// The decades 10^k within [lo, hi] (at least one: the nearest below lo when none lies inside;
/// none where [lo, hi] is not a positive, finite range).
pub fn decades(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi.is_finite() && hi >= lo) {
        return Vec::new();
    }
    let (k0, k1) = (lo.log10().ceil() as i32, hi.log10().floor() as i32);
    if k1 < k0 {
        return vec![10f64.powi(k1)];
    }
    (k0..=k1).map(|k| 10f64.powi(k)).collect()
}

/// The labelled ticks of a log axis over [lo, hi]: its decades when it holds two or more, else
/// 1, 2 and 5 times them, else every integer multiple (at least two for any range wider than a
/// factor 4, as every figure's log axis is: it pads its data by a factor 2 each side).
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let d = multiples(lo, hi, &[1]);
    if d.len() >= 2 {
        return d;
    }
    let t = multiples(lo, hi, &[1, 2, 5]);
    if t.len() >= 2 {
        return t;
    }
    multiples(lo, hi, &[1, 2, 3, 4, 5, 6, 7, 8, 9])
}

/// A log axis over `range` with bold (labelled) ticks at [`log_ticks`] and light ones at the
/// other integer multiples of each decade.
pub fn log_axis(range: Range<f64>) -> WithKeyPoints<LogCoord<f64>> {
    let (lo, hi) = (range.start, range.end);
    let major = log_ticks(lo, hi);
    let minor: Vec<f64> = multiples(lo, hi, &[1, 2, 3, 4, 5, 6, 7, 8, 9])
        .into_iter()
        .filter(|v| !major.iter().any(|m| (m / v - 1.0).abs() < 1e-9))
        .collect();
    range
        .log_scale()
        .with_key_points(major)
        .with_light_points(minor)
}

/// A number of a title or legend at `digits` significant digits, trailing zeros kept so the
/// precision shows (`27.99883527` → `28.00` at 4), exponent form as [`tick_label`] has it.
pub fn figure_number(v: f64, digits: usize) -> String {
    if !v.is_finite() || v == 0.0 {
        return tick_label(v);
    }
    let a = v.abs();
    if !(1e-4..1e6).contains(&a) {
        return exponent_label(v);
    }
    let magnitude = a.log10().floor() as i32;
    let decimals = (digits as i32 - 1 - magnitude).max(0) as usize;
    // Rounding may carry into a new digit (9.9996 → 10.000): one decimal fewer then.
    let s = format!("{v:.decimals$}");
    let carried = s
        .trim_start_matches('-')
        .split('.')
        .next()
        .map_or(0, str::len) as i32
        > magnitude.max(0) + 1;
    if carried && decimals > 0 {
        format!("{v:.*}", decimals - 1)
    } else {
        s
    }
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
/// and light grey minor lines; the chart's plotting area and its labelled ticks go to `audit`.
pub fn draw_mesh<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    (x_desc, x_scale): (&str, Scale),
    (y_desc, y_scale): (&str, Scale),
    text: AxisText,
    audit: &Audit,
) -> DrawResult
where
    DB: DrawingBackend + 'a,
    X: F64Axis,
    Y: F64Axis,
{
    let (px, py) = chart.plotting_area().get_pixel_range();
    audit.panel(((px.start, py.start), (px.end - 1, py.end - 1)));
    let (xr, yr) = (chart.x_range(), chart.y_range());
    // Plotters calls a formatter once per labelled (bold) tick it draws.
    let x_label = move |v: &f64| {
        let l = x_scale.label(*v, &xr);
        audit.tick(Axis::X, &l);
        l
    };
    let y_label = move |v: &f64| {
        let l = y_scale.label(*v, &yr);
        audit.tick(Axis::Y, &l);
        l
    };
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
    fn a_log_axis_takes_its_range_from_positive_values_only() {
        // 0 and negative values have no log coordinate: the range ignores them (2 to 50, padded
        // by 2: 1 to 100), and a range from 0 gives no ticks rather than 2^31 decades.
        let r = log_extent([0.0, 2.0, -3.0, 50.0, f64::NAN], 2.0);
        assert_eq!((r.start, r.end), (1.0, 100.0));
        let none = log_extent([0.0], 2.0);
        assert_eq!((none.start, none.end), (0.1, 10.0));
        assert!(log_ticks(0.0, 1.0).is_empty());
        assert!(decades(0.0, 1.0).is_empty());
        assert!(decades(-1.0, f64::INFINITY).is_empty());
    }

    #[test]
    fn log_axes_label_every_decade_below_one_too() {
        assert_eq!(decades(0.004, 30.0), vec![0.01, 0.1, 1.0, 10.0]);
        let labels: Vec<String> = decades(0.004, 30.0)
            .into_iter()
            .map(log_tick_label)
            .collect();
        assert_eq!(labels, ["0.01", "0.1", "1", "10"]);
        assert_eq!(log_tick_label(3.0), "3");
        assert_eq!(log_tick_label(0.30000000000000004), "0.3");
        assert_eq!(log_tick_label(1e-6), "1e-6");
        assert_eq!(decades(2.0, 5.0), vec![1.0]);
    }

    /// A range of less than two decades still gets two labels or more: 1-2-5, then every
    /// integer multiple (the four-shell spectrum of issue 27 item 9 spans 0.17 to 4.6).
    #[test]
    fn a_narrow_log_axis_has_two_labels_or_more() {
        assert_eq!(log_ticks(0.004, 30.0), vec![0.01, 0.1, 1.0, 10.0]);
        assert_eq!(log_ticks(0.17, 4.6), vec![0.2, 0.5, 1.0, 2.0]);
        assert_eq!(log_ticks(2.5, 4.5), vec![3.0, 4.0]);
        for (lo, hi) in [(0.3, 0.9), (7.0, 13.0), (0.02, 0.049), (1.3, 5.2)] {
            assert!(
                log_ticks(lo, hi).len() >= 2,
                "{lo}..{hi}: {:?}",
                log_ticks(lo, hi)
            );
        }
    }

    #[test]
    fn title_numbers_carry_the_precision_asked() {
        assert_eq!(figure_number(27.99883527, 4), "28.00");
        assert_eq!(figure_number(9.99996, 4), "10.00");
        assert_eq!(figure_number(0.123456, 3), "0.123");
        assert_eq!(figure_number(1234.6, 3), "1235");
        assert_eq!(figure_number(-2.71049, 3), "-2.71");
    }
}
