//! The canvas every plotters figure is drawn on: a white RGB buffer behind a [`TextBackend`]
//! (text from the embedded DejaVu Sans, `assets/DejaVuSans.ttf`, so no system font is needed),
//! and the PNG writer.

use std::path::Path;
use std::sync::OnceLock;

use image::{ImageBuffer, ImageFormat, PixelWithColorType, RgbImage};
use plotters::coord::Shift;
use plotters::prelude::{DrawingArea, IntoDrawingArea};
use plotters::style::FontStyle;

use super::FigureError;
use super::text::{FONT_BYTES, TextBackend, font};

/// The font family name figures ask for; the embedded font is registered under it.
pub(crate) const FONT: &str = "sans-serif";

/// The plotters drawing area of a canvas.
pub(crate) type Area<'a> = DrawingArea<TextBackend<'a>, Shift>;

/// Registers the embedded font under plotters' generic family names with plotters' own
/// `ab_glyph` renderer, once per process. [`TextBackend`] draws all text itself, but plotters
/// still asks its renderer for the size of legend entries, and without a registered font
/// (or without the `ab_glyph` feature, where it panics) that would fail. False if the font
/// bytes were refused.
fn font_registered() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED.get_or_init(|| {
        ["sans-serif", "serif", "monospace"].iter().all(|family| plotters::style::register_font(family, FontStyle::Normal, FONT_BYTES).is_ok())
    })
}

/// Draws a `width` × `height` px figure with `draw` on a white canvas and writes it to `path`
/// as PNG (its folder created if missing).
pub(crate) fn render_png<F>(path: &Path, width: u32, height: u32, draw: F) -> Result<(), FigureError>
where
    F: FnOnce(&Area<'_>) -> Result<(), FigureError>,
{
    let (true, Some(font)) = (font_registered(), font()) else {
        return Err(FigureError::Font { path: path.to_path_buf() });
    };
    let len = (width as usize) * (height as usize) * 3;
    let mut buffer = vec![255u8; len];
    {
        let root = TextBackend::new(&mut buffer, (width, height), font).into_drawing_area();
        draw(&root)?;
        root.present().map_err(|e| FigureError::draw(path, e))?;
    }
    let image = RgbImage::from_raw(width, height, buffer).ok_or_else(|| FigureError::input_at(path, "canvas buffer of the wrong size"))?;
    save_png(path, &image)
}

/// Draws text on an existing RGB image (for labels on tiled images); the font as in [`render_png`].
pub(crate) fn draw_on_image<F>(path: &Path, image: &mut RgbImage, draw: F) -> Result<(), FigureError>
where
    F: FnOnce(&Area<'_>) -> Result<(), FigureError>,
{
    let (true, Some(font)) = (font_registered(), font()) else {
        return Err(FigureError::Font { path: path.to_path_buf() });
    };
    let (width, height) = image.dimensions();
    let root = TextBackend::new(image.as_mut(), (width, height), font).into_drawing_area();
    draw(&root)?;
    root.present().map_err(|e| FigureError::draw(path, e))
}

/// Writes `image` to `path` as PNG, creating its folder if missing.
pub(crate) fn save_png<P>(path: &Path, image: &ImageBuffer<P, Vec<u8>>) -> Result<(), FigureError>
where
    P: PixelWithColorType<Subpixel = u8>,
{
    if image.width() == 0 || image.height() == 0 {
        return Err(FigureError::input_at(path, "the image is empty (0 px wide or high)"));
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty() && !p.exists()) {
        std::fs::create_dir_all(parent).map_err(|source| FigureError::Io { path: path.to_path_buf(), source })?;
    }
    // Encoded under lear-io's part name and renamed, so a killed run leaves no half a PNG.
    lear_io::write_with_mapped(
        path,
        |part| image.save_with_format(part, ImageFormat::Png).map_err(|source| FigureError::Save { path: path.to_path_buf(), source }),
        |source| FigureError::Io { path: path.to_path_buf(), source },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::*;

    #[test]
    fn text_renders_with_the_embedded_font() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/text.png");
        render_png(&path, 200, 60, |root| {
            root.draw(&Text::new("Hello 1.5 m", (10, 20), (FONT, 20).into_font())).map_err(|e| FigureError::draw(&path, e))
        })
        .unwrap();
        let image = image::open(&path).unwrap().to_rgb8();
        assert_eq!(image.dimensions(), (200, 60));
        // Some pixels are no longer white: the glyphs were drawn.
        assert!(image.pixels().filter(|p| p.0 != [255, 255, 255]).count() > 50);
    }

    #[test]
    fn an_empty_image_is_an_error_not_a_panic() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.png");
        let err = save_png(&path, &RgbImage::new(0, 3)).unwrap_err();
        assert!(err.to_string().contains("empty.png"), "{err}");
    }
}
