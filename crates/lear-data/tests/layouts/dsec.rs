//! A DSEC sequence in the exact published layout (Blosc + zstd `events.h5` with `ms_to_idx` and
//! `t_offset`, `rectify_map.h5`, 16-bit disparity PNGs, `cam_to_cam.yaml`, timestamp files):
//! a wall at 8 m with a box at 4 m, and events on the box's edges. Shared by lear-data's DSEC
//! test and lear-cli's guide test (`#[path]`-included).

use std::path::{Path, PathBuf};

use lear_events::Events;
use lear_events::h5_layout::H5EventWriter;

pub const W: usize = 640;
pub const H: usize = 480;
pub const T_OFFSET: i64 = 1_000_000_000;
pub const FX: f64 = 569.2874;
pub const BASELINE_FX: f64 = 0.6 * FX; // Q₂₃ / Q₃₂ with a 0.6 m baseline
/// The RGB camera camRect1, made small for the tests (DSEC's is 1440×1080).
pub const RGB_W: usize = 160;
pub const RGB_H: usize = 120;
pub const RGB_FX: f64 = 127.9;
pub const RGB_BASELINE_FX: f64 = 0.5 * RGB_FX;

/// Whether camRect1 pixel (col, row) sees the box (the wall elsewhere), and its disparity.
pub fn rgb_disparity(col: usize, row: usize) -> (bool, f64) {
    let on_box = (60..100).contains(&col) && (45..80).contains(&row);
    (on_box, RGB_BASELINE_FX / if on_box { 4.0 } else { 8.0 })
}

pub fn yaml() -> String {
    format!(
        "intrinsics:\n  cam0:\n    camera_matrix: [555.0, 555.0, 320.0, 240.0]\n    distortion_coeffs: [-0.08, 0.15, 0.0, 0.0]\n    distortion_model: radtan\n    resolution: [{W}, {H}]\n  camRect0:\n    camera_matrix: [{FX}, {FX}, 336.2678, 222.2889]\n    resolution: [{W}, {H}]\n  camRect1:\n    camera_matrix: [{RGB_FX}, {RGB_FX}, 80.4, 63.3]\n    resolution: [{RGB_W}, {RGB_H}]\nextrinsics:\n  T_10:\n  - [1.0, 0.0, 0.0, -0.05]\n  - [0.0, 1.0, 0.0, 0.0]\n  - [0.0, 0.0, 1.0, 0.0]\n  - [0.0, 0.0, 0.0, 1.0]\ndisparity_to_depth:\n  cams_03:\n  - [1.0, 0.0, 0.0, -336.2678]\n  - [0.0, 1.0, 0.0, -222.2889]\n  - [0.0, 0.0, 0.0, {FX}]\n  - [0.0, 0.0, {q32}, 0.0]\n  cams_12:\n  - [1.0, 0.0, 0.0, -80.4]\n  - [0.0, 1.0, 0.0, -63.3]\n  - [0.0, 0.0, 0.0, {RGB_FX}]\n  - [0.0, 0.0, {rgb_q32}, 0.0]\n",
        q32 = FX / BASELINE_FX,
        rgb_q32 = RGB_FX / RGB_BASELINE_FX
    )
}

/// Disparity of the scene at (col, row): a wall at 8 m with a box at 4 m in the middle.
pub fn disparity(col: usize, row: usize) -> f64 {
    let z = if (250..390).contains(&col) && (180..300).contains(&row) { 4.0 } else { 8.0 };
    BASELINE_FX / z
}

/// Writes the sequence `zurich_city_99_a` into `root` and returns its folder.
pub fn write_dsec(root: &Path, maps: usize) -> PathBuf {
    let dir = root.join("zurich_city_99_a");
    for sub in ["events/left", "disparity/event", "disparity/image", "calibration", "images/left/rectified"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    // Events: edges of the box (cols 250 and 389), polarity flipping in 1 ms bursts so that STC
    // and Trail pass some, over 0–(maps·100) ms of the image clock.
    let mut events = Events::default();
    for ms in 0..(maps as i64 * 100) {
        for row in (180..300).step_by(3) {
            for col in [250u16, 389] {
                let p = ((ms / 2) % 2) as u8;
                events.push(T_OFFSET + ms * 1000 + row as i64, col, row as u16, p);
            }
        }
    }
    let mut w = H5EventWriter::create_dsec(&dir.join("events/left/events.h5"), T_OFFSET).unwrap();
    w.append(events.as_ref()).unwrap();
    w.finish().unwrap();
    // Rectification: a 2 px shift to the right.
    let map: Vec<f32> = (0..H).flat_map(|r| (0..W).flat_map(move |c| [c as f32 + 2.0, r as f32])).collect();
    let f = lear_h5::H5File::create(dir.join("events/left/rectify_map.h5")).unwrap();
    f.write_nd("/rectify_map", &[H, W, 2], &map, &lear_h5::DatasetOptions::default()).unwrap();
    f.close().unwrap();
    // Disparity maps every 100 ms; invalid (0) on every 4th column.
    let mut stamps = String::new();
    for k in 0..maps {
        let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(W as u32, H as u32, |c, r| {
            let v = if c % 4 == 0 { 0 } else { (disparity(c as usize, r as usize) * 256.0).round() as u16 };
            image::Luma([v])
        });
        img.save(dir.join(format!("disparity/event/{:06}.png", 2 * k))).unwrap();
        let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(RGB_W as u32, RGB_H as u32, |c, r| image::Luma([(rgb_disparity(c as usize, r as usize).1 * 256.0).round() as u16]));
        img.save(dir.join(format!("disparity/image/{:06}.png", 2 * k))).unwrap();
        stamps.push_str(&format!("{}\n", T_OFFSET + k as i64 * 100_000));
    }
    std::fs::write(dir.join("disparity/timestamps.txt"), stamps).unwrap();
    std::fs::write(dir.join("calibration/cam_to_cam.yaml"), yaml()).unwrap();
    // RGB images at 20 Hz (every second one on a disparity timestamp): a bright box on a
    // darker wall, the wall's brightness moving with the image index.
    let mut image_stamps = String::new();
    for k in 0..2 * maps {
        let rgb = image::RgbImage::from_fn(RGB_W as u32, RGB_H as u32, |c, r| match rgb_disparity(c as usize, r as usize).0 {
            true => image::Rgb([200, 180, 160]),
            false => image::Rgb([40 + k as u8, 60, 80]),
        });
        rgb.save(dir.join(format!("images/left/rectified/{k:06}.png"))).unwrap();
        image_stamps.push_str(&format!("{}\n", T_OFFSET + k as i64 * 50_000));
    }
    std::fs::write(dir.join("images/timestamps.txt"), image_stamps).unwrap();
    dir
}
