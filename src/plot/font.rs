//! The bundled DejaVu Sans registered with plotters, so figures lay out text without system fonts.
//!
//! The font is assets/fonts/DejaVuSans.ttf (Bitstream Vera licence beside it). Every figure of the
//! program registers it through [`ensure_registered`] ([`super::render`] does).

use std::sync::OnceLock;

use plotters::style::FontStyle;

/// The family name every text style of our figures uses.
pub const FAMILY: &str = "sans-serif";

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Register the bundled font once; false if it could not be parsed (a broken build).
pub fn ensure_registered() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok())
}

/// Draw a chart's series legend as every figure of the program does: a white box of the given
/// opacity with a black border, our font at `size` px, at `position`.
pub fn draw_legend<'a, DB, CT>(
    chart: &mut plotters::chart::ChartContext<'a, DB, CT>,
    position: plotters::chart::SeriesLabelPosition,
    size: u32,
    opacity: f64,
) -> Result<(), String>
where
    DB: plotters::prelude::DrawingBackend + 'a,
    CT: plotters::coord::CoordTranslate,
{
    use plotters::style::{Color, BLACK, WHITE};
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(opacity))
        .border_style(BLACK)
        .label_font((FAMILY, size))
        .draw()
        .map_err(|e| e.to_string())
}
