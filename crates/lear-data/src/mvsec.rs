//! The MVSEC reader (lear-reference.md §7.4; §6 for the event frame, §7.2 for the frame
//! numbering): one sequence's `<seq>_data.hdf5` and `<seq>_gt.hdf5` as the MVSEC writer
//! scripts lay them out, its frames built the way LEAR's `DatasetMVSEC` expects them.
//!
//! ```text
//! <seq>_data.hdf5   davis/left/events     (N, 4) f64: x, y, t (s, absolute ROS time), p (−1/+1), sorted by t
//!                   velodyne/scans        (S, max_pts, 4) f32: x, y, z, intensity in the LiDAR frame, NaN-padded
//!                   velodyne/scans_ts     (S,) f64, s
//! <seq>_gt.hdf5     davis/left/odometry   (n, 4, 4) f64: world_from_cam (camera → odometry world)
//!                   davis/left/odometry_ts (n,) f64, s
//! ```
//!
//! The calibration is not in the files: [`MvsecCalib`] carries it and the reader takes one as
//! an argument ([`MvsecCalib::indoor_flying`] is the published indoor_flying calibration; other
//! scenes need their own). Frames are keyed by odometry index n = 1..n−1 (`point_cloud_{idx+1}`
//! of §7.4); the frame time is `odometry_ts[n]`.
//!
//! **Event frame (§6, §7.4).** The events of the `window_us` before the frame time (the
//! official window rule of §6.2, `idx_cur_quirk` included), times converted to integer µs
//! relative to the file's first event (absolute µs ≈ 1.5·10¹⁵ would wreck the f32 time surface),
//! polarity p > 0 → 1 else 0, STC + Trail at the full 346×260 (no half resolution), the
//! deblurred time surface, then both channels undistorted as `cv2.fisheye.undistortImage(frame,
//! K, D, Knew=K)` does ([`Undistortion`]). The frames' intrinsics are K itself. The window is
//! found by binary search on the t column, reading single rows ([`lear_h5::H5File::read_rows_2d`]),
//! never the whole event array. The test crop is 320×240 at (row 10, col 13), which is
//! [`lear_depth::CropWindow::centre_test`] of 346×260; max depth 10 m (indoor).
//!
//! **Map (our choice: the official MVSEC preprocessing is unpublished).** Following EVLoc's
//! history: every Velodyne scan is paired with the odometry pose nearest in time to its
//! timestamp (a scan more than [`MAX_SCAN_GAP_S`] from every pose, as when the LiDAR runs
//! before or after the motion capture, is left out and listed in
//! [`MvsecFrames::skipped_scans`]; a timestamp that is not finite is an error naming the file
//! and the scan), NaN rows and ego points (|x| < 3 and |y| < 3 m in the LiDAR frame) are
//! dropped, and the rest go into the odometry world as `world_from_cam · cam_from_lidar · p`.
//! All points are kept (no voxel downsampling). The local map of frame n is
//! `cam_from_world(n) · map`, kept where −1 < z < 10 and −5 < y < 5 m in the camera frame,
//! through the bucketed crop of [`crate::local_map`].

use std::ops::Range;
use std::path::{Path, PathBuf};

use lear_events::Events;
use lear_geom::PinholeCamera;
use lear_h5::H5File;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion};

use crate::error::{DataError, Result};
use crate::event_frame::{EventFrameOptions, EventFrameProblem, EventFrameStats, event_frame_of};
use crate::frame::{Frame, FrameSource};
use crate::local_map::{BucketedMap, MapRange};
use crate::m3ed::{Camera, pose_from_row_major};

/// The DAVIS 346 sensor width, px.
pub const WIDTH: usize = 346;
/// The DAVIS 346 sensor height, px.
pub const HEIGHT: usize = 260;
/// A scan further than this from every odometry pose (s) has no pose to place it: it is left out.
pub const MAX_SCAN_GAP_S: f64 = 0.05;
/// LiDAR points with |x| and |y| both below this (m, LiDAR frame) are the platform and dropped.
pub const EGO_HALF_SIDE_M: f32 = 3.0;
/// The depth normalisation of the indoor scenes, m (§7.4).
pub const MAX_DEPTH_M: f32 = 10.0;

const EVENTS: &str = "/davis/left/events";
const SCANS: &str = "/velodyne/scans";
const SCANS_TS: &str = "/velodyne/scans_ts";
const ODOMETRY: &str = "/davis/left/odometry";
const ODOMETRY_TS: &str = "/davis/left/odometry_ts";

/// The two files of one MVSEC sequence.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MvsecFiles {
    /// The sequence name, `<seq>` (e.g. `indoor_flying1`).
    pub sequence: String,
    /// `<seq>_data.hdf5`: events and Velodyne scans.
    pub data: PathBuf,
    /// `<seq>_gt.hdf5`: the odometry.
    pub gt: PathBuf,
}

impl MvsecFiles {
    /// The files of `sequence` in `dir`; errors name the missing file.
    pub fn named(dir: &Path, sequence: &str) -> Result<Self> {
        let need = |suffix: &str, what: &str| -> Result<PathBuf> {
            let p = dir.join(format!("{sequence}_{suffix}"));
            if p.is_file() { Ok(p) } else { Err(DataError::Missing { path: p, what: what.into() }) }
        };
        let data = need("data.hdf5", "the MVSEC events and Velodyne scans `<seq>_data.hdf5`")?;
        let gt = need("gt.hdf5", "the MVSEC odometry `<seq>_gt.hdf5`")?;
        Ok(MvsecFiles { sequence: sequence.to_owned(), data, gt })
    }

    /// The files of the one sequence in `dir` (a single `<seq>_data.hdf5`).
    pub fn in_dir(dir: &Path) -> Result<Self> {
        let entries = std::fs::read_dir(dir).map_err(crate::error::io_err("list", dir))?;
        let mut names: Vec<String> = entries
            .filter_map(|e| e.ok())
            .filter_map(|e| e.file_name().to_str().and_then(|n| n.strip_suffix("_data.hdf5")).map(str::to_owned))
            .collect();
        names.sort();
        match names.as_slice() {
            [one] => Self::named(dir, one),
            [] => Err(DataError::Missing { path: dir.to_path_buf(), what: "a `<seq>_data.hdf5` file (MVSEC layout)".into() }),
            many => Err(DataError::Invalid { path: dir.to_path_buf(), what: format!("holds {} MVSEC sequences ({}); name one", many.len(), many.join(", ")) }),
        }
    }
}

/// The left DAVIS calibration of an MVSEC scene (not stored in the hdf5 files): equidistant
/// (Kalibr / OpenCV fisheye) intrinsics and the LiDAR-to-camera transform.
#[derive(Clone, Debug, PartialEq)]
pub struct MvsecCalib {
    /// K = (fx, fy, cx, cy), px, at the sensor's full resolution.
    pub intrinsics: [f64; 4],
    /// Equidistant distortion (k1, k2, k3, k4), OpenCV's `fisheye` order.
    pub distortion: [f64; 4],
    /// `T_cam0_lidar`: Velodyne frame → left DAVIS frame, metres.
    pub cam_from_lidar: Isometry3<f64>,
    /// Sensor (width, height), px.
    pub resolution: (usize, usize),
}

impl MvsecCalib {
    /// MVSEC's published calibration of the indoor_flying scenes (left DAVIS, Kalibr
    /// equidistant; `T_cam0_lidar` of the same release). Use it for indoor_flying only.
    pub fn indoor_flying() -> Self {
        let t = [
            0.01140786, -0.99985524, 0.01262402, 0.03651404, //
            0.04312291, -0.01212116, -0.99899624, -0.08637514, //
            0.99900464, 0.0119408, 0.04297839, -0.12882002, //
            0.0, 0.0, 0.0, 1.0,
        ];
        MvsecCalib {
            intrinsics: [226.38018519795807, 226.15002947047415, 173.6470807871759, 133.73271487507847],
            distortion: [-0.048031442223833355, 0.011330957517194437, -0.055378166304281135, 0.021500973881459395],
            cam_from_lidar: pose_from_row_major(&t).expect("the published T_cam0_lidar is rigid"),
            resolution: (WIDTH, HEIGHT),
        }
    }

    /// Another scene's calibration: K = (fx, fy, cx, cy) px, D = (k1..k4), `T_cam0_lidar` as a
    /// row-major 4×4, the sensor size. `None` unless K is finite with fx, fy > 0, D is finite
    /// and the transform is rigid.
    pub fn new(intrinsics: [f64; 4], distortion: [f64; 4], cam_from_lidar_row_major: &[f64; 16], resolution: (usize, usize)) -> Option<Self> {
        let ok = intrinsics.iter().chain(&distortion).all(|v| v.is_finite()) && intrinsics[0] > 0.0 && intrinsics[1] > 0.0;
        let cam_from_lidar = pose_from_row_major(cam_from_lidar_row_major)?;
        (ok && resolution.0 > 0 && resolution.1 > 0).then_some(MvsecCalib { intrinsics, distortion, cam_from_lidar, resolution })
    }

    /// The pinhole camera K of the (undistorted) event frames, at full resolution.
    pub fn camera(&self) -> PinholeCamera {
        let [fx, fy, cx, cy] = self.intrinsics;
        PinholeCamera::new(fx, fy, cx, cy, self.resolution.0, self.resolution.1)
    }

    /// The distorted pixel (u, v) of normalised pinhole coordinates (x, y) = (X/Z, Y/Z):
    /// θ = atan r, θ_d = θ(1 + k1θ² + k2θ⁴ + k3θ⁶ + k4θ⁸), (u, v) = K·(θ_d/r)·(x, y)
    /// (OpenCV's fisheye model; scale 1 at r = 0).
    pub fn distort_normalised(&self, x: f64, y: f64) -> (f64, f64) {
        let [fx, fy, cx, cy] = self.intrinsics;
        let [k1, k2, k3, k4] = self.distortion;
        let r = (x * x + y * y).sqrt();
        let theta = r.atan();
        let t2 = theta * theta;
        let theta_d = theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))));
        let s = if r == 0.0 { 1.0 } else { theta_d / r };
        (fx * x * s + cx, fy * y * s + cy)
    }
}

/// OpenCV's `INTER_TAB_SIZE`: remap positions are quantised to 1/32 px.
const TAB: f64 = 32.0;

/// `cv2.fisheye.undistortImage(img, K, D, Knew=K)` for f32 images: for each output pixel
/// (col u, row v) the source position `distort_normalised((u − cx)/fx, (v − cy)/fy)`, rounded
/// to 1/32 px as OpenCV's `CV_16SC2` maps are, sampled bilinearly; neighbours outside the image
/// count as 0 (`BORDER_CONSTANT`).
#[derive(Clone, Debug, PartialEq)]
pub struct Undistortion {
    width: usize,
    height: usize,
    /// Per output pixel: the source top-left (col, row) and its 1/32 fractions (a, b).
    taps: Vec<(i32, i32, u8, u8)>,
}

impl Undistortion {
    /// The map of `calib` at its resolution.
    pub fn new(calib: &MvsecCalib) -> Self {
        let (width, height) = calib.resolution;
        let [fx, fy, cx, cy] = calib.intrinsics;
        let mut taps = Vec::with_capacity(width * height);
        for v in 0..height {
            for u in 0..width {
                let (su, sv) = calib.distort_normalised((u as f64 - cx) / fx, (v as f64 - cy) / fy);
                let q = |s: f64| (s * TAB).round_ties_even().clamp(i32::MIN as f64, i32::MAX as f64) as i32;
                let (iu, iv) = (q(su), q(sv));
                taps.push((iu >> 5, iv >> 5, (iu & 31) as u8, (iv & 31) as u8));
            }
        }
        Undistortion { width, height, taps }
    }

    /// The (quantised) source position of output pixel (col, row), px.
    pub fn source(&self, col: usize, row: usize) -> (f64, f64) {
        let (x, y, a, b) = self.taps[row * self.width + col];
        (x as f64 + a as f64 / TAB, y as f64 + b as f64 / TAB)
    }

    /// Undistorts every channel of `frame` (which must be `width × height`; others are
    /// returned as all-zero frames of the map's size).
    pub fn apply(&self, frame: &lear_events::Frame) -> lear_events::Frame {
        let (w, h) = (self.width, self.height);
        let mut out = lear_events::Frame::zeros(frame.channels, h, w);
        if (frame.width, frame.height) != (w, h) {
            return out;
        }
        for c in 0..frame.channels {
            let src = frame.channel(c);
            let at = |x: i32, y: i32| -> f32 {
                if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h { src[y as usize * w + x as usize] } else { 0.0 }
            };
            let dst = &mut out.data[c * w * h..(c + 1) * w * h];
            for (d, &(x, y, a, b)) in dst.iter_mut().zip(&self.taps) {
                let (a, b) = (a as f32 / TAB as f32, b as f32 / TAB as f32);
                let wts = [(1.0 - b) * (1.0 - a), (1.0 - b) * a, b * (1.0 - a), b * a];
                *d = at(x, y) * wts[0] + at(x + 1, y) * wts[1] + at(x, y + 1) * wts[2] + at(x + 1, y + 1) * wts[3];
            }
        }
        out
    }
}

/// Builds [`Frame`]s of an MVSEC sequence.
pub struct MvsecFrames {
    /// The files.
    pub files: MvsecFiles,
    /// The calibration the frames were built with.
    pub calib: MvsecCalib,
    /// `davis/left/odometry_ts`, s (absolute ROS time).
    pub odometry_ts: Vec<f64>,
    /// `davis/left/odometry`: camera → odometry world, metres.
    pub world_from_cam: Vec<Isometry3<f64>>,
    /// Indices of the Velodyne scans left out of the map: more than [`MAX_SCAN_GAP_S`] from
    /// every odometry pose (the LiDAR ran outside the motion capture's span).
    pub skipped_scans: Vec<usize>,
    map: BucketedMap,
    events: H5File,
    event_count: usize,
    first_event_s: f64,
    undistortion: Undistortion,
    options: EventFrameOptions,
}

fn read_odometry(path: &Path) -> Result<(Vec<f64>, Vec<Isometry3<f64>>)> {
    let f = H5File::open(path)?;
    let ts: Vec<f64> = f.read_1d(ODOMETRY_TS)?;
    let m: Vec<f64> = f.read_nd_shape(ODOMETRY, &[ts.len(), 4, 4])?;
    let bad = |frame: usize, what: String| DataError::Frame { path: path.to_path_buf(), frame, what };
    if ts.len() < 2 {
        return Err(DataError::Invalid { path: path.to_path_buf(), what: format!("`{ODOMETRY_TS}` has {} poses, need at least 2", ts.len()) });
    }
    for (n, w) in ts.windows(2).enumerate() {
        if !(w[0].is_finite() && w[1].is_finite() && w[1] > w[0]) {
            return Err(bad(n + 1, format!("`{ODOMETRY_TS}` is not finite and strictly increasing ({} then {})", w[0], w[1])));
        }
    }
    let poses = m
        .chunks_exact(16)
        .enumerate()
        .map(|(n, c)| pose_from_row_major(c).ok_or_else(|| bad(n, format!("`{ODOMETRY}` is not a finite rigid transform"))))
        .collect::<Result<Vec<_>>>()?;
    Ok((ts, poses))
}

/// The index of the time in `ts` (ascending) nearest to `t`.
fn nearest(ts: &[f64], t: f64) -> usize {
    let i = ts.partition_point(|&v| v < t);
    if i == 0 {
        0
    } else if i == ts.len() || t - ts[i - 1] <= ts[i] - t {
        i - 1
    } else {
        i
    }
}

/// The global map in the odometry world, and the scans left out for lack of a pose (see the
/// module doc).
fn read_map(f: &H5File, calib: &MvsecCalib, ts: &[f64], world_from_cam: &[Isometry3<f64>]) -> Result<(Vec<Point3<f32>>, Vec<usize>)> {
    let path = f.path();
    let scan_ts: Vec<f64> = f.read_1d(SCANS_TS)?;
    let shape = f.shape(SCANS)?;
    let &[s, pts, 4] = shape.as_slice() else {
        return Err(DataError::Invalid { path: path.to_path_buf(), what: format!("`{SCANS}` has shape {shape:?}, expected (S, max_pts, 4)") });
    };
    if s != scan_ts.len() {
        return Err(DataError::Invalid { path: path.to_path_buf(), what: format!("`{SCANS}` has {s} scans but `{SCANS_TS}` {} times", scan_ts.len()) });
    }
    let (mut map, mut skipped) = (Vec::new(), Vec::new());
    for (k, &t) in scan_ts.iter().enumerate() {
        let i = nearest(ts, t);
        let gap = (t - ts[i]).abs();
        if !gap.is_finite() {
            return Err(DataError::Invalid { path: path.to_path_buf(), what: format!("`{SCANS_TS}`[{k}] = {t} s is not a time") });
        }
        if gap > MAX_SCAN_GAP_S {
            skipped.push(k);
            continue;
        }
        let world_from_lidar = world_from_cam[i] * calib.cam_from_lidar;
        let rows: Vec<f32> = f.read_rows(SCANS, k, k + 1)?;
        debug_assert_eq!(rows.len(), pts * 4);
        for r in rows.chunks_exact(4) {
            let (x, y, z) = (r[0], r[1], r[2]);
            if !(x.is_finite() && y.is_finite() && z.is_finite()) || (x.abs() < EGO_HALF_SIDE_M && y.abs() < EGO_HALF_SIDE_M) {
                continue;
            }
            let p = world_from_lidar * Point3::new(x as f64, y as f64, z as f64);
            map.push(Point3::new(p.x as f32, p.y as f32, p.z as f32));
        }
    }
    if map.is_empty() {
        return Err(DataError::Invalid {
            path: path.to_path_buf(),
            what: format!("`{SCANS}` holds no map point (after dropping NaN and ego points, and {} scans more than {MAX_SCAN_GAP_S} s from every odometry pose)", skipped.len()),
        });
    }
    Ok((map, skipped))
}

impl MvsecFrames {
    /// Opens and checks a sequence with `calib`; builds the global map. `options.half_resolution`
    /// is ignored (MVSEC frames are full size). Errors name the file, the dataset and the frame
    /// or scan.
    pub fn open(files: MvsecFiles, calib: MvsecCalib, options: EventFrameOptions) -> Result<Self> {
        let (odometry_ts, world_from_cam) = read_odometry(&files.gt)?;
        let f = H5File::open(&files.data)?;
        let shape = f.shape(EVENTS)?;
        let event_count = match shape.as_slice() {
            &[n, 4] if n > 0 => n,
            _ => return Err(DataError::Invalid { path: files.data.clone(), what: format!("`{EVENTS}` has shape {shape:?}, expected (N > 0, 4)") }),
        };
        let first_event_s = f.read_rows_2d::<f64>(EVENTS, 0, 1)?[2];
        if !first_event_s.is_finite() {
            return Err(DataError::Invalid { path: files.data.clone(), what: format!("`{EVENTS}` row 0 has t = {first_event_s}") });
        }
        let (map, skipped_scans) = read_map(&f, &calib, &odometry_ts, &world_from_cam)?;
        let map = BucketedMap::new(map);
        let undistortion = Undistortion::new(&calib);
        let options = EventFrameOptions { half_resolution: false, ..options };
        Ok(MvsecFrames { files, calib, odometry_ts, world_from_cam, map, skipped_scans, events: f, event_count, first_event_s, undistortion, options })
    }

    /// The global map, odometry world, metres.
    pub fn map(&self) -> &[Point3<f32>] {
        self.map.points()
    }

    /// The local map of odometry pose `n` in its camera frame: −1 < z < 10, −5 < y < 5 m.
    pub fn local_map(&self, n: usize) -> Vec<Point3<f32>> {
        // A rotation taking camera (x, y, z) to (z, y, −x), so that the LiDAR-frame box of
        // MapRange::Indoor (−1 < x < 10, −5 < y < 5) is the camera-frame box.
        let p = Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0);
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(p));
        let box_from_cam = Isometry3::from_parts(Translation3::identity(), rot);
        let box_from_world = box_from_cam * self.world_from_cam[n].inverse();
        self.map.local_map(&box_from_world, &box_from_cam.inverse(), MapRange::Indoor)
    }

    /// The undistortion map of the frames.
    pub fn undistortion(&self) -> &Undistortion {
        &self.undistortion
    }

    fn frame_err(&self, frame: usize, what: String) -> DataError {
        DataError::Frame { path: self.files.data.clone(), frame, what }
    }

    /// Event time of row `i`, µs relative to the first event (rounded).
    fn rel_us(&self, t_s: f64) -> i64 {
        ((t_s - self.first_event_s) * 1e6).round() as i64
    }

    /// The first event row with relative time ≥ `t_rel_us` (binary search on single rows).
    fn first_at_or_after(&self, t_rel_us: i64, frame: usize) -> Result<usize> {
        let (mut lo, mut hi) = (0, self.event_count);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            let t = self.events.read_rows_2d::<f64>(EVENTS, mid, mid + 1)?[2];
            if !t.is_finite() {
                return Err(self.frame_err(frame, format!("`{EVENTS}` row {mid} has t = {t}")));
            }
            if self.rel_us(t) < t_rel_us { lo = mid + 1 } else { hi = mid }
        }
        Ok(lo)
    }

    /// The events of frame `n`'s window (§6.2), times in µs relative to the first event, as
    /// the rows of `davis/left/events` they came from.
    pub fn window_events(&self, n: usize) -> Result<(Range<usize>, Events)> {
        let t_cur = self.rel_us(self.odometry_ts[n]);
        let w = self.options.window_us;
        let lo = self.first_at_or_after(t_cur.saturating_sub(w), n)?.saturating_sub(1);
        let hi = (self.first_at_or_after(t_cur, n)? + 1).min(self.event_count);
        let rows: Vec<f64> = self.events.read_rows_2d(EVENTS, lo, hi)?;
        let t: Vec<i64> = rows.chunks_exact(4).map(|r| self.rel_us(r[2])).collect();
        let r = lear_events::window::official(&t, t_cur, w, self.options.idx_cur_quirk);
        let mut events = Events::with_capacity(r.len());
        for i in r.clone() {
            let row = &rows[4 * i..4 * i + 4];
            let pixel = |v: f64, size: usize| (v.fract() == 0.0 && v >= 0.0 && v < size as f64).then_some(v as u16);
            match (pixel(row[0], self.calib.resolution.0), pixel(row[1], self.calib.resolution.1), row[3].is_finite()) {
                (Some(x), Some(y), true) => events.push(t[i], x, y, u8::from(row[3] > 0.0)),
                _ => return Err(self.frame_err(n, format!("`{EVENTS}` row {} = {row:?} is not an event (integer pixel inside {:?}, finite p)", lo + i, self.calib.resolution))),
            }
        }
        Ok((lo + r.start..lo + r.end, events))
    }

    /// Frame `n`'s deblurred time surface before the undistortion (the sensor's pixels).
    pub fn distorted_event_frame(&self, n: usize) -> Result<(lear_events::Frame, EventFrameStats)> {
        if n == 0 || n >= self.odometry_ts.len() {
            return Err(self.frame_err(n, format!("frames are 1..{} (odometry poses)", self.odometry_ts.len())));
        }
        let (range, events) = self.window_events(n)?;
        let t = self.odometry_ts[n];
        if events.is_empty() {
            return Err(self.frame_err(n, format!("no events in the {} µs before t = {t} s", self.options.window_us)));
        }
        let (w, h) = self.calib.resolution;
        // MVSEC's 346×260 sensor is used at full resolution (the undistortion follows).
        let options = EventFrameOptions { half_resolution: false, ..self.options };
        event_frame_of(events.as_ref(), w as u32, h as u32, &options, None).map_err(|problem| match problem {
            EventFrameProblem::Empty => self.frame_err(n, format!("none of the {} events before t = {t} s passes STC and Trail", events.len())),
            EventFrameProblem::Events(p) => self.frame_err(n, format!("events at rows {range:?}: {p}")),
            EventFrameProblem::Threshold(e) => self.frame_err(n, e),
        })
    }
}

impl FrameSource for MvsecFrames {
    fn sequence_name(&self) -> &str {
        &self.files.sequence
    }

    fn camera_side(&self) -> Camera {
        Camera::Left
    }

    fn pose_count(&self) -> usize {
        self.odometry_ts.len()
    }

    fn frame_indices(&self) -> Vec<usize> {
        (1..self.odometry_ts.len()).collect()
    }

    fn source(&self) -> String {
        self.files.data.parent().map(|p| p.display().to_string()).unwrap_or_default()
    }

    fn range_name(&self) -> String {
        "velodyne".into()
    }

    fn event_options(&self) -> EventFrameOptions {
        self.options
    }

    fn frame(&self, n: usize) -> Result<(Frame, EventFrameStats)> {
        let (distorted, stats) = self.distorted_event_frame(n)?;
        let frame = Frame {
            sequence: self.files.sequence.clone(),
            camera_side: Camera::Left,
            index: n,
            t_us: (self.odometry_ts[n] * 1e6).round() as i64,
            camera: self.calib.camera(),
            points: self.local_map(n),
            event_frame: self.undistortion.apply(&distorted),
            cam_from_cam0: self.world_from_cam[n].inverse() * self.world_from_cam[0],
        };
        Ok((frame, stats))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point projected through the fisheye model, put into an image and undistorted, lands
    /// where the pinhole K projects it: an image holding its own column (row) coordinate,
    /// undistorted, holds at pinhole pixel (u, v) the fisheye pixel of the same ray.
    #[test]
    fn undistortion_moves_fisheye_points_to_their_pinhole_pixels() {
        let calib = MvsecCalib::indoor_flying();
        let und = Undistortion::new(&calib);
        let (w, h) = calib.resolution;
        let mut ramp = lear_events::Frame::zeros(2, h, w);
        for r in 0..h {
            for c in 0..w {
                ramp.data[r * w + c] = c as f32;
                ramp.data[w * h + r * w + c] = r as f32;
            }
        }
        let out = und.apply(&ramp);
        let [fx, fy, cx, cy] = calib.intrinsics;
        let [k1, k2, k3, k4] = calib.distortion;
        for (u, v) in [(173usize, 133usize), (20, 30), (300, 200), (60, 240), (330, 15), (200, 100)] {
            // A 3-D point on the pinhole ray of (u, v), at 4 m.
            let p = Point3::new((u as f64 - cx) / fx * 4.0, (v as f64 - cy) / fy * 4.0, 4.0);
            // Its fisheye pixel, from the angle to the optical axis.
            let theta = (p.x.hypot(p.y)).atan2(p.z);
            let theta_d = theta * (1.0 + k1 * theta.powi(2) + k2 * theta.powi(4) + k3 * theta.powi(6) + k4 * theta.powi(8));
            let phi = p.y.atan2(p.x);
            let (du, dv) = (fx * theta_d * phi.cos() + cx, fy * theta_d * phi.sin() + cy);
            assert!((out.at(0, v, u) as f64 - du).abs() < 0.05, "({u}, {v}): col {} vs {du}", out.at(0, v, u));
            assert!((out.at(1, v, u) as f64 - dv).abs() < 0.05, "({u}, {v}): row {} vs {dv}", out.at(1, v, u));
        }
        // The principal point is (almost) a fixed point.
        let (su, sv) = und.source(173, 133);
        assert!((su - 173.0).abs() < 1.0 && (sv - 133.0).abs() < 1.0);
    }

    #[test]
    fn indoor_flying_calibration_is_the_published_one() {
        let c = MvsecCalib::indoor_flying();
        let t = c.cam_from_lidar.to_homogeneous();
        assert!((t[(0, 1)] + 0.99985524).abs() < 1e-4 && (t[(2, 3)] + 0.12882002).abs() < 1e-12);
        assert_eq!(c.camera().width, 346);
        assert!(MvsecCalib::new(c.intrinsics, c.distortion, &[2.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0], (346, 260)).is_none());
    }
}
