//! A preview picture of a simulated sequence, for people: the rendered frame, its event image
//! (the 100 ms before it: ON red, OFF blue, on white) and a bird's-eye view of the global map
//! with the trajectory, side by side, H pixels tall. Drawn with the `image` crate only (no fonts).

use image::{Rgb, RgbImage};
use nalgebra::Point3;

use crate::sequence::Sequence;

/// Draws the preview of `seq`, or `None` when the sequence is too short to have one (under
/// 100 ms).
pub fn preview_image(seq: &Sequence) -> Option<RgbImage> {
    let preview = seq.preview.as_ref()?;
    let (w, h) = (preview.frame.width as u32, preview.frame.height as u32);
    let bev = h;
    let mut img = RgbImage::from_pixel(2 * w + bev, h, Rgb([255, 255, 255]));
    for row in 0..h {
        for col in 0..w {
            let i = (row * w + col) as usize;
            // Display gamma 1/2.2 so dark regions stay readable.
            let g = (f64::from(preview.frame.intensity[i]).clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0) as u8;
            img.put_pixel(col, row, Rgb([g, g, g]));
            let (on, off) = (preview.on_counts[i], preview.off_counts[i]);
            let colour = if on > off {
                Rgb([220, 40, 40])
            } else if off > on {
                Rgb([40, 60, 220])
            } else if on > 0 {
                Rgb([60, 60, 60])
            } else {
                Rgb([255, 255, 255])
            };
            img.put_pixel(w + col, row, colour);
        }
    }
    // Bird's-eye view in L0 (x forward, y left, z up): x up the image, y to the left.
    let lidar0_from_world = seq.trajectory.world_from_body(seq.ts_us[0] as f64 * 1e-6).inverse();
    let end_s = *seq.ts_us.last()? as f64 * 1e-6;
    let path: Vec<Point3<f64>> = (0..=200)
        .map(|k| Point3::from((lidar0_from_world * seq.trajectory.world_from_body(end_s * k as f64 / 200.0)).translation.vector))
        .collect();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in seq.map.iter().map(|m| &m.p).chain(&path) {
        lo = [lo[0].min(p.x), lo[1].min(p.y)];
        hi = [hi[0].max(p.x), hi[1].max(p.y)];
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-3) * 1.05;
    let (mid_x, mid_y) = (0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]));
    let size = f64::from(bev);
    let to_px = |p: &Point3<f64>| {
        let col = (0.5 - (p.y - mid_y) / span) * size;
        let row = (0.5 - (p.x - mid_x) / span) * size;
        (col >= 0.0 && row >= 0.0 && col < size && row < size).then(|| (2 * w + col as u32, row as u32))
    };
    let (z_lo, z_hi) = seq.map.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), m| (a.min(m.p.z), b.max(m.p.z)));
    for m in &seq.map {
        if let Some((c, r)) = to_px(&m.p) {
            // Darker is higher, so walls and furniture stand out from the floor.
            let f = if z_hi > z_lo { (m.p.z - z_lo) / (z_hi - z_lo) } else { 0.5 };
            let g = (200.0 - 170.0 * f) as u8;
            img.put_pixel(c, r, Rgb([g, g, g]));
        }
    }
    for p in &path {
        if let Some((c, r)) = to_px(p) {
            for (dc, dr) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                if c + dc < img.width() && r + dr < img.height() {
                    img.put_pixel(c + dc, r + dr, Rgb([20, 170, 60]));
                }
            }
        }
    }
    Some(img)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::esim::SimEvent;
    use crate::lidar::LidarConfig;
    use crate::presets::preset;
    use crate::sequence::{EventSink, SimConfig, simulate};

    struct Discard;
    impl EventSink for Discard {
        fn push(&mut self, _: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
            Ok(())
        }
    }

    #[test]
    fn preview_has_three_non_empty_panels() {
        let config = SimConfig {
            seconds: 0.2,
            width: 96,
            height: 64,
            lidar: LidarConfig { columns: 128, beams: 16, ..LidarConfig::default() },
            ..SimConfig::default()
        };
        let seq = simulate(&preset("indoor", 2).unwrap(), &config, &mut Discard, &mut |_| {}).unwrap();
        let img = preview_image(&seq).expect("a preview");
        assert_eq!((img.width(), img.height()), (96 * 2 + 64, 64));
        let white = Rgb([255u8, 255, 255]);
        for (panel, cols) in [("frame", 0..96), ("events", 96..192), ("map", 192..256)] {
            let marked = cols.flat_map(|c| (0..64).map(move |r| (c, r))).filter(|&(c, r)| *img.get_pixel(c, r) != white).count();
            assert!(marked > 20, "{panel} panel is empty");
        }
        assert!(img.pixels().any(|p| *p == Rgb([20, 170, 60])), "no trajectory drawn");
    }
}
