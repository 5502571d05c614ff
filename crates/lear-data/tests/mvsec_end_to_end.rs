//! An MVSEC sequence written in the published layout (`<seq>_data.hdf5` with the (N, 4) f64
//! `davis/left/events` and NaN-padded `velodyne/scans`, `<seq>_gt.hdf5` with
//! `davis/left/odometry`) and read end to end: the map on the synthetic surfaces, the fisheye
//! undistortion against a direct evaluation, the prepared file, bad input named.

use std::path::{Path, PathBuf};

use lear_data::mvsec::{HEIGHT, MvsecCalib, MvsecFiles, MvsecFrames, WIDTH};
use lear_data::{EventFrameOptions, FrameSource, PreparedSequence, prepare};
use lear_depth::CropWindow;

#[path = "layouts/mvsec.rs"]
mod layout;
use layout::*;

fn open(dir: &Path) -> lear_data::error::Result<MvsecFrames> {
    MvsecFrames::open(MvsecFiles::in_dir(dir)?, MvsecCalib::indoor_flying(), EventFrameOptions::default())
}

/// `cv2.fisheye.undistortImage(src, K, D, Knew=K)` at one output pixel, evaluated directly.
fn undistorted_at(src: &lear_events::Frame, c: usize, u: usize, v: usize) -> f32 {
    let k = MvsecCalib::indoor_flying();
    let [fx, fy, cx, cy] = k.intrinsics;
    let (x, y) = ((u as f64 - cx) / fx, (v as f64 - cy) / fy);
    let r = x.hypot(y);
    let th = r.atan();
    let d = k.distortion;
    let thd = th * (1.0 + d[0] * th.powi(2) + d[1] * th.powi(4) + d[2] * th.powi(6) + d[3] * th.powi(8));
    let s = if r > 0.0 { thd / r } else { 1.0 };
    // OpenCV's CV_16SC2 map: positions in 1/32 px.
    let (su, sv) = (((fx * x * s + cx) * 32.0).round() / 32.0, ((fy * y * s + cy) * 32.0).round() / 32.0);
    let (x0, y0) = (su.floor(), sv.floor());
    let (a, b) = ((su - x0) as f32, (sv - y0) as f32);
    let at = |xx: f64, yy: f64| {
        if xx < 0.0 || yy < 0.0 || xx >= WIDTH as f64 || yy >= HEIGHT as f64 { 0.0 } else { src.at(c, yy as usize, xx as usize) }
    };
    at(x0, y0) * (1.0 - a) * (1.0 - b) + at(x0 + 1.0, y0) * a * (1.0 - b) + at(x0, y0 + 1.0) * (1.0 - a) * b + at(x0 + 1.0, y0 + 1.0) * a * b
}

#[test]
fn mvsec_layout_reads_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    write_mvsec(dir.path(), &Faults::default());
    let frames = open(dir.path()).unwrap();
    assert_eq!(frames.frame_indices(), vec![1, 2, 3, 4, 5]);
    assert_eq!(frames.pose_count(), POSES);
    // Every scan's surface points are in the map; the ego point and the NaN rows are not.
    assert_eq!(frames.map().len(), POSES * surfaces().len());

    let (frame, stats) = frames.frame(3).unwrap();
    assert_eq!(frame.t_us, (ts(3) * 1e6).round() as i64);
    assert!(stats.filtered_events > 0 && stats.filtered_events < stats.window_events, "{stats:?}");
    assert_eq!((frame.camera.fx, frame.camera.cx, frame.camera.width, frame.camera.height), (226.38018519795807, 173.6470807871759, WIDTH, HEIGHT));
    let want = world_from_cam(3).inverse() * world_from_cam(0);
    assert!((frame.cam_from_cam0.to_homogeneous() - want.to_homogeneous()).abs().max() < 1e-9);

    // The local map: on the surfaces (1 cm), inside the camera-frame crop, both surfaces seen,
    // the wall's far rows cropped away (|y| ≥ 5 m).
    assert!(!frame.points.is_empty());
    let (mut wall, mut face) = (0, 0);
    for p in &frame.points {
        assert!(p.z > -1.0 && p.z < 10.0 && p.y > -5.0 && p.y < 5.0, "{p:?}");
        let w = world_from_cam(3) * p.cast::<f64>();
        assert!(off_surface(&w) < 0.01, "{p:?} → {w:?}");
        if (w.z - 3.5).abs() < 0.01 { face += 1 } else { wall += 1 }
    }
    assert_eq!(face, POSES * 13 * 13);
    assert!(wall > 0 && frame.points.len() < frames.map().len(), "{wall} of {}", frames.map().len());

    // The event frame: the undistortion of the deblurred surface, checked pixel by pixel where
    // it is non-zero and at a few fixed pixels; the edges stay near their columns.
    let (distorted, _) = frames.distorted_event_frame(3).unwrap();
    let ev = &frame.event_frame;
    assert_eq!((ev.channels, ev.width, ev.height), (2, WIDTH, HEIGHT));
    let mut lit = 0;
    for c in 0..2 {
        for v in 0..HEIGHT {
            for u in 0..WIDTH {
                let got = ev.at(c, v, u);
                if got != 0.0 || [(0, 0), (173, 133), (345, 259), (60, 120)].contains(&(u, v)) {
                    let want = undistorted_at(&distorted, c, u, v);
                    assert!((got - want).abs() <= 1e-4 * want.abs().max(1.0), "channel {c} ({u}, {v}): {got} vs {want}");
                    if got != 0.0 {
                        lit += 1;
                        assert!((u as i32 - 150).abs() < 4 || (u as i32 - 56).abs() < 12, "event at column {u}");
                    }
                }
            }
        }
    }
    assert!(lit > 20, "{lit} lit pixels");

    // Prepared: frame 5 has no events in its window and is skipped, named.
    let out = tempfile::tempdir().unwrap();
    let report = prepare(&frames, out.path(), 2, &|_, _| {}).unwrap();
    assert_eq!(report.frames, 4);
    assert_eq!(report.skipped.len(), 1);
    assert_eq!(report.skipped[0].0, 5);
    assert!(report.skipped[0].1.contains("_data.hdf5") && report.skipped[0].1.contains("frame 5"), "{:?}", report.skipped);
    let prepared = PreparedSequence::open(&report.out).unwrap();
    assert_eq!(prepared.frame(2).unwrap(), frame);

    // LEAR's MVSEC test crop 320×240 at (10, 13) is the centre crop (§7.4).
    let crop = CropWindow::centre_test(WIDTH, HEIGHT, 320, 240).unwrap();
    assert_eq!((crop.row_off, crop.col_off), (10, 13));
}

fn file(dir: &Path, suffix: &str) -> PathBuf {
    dir.join(format!("{SEQ}_{suffix}"))
}

#[test]
fn bad_mvsec_files_are_named() {
    let dir = tempfile::tempdir().unwrap();
    write_mvsec(dir.path(), &Faults { non_rigid_pose: Some(2), ..Faults::default() });
    let e = open(dir.path()).err().unwrap().to_string();
    assert!(e.contains("_gt.hdf5") && e.contains("frame 2") && e.contains("odometry") && e.contains("rigid"), "{e}");

    // A scan far from every odometry pose (the LiDAR running outside the motion capture) is
    // left out of the map and listed; the sequence still opens.
    write_mvsec(dir.path(), &Faults { far_scan: Some(3), ..Faults::default() });
    assert_eq!(open(dir.path()).unwrap().skipped_scans, vec![3]);

    std::fs::remove_file(file(dir.path(), "gt.hdf5")).unwrap();
    let e = open(dir.path()).err().unwrap().to_string();
    assert!(e.contains(&format!("{SEQ}_gt.hdf5")), "{e}");
}

/// The undistortion agrees with OpenCV's own `cv2.fisheye.undistortImage(img, K, D, Knew=K)`
/// (opencv-python-headless 5.1.0.95; `tests/fixtures/mvsec/make_undistort_fixture.py`) on a
/// 346×260 float image with MVSEC's indoor_flying calibration, at every 5th row and column
/// (3 640 pixels). Measured on 2026-12-21: identical bit for bit; the test allows 1e-3 of the
/// image's 0–150 range, for other OpenCV builds' f32 interpolation tables.
#[test]
fn undistortion_matches_opencv_fisheye_undistort_image() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/mvsec/undistort_opencv.npy");
    let bytes = std::fs::read(&path).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    assert_eq!(npy.shape(), &[52, 70]);
    let expected: Vec<f32> = npy.into_vec().unwrap();
    let mut image = lear_events::Frame::zeros(1, HEIGHT, WIDTH);
    for y in 0..HEIGHT {
        for x in 0..WIDTH {
            image.data[y * WIDTH + x] = ((x * 7 + y * 13) % 97 + (x / 17) * 3) as f32;
        }
    }
    let ours = lear_data::mvsec::Undistortion::new(&MvsecCalib::indoor_flying()).apply(&image);
    let mut worst = (0.0f32, 0, 0);
    for (r, y) in (0..HEIGHT).step_by(5).enumerate() {
        for (c, x) in (0..WIDTH).step_by(5).enumerate() {
            let d = (ours.data[y * WIDTH + x] - expected[r * 70 + c]).abs();
            if d > worst.0 {
                worst = (d, x, y);
            }
        }
    }
    eprintln!("largest difference from OpenCV: {} at (col {}, row {})", worst.0, worst.1, worst.2);
    assert!(worst.0 < 1e-3, "largest difference {} at (col {}, row {})", worst.0, worst.1, worst.2);
}
