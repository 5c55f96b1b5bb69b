//! The marker shapes of every figure, drawn in pixels about a point, so that a series is told
//! apart by shape and fill as well as colour: a hollow shape is a white one with a coloured
//! outline (plotters' `TriangleMarker` fills whatever style it is given, which is how a hollow
//! and a filled triangle once looked the same).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{e2s, DrawResult};

/// A marker's outline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// ●
    Circle,
    /// ■
    Square,
    /// ◆
    Diamond,
    /// ▲
    TriangleUp,
    /// ▼
    TriangleDown,
    /// ×
    Cross,
}

/// A marker: shape, fill, colour and half size in px.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Symbol {
    /// Its outline.
    pub shape: Shape,
    /// Filled, or white inside a coloured outline (a cross is always strokes).
    pub filled: bool,
    /// Its colour.
    pub color: RGBColor,
    /// Half its width in px.
    pub size: i32,
}

impl Symbol {
    /// A filled `shape` of half width 5 px.
    pub fn filled(shape: Shape, color: RGBColor) -> Self {
        Symbol {
            shape,
            filled: true,
            color,
            size: 5,
        }
    }

    /// A hollow `shape` of half width 5 px.
    pub fn hollow(shape: Shape, color: RGBColor) -> Self {
        Symbol {
            filled: false,
            ..Symbol::filled(shape, color)
        }
    }

    /// The same symbol in another colour (a legend draws a kind of mark in black).
    pub fn in_color(self, color: RGBColor) -> Self {
        Symbol { color, ..self }
    }
}

/// The outline of `shape` of half width `r` about (x, y).
fn outline(shape: Shape, (x, y): (i32, i32), r: i32) -> Vec<(i32, i32)> {
    match shape {
        Shape::Square => vec![
            (x - r, y - r),
            (x + r, y - r),
            (x + r, y + r),
            (x - r, y + r),
        ],
        Shape::Diamond => vec![
            (x, y - r - 1),
            (x + r + 1, y),
            (x, y + r + 1),
            (x - r - 1, y),
        ],
        Shape::TriangleUp => vec![(x, y - r - 1), (x + r + 1, y + r), (x - r - 1, y + r)],
        Shape::TriangleDown => vec![(x, y + r + 1), (x + r + 1, y - r), (x - r - 1, y - r)],
        Shape::Circle | Shape::Cross => Vec::new(),
    }
}

/// Draw `s` centred on pixel `at` of `area`.
pub fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    at: (i32, i32),
    s: Symbol,
) -> DrawResult {
    let (x, y) = at;
    let r = s.size;
    let stroke = s.color.stroke_width(2);
    match s.shape {
        Shape::Cross => {
            area.draw(&PathElement::new(
                vec![(x - r, y - r), (x + r, y + r)],
                stroke,
            ))
            .map_err(e2s)?;
            area.draw(&PathElement::new(
                vec![(x - r, y + r), (x + r, y - r)],
                stroke,
            ))
            .map_err(e2s)
        }
        Shape::Circle => {
            let fill = if s.filled { s.color } else { WHITE };
            area.draw(&Circle::new(at, r, fill.filled())).map_err(e2s)?;
            area.draw(&Circle::new(at, r, stroke)).map_err(e2s)
        }
        shape => {
            let pts = outline(shape, at, r);
            let fill = if s.filled { s.color } else { WHITE };
            area.draw(&Polygon::new(pts.clone(), fill.filled()))
                .map_err(e2s)?;
            let mut closed = pts.clone();
            closed.push(pts[0]);
            area.draw(&PathElement::new(closed, stroke)).map_err(e2s)
        }
    }
}
