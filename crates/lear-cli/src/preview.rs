//! The preview PNG of `lear dataset info`: one row per sample, four panels each: the event input
//! (red ON, blue OFF) or the RGB input, the depth input (colour-mapped), the GT flow (hue = direction, brightness
//! = length) and the GT edge mask (white).

use std::path::Path;

use anyhow::Context;
use lear_data::Sample;
use lear_data::rgb::{IMAGENET_MEAN, IMAGENET_STD};

/// Writes the preview of `samples` to `path` (atomically).
pub fn write_sample_preview(path: &Path, samples: &[Sample]) -> anyhow::Result<()> {
    let (w, h) = (samples[0].crop.width as u32, samples[0].crop.height as u32);
    let gap = 4u32;
    let mut img = image::RgbImage::from_pixel(4 * w + 3 * gap, samples.len() as u32 * (h + gap) - gap, image::Rgb([40, 40, 40]));
    let to_u8 = |v: f32| (v * 255.0).round().clamp(0.0, 255.0) as u8;
    for (r, s) in samples.iter().enumerate() {
        let y0 = r as u32 * (h + gap);
        let n = (w * h) as usize;
        let depth_max = s.depth_input.data.iter().copied().fold(0.0f32, f32::max).max(1e-6);
        let flow_max = s.gt.as_ref().map_or(1.0, |g| g.flow.data.iter().map(|f| f[0].hypot(f[1])).fold(1.0f32, f32::max));
        for i in 0..n {
            let (x, y) = ((i as u32) % w, (i as u32) / w);
            let ev = match s.event_input.channels {
                // An RGB input, ImageNet-normalised: shown as the camera saw it.
                3 => image::Rgb(std::array::from_fn(|c| to_u8(s.event_input.data[c * n + i] * IMAGENET_STD[c] + IMAGENET_MEAN[c]))),
                _ => image::Rgb([to_u8(s.event_input.data[i]), 0, to_u8(s.event_input.data[n + i])]),
            };
            let d = s.depth_input.data[i];
            let depth = if d > 0.0 { image::Rgb(lear_depth::depth_io::depth_colour(d, depth_max)) } else { image::Rgb([0, 0, 0]) };
            let (flow, edge) = match &s.gt {
                Some(g) => {
                    let [du, dv] = g.flow.data[i];
                    let flow = if du != 0.0 || dv != 0.0 { hsv(dv.atan2(du), du.hypot(dv) / flow_max) } else { image::Rgb([0, 0, 0]) };
                    let e = if g.edge_mask.data[i] { 255 } else { 0 };
                    (flow, image::Rgb([e, e, e]))
                }
                None => (image::Rgb([0, 0, 0]), image::Rgb([0, 0, 0])),
            };
            for (k, px) in [ev, depth, flow, edge].into_iter().enumerate() {
                img.put_pixel(k as u32 * (w + gap) + x, y0 + y, px);
            }
        }
    }
    lear_io::write_with(path, |part| img.save_with_format(part, image::ImageFormat::Png).map_err(std::io::Error::other))
        .with_context(|| format!("writing {}", path.display()))
}

/// Hue from an angle (radians), value from a fraction in [0, 1] (brightened so short flows show).
fn hsv(angle: f32, fraction: f32) -> image::Rgb<u8> {
    let h = (angle.to_degrees().rem_euclid(360.0)) / 60.0;
    let v = 0.35 + 0.65 * fraction.clamp(0.0, 1.0);
    let x = v * (1.0 - (h % 2.0 - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (v, x, 0.0),
        1 => (x, v, 0.0),
        2 => (0.0, v, x),
        3 => (0.0, x, v),
        4 => (x, 0.0, v),
        _ => (v, 0.0, x),
    };
    image::Rgb([(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8])
}
