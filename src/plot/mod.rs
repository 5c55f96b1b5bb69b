//! The drawing every figure of the program shares (theory's critical lengths, the pictures and
//! spectra plots, a scan's critical-size and growth figures, the bench trade's Pareto plot): the
//! file output by extension with the bundled font ([`font`]) and its text laid out the same in
//! SVG and PNG ([`typeset`]), axes whose ticks read as a person writes numbers and whose log axes
//! carry at least two labels ([`axes`]), marker shapes ([`symbol`]), the legend outside the axes
//! ([`legend`]), the marks of a critical-size bracket ([`marks`]), and the record of what each
//! figure drew that the figure test checks ([`audit`]).

pub mod audit;
pub mod axes;
pub mod font;
pub mod legend;
pub mod marks;
pub mod scan_figures;
pub mod symbol;
pub mod trade;
pub mod typeset;

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use audit::Audit;
use typeset::Typeset;

/// The series colours of every figure with more than two series (a growth panel's φ's, the
/// trade's S values): ten before a colour repeats, where a growth panel changes the marker's
/// shape instead (`scan_figures::GROWTH_SHAPES`).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(60, 60, 60),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
];

/// What drawing returns: the backend's error as text.
pub type DrawResult = Result<(), String>;

/// An f64 axis of a plotters chart, as every chart here has: the bound the drawing helpers
/// share, said once.
pub trait F64Axis:
    plotters::coord::ranged1d::Ranged<ValueType = f64> + plotters::coord::ranged1d::ValueFormatter<f64>
{
}

impl<T> F64Axis for T where
    T: plotters::coord::ranged1d::Ranged<ValueType = f64>
        + plotters::coord::ranged1d::ValueFormatter<f64>
{
}

/// A figure drawable on any plotters backend (SVG or bitmap).
pub trait Figure {
    /// Pixel size.
    fn size(&self) -> (u32, u32);
    /// Draw onto `root`, recording what it draws in `audit`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, audit: &Audit) -> DrawResult;
}

/// The image formats, by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageFormat {
    /// Scalable vector graphics (`.svg`).
    Svg,
    /// Portable network graphics (`.png`).
    Png,
}

impl ImageFormat {
    /// The format of `path` by its extension (case-insensitive); `None` for anything else.
    pub fn of(path: &Path) -> Option<Self> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("svg") => Some(ImageFormat::Svg),
            Some("png") => Some(ImageFormat::Png),
            _ => None,
        }
    }
}

/// Write `figure` to `path` as SVG or PNG by its extension, with the bundled font laid out by
/// [`typeset`]. The figure is drawn in memory and written whole ([`crate::atomic::write`]): a
/// full disk leaves the old file or none, never half a PNG. What it drew goes to a running
/// [`audit::capture`].
pub fn render(path: &Path, figure: &impl Figure) -> DrawResult {
    if !font::ensure_registered() {
        return Err("the bundled font assets/fonts/DejaVuSans.ttf could not be registered".into());
    }
    let fail = |m: String| format!("could not draw '{}': {m}", path.display());
    let audit = Audit::new(figure.size());
    let bytes = match ImageFormat::of(path) {
        Some(ImageFormat::Svg) => {
            let mut text = String::new();
            {
                let svg = SVGBackend::with_string(&mut text, figure.size());
                let root = Typeset::new(svg, false, &audit).into_drawing_area();
                figure.draw(&root, &audit).map_err(fail)?;
                root.present().map_err(|e| fail(e.to_string()))?;
            }
            text.into_bytes()
        }
        Some(ImageFormat::Png) => {
            let (w, h) = figure.size();
            let mut rgb = vec![0u8; w as usize * h as usize * 3];
            {
                let bitmap = BitMapBackend::with_buffer(&mut rgb, (w, h));
                let root = Typeset::new(bitmap, true, &audit).into_drawing_area();
                figure.draw(&root, &audit).map_err(fail)?;
                root.present().map_err(|e| fail(e.to_string()))?;
            }
            png(&rgb, w, h).map_err(|e| fail(e.to_string()))?
        }
        None => {
            return Err(format!(
                "'{}': a figure must end in .svg or .png",
                path.display()
            ))
        }
    };
    crate::atomic::write(path, &bytes)
        .map_err(|e| format!("could not write '{}': {e}", path.display()))?;
    audit::captured(path.to_path_buf(), audit.into_record());
    Ok(())
}

/// A figure split in two: the plot (left) and the legend strip (right).
pub type Split<DB> = (DrawingArea<DB, Shift>, DrawingArea<DB, Shift>);

/// Fill `root` white and split it into the plot (left) and a strip on the right for the legend
/// of `entries` at `text` px, `gap` px wider than the legend, which so never covers data.
pub fn legend_strip<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    entries: &[legend::Entry],
    text: u32,
    gap: i32,
) -> Result<Split<DB>, String> {
    root.fill(&WHITE).map_err(e2s)?;
    let (width, _) = legend::extent(entries, text);
    let w = root.dim_in_pixel().0 as i32;
    Ok(root.split_horizontally(w - width - gap))
}

/// An RGB buffer as PNG, with the encoder and settings of plotters' own file output.
fn png(rgb: &[u8], w: u32, h: u32) -> image::ImageResult<Vec<u8>> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out).write_image(rgb, w, h, image::ColorType::Rgb8)?;
    Ok(out)
}

/// A drawing error as text.
pub fn e2s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}
