//! [`TextBackend`]: plotters' bitmap backend with text laid out and rasterised by `ab_glyph`
//! directly, from the embedded DejaVu Sans.
//!
//! plotters 0.3.7's own `ab_glyph` renderer places each glyph's outline at the pen position
//! without its left side bearing, so letters drift apart ("p oses", "refin ed"). This backend
//! delegates every shape to [`BitMapBackend`] and replaces only `draw_text` and
//! `estimate_text_size`: glyphs at pen position + kerning, each outline at its own pixel
//! bounds, anchored and rotated as plotters asks.

use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, Glyph, PxScale, ScaleFont, point};
use plotters::prelude::{BitMapBackend, DrawingBackend};
use plotters::style::text_anchor::{HPos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind};

/// DejaVu Sans 2.37 (see `assets/README.md` for its origin and licence).
pub(crate) static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// The embedded font, parsed once; `None` if the bytes were refused.
pub(crate) fn font() -> Option<&'static FontRef<'static>> {
    static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(FONT_BYTES).ok()).as_ref()
}

/// A line of text laid out along its baseline: the glyphs with their positions (origin at
/// the top left of the line box), the box's width and height in px.
struct Layout {
    glyphs: Vec<Glyph>,
    width: f32,
    height: f32,
}

/// Lays out `text` in `font` at `size` px (the line height, ascent − descent); control
/// characters are skipped.
fn layout(font: &FontRef<'static>, size: f64, text: &str) -> Layout {
    let scale = PxScale::from((size as f32).max(1.0));
    let scaled = font.as_scaled(scale);
    let mut glyphs = Vec::with_capacity(text.len());
    let mut caret = 0.0f32;
    let mut previous = None;
    for c in text.chars().filter(|c| !c.is_control()) {
        let id = scaled.glyph_id(c);
        if let Some(previous) = previous {
            caret += scaled.kern(previous, id);
        }
        glyphs.push(id.with_scale_and_position(scale, point(caret, scaled.ascent())));
        caret += scaled.h_advance(id);
        previous = Some(id);
    }
    Layout { glyphs, width: caret, height: scaled.height() }
}

/// A [`BitMapBackend`] drawing text with the embedded font (see the module documentation).
pub(crate) struct TextBackend<'a> {
    inner: BitMapBackend<'a>,
    font: &'static FontRef<'static>,
}

impl<'a> TextBackend<'a> {
    /// A backend over an RGB buffer of `width` × `height` px.
    pub(crate) fn new(buffer: &'a mut [u8], (width, height): (u32, u32), font: &'static FontRef<'static>) -> Self {
        TextBackend { inner: BitMapBackend::with_buffer(buffer, (width, height)), font }
    }
}

type Error<'a> = DrawingErrorKind<<BitMapBackend<'a> as DrawingBackend>::ErrorType>;

impl<'a> DrawingBackend for TextBackend<'a> {
    type ErrorType = <BitMapBackend<'a> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), Error<'a>> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), Error<'a>> {
        self.inner.present()
    }

    fn draw_pixel(&mut self, point: BackendCoord, colour: BackendColor) -> Result<(), Error<'a>> {
        self.inner.draw_pixel(point, colour)
    }

    fn draw_line<S: BackendStyle>(&mut self, from: BackendCoord, to: BackendCoord, style: &S) -> Result<(), Error<'a>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(&mut self, upper_left: BackendCoord, bottom_right: BackendCoord, style: &S, fill: bool) -> Result<(), Error<'a>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(&mut self, path: I, style: &S) -> Result<(), Error<'a>> {
        self.inner.draw_path(path, style)
    }

    fn draw_circle<S: BackendStyle>(&mut self, centre: BackendCoord, radius: u32, style: &S, fill: bool) -> Result<(), Error<'a>> {
        self.inner.draw_circle(centre, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(&mut self, vertices: I, style: &S) -> Result<(), Error<'a>> {
        self.inner.fill_polygon(vertices, style)
    }

    fn blit_bitmap(&mut self, pos: BackendCoord, size: (u32, u32), src: &[u8]) -> Result<(), Error<'a>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn estimate_text_size<S: BackendTextStyle>(&self, text: &str, style: &S) -> Result<(u32, u32), Error<'a>> {
        let layout = layout(self.font, style.size(), text);
        Ok((layout.width.ceil() as u32, layout.height.ceil() as u32))
    }

    fn draw_text<S: BackendTextStyle>(&mut self, text: &str, style: &S, pos: BackendCoord) -> Result<(), Error<'a>> {
        let colour = style.color();
        if colour.alpha == 0.0 {
            return Ok(());
        }
        let layout = layout(self.font, style.size(), text);
        let (width, height) = (layout.width.round() as i32, layout.height.round() as i32);
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0,
            HPos::Center => -width / 2,
            HPos::Right => -width,
        };
        let dy = match anchor.v_pos {
            VPos::Top => 0,
            VPos::Center => -height / 2,
            VPos::Bottom => -height,
        };
        let transform = style.transform();
        let (w, h) = self.get_size();
        let mut pixels = Vec::new();
        for glyph in layout.glyphs {
            if let Some(outline) = self.font.outline_glyph(glyph) {
                let bounds = outline.px_bounds();
                let (x0, y0) = (bounds.min.x as i32, bounds.min.y as i32);
                outline.draw(|x, y, coverage| {
                    if coverage > 0.0 {
                        let (x, y) = transform.transform(x0 + x as i32 + dx, y0 + y as i32 + dy);
                        let (x, y) = (pos.0 + x, pos.1 + y);
                        if x >= 0 && y >= 0 && x < w as i32 && y < h as i32 {
                            pixels.push(((x, y), coverage.min(1.0)));
                        }
                    }
                });
            }
        }
        for (point, coverage) in pixels {
            self.inner.draw_pixel(point, BackendColor { alpha: colour.alpha * f64::from(coverage), rgb: colour.rgb })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_font_parses_and_lays_out_with_bearings() {
        let font = font().expect("embedded font");
        let l = layout(font, 20.0, "poses");
        assert_eq!(l.glyphs.len(), 5);
        assert!(l.width > 40.0 && l.width < 70.0, "{}", l.width);
        assert!((l.height - 20.0).abs() < 0.5, "{}", l.height);
        // Each glyph's outline starts right of the previous one's start and the gaps between
        // neighbouring outlines stay small (plotters' own renderer left gaps of several px).
        let bounds: Vec<_> = l.glyphs.into_iter().filter_map(|g| font.outline_glyph(g)).map(|o| o.px_bounds()).collect();
        for pair in bounds.windows(2) {
            assert!(pair[1].min.x > pair[0].min.x);
            assert!(pair[1].min.x - pair[0].max.x < 3.0, "gap {}", pair[1].min.x - pair[0].max.x);
        }
    }
}
