//! The marks of a critical size measured between a stable and an unstable box: a bar from the
//! largest stable to the smallest unstable size with a dot at the midpoint; a one-sided bound as
//! an arrow pointing where the critical size lies (only stable sizes: above the largest; only
//! unstable ones: below the smallest); an inconsistent pair (a stable size above an unstable one)
//! as a dashed bar with × at both ends, never as an ordinary bar; and the legend entries that
//! say so. Drawn in pixels (a bar sits a few px beside its φ, so the marks of one φ stand apart),
//! each recorded in the figure's audit.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::audit::Audit;
use super::legend::{Entry, Key};
use super::{e2s, DrawResult};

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

impl Drawn {
    /// Count `b` in.
    pub fn add(&mut self, b: &Bound) {
        match b {
            Bound::Between { .. } => self.between = true,
            Bound::Above(_) | Bound::Below(_) => self.one_sided = true,
            Bound::Inconsistent { .. } => self.inconsistent = true,
        }
    }
}

/// Length of a one-sided bound's arrow in pixels.
const ARROW_PX: i32 = 34;
/// Half width of the bars' end caps in pixels.
const CAP_PX: i32 = 4;

/// Draw `bound` on `area` (the whole figure) at pixel column `x`, `y_px` mapping a size to its
/// pixel row, in `color`; its ends go to `audit`.
pub fn draw_bound<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x: i32,
    y_px: &dyn Fn(f64) -> i32,
    bound: Bound,
    color: RGBColor,
    audit: &Audit,
) -> DrawResult {
    let path = |pts: Vec<(i32, i32)>, w: u32| {
        area.draw(&PathElement::new(pts, color.stroke_width(w)))
            .map_err(e2s)
    };
    let cap = |y: i32| path(vec![(x - CAP_PX, y), (x + CAP_PX, y)], 2);
    match bound {
        Bound::Between {
            lower,
            upper,
            critical,
        } => {
            let (lo, up) = (y_px(lower), y_px(upper));
            path(vec![(x, lo), (x, up)], 3)?;
            cap(lo)?;
            cap(up)?;
            if let Some(c) = critical {
                area.draw(&Circle::new((x, y_px(c)), 3, color.filled()))
                    .map_err(e2s)?;
            }
            for y in [lo, up] {
                audit.mark((x, y), Key::Bracket(color));
            }
        }
        Bound::Above(v) | Bound::Below(v) => {
            // Pixel y grows downwards: an upward arrow has negative offsets.
            let dir = if matches!(bound, Bound::Above(_)) {
                -1
            } else {
                1
            };
            let y = y_px(v);
            cap(y)?;
            path(vec![(x, y), (x, y + dir * ARROW_PX)], 3)?;
            area.draw(&Polygon::new(
                vec![
                    (x, y + dir * (ARROW_PX + 9)),
                    (x - 5, y + dir * (ARROW_PX - 2)),
                    (x + 5, y + dir * (ARROW_PX - 2)),
                ],
                color.filled(),
            ))
            .map_err(e2s)?;
            audit.mark((x, y), Key::Arrow(color));
        }
        Bound::Inconsistent { lower, upper } => {
            let (lo, up) = (y_px(lower), y_px(upper));
            let (top, bottom) = (lo.min(up), lo.max(up));
            let mut y = top;
            while y < bottom {
                path(vec![(x, y), (x, (y + 4).min(bottom))], 2)?;
                y += 8;
            }
            for y in [lo, up] {
                path(vec![(x - 5, y - 5), (x + 5, y + 5)], 2)?;
                path(vec![(x - 5, y + 5), (x + 5, y - 5)], 2)?;
                audit.mark((x, y), Key::DashedBar(color));
            }
        }
    }
    Ok(())
}

/// Legend entries, in black, for the kinds of mark in `drawn` (their colour is the mode's, named
/// by the figure's line entries).
pub fn legend_entries(drawn: Drawn) -> Vec<Entry> {
    let mut out = Vec::new();
    if drawn.between {
        out.push(Entry::new(
            "MD bracket: largest stable to smallest unstable L/d, ● midpoint",
            Key::Bracket(BLACK),
        ));
    }
    if drawn.one_sided {
        out.push(Entry::new(
            "one-sided MD bound: ↑ all sizes stable, ↓ all unstable",
            Key::Arrow(BLACK),
        ));
    }
    if drawn.inconsistent {
        out.push(Entry::new(
            "inconsistent MD sizes: a stable one (×) above an unstable one",
            Key::DashedBar(BLACK),
        ));
    }
    out
}
