//! What a figure drew, recorded while it draws, so that a test can check mechanically what a
//! reader would see wrong: a text with a character the bundled font has no glyph for (drawn as a
//! box in the PNG), an axis with fewer than two labelled ticks, two legend entries with the same
//! mark, a mark the legend does not explain, a legend covering a mark, a mark outside its axes.
//!
//! [`super::render`] keeps one [`Audit`] per file it draws; [`capture`] hands a test the records
//! of every figure drawn inside it (the library's own drawing calls, so the checks see exactly
//! what the commands write).

use std::cell::RefCell;
use std::path::PathBuf;

use plotters::style::BLACK;

use super::legend::{Entry, Key};

/// A pixel rectangle of the whole figure: top left and bottom right, inclusive.
pub type Rect = ((i32, i32), (i32, i32));

/// One chart (a figure has one, or one per panel): its plotting area and labelled ticks.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Panel {
    /// The plotting area, figure pixels.
    pub plot: Rect,
    /// The x axis's tick labels (non-empty ones), in drawing order.
    pub x_ticks: Vec<String>,
    /// The y axis's.
    pub y_ticks: Vec<String>,
}

/// A mark of the data as drawn: where (figure pixels) and with which key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mark {
    /// Its pixel.
    pub at: (i32, i32),
    /// What it looks like (it must be a legend entry's).
    pub key: Key,
}

/// Everything one figure recorded.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Record {
    /// The figure's pixel size.
    pub size: (u32, u32),
    /// Every text drawn.
    pub texts: Vec<String>,
    /// The charts.
    pub panels: Vec<Panel>,
    /// The legend's box and entries.
    pub legend: Option<(Rect, Vec<Entry>)>,
    /// The data's marks (markers, bar ends, curve vertices).
    pub marks: Vec<Mark>,
}

/// The recorder a figure draws with (interior mutability: tick formatters and the text backend
/// hold shared references).
#[derive(Debug, Default)]
pub struct Audit(RefCell<Record>);

/// Which axis a tick label belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// Horizontal.
    X,
    /// Vertical.
    Y,
}

impl Audit {
    /// A recorder for a figure of `size` px.
    pub fn new(size: (u32, u32)) -> Self {
        Audit(RefCell::new(Record {
            size,
            ..Record::default()
        }))
    }

    /// A text was drawn.
    pub fn text(&self, t: &str) {
        self.0.borrow_mut().texts.push(t.to_string());
    }

    /// A chart's mesh begins: the following ticks are its.
    pub fn panel(&self, plot: Rect) {
        self.0.borrow_mut().panels.push(Panel {
            plot,
            ..Panel::default()
        });
    }

    /// Tick label `label` on `axis` of the last chart (empty labels are unlabelled ticks).
    pub fn tick(&self, axis: Axis, label: &str) {
        if label.is_empty() {
            return;
        }
        let mut r = self.0.borrow_mut();
        if let Some(p) = r.panels.last_mut() {
            let ticks = match axis {
                Axis::X => &mut p.x_ticks,
                Axis::Y => &mut p.y_ticks,
            };
            if !ticks.iter().any(|t| t == label) {
                ticks.push(label.to_string());
            }
        }
    }

    /// The legend's box and entries.
    pub fn legend(&self, rect: Rect, entries: Vec<Entry>) {
        self.0.borrow_mut().legend = Some((rect, entries));
    }

    /// A mark of the data at pixel `at`, drawn as `key` shows.
    pub fn mark(&self, at: (i32, i32), key: Key) {
        self.0.borrow_mut().marks.push(Mark { at, key });
    }

    /// What was recorded.
    pub fn into_record(self) -> Record {
        self.0.into_inner()
    }
}

fn inside(((x0, y0), (x1, y1)): Rect, (x, y): (i32, i32), slack: i32) -> bool {
    x >= x0 - slack && x <= x1 + slack && y >= y0 - slack && y <= y1 + slack
}

impl Record {
    /// What a reader would find wrong, one line each; empty when the figure passes.
    pub fn problems(&self) -> Vec<String> {
        let mut out = Vec::new();
        for t in &self.texts {
            for c in t.chars().filter(|&c| !super::font::has_glyph(c)) {
                out.push(format!("text '{t}': no glyph for U+{:04X}", c as u32));
            }
        }
        for (i, p) in self.panels.iter().enumerate() {
            for (axis, ticks) in [("x", &p.x_ticks), ("y", &p.y_ticks)] {
                if ticks.len() < 2 {
                    out.push(format!(
                        "panel {i}: the {axis} axis has {} labelled tick(s) {ticks:?}",
                        ticks.len()
                    ));
                }
            }
        }
        let entries: &[Entry] = self.legend.as_ref().map_or(&[], |l| &l.1);
        for (i, a) in entries.iter().enumerate() {
            for b in &entries[i + 1..] {
                if a.key == b.key {
                    out.push(format!("'{}' and '{}' share one mark", a.label, b.label));
                }
                if a.label == b.label {
                    out.push(format!("two legend entries say '{}'", a.label));
                }
            }
        }
        // A mark is explained by an entry with its key, or by a black entry of its shape and
        // another entry of its colour (a legend that lists kinds of mark once, in black).
        let explained = |k: Key| {
            entries.iter().any(|e| e.key == k)
                || (entries.iter().any(|e| e.key == k.in_color(BLACK))
                    && entries.iter().any(|e| e.key.color() == k.color()))
        };
        let mut unexplained: Vec<Key> = Vec::new();
        for m in &self.marks {
            if !explained(m.key) && !unexplained.contains(&m.key) {
                unexplained.push(m.key);
                out.push(format!(
                    "a mark {:?} at {:?} has no legend entry",
                    m.key, m.at
                ));
            }
            if let Some((rect, _)) = &self.legend {
                if inside(*rect, m.at, 0) {
                    out.push(format!("the legend {rect:?} covers a mark at {:?}", m.at));
                }
            }
            // A mark is drawn within some chart (a few px of offset beside a point allowed).
            if !self.panels.iter().any(|p| inside(p.plot, m.at, 1)) {
                out.push(format!("a mark at {:?} lies outside every chart", m.at));
            }
        }
        if let Some((((x0, y0), (x1, y1)), _)) = &self.legend {
            let (w, h) = (self.size.0 as i32, self.size.1 as i32);
            if *x0 < 0 || *y0 < 0 || *x1 >= w || *y1 >= h {
                out.push(format!(
                    "the legend {:?} runs off the figure",
                    ((x0, y0), (x1, y1))
                ));
            }
        }
        out
    }
}

thread_local! {
    static CAPTURE: RefCell<Option<Vec<(PathBuf, Record)>>> = const { RefCell::new(None) };
}

/// Run `f` and return, beside its result, the record of every figure drawn on this thread
/// while it ran, with the file each went to.
pub fn capture<R>(f: impl FnOnce() -> R) -> (R, Vec<(PathBuf, Record)>) {
    CAPTURE.with(|c| *c.borrow_mut() = Some(Vec::new()));
    let r = f();
    let got = CAPTURE.with(|c| c.borrow_mut().take()).unwrap_or_default();
    (r, got)
}

/// Hand a drawn figure's record to a running [`capture`] (none running: dropped).
pub(super) fn captured(path: PathBuf, record: Record) {
    CAPTURE.with(|c| {
        if let Some(v) = c.borrow_mut().as_mut() {
            v.push((path, record));
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::symbol::{Shape, Symbol};
    use plotters::style::RGBColor;

    fn good() -> Record {
        let dot = Key::Mark(Symbol::filled(Shape::Circle, RGBColor(1, 2, 3)));
        let tri = Key::Mark(Symbol::hollow(Shape::TriangleUp, RGBColor(1, 2, 3)));
        Record {
            size: (500, 400),
            texts: vec!["ρ̂ and p̂ = 1".into()],
            panels: vec![Panel {
                plot: ((50, 20), (350, 350)),
                x_ticks: vec!["0".into(), "1".into()],
                y_ticks: vec!["0.1".into(), "1".into()],
            }],
            legend: Some((
                ((360, 20), (490, 80)),
                vec![Entry::new("measured", dot), Entry::new("theory", tri)],
            )),
            marks: vec![
                Mark {
                    at: (100, 100),
                    key: dot,
                },
                Mark {
                    at: (200, 100),
                    key: tri,
                },
            ],
        }
    }

    /// Each check fails on the figure fault it names (so the figure test can fail).
    #[test]
    fn every_check_finds_its_fault() {
        assert_eq!(good().problems(), Vec::<String>::new());
        let fault = |f: &dyn Fn(&mut Record), want: &str| {
            let mut r = good();
            f(&mut r);
            let p = r.problems();
            assert!(p.iter().any(|l| l.contains(want)), "{want}: {p:?}");
        };
        fault(&|r| r.texts.push("a 中 b".into()), "no glyph for U+4E2D");
        fault(
            &|r| r.panels[0].y_ticks.truncate(1),
            "y axis has 1 labelled",
        );
        fault(
            &|r| {
                let l = r.legend.as_mut().unwrap();
                l.1[1].key = l.1[0].key;
            },
            "share one mark",
        );
        fault(
            &|r| r.legend.as_mut().unwrap().1.truncate(1),
            "has no legend entry",
        );
        // A black kind entry explains a coloured mark only with an entry of that colour.
        fault(
            &|r| {
                let l = r.legend.as_mut().unwrap();
                l.1[1].key = l.1[1].key.in_color(plotters::style::BLACK);
                l.1[0].key = Key::Swatch(RGBColor(9, 9, 9));
            },
            "has no legend entry",
        );
        fault(&|r| r.marks[0].at = (400, 50), "covers a mark");
        fault(&|r| r.marks[0].at = (10, 380), "outside every chart");
        fault(
            &|r| r.legend.as_mut().unwrap().0 = ((360, 20), (520, 80)),
            "runs off the figure",
        );
    }
}
