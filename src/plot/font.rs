//! The bundled DejaVu Sans registered with plotters, so figures lay out text without system fonts.
//!
//! The font is assets/fonts/DejaVuSans.ttf (Bitstream Vera licence beside it). Every figure of the
//! program registers it through [`ensure_registered`] ([`super::render`] does); [`face`] is the same font
//! for [`super::typeset`]'s layout and the glyph check.

use std::sync::OnceLock;

use plotters::style::FontStyle;

/// The family name every text style of our figures uses.
pub const FAMILY: &str = "sans-serif";

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The bundled font's outlines and metrics, parsed once, for [`super::typeset`]'s layout and
/// glyph check.
pub fn face() -> &'static ab_glyph::FontRef<'static> {
    static FACE: OnceLock<ab_glyph::FontRef<'static>> = OnceLock::new();
    FACE.get_or_init(|| {
        ab_glyph::FontRef::try_from_slice(FONT).expect("the bundled DejaVu Sans parses")
    })
}

/// Whether the bundled font has a glyph for `c` (not the .notdef box).
pub fn has_glyph(c: char) -> bool {
    use ab_glyph::Font;
    face().glyph_id(c).0 != 0
}

/// Register the bundled font once; false if it could not be parsed (a broken build).
pub fn ensure_registered() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok())
}
