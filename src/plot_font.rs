//! Registers the bundled DejaVu Sans with plotters, so figures lay out text without system fonts.
//!
//! The font is assets/fonts/DejaVuSans.ttf (Bitstream Vera licence beside it). Every figure of the
//! program (theory curves, pictures, spectra plots) registers it through [`ensure_registered`].

use std::sync::OnceLock;

use plotters::style::FontStyle;

/// The family name every text style of our figures uses.
pub const FAMILY: &str = "sans-serif";

static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// Register the bundled font once; false if it could not be parsed (a broken build).
pub fn ensure_registered() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok())
}
