//! LEAR's edge probability map as a grey image.

use image::{GrayImage, Luma};

use super::FigureError;
use super::flow_colour::check_shape;

/// An edge probability map as a `width` × `height` grey image: a probability p ∈ [0, 1] becomes
/// the grey level 255 · p (rounded; values outside [0, 1] clamped, NaN black). `prob` is
/// `height` × `width`, row-major (a 1 × H × W tensor's data as is).
///
/// Errors (without a path) if the length is not height · width or the image is empty.
pub fn edge_to_gray(prob: &[f32], height: usize, width: usize) -> Result<GrayImage, FigureError> {
    check_shape("edge map", prob.len(), 1, height, width)?;
    let mut image = GrayImage::new(width as u32, height as u32);
    for (pixel, &p) in image.pixels_mut().zip(prob) {
        *pixel = Luma([probability_grey(p)]);
    }
    Ok(image)
}

/// The grey level of one probability: 255 · p rounded, clamped to 0..=255; NaN → 0.
pub fn probability_grey(p: f32) -> u8 {
    if p.is_nan() { 0 } else { (255.0 * p.clamp(0.0, 1.0)).round() as u8 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probabilities_to_grey_levels() {
        let image = edge_to_gray(&[0.0, 0.5, 1.0, f32::NAN, -3.0, 7.0, f32::INFINITY, 0.2], 2, 4).unwrap();
        assert_eq!(image.dimensions(), (4, 2));
        let levels: Vec<u8> = image.pixels().map(|p| p.0[0]).collect();
        assert_eq!(levels, [0, 128, 255, 0, 0, 255, 255, 51]);
    }

    #[test]
    fn shape_errors() {
        let err = edge_to_gray(&[0.0; 5], 2, 3).unwrap_err();
        assert!(err.to_string().contains("expected 1 × 2 × 3 = 6"), "{err}");
        assert!(edge_to_gray(&[], 0, 0).is_err());
    }
}
