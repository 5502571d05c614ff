//! A DSEC sequence written in the exact published layout (Blosc + zstd `events.h5` with
//! `ms_to_idx` and `t_offset`, `rectify_map.h5`, 16-bit disparity PNGs, `cam_to_cam.yaml`,
//! timestamp files) and read end to end: frames, the prepared file, samples.

use std::path::Path;

use lear_data::dsec::{DsecFiles, DsecFrames, read_cam_to_cam};
use lear_data::{EventFrameOptions, FrameSource, PreparedSequence, SampleOptions, Targets, build_sample, prepare};
use lear_depth::CropWindow;
use lear_events::Events;
use lear_events::h5_layout::H5EventWriter;
use lear_geom::Perturbation;

const W: usize = 640;
const H: usize = 480;
const T_OFFSET: i64 = 1_000_000_000;
const FX: f64 = 569.2874;
const BASELINE_FX: f64 = 0.6 * FX; // Q₂₃ / Q₃₂ with a 0.6 m baseline

fn yaml() -> String {
    format!(
        "intrinsics:\n  cam0:\n    camera_matrix: [555.0, 555.0, 320.0, 240.0]\n    distortion_coeffs: [-0.08, 0.15, 0.0, 0.0]\n    distortion_model: radtan\n    resolution: [{W}, {H}]\n  camRect0:\n    camera_matrix: [{FX}, {FX}, 336.2678, 222.2889]\n    resolution: [{W}, {H}]\n  camRect1:\n    camera_matrix: [1150.8, 1150.8, 723.4, 570.1]\n    resolution: [1440, 1080]\nextrinsics:\n  T_10:\n  - [1.0, 0.0, 0.0, -0.05]\n  - [0.0, 1.0, 0.0, 0.0]\n  - [0.0, 0.0, 1.0, 0.0]\n  - [0.0, 0.0, 0.0, 1.0]\ndisparity_to_depth:\n  cams_03:\n  - [1.0, 0.0, 0.0, -336.2678]\n  - [0.0, 1.0, 0.0, -222.2889]\n  - [0.0, 0.0, 0.0, {FX}]\n  - [0.0, 0.0, {q32}, 0.0]\n",
        q32 = FX / BASELINE_FX
    )
}

/// Disparity of the scene at (col, row): a wall at 8 m with a box at 4 m in the middle.
fn disparity(col: usize, row: usize) -> f64 {
    let z = if (250..390).contains(&col) && (180..300).contains(&row) { 4.0 } else { 8.0 };
    BASELINE_FX / z
}

/// Writes the sequence `zurich_city_99_a` into `root` and returns its folder.
fn write_dsec(root: &Path, maps: usize) -> std::path::PathBuf {
    let dir = root.join("zurich_city_99_a");
    for sub in ["events/left", "disparity/event", "calibration", "images/left/rectified"] {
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
        stamps.push_str(&format!("{}\n", T_OFFSET + k as i64 * 100_000));
    }
    std::fs::write(dir.join("disparity/timestamps.txt"), stamps).unwrap();
    std::fs::write(dir.join("calibration/cam_to_cam.yaml"), yaml()).unwrap();
    let rgb = image::RgbImage::from_pixel(8, 6, image::Rgb([10, 20, 30]));
    rgb.save(dir.join("images/left/rectified/000000.png")).unwrap();
    std::fs::write(dir.join("images/timestamps.txt"), format!("{T_OFFSET}\n")).unwrap();
    dir
}

#[test]
fn dsec_layout_reads_end_to_end() {
    let root = tempfile::tempdir().unwrap();
    let dir = write_dsec(root.path(), 4);
    let calib = read_cam_to_cam(&dir.join("calibration/cam_to_cam.yaml")).unwrap();
    assert_eq!((calib.event_camera.fx, calib.event_camera.width), (FX, W));
    assert_eq!(calib.rgb_camera.unwrap().width, 1440);

    let frames = DsecFrames::open(DsecFiles::in_dir(&dir).unwrap(), EventFrameOptions::default()).unwrap();
    assert_eq!(frames.frame_indices(), vec![1, 2, 3]);
    assert_eq!(frames.rgb_frames().unwrap().len(), 1);
    let (frame, stats) = frames.frame(2).unwrap();
    assert_eq!(frame.t_us, T_OFFSET + 200_000);
    assert!(stats.filtered_events > 0 && stats.filtered_events < stats.window_events, "{stats:?}");
    // Points: 3 of every 4 columns have a disparity; depths are the scene's (disparity was
    // rounded to 1/256 px).
    assert_eq!(frame.points.len(), W * H * 3 / 4);
    let centre = frame.points.iter().find(|p| p.x.abs() < 0.01 && p.y.abs() < 0.01 && p.z < 5.0).expect("a box point on the axis");
    assert!((centre.z - 4.0).abs() < 0.01, "{centre:?}");
    // Events landed 2 px right of the raw edge columns, at full resolution.
    let (ev, cols) = (&frame.event_frame, [252usize, 391]);
    assert_eq!((ev.width, ev.height), (W, H));
    for c in 0..W {
        let any = (0..H).any(|r| ev.at(0, r, c) > 0.0 || ev.at(1, r, c) > 0.0);
        assert_eq!(any, cols.contains(&c), "column {c}");
    }

    // Prepared and sampled like any sequence.
    let out = tempfile::tempdir().unwrap();
    let report = prepare(&frames, out.path(), 2, &|_, _| {}).unwrap();
    assert_eq!((report.frames, report.skipped.len()), (3, 0));
    let prepared = PreparedSequence::open(&report.out).unwrap();
    assert_eq!(prepared.frame(1).unwrap(), frame);
    let opts = SampleOptions { crop_width: 480, crop_height: 360, max_depth_m: 100.0, ..SampleOptions::default() };
    let crop = CropWindow::centre_test(W, H, 480, 360).unwrap();
    assert_eq!((crop.row_off, crop.col_off), (60, 80)); // lear-reference.md §7.3
    let p = Perturbation { tx: 0.1, ty: 0.05, tz: 0.02, rx: 0.01, ry: 0.02, rz: -0.01 };
    let s = build_sample(&frame, &p, crop, &opts, Targets::Training).unwrap();
    assert!(s.gt.unwrap().flow_owners > 10_000);
}

#[test]
fn bad_dsec_files_are_named() {
    let root = tempfile::tempdir().unwrap();
    let dir = write_dsec(root.path(), 2);
    std::fs::write(dir.join("disparity/timestamps.txt"), "1000000000\nabc\n").unwrap();
    let e = DsecFrames::open(DsecFiles::in_dir(&dir).unwrap(), EventFrameOptions::default()).err().unwrap().to_string();
    assert!(e.contains("timestamps.txt") && e.contains("line 2"), "{e}");
    std::fs::write(dir.join("calibration/cam_to_cam.yaml"), "intrinsics: {}\ndisparity_to_depth: {}\n").unwrap();
    let e = read_cam_to_cam(&dir.join("calibration/cam_to_cam.yaml")).unwrap_err().to_string();
    assert!(e.contains("cam_to_cam.yaml") && e.contains("camRect0"), "{e}");
    std::fs::remove_file(dir.join("events/left/rectify_map.h5")).unwrap();
    let e = DsecFiles::in_dir(&dir).unwrap_err().to_string();
    assert!(e.contains("rectify_map.h5"), "{e}");
}
