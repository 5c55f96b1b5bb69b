//! The legend every figure draws, outside its axes: one entry per kind of mark or line, each a
//! [`Key`] (the mark as drawn) and a label, in a white box with a black border beside or below
//! the plot, so it never covers data. Its box and entries go into the figure's
//! [`super::audit::Audit`], where a test checks that every key is distinct, that every drawn
//! mark has an entry and that the box is clear of every mark.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::audit::Audit;
use super::font::FAMILY;
use super::symbol::{self, Symbol};
use super::{e2s, DrawResult};

/// How an entry's mark looks: what the figure draws for the things the entry names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// A line, solid or dashed, with an optional marker on it.
    Line {
        /// Its colour.
        color: RGBColor,
        /// Dashed (standard Sonine in the paper's figures) or solid.
        dashed: bool,
        /// A marker at its points.
        marker: Option<Symbol>,
    },
    /// A marker alone.
    Mark(Symbol),
    /// A marker with a vertical bar through it (a mean ± its spread, a fit with its interval).
    VerticalBar(Symbol),
    /// A marker on a horizontal bar (a zero crossing with its interval).
    HorizontalBar(Symbol),
    /// A bar with end caps and a dot: an MD bracket from stable to unstable.
    Bracket(RGBColor),
    /// An arrow from a capped end: a one-sided MD bound.
    Arrow(RGBColor),
    /// A dashed bar: an inconsistent pair (its ends are marked by their own entry).
    DashedBar(RGBColor),
    /// A filled swatch: a colour that means one value (the trade's S).
    Swatch(RGBColor),
}

impl Key {
    /// Its colour.
    pub fn color(self) -> RGBColor {
        match self {
            Key::Line { color, .. }
            | Key::Bracket(color)
            | Key::Arrow(color)
            | Key::DashedBar(color)
            | Key::Swatch(color) => color,
            Key::Mark(m) | Key::VerticalBar(m) | Key::HorizontalBar(m) => m.color,
        }
    }

    /// The same key in `color`: a legend lists a kind of mark once, in black, and lets the
    /// figure's other entries say what each colour means.
    pub fn in_color(self, color: RGBColor) -> Key {
        match self {
            Key::Line { dashed, marker, .. } => Key::Line {
                color,
                dashed,
                marker: marker.map(|m| m.in_color(color)),
            },
            Key::Bracket(_) => Key::Bracket(color),
            Key::Arrow(_) => Key::Arrow(color),
            Key::DashedBar(_) => Key::DashedBar(color),
            Key::Swatch(_) => Key::Swatch(color),
            Key::Mark(m) => Key::Mark(m.in_color(color)),
            Key::VerticalBar(m) => Key::VerticalBar(m.in_color(color)),
            Key::HorizontalBar(m) => Key::HorizontalBar(m.in_color(color)),
        }
    }
}

/// One line of a legend.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// The words.
    pub label: String,
    /// The mark.
    pub key: Key,
}

impl Entry {
    /// An entry.
    pub fn new(label: impl Into<String>, key: Key) -> Self {
        Entry {
            label: label.into(),
            key,
        }
    }
}

/// Width of the slot a key is drawn in, px.
const KEY_PX: i32 = 34;
/// Padding inside the box, px.
const PAD: i32 = 8;

/// The box a legend of `entries` at `size` px takes: (width, height), measured as
/// [`super::typeset`] lays the text out (so a figure can size itself before it draws).
pub fn extent(entries: &[Entry], size: u32) -> (i32, i32) {
    let text = entries
        .iter()
        .map(|e| super::typeset::text_width(&e.label, f64::from(size)).ceil() as i32)
        .max()
        .unwrap_or(0);
    let row = size as i32 + 8;
    (KEY_PX + text + 3 * PAD, row * entries.len() as i32 + PAD)
}

/// Stroke the segment `from`–`to` of `area` in `style`.
fn segment<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    from: (i32, i32),
    to: (i32, i32),
    style: ShapeStyle,
) -> DrawResult {
    area.draw(&PathElement::new(vec![from, to], style))
        .map_err(e2s)
}

/// Draw the key `k` centred on pixel (x, y) of `area` in a slot [`KEY_PX`] wide.
pub fn draw_key<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    k: Key,
) -> DrawResult {
    let h = KEY_PX / 2 - 2;
    match k {
        Key::Line {
            color,
            dashed,
            marker,
        } => {
            let style = color.stroke_width(2);
            if dashed {
                for (a, b) in [(-h, -h / 3 - 2), (-h / 3 + 2, h / 3 - 2), (h / 3 + 2, h)] {
                    segment(area, (x + a, y), (x + b, y), style)?;
                }
            } else {
                segment(area, (x - h, y), (x + h, y), style)?;
            }
            if let Some(m) = marker {
                symbol::draw(area, (x, y), m)?;
            }
        }
        Key::Mark(m) => symbol::draw(area, (x, y), m)?,
        Key::VerticalBar(m) => {
            segment(area, (x, y - 8), (x, y + 8), m.color.stroke_width(1))?;
            symbol::draw(area, (x, y), m)?;
        }
        Key::HorizontalBar(m) => {
            segment(area, (x - h, y), (x + h, y), m.color.stroke_width(2))?;
            for end in [x - h, x + h] {
                segment(area, (end, y - 4), (end, y + 4), m.color.stroke_width(2))?;
            }
            symbol::draw(area, (x, y), m)?;
        }
        Key::Bracket(color) => {
            segment(area, (x, y - 8), (x, y + 8), color.stroke_width(3))?;
            for end in [y - 8, y + 8] {
                segment(area, (x - 4, end), (x + 4, end), color.stroke_width(2))?;
            }
            area.draw(&Circle::new((x, y), 3, color.filled()))
                .map_err(e2s)?;
        }
        Key::Arrow(color) => {
            segment(area, (x - 4, y + 8), (x + 4, y + 8), color.stroke_width(2))?;
            segment(area, (x, y + 8), (x, y - 3), color.stroke_width(2))?;
            area.draw(&Polygon::new(
                vec![(x, y - 9), (x - 4, y - 3), (x + 4, y - 3)],
                color.filled(),
            ))
            .map_err(e2s)?;
        }
        Key::DashedBar(color) => {
            for (a, b) in [(-5, -2), (2, 5)] {
                segment(area, (x, y + a), (x, y + b), color.stroke_width(2))?;
            }
            for end in [y - 8, y + 8] {
                for d in [-3, 3] {
                    segment(
                        area,
                        (x - 3, end - d),
                        (x + 3, end + d),
                        color.stroke_width(1),
                    )?;
                }
            }
        }
        Key::Swatch(color) => {
            area.draw(&Rectangle::new(
                [(x - 7, y - 5), (x + 7, y + 5)],
                color.filled(),
            ))
            .map_err(e2s)?;
        }
    }
    Ok(())
}

/// Draw the legend of `entries` with its top left corner at pixel `at` of `area`, text at
/// `size` px, and record its box and entries in `audit`.
pub fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    at: (i32, i32),
    entries: &[Entry],
    size: u32,
    audit: &Audit,
) -> DrawResult {
    if entries.is_empty() {
        return Ok(());
    }
    let (w, h) = extent(entries, size);
    let (x0, y0) = at;
    area.draw(&Rectangle::new(
        [(x0, y0), (x0 + w, y0 + h)],
        WHITE.filled(),
    ))
    .map_err(e2s)?;
    area.draw(&Rectangle::new([(x0, y0), (x0 + w, y0 + h)], BLACK))
        .map_err(e2s)?;
    let row = size as i32 + 8;
    let style = TextStyle::from((FAMILY, size)).pos(plotters::style::text_anchor::Pos::new(
        plotters::style::text_anchor::HPos::Left,
        plotters::style::text_anchor::VPos::Center,
    ));
    for (i, e) in entries.iter().enumerate() {
        let y = y0 + PAD / 2 + row * i as i32 + row / 2;
        draw_key(area, (x0 + PAD + KEY_PX / 2, y), e.key)?;
        area.draw_text(&e.label, &style, (x0 + PAD + KEY_PX + PAD, y))
            .map_err(e2s)?;
    }
    let (bx, by) = area.get_base_pixel();
    audit.legend(
        ((bx + x0, by + y0), (bx + x0 + w, by + y0 + h)),
        entries.to_vec(),
    );
    Ok(())
}
