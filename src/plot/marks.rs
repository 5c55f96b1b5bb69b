//! The marks of a critical size measured between a stable and an unstable box: a bar from the
//! largest stable to the smallest unstable size with a dot at the midpoint; a one-sided bound as
//! an arrow pointing where the critical size lies (only stable sizes: above the largest; only
//! unstable ones: below the smallest); an inconsistent pair (a stable size above an unstable one)
//! as a dashed bar with crosses, never as an ordinary bar; and the legend entries that say so.

use plotters::prelude::*;

use super::{e2s, DrawResult, F64Axis};

/// What is known of one critical size, in the units of the y axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// Stable at `lower`, unstable at `upper` ≥ `lower`; `critical` their midpoint.
    Between {
        /// Largest stable size.
        lower: f64,
        /// Smallest unstable size.
        upper: f64,
        /// The estimate (drawn as a dot).
        critical: Option<f64>,
    },
    /// Only stable sizes: the critical size is above this, the largest.
    Above(f64),
    /// Only unstable sizes: the critical size is below this, the smallest.
    Below(f64),
    /// A stable size (`lower`) above an unstable one (`upper`): no estimate.
    Inconsistent {
        /// The stable size, above `upper`.
        lower: f64,
        /// The unstable size.
        upper: f64,
    },
}

/// Which kinds of mark a figure drew (for its legend).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Drawn {
    /// Some two-sided bar.
    pub between: bool,
    /// Some arrow.
    pub one_sided: bool,
    /// Some inconsistent pair.
    pub inconsistent: bool,
}

/// Length of a one-sided bound's arrow in pixels.
const ARROW_PX: i32 = 34;
/// Half width of the bars' end caps in pixels.
const CAP_PX: i32 = 5;

/// Draw `bound` at `x` in `color`, recording its kind in `drawn`.
pub fn draw_bound<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    x: f64,
    bound: Bound,
    color: RGBColor,
    drawn: &mut Drawn,
) -> DrawResult
where
    DB: DrawingBackend + 'a,
    X: F64Axis,
    Y: F64Axis,
{
    let cap = |y: f64| {
        EmptyElement::at((x, y))
            + PathElement::new(vec![(-CAP_PX, 0), (CAP_PX, 0)], color.stroke_width(2))
    };
    match bound {
        Bound::Between {
            lower,
            upper,
            critical,
        } => {
            drawn.between = true;
            chart
                .draw_series([PathElement::new(
                    vec![(x, lower), (x, upper)],
                    color.stroke_width(3),
                )])
                .map_err(e2s)?;
            chart.draw_series([cap(lower), cap(upper)]).map_err(e2s)?;
            if let Some(c) = critical {
                chart
                    .draw_series([Circle::new((x, c), 4, color.filled())])
                    .map_err(e2s)?;
            }
        }
        Bound::Above(y) | Bound::Below(y) => {
            drawn.one_sided = true;
            // Pixel y grows downwards: an upward arrow has negative offsets.
            let dir = if matches!(bound, Bound::Above(_)) {
                -1
            } else {
                1
            };
            chart
                .draw_series([cap(y)
                    + PathElement::new(vec![(0, 0), (0, dir * ARROW_PX)], color.stroke_width(3))
                    + Polygon::new(
                        vec![
                            (0, dir * (ARROW_PX + 9)),
                            (-6, dir * (ARROW_PX - 2)),
                            (6, dir * (ARROW_PX - 2)),
                        ],
                        color.filled(),
                    )])
                .map_err(e2s)?;
        }
        Bound::Inconsistent { lower, upper } => {
            drawn.inconsistent = true;
            chart
                .draw_series(DashedLineSeries::new(
                    [(x, upper), (x, lower)],
                    4,
                    4,
                    color.stroke_width(2),
                ))
                .map_err(e2s)?;
            chart
                .draw_series([lower, upper].map(|y| Cross::new((x, y), 6, color.stroke_width(2))))
                .map_err(e2s)?;
        }
    }
    Ok(())
}

/// Legend entries, in black, for the kinds of mark in `drawn`.
pub fn legend_entries<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    drawn: Drawn,
) -> DrawResult
where
    DB: DrawingBackend + 'a,
    X: F64Axis,
    Y: F64Axis,
{
    let none = std::iter::empty::<Circle<(f64, f64), i32>>;
    if drawn.between {
        chart
            .draw_series(none())
            .map_err(e2s)?
            .label("MD bracket: largest stable to smallest unstable L/d, ● midpoint")
            .legend(|(x, y)| {
                EmptyElement::at((x + 10, y))
                    + PathElement::new(vec![(0, -7), (0, 7)], BLACK.stroke_width(3))
                    + Circle::new((0, 0), 3, BLACK.filled())
            });
    }
    if drawn.one_sided {
        chart
            .draw_series(none())
            .map_err(e2s)?
            .label("one-sided MD bound: ↑ all sizes stable, ↓ all unstable")
            .legend(|(x, y)| {
                EmptyElement::at((x + 10, y))
                    + PathElement::new(vec![(0, 7), (0, -4)], BLACK.stroke_width(2))
                    + Polygon::new(vec![(0, -9), (-4, -3), (4, -3)], BLACK.filled())
            });
    }
    if drawn.inconsistent {
        chart
            .draw_series(none())
            .map_err(e2s)?
            .label("inconsistent MD sizes: a stable one (×) above an unstable one (×)")
            .legend(|(x, y)| {
                EmptyElement::at((x + 10, y)) + Cross::new((0, 0), 5, BLACK.stroke_width(2))
            });
    }
    Ok(())
}
