//! The text of every figure, laid out once for both file formats: a drawing backend that wraps
//! plotters' SVG or bitmap backend, measures text with the bundled font's own metrics, draws the
//! glyphs of a PNG itself and writes each text it is given into the figure's [`Audit`].
//!
//! Why not plotters' raster text: its ab_glyph layout places every glyph's box at the pen and
//! drops the glyph's side bearing, so letters sit unevenly ("cl uster") and a combining mark —
//! zero advance, drawn left of the pen over the letter before it — lands after that letter
//! instead ("ρ;ˆp ˆ=" for "ρ̂, p̂ ="). No precomposed ρ̂ or p̂ exists in Unicode, and DejaVu Sans
//! carries U+0302 with its offset, so honouring the bearings is the whole fix and keeps the text
//! the same characters the SVG writes. The SVG backend still writes `<text>` (a viewer lays it
//! out); only its measured size comes from here, so both formats place the same boxes.

use ab_glyph::{point, Font, ScaleFont};
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
};

use super::audit::Audit;
use super::font::face;

/// A backend that typesets text with the bundled font: drawn here when `raster` (PNG), passed
/// to the inner backend otherwise (SVG); every text recorded in `audit`.
pub struct Typeset<'a, B> {
    inner: B,
    raster: bool,
    audit: &'a Audit,
}

impl<'a, B: DrawingBackend> Typeset<'a, B> {
    /// Wrap `inner`; `raster` when it is a bitmap, whose text this backend draws itself.
    pub fn new(inner: B, raster: bool, audit: &'a Audit) -> Self {
        Typeset {
            inner,
            raster,
            audit,
        }
    }
}

/// One glyph of a laid-out line: its id and its pen position (x along the baseline).
struct Placed {
    id: ab_glyph::GlyphId,
    x: f32,
}

/// A line of text at `size` px: its glyphs, its width and height, and its baseline's depth
/// below the top of the box (the ascent).
struct Line {
    glyphs: Vec<Placed>,
    width: f32,
    height: f32,
    ascent: f32,
}

/// Lay out `text` at `size` px: each glyph at the pen, the pen moved by the glyph's advance and
/// the kerning of the pair. A combining mark has no advance, so it stays over the letter before
/// it; its outline's bearing (applied when drawn) places it there.
fn layout(text: &str, size: f64) -> Line {
    let font = face().as_scaled(size as f32);
    let mut x = 0f32;
    let mut prev = None;
    let mut glyphs = Vec::with_capacity(text.len());
    for c in text.chars() {
        let id = font.glyph_id(c);
        if let Some(p) = prev {
            x += font.kern(p, id);
        }
        glyphs.push(Placed { id, x });
        x += font.h_advance(id);
        prev = Some(id);
    }
    Line {
        glyphs,
        width: x,
        height: font.ascent() - font.descent(),
        ascent: font.ascent(),
    }
}

/// The width in px of `text` at `size` px, as both formats lay it out.
pub fn text_width(text: &str, size: f64) -> f64 {
    f64::from(layout(text, size).width)
}

impl<B: DrawingBackend> DrawingBackend for Typeset<'_, B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }

    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_path(path, style)
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn estimate_text_size<TStyle: BackendTextStyle>(
        &self,
        text: &str,
        style: &TStyle,
    ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        let line = layout(text, style.size());
        Ok((line.width.ceil() as u32, line.height.ceil() as u32))
    }

    fn draw_text<TStyle: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &TStyle,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.audit.text(text);
        if !self.raster {
            return self.inner.draw_text(text, style, pos);
        }
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let size = style.size();
        let line = layout(text, size);
        // The anchor as plotters' default text drawing reads it: the box's corner, edge
        // midpoint or centre at `pos`, then the font transform (a y axis's description is
        // turned by 270°) about `pos`.
        let (w, h) = (line.width.round() as i32, line.height.round() as i32);
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => -w,
            HPos::Center => -w / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -h / 2,
            VPos::Bottom => -h,
        };
        let trans = style.transform();
        let (fw, fh) = self.inner.get_size();
        let font = face().as_scaled(size as f32);
        for g in &line.glyphs {
            let glyph =
                g.id.with_scale_and_position(font.scale(), point(g.x, line.ascent));
            let Some(outline) = font.outline_glyph(glyph) else {
                continue; // a space
            };
            // The outline's bounds are where the glyph lies in the line's box, its bearing
            // (negative for a combining mark) included.
            let b = outline.px_bounds();
            let (bx, by) = (b.min.x as i32, b.min.y as i32);
            let mut pixels = Vec::new();
            outline.draw(|x, y, coverage| pixels.push((x as i32, y as i32, coverage)));
            for (x, y, coverage) in pixels {
                if coverage <= 0.0 {
                    continue;
                }
                let (x, y) = trans.transform(bx + x + dx, by + y + dy);
                let (x, y) = (pos.0 + x, pos.1 + y);
                if x >= 0 && y >= 0 && x < fw as i32 && y < fh as i32 {
                    self.inner.draw_pixel(
                        (x, y),
                        BackendColor {
                            alpha: color.alpha * f64::from(coverage.min(1.0)),
                            rgb: color.rgb,
                        },
                    )?;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hat of p̂ (p + U+0302) lies over the p, not after it: the combining mark adds no
    /// width and its outline starts left of the pen (DejaVu Sans draws it with a negative
    /// bearing), so the line is as wide as the bare letter.
    #[test]
    fn a_combining_hat_sits_over_its_letter() {
        let bare = layout("p", 20.0);
        let hat = layout("p\u{302}", 20.0);
        assert_eq!(bare.width, hat.width);
        let font = face().as_scaled(20.0);
        let g = hat.glyphs[1]
            .id
            .with_scale_and_position(font.scale(), point(hat.glyphs[1].x, hat.ascent));
        let b = font
            .outline_glyph(g)
            .expect("U+0302 has an outline")
            .px_bounds();
        assert!(
            b.max.x <= hat.width + 0.5 && b.min.x >= 0.0,
            "{b:?} over 0..{}",
            hat.width
        );
        // Above the x-height: the hat is drawn above the letter's bowl, not beside it.
        assert!(b.max.y < hat.ascent - 0.4 * font.ascent(), "{b:?}");
    }
}
