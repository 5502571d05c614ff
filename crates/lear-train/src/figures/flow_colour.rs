//! Optical flow as colour: the Middlebury colour wheel (Baker et al., "A Database and
//! Evaluation Methodology for Optical Flow", IJCV 2011), the coding of RAFT's and flow_vis'
//! figures. The hue gives the flow's direction, the saturation its length relative to a
//! normalisation: zero flow is white, flow of the normalising length a fully saturated colour.

use image::{Rgb, RgbImage};

use super::FigureError;

/// The wheel's segments: (number of colours, the channel that stays at 255, the channel that
/// changes, whether it rises 0 → 255 or falls 255 → 0). Red → yellow → green → cyan → blue →
/// magenta → red; 15 + 6 + 4 + 11 + 13 + 6 = 55 colours.
const SEGMENTS: [(usize, usize, usize, bool); 6] = [
    (15, 0, 1, true),  // RY: red 255, green rises
    (6, 1, 0, false),  // YG: green 255, red falls
    (4, 1, 2, true),   // GC: green 255, blue rises
    (11, 2, 1, false), // CB: blue 255, green falls
    (13, 2, 0, true),  // BM: blue 255, red rises
    (6, 0, 2, false),  // MR: red 255, blue falls
];

/// The number of colours of the wheel.
pub const WHEEL_COLOURS: usize = 55;

/// Below this normalising length the flow counts as zero everywhere (avoids a division by 0).
const EPSILON: f32 = 1e-5;

/// The 55 colours of the wheel, as RGB in 0..=255 (the values of the reference code: the
/// changing channel is ⌊255 · i / n⌋ rising, or 255 − ⌊255 · i / n⌋ falling, i = 0..n).
pub fn colour_wheel() -> [[u8; 3]; WHEEL_COLOURS] {
    let mut wheel = [[0u8; 3]; WHEEL_COLOURS];
    let mut k = 0;
    for (n, full, changing, rising) in SEGMENTS {
        for i in 0..n {
            let ramp = (255 * i / n) as u8;
            wheel[k][full] = 255;
            wheel[k][changing] = if rising { ramp } else { 255 - ramp };
            k += 1;
        }
    }
    wheel
}

/// The colour of one flow vector `(u, v)` already divided by the normalising length (so a
/// length of 1 is fully saturated). Longer vectors get the saturated colour darkened to 75 %;
/// a non-finite component gives black.
pub fn flow_colour(wheel: &[[u8; 3]; WHEEL_COLOURS], u: f32, v: f32) -> [u8; 3] {
    if !(u.is_finite() && v.is_finite()) {
        return [0, 0, 0];
    }
    let radius = (u * u + v * v).sqrt();
    // The angle measured from −u (a = 0) through −v; a ∈ [−1, 1] covers the circle once, so +u
    // (a = ±1) is red, the wheel's first colour, and −u (a = 0) is cyan-blue, its middle one.
    let a = (-v).atan2(-u) / std::f32::consts::PI;
    let fk = (a + 1.0) / 2.0 * (WHEEL_COLOURS - 1) as f32;
    let k0 = (fk.floor() as usize).min(WHEEL_COLOURS - 1);
    let k1 = if k0 + 1 == WHEEL_COLOURS { 0 } else { k0 + 1 };
    let f = fk - k0 as f32;
    let mut rgb = [0u8; 3];
    for (c, out) in rgb.iter_mut().enumerate() {
        let col0 = f32::from(wheel[k0][c]) / 255.0;
        let col1 = f32::from(wheel[k1][c]) / 255.0;
        let col = (1.0 - f) * col0 + f * col1;
        let col = if radius <= 1.0 { 1.0 - radius * (1.0 - col) } else { col * 0.75 };
        *out = (255.0 * col).floor().clamp(0.0, 255.0) as u8;
    }
    rgb
}

/// Checks that `len` values make `channels` × `height` × `width` with a non-empty image whose
/// sides fit in `u32`.
pub(crate) fn check_shape(what: &str, len: usize, channels: usize, height: usize, width: usize) -> Result<(), FigureError> {
    if height == 0 || width == 0 {
        return Err(FigureError::input(format!("{what}: the image is empty ({height} × {width} px)")));
    }
    if u32::try_from(height).is_err() || u32::try_from(width).is_err() {
        return Err(FigureError::input(format!("{what}: {height} × {width} px is too large for an image")));
    }
    let expected = height.checked_mul(width).and_then(|n| n.checked_mul(channels));
    if expected != Some(len) {
        let expected = expected.map_or("more than fits in memory".to_string(), |n| n.to_string());
        return Err(FigureError::input(format!("{what} has {len} values, expected {channels} × {height} × {width} = {expected}")));
    }
    Ok(())
}

/// The largest finite length of the flow vectors of a channel-first 2 × H × W flow (0 if none).
pub fn max_flow_magnitude(flow: &[f32]) -> f32 {
    let (u, v) = flow.split_at(flow.len() / 2);
    u.iter().zip(v).map(|(u, v)| (u * u + v * v).sqrt()).filter(|m| m.is_finite()).fold(0.0, f32::max)
}

/// Checks a caller's normalising length: positive and finite.
pub(crate) fn check_max_magnitude(max_magnitude: Option<f32>) -> Result<(), FigureError> {
    match max_magnitude {
        Some(m) if !(m.is_finite() && m > 0.0) => Err(FigureError::input(format!("max_magnitude must be positive and finite, got {m}"))),
        _ => Ok(()),
    }
}

/// A flow field as a `width` × `height` RGB image in the Middlebury colour coding.
///
/// `flow` is channel-first 2 × `height` × `width` in px: channel 0 the displacement Δu along
/// the columns (right positive), channel 1 Δv along the rows (down positive), each row-major.
/// The vectors are divided by `max_magnitude` (px) if given, otherwise by the largest finite
/// vector length of this flow; vectors longer than the normalisation are drawn darkened. Zero
/// flow is white, a vector with a NaN or infinite component black. Pure +u (right) is red,
/// −u (left) cyan-blue, +v (down) orange-yellow, −v (up) blue-violet.
///
/// Errors (without a path) if the length is not 2 · height · width, the image is empty, or
/// `max_magnitude` is not positive and finite.
pub fn flow_to_rgb(flow: &[f32], height: usize, width: usize, max_magnitude: Option<f32>) -> Result<RgbImage, FigureError> {
    check_shape("flow", flow.len(), 2, height, width)?;
    check_max_magnitude(max_magnitude)?;
    let norm = max_magnitude.unwrap_or_else(|| max_flow_magnitude(flow)).max(EPSILON);
    let wheel = colour_wheel();
    let (u, v) = flow.split_at(height * width);
    let mut image = RgbImage::new(width as u32, height as u32);
    for (i, pixel) in image.pixels_mut().enumerate() {
        *pixel = Rgb(flow_colour(&wheel, u[i] / norm, v[i] / norm));
    }
    Ok(image)
}

/// The colour wheel as a `size` × `size` px legend: the colour of the flow pointing from the
/// centre to each pixel, a vector reaching the inscribed circle's edge being fully saturated;
/// white outside the circle. An empty image for `size` 0.
pub fn flow_wheel_legend(size: usize) -> RgbImage {
    let side = u32::try_from(size).unwrap_or(u32::MAX).min(4096);
    let wheel = colour_wheel();
    let centre = (side as f32 - 1.0) / 2.0;
    let radius = (side as f32 / 2.0).max(EPSILON);
    RgbImage::from_fn(side, side, |x, y| {
        let (u, v) = ((x as f32 - centre) / radius, (y as f32 - centre) / radius);
        if u * u + v * v > 1.0 { Rgb([255, 255, 255]) } else { Rgb(flow_colour(&wheel, u, v)) }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1 × 3 flow: +u, −u, zero.
    fn three_pixels() -> Vec<f32> {
        vec![1.0, -1.0, 0.0, 0.0, 0.0, 0.0]
    }

    #[test]
    fn the_wheel_has_the_reference_colours() {
        let wheel = colour_wheel();
        assert_eq!(wheel[0], [255, 0, 0]); // red
        assert_eq!(wheel[15], [255, 255, 0]); // yellow
        assert_eq!(wheel[21], [0, 255, 0]); // green
        assert_eq!(wheel[25], [0, 255, 255]); // cyan
        assert_eq!(wheel[36], [0, 0, 255]); // blue
        assert_eq!(wheel[49], [255, 0, 255]); // magenta
        assert_eq!(wheel[14], [255, 238, 0]); // ⌊255 · 14 / 15⌋
        assert_eq!(wheel[54], [255, 0, 43]); // 255 − ⌊255 · 5 / 6⌋
    }

    #[test]
    fn plus_u_is_red_minus_u_cyan_zero_white() {
        let image = flow_to_rgb(&three_pixels(), 1, 3, None).unwrap();
        assert_eq!(image.dimensions(), (3, 1));
        let [r, g, b] = image.get_pixel(0, 0).0;
        assert!(r > 200 && g < 60 && b < 60, "+u gave {:?}", [r, g, b]);
        let [r, g, b] = image.get_pixel(1, 0).0;
        assert!(r < 60 && g > 150 && b > 200, "−u gave {:?}", [r, g, b]);
        assert_eq!(image.get_pixel(2, 0).0, [255, 255, 255]);
    }

    #[test]
    fn vertical_flow_colours() {
        // +v (down): orange-yellow; −v (up): blue-violet.
        let image = flow_to_rgb(&[0.0, 0.0, 2.0, -2.0], 1, 2, None).unwrap();
        let [r, g, b] = image.get_pixel(0, 0).0;
        assert!(r > 240 && g > 180 && b < 30, "+v gave {:?}", [r, g, b]);
        let [r, g, b] = image.get_pixel(1, 0).0;
        assert!(b > 240 && g < 30 && r > 60 && r < 140, "−v gave {:?}", [r, g, b]);
    }

    #[test]
    fn normalisation_and_saturation() {
        // Half the given normalisation: a pale red; beyond it: red darkened to 75 %.
        let image = flow_to_rgb(&[1.0, 4.0, 0.0, 0.0], 1, 2, Some(2.0)).unwrap();
        assert_eq!(image.get_pixel(0, 0).0, [255, 127, 127]);
        assert_eq!(image.get_pixel(1, 0).0, [191, 0, 0]);
    }

    #[test]
    fn nan_is_black_and_all_zero_is_white() {
        let image = flow_to_rgb(&[f32::NAN, 1.0, 0.0, f32::INFINITY], 1, 2, None).unwrap();
        assert_eq!(image.get_pixel(0, 0).0, [0, 0, 0]);
        assert_eq!(image.get_pixel(1, 0).0, [0, 0, 0]);
        let image = flow_to_rgb(&[0.0; 8], 2, 2, None).unwrap();
        assert!(image.pixels().all(|p| p.0 == [255, 255, 255]));
    }

    #[test]
    fn shape_errors() {
        let err = flow_to_rgb(&[0.0; 5], 1, 3, None).unwrap_err();
        assert!(err.to_string().contains("expected 2 × 1 × 3 = 6"), "{err}");
        assert!(flow_to_rgb(&[], 0, 3, None).is_err());
        assert!(flow_to_rgb(&[0.0; 6], 1, 3, Some(0.0)).is_err());
        assert!(flow_to_rgb(&[0.0; 6], 1, 3, Some(f32::NAN)).is_err());
        assert!(flow_to_rgb(&[0.0; 6], usize::MAX, 3, None).is_err());
    }

    #[test]
    fn the_legend_is_square_white_outside_and_red_to_the_right() {
        let legend = flow_wheel_legend(65);
        assert_eq!(legend.dimensions(), (65, 65));
        assert_eq!(legend.get_pixel(0, 0).0, [255, 255, 255]);
        assert_eq!(legend.get_pixel(32, 32).0, [255, 255, 255]);
        let [r, g, b] = legend.get_pixel(63, 32).0;
        assert!(r > 200 && g < 60 && b < 60, "{:?}", [r, g, b]);
        assert_eq!(flow_wheel_legend(0).dimensions(), (0, 0));
    }
}
