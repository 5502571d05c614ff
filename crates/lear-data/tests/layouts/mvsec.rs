//! An MVSEC sequence in the published layout (`<seq>_data.hdf5` with the (N, 4) f64
//! `davis/left/events` and NaN-padded `velodyne/scans`, `<seq>_gt.hdf5` with
//! `davis/left/odometry`): a wall and a box face seen by a slowly moving camera, with optional
//! faults. Shared by lear-data's MVSEC test and lear-cli's guide test (`#[path]`-included).

use std::path::Path;

use lear_data::mvsec::MvsecCalib;
use lear_h5::{Compression, DatasetOptions, H5File};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

pub const SEQ: &str = "indoor_flying9";
pub const T0: f64 = 1_506_117_900.0; // absolute ROS time, s
pub const POSES: usize = 6;
pub const EVENTS_MS: i64 = 450; // events stop before frame 5's window
pub const EDGE_COLS: [u16; 2] = [150, 60];

pub fn ts(k: usize) -> f64 {
    T0 + 0.1 + 0.1 * k as f64
}

pub fn world_from_cam(k: usize) -> Isometry3<f64> {
    let k = k as f64;
    Isometry3::from_parts(Translation3::new(0.02 * k, -0.01 * k, 0.03 * k), UnitQuaternion::from_scaled_axis(Vector3::new(0.002 * k, 0.01 * k, -0.003 * k)))
}

/// The scene in the odometry world: a wall at z = 6 m and a box face at z = 3.5 m.
pub fn surfaces() -> Vec<Point3<f64>> {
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
pub fn off_surface(p: &Point3<f64>) -> f64 {
    let wall = if p.x.abs() <= 8.0 + 1e-6 && p.y.abs() <= 7.0 + 1e-6 { (p.z - 6.0).abs() } else { f64::INFINITY };
    let face = if p.x.abs() <= 0.6 + 1e-6 && p.y.abs() <= 0.6 + 1e-6 { (p.z - 3.5).abs() } else { f64::INFINITY };
    wall.min(face)
}

#[derive(Default)]
pub struct Faults {
    pub non_rigid_pose: Option<usize>,
    pub far_scan: Option<usize>,
}

pub fn write_mvsec(dir: &Path, faults: &Faults) {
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
