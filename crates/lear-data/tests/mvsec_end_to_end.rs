//! An MVSEC sequence written in the published layout (`<seq>_data.hdf5` with the (N, 4) f64
//! `davis/left/events` and NaN-padded `velodyne/scans`, `<seq>_gt.hdf5` with
//! `davis/left/odometry`) and read end to end: the map on the synthetic surfaces, the fisheye
//! undistortion against a direct evaluation, the prepared file, bad input named.

use std::path::{Path, PathBuf};

use lear_data::mvsec::{HEIGHT, MvsecCalib, MvsecFiles, MvsecFrames, WIDTH};
use lear_data::{EventFrameOptions, FrameSource, PreparedSequence, prepare};
use lear_depth::CropWindow;
use lear_h5::{Compression, DatasetOptions, H5File};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

const SEQ: &str = "indoor_flying9";
const T0: f64 = 1_506_117_900.0; // absolute ROS time, s
const POSES: usize = 6;
const EVENTS_MS: i64 = 450; // events stop before frame 5's window
const EDGE_COLS: [u16; 2] = [150, 60];

fn ts(k: usize) -> f64 {
    T0 + 0.1 + 0.1 * k as f64
}

fn world_from_cam(k: usize) -> Isometry3<f64> {
    let k = k as f64;
    Isometry3::from_parts(Translation3::new(0.02 * k, -0.01 * k, 0.03 * k), UnitQuaternion::from_scaled_axis(Vector3::new(0.002 * k, 0.01 * k, -0.003 * k)))
}

/// The scene in the odometry world: a wall at z = 6 m and a box face at z = 3.5 m.
fn surfaces() -> Vec<Point3<f64>> {
    let mut pts = Vec::new();
    for i in -32..=32 {
        for j in -28..=28 {
            pts.push(Point3::new(i as f64 * 0.25, j as f64 * 0.25, 6.0));
        }
    }
    for i in -6..=6 {
        for j in -6..=6 {
            pts.push(Point3::new(i as f64 * 0.1, j as f64 * 0.1, 3.5));
        }
    }
    pts
}

/// Distance of a world point to the scene's surfaces.
fn off_surface(p: &Point3<f64>) -> f64 {
    let wall = if p.x.abs() <= 8.0 + 1e-6 && p.y.abs() <= 7.0 + 1e-6 { (p.z - 6.0).abs() } else { f64::INFINITY };
    let face = if p.x.abs() <= 0.6 + 1e-6 && p.y.abs() <= 0.6 + 1e-6 { (p.z - 3.5).abs() } else { f64::INFINITY };
    wall.min(face)
}

#[derive(Default)]
struct Faults {
    non_rigid_pose: Option<usize>,
    far_scan: Option<usize>,
}

fn write_mvsec(dir: &Path, faults: &Faults) {
    let calib = MvsecCalib::indoor_flying();
    // Events: two vertical edges, one event per pixel and ms, polarity flipping every 2 ms.
    let mut ev: Vec<f64> = Vec::new();
    for ms in 0..EVENTS_MS {
        for row in (100..160).step_by(3) {
            for col in EDGE_COLS {
                let p = if (ms / 2) % 2 == 0 { 1.0 } else { -1.0 };
                ev.extend([col as f64, row as f64, T0 + 0.0005 + ms as f64 * 1e-3 + row as f64 * 1e-6, p]);
            }
        }
    }
    // Scans: one per pose, 20 ms after it, the surfaces in the LiDAR frame, an ego point, NaN padding.
    let scene = surfaces();
    let max_pts = scene.len() + 4;
    let mut scans: Vec<f32> = Vec::new();
    let mut scans_ts = Vec::new();
    for k in 0..POSES {
        let lidar_from_world = (world_from_cam(k) * calib.cam_from_lidar).inverse();
        for p in &scene {
            let q = lidar_from_world * p;
            scans.extend([q.x as f32, q.y as f32, q.z as f32, 10.0]);
        }
        scans.extend([1.0, -2.0, 0.5, 3.0]);
        for _ in 0..3 {
            scans.extend([f32::NAN; 4]);
        }
        scans_ts.push(ts(k) + 0.02 + if faults.far_scan == Some(k) { 0.5 } else { 0.0 });
    }
    let f = H5File::create(dir.join(format!("{SEQ}_data.hdf5"))).unwrap();
    f.write_nd("/davis/left/events", &[ev.len() / 4, 4], &ev, &DatasetOptions::chunked(1000, Compression::None)).unwrap();
    f.write_nd("/velodyne/scans", &[POSES, max_pts, 4], &scans, &DatasetOptions::default()).unwrap();
    f.write_1d("/velodyne/scans_ts", &scans_ts, &DatasetOptions::default()).unwrap();
    f.close().unwrap();

    let mut odo: Vec<f64> = Vec::new();
    for k in 0..POSES {
        let mut m = world_from_cam(k).to_homogeneous();
        if faults.non_rigid_pose == Some(k) {
            m[(0, 0)] *= 1.2;
        }
        odo.extend(m.transpose().iter()); // row-major
    }
    let stamps: Vec<f64> = (0..POSES).map(ts).collect();
    let g = H5File::create(dir.join(format!("{SEQ}_gt.hdf5"))).unwrap();
    for (m, t) in [("odometry", "odometry_ts"), ("pose", "pose_ts")] {
        g.write_nd(&format!("/davis/left/{m}"), &[POSES, 4, 4], &odo, &DatasetOptions::default()).unwrap();
        g.write_1d(&format!("/davis/left/{t}"), &stamps, &DatasetOptions::default()).unwrap();
    }
    g.close().unwrap();
}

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

    write_mvsec(dir.path(), &Faults { far_scan: Some(3), ..Faults::default() });
    let e = open(dir.path()).err().unwrap().to_string();
    assert!(e.contains("_data.hdf5") && e.contains("velodyne/scans_ts") && e.contains("[3]"), "{e}");

    std::fs::remove_file(file(dir.path(), "gt.hdf5")).unwrap();
    let e = open(dir.path()).err().unwrap().to_string();
    assert!(e.contains(&format!("{SEQ}_gt.hdf5")), "{e}");
}
