//! The official tools' prepared layout, `generated_PoseTracking/{platform}/` (lear-reference.md
//! §7.1–§7.2), read as frames so that data prepared with `map2pc.py` and `event2frame.py` feeds
//! this project without recomputing anything:
//!
//! ```text
//! <root>/<seq>/<seq>_pose_gt.h5                         copied in by hand (Ln_T_L0, Cn_T_C0)
//! <root>/<seq>/local_maps/point_cloud_%05d.h5           `PC` (4, K) float16, camera frame, homogeneous
//! <root>/<seq>/event_frames_<repr>/<camera>/event_frame_%05d.npy   (H, W, 2) float32
//! <root>/test_RT_seq_<seq>_<r>_<t>.csv                  the test init poses
//! ```
//!
//! Event frame i ends at GT pose i + 1 and is paired with `point_cloud_{i+1}` (§6.2, §7.2), so
//! frame n here is `event_frame_{n−1}` with `point_cloud_{n}`, as everywhere in this crate. The
//! official loader takes the intrinsics from hard-coded tables; here they are given: read from
//! the sequence's `<seq>_data.h5` (halved for a `_half` representation) or passed explicitly.
//! A right-camera map is the left map moved by the inverse of the right camera's
//! `T_to_prophesee_left`, which the official loader hard-codes per sequence group.

use std::path::{Path, PathBuf};

use lear_geom::PinholeCamera;
use lear_h5::H5File;
use nalgebra::{Isometry3, Point3};

use crate::error::{DataError, Result};
use crate::event_frame::{EventFrameOptions, EventFrameStats};
use crate::frame::{Frame, FrameSource};
use crate::m3ed::{Camera, PoseGt};

/// One sequence of the official layout.
pub struct OfficialFrames {
    /// The sequence name.
    pub sequence: String,
    /// `<root>/<seq>`.
    pub dir: PathBuf,
    /// The event-frame representation, e.g. `ours_denoise_stc_trail_pre_100000_half`.
    pub repr: String,
    /// The camera.
    pub camera_side: Camera,
    /// The event frames' camera (intrinsics at the frames' resolution).
    pub camera: PinholeCamera,
    /// The chosen camera from the left camera (identity for the left camera).
    pub cam_from_left: Isometry3<f64>,
    /// The GT poses of the copied pose file.
    pub poses: PoseGt,
}

impl OfficialFrames {
    /// Opens `<root>/<sequence>`. `camera` gives the intrinsics at the frames' resolution;
    /// `cam_from_left` the right camera's offset (identity for the left camera).
    pub fn open(root: &Path, sequence: &str, repr: &str, camera_side: Camera, camera: PinholeCamera, cam_from_left: Isometry3<f64>) -> Result<Self> {
        let dir = root.join(sequence);
        let pose_gt = dir.join(format!("{sequence}_pose_gt.h5"));
        if !pose_gt.is_file() {
            return Err(DataError::Missing { path: pose_gt, what: "the pose file, copied into the generated folder as the official loader expects".into() });
        }
        let frames_dir = dir.join(format!("event_frames_{repr}")).join(camera_side.name());
        if !frames_dir.is_dir() {
            return Err(DataError::Missing { path: frames_dir, what: format!("the `{repr}` event frames") });
        }
        if !dir.join("local_maps").is_dir() {
            return Err(DataError::Missing { path: dir.join("local_maps"), what: "the local maps of map2pc.py".into() });
        }
        let poses = PoseGt::read(&pose_gt)?;
        Ok(OfficialFrames { sequence: sequence.to_owned(), dir, repr: repr.to_owned(), camera_side, camera, cam_from_left, poses })
    }

    fn map_path(&self, n: usize) -> PathBuf {
        self.dir.join("local_maps").join(format!("point_cloud_{n:05}.h5"))
    }

    fn frame_path(&self, i: usize) -> PathBuf {
        self.dir.join(format!("event_frames_{}", self.repr)).join(self.camera_side.name()).join(format!("event_frame_{i:05}.npy"))
    }
}

/// Reads `PC` of a `point_cloud_*.h5`: (4, K) or (3, K), or (K, 3) / (K, 4), any float type
/// (the official files are float16); the homogeneous row is ignored, non-finite points dropped.
pub fn read_local_map(path: &Path) -> Result<Vec<Point3<f32>>> {
    let f = H5File::open(path)?;
    let a = f.read_nd::<f32>("/PC")?;
    let bad = |what: String| DataError::Invalid { path: path.to_path_buf(), what };
    let (rows, cols) = match a.shape.as_slice() {
        &[r, c] => (r, c),
        other => return Err(bad(format!("`PC` has shape {other:?}, expected (4, K)"))),
    };
    // The official layout is (4, K); (3, K) and the transposed (K, 3) / (K, 4) are accepted as
    // the official loader accepts them.
    let (n, at): (usize, Box<dyn Fn(usize, usize) -> f32 + '_>) = if rows == 4 || (rows == 3 && !matches!(cols, 3 | 4)) {
        (cols, Box::new(|k, c| a.data[c * cols + k]))
    } else if matches!(cols, 3 | 4) {
        (rows, Box::new(|k, c| a.data[k * cols + c]))
    } else {
        return Err(bad(format!("`PC` has shape {:?}, expected (4, K), (3, K), (K, 3) or (K, 4)", a.shape)));
    };
    Ok((0..n).map(|k| Point3::new(at(k, 0), at(k, 1), at(k, 2))).filter(|p| p.iter().all(|v| v.is_finite())).collect())
}

/// Reads an official `event_frame_*.npy`: (H, W, C) float32, into a C×H×W frame.
pub fn read_event_frame_npy(path: &Path) -> Result<lear_events::Frame> {
    let bad = |what: String| DataError::Invalid { path: path.to_path_buf(), what };
    let bytes = std::fs::read(path).map_err(crate::error::io_err("read", path))?;
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(|e| bad(format!("not a .npy file: {e}")))?;
    let shape: Vec<usize> = npy.shape().iter().map(|&d| d as usize).collect();
    let [h, w, c] = shape[..] else { return Err(bad(format!("shape {shape:?}, expected (H, W, C)"))) };
    if npy.order() == npyz::Order::Fortran {
        return Err(bad("Fortran order; the official tools write C order".into()));
    }
    let values: Vec<f32> = npy
        .try_data::<f32>()
        .map_err(|npy| bad(format!("dtype {:?}, expected float32", npy.dtype())))?
        .collect::<std::io::Result<_>>()
        .map_err(|e| bad(e.to_string()))?;
    if values.len() != h * w * c {
        return Err(bad(format!("{} values for shape {shape:?}", values.len())));
    }
    let mut frame = lear_events::Frame::zeros(c, h, w);
    for (i, v) in values.iter().enumerate() {
        let (pixel, ch) = (i / c, i % c);
        frame.data[ch * h * w + pixel] = *v;
    }
    Ok(frame)
}

impl FrameSource for OfficialFrames {
    fn sequence_name(&self) -> &str {
        &self.sequence
    }

    fn camera_side(&self) -> Camera {
        self.camera_side
    }

    fn pose_count(&self) -> usize {
        self.poses.len()
    }

    /// Every n ≥ 1 with both `event_frame_{n−1}` and `point_cloud_{n}` present.
    fn frame_indices(&self) -> Vec<usize> {
        (1..self.poses.len()).filter(|&n| self.frame_path(n - 1).is_file() && self.map_path(n).is_file()).collect()
    }

    fn source(&self) -> String {
        self.dir.display().to_string()
    }

    fn range_name(&self) -> String {
        "official".into()
    }

    fn event_options(&self) -> EventFrameOptions {
        let window_us = self.repr.split("_pre_").nth(1).and_then(|t| t.split('_').next()?.parse().ok()).unwrap_or(100_000);
        EventFrameOptions { window_us, half_resolution: self.repr.ends_with("_half"), ..EventFrameOptions::default() }
    }

    fn frame(&self, n: usize) -> Result<(Frame, EventFrameStats)> {
        let frame_err = |what: String| DataError::Frame { path: self.dir.clone(), frame: n, what };
        if n == 0 || n >= self.poses.len() {
            return Err(frame_err(format!("frames are 1..{} (event frame n − 1, map n)", self.poses.len())));
        }
        let event_frame = read_event_frame_npy(&self.frame_path(n - 1))?;
        if event_frame.channels != 2 || event_frame.width != self.camera.width || event_frame.height != self.camera.height {
            return Err(DataError::Invalid {
                path: self.frame_path(n - 1),
                what: format!("event frame is {}×{}×{}, the camera is {}×{}×2", event_frame.height, event_frame.width, event_frame.channels, self.camera.height, self.camera.width),
            });
        }
        let left = read_local_map(&self.map_path(n))?;
        let points = if self.camera_side == Camera::Left {
            left
        } else {
            left.iter().map(|p| (self.cam_from_left * p.cast::<f64>()).cast::<f32>()).collect()
        };
        // The official frames are already filtered: only the pixels that hold an event are known.
        let active = (0..self.camera.width * self.camera.height).filter(|&i| event_frame.data[i] > 0.0 || event_frame.data[i + self.camera.width * self.camera.height] > 0.0).count();
        let frame = Frame {
            sequence: self.sequence.clone(),
            camera_side: self.camera_side,
            index: n,
            // The official layout keeps no events, so the frame time is the GT time itself.
            t_us: self.poses.ts_us[n],
            camera: self.camera,
            points,
            event_frame,
            cam_from_cam0: self.cam_from_left * self.poses.cam_from_cam0[n],
        };
        Ok((frame, EventFrameStats { window_events: active, filtered_events: active }))
    }
}
