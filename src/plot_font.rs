//! The bundled font's old path: it lives in [`crate::plot::font`] with the rest of the plotting
//! code; this re-export keeps code written against `crate::plot_font` building.

pub use crate::plot::font::{draw_legend, ensure_registered, FAMILY};
