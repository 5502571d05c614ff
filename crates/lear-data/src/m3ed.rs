//! The M3ED reader (data-formats.md §1; lear-reference.md §6.2, §7.1): one sequence's
//! `<seq>_data.h5` (events and calibration), `<seq>_pose_gt.h5` (GT poses) and
//! `<seq>_global.pcd` (the LiDAR map in L0).
//!
//! Frames (data-formats.md §1.5): L0 the LiDAR at the first GT pose (the map frame), Ln the
//! LiDAR at GT pose n, C the event camera. A map point reaches the left camera at pose n as
//! `X_C = left_from_lidar · Ln_T_L0[n] · X_L0`, and the right camera through the inverse of its
//! `T_to_prophesee_left`. Everything is read from the files, nothing from hard-coded tables.

use std::path::{Path, PathBuf};

use lear_events::h5_layout::H5EventReader;
use lear_geom::se3::isometry_from_matrix4;
use lear_h5::H5File;
use nalgebra::{Isometry3, Matrix4, Point3};

use crate::error::{DataError, Result};

/// Which of M3ED's cameras frames are built for: the two Prophesee event cameras, or the OVC
/// RGB camera (the RGB peer, issue 16).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Camera {
    /// `/prophesee/left`, the camera the GT poses are given for.
    Left,
    /// `/prophesee/right` (stereo augmentation in training, lear-reference.md §7.2).
    Right,
    /// `/ovc/rgb`, the standard camera ([`crate::m3ed_rgb::OvcRgb`]): RGB frames instead of
    /// event frames, at the GT poses' times.
    Rgb,
}

impl Camera {
    /// `"left"`, `"right"` or `"rgb"`, as in the HDF5 paths.
    pub fn name(self) -> &'static str {
        match self {
            Camera::Left => "left",
            Camera::Right => "right",
            Camera::Rgb => "rgb",
        }
    }

    /// The camera whose frames are of `image`: the left event camera, or the RGB camera.
    pub fn for_image(image: crate::sample::ImageKind) -> Camera {
        match image {
            crate::sample::ImageKind::Events => Camera::Left,
            crate::sample::ImageKind::Rgb => Camera::Rgb,
        }
    }

    /// What the camera's frames are: event frames or RGB frames.
    pub fn image_kind(self) -> crate::sample::ImageKind {
        match self {
            Camera::Left | Camera::Right => crate::sample::ImageKind::Events,
            Camera::Rgb => crate::sample::ImageKind::Rgb,
        }
    }
}

impl std::str::FromStr for Camera {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "left" => Ok(Camera::Left),
            "right" => Ok(Camera::Right),
            "rgb" => Ok(Camera::Rgb),
            other => Err(format!("camera `{other}`: expected `left`, `right` or `rgb`")),
        }
    }
}

/// The three files of one sequence (data-formats.md §1.1).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct M3edFiles {
    /// The sequence name, `<seq>`.
    pub sequence: String,
    /// `<seq>_data.h5`.
    pub data: PathBuf,
    /// `<seq>_pose_gt.h5`.
    pub pose_gt: PathBuf,
    /// `<seq>_global.pcd`.
    pub global_map: PathBuf,
}

impl M3edFiles {
    /// The files of the one sequence in `dir` (the folder holding a single `<seq>_data.h5`, as
    /// M3ED and `lear simulate` lay them out). Errors name the folder and the missing file.
    pub fn in_dir(dir: &Path) -> Result<Self> {
        let entries = std::fs::read_dir(dir).map_err(crate::error::io_err("list", dir))?;
        let mut names: Vec<String> = entries
            .filter_map(|e| e.ok())
            .filter_map(|e| e.file_name().to_str().map(str::to_owned))
            .filter_map(|n| n.strip_suffix("_data.h5").map(str::to_owned))
            .collect();
        names.sort();
        match names.as_slice() {
            [one] => Self::named(dir, one),
            [] => Err(DataError::Missing { path: dir.to_path_buf(), what: "a `<seq>_data.h5` file (M3ED layout)".into() }),
            many => Err(DataError::Invalid {
                path: dir.to_path_buf(),
                what: format!("holds {} sequences ({}); name one", many.len(), many.join(", ")),
            }),
        }
    }

    /// The files of sequence `sequence` in `dir`; each must exist.
    pub fn named(dir: &Path, sequence: &str) -> Result<Self> {
        let files = M3edFiles {
            sequence: sequence.to_owned(),
            data: dir.join(format!("{sequence}_data.h5")),
            pose_gt: dir.join(format!("{sequence}_pose_gt.h5")),
            global_map: dir.join(format!("{sequence}_global.pcd")),
        };
        for (path, what) in [
            (&files.data, "the events and calibration `<seq>_data.h5`"),
            (&files.pose_gt, "the ground-truth poses `<seq>_pose_gt.h5`"),
            (&files.global_map, "the LiDAR map `<seq>_global.pcd`"),
        ] {
            if !path.is_file() {
                return Err(DataError::Missing { path: path.clone(), what: what.into() });
            }
        }
        Ok(files)
    }
}

/// One camera's calibration as stored in `<seq>_data.h5` (data-formats.md §1.2).
#[derive(Clone, Debug, PartialEq)]
pub struct CameraCalib {
    /// `calib/intrinsics`: (fx, fy, cx, cy), full-resolution pixels.
    pub intrinsics: [f64; 4],
    /// `calib/resolution`: (width, height), pixels.
    pub resolution: (usize, usize),
    /// `calib/distortion_coeffs`: radtan (k1, k2, p1, p2). The official pipeline ignores them.
    pub distortion: [f64; 4],
    /// `calib/T_to_prophesee_left`: maps this camera's points into the left camera.
    pub left_from_cam: Isometry3<f64>,
}

/// The GT poses of `<seq>_pose_gt.h5` (data-formats.md §1.3), one entry per GT pose n.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseGt {
    /// `/ts`, µs.
    pub ts_us: Vec<i64>,
    /// `/ts_map_prophesee_left`: index of the first left event with t ≥ `ts[n]`.
    pub ts_event_index: Vec<u64>,
    /// `/Ln_T_L0`: the map (L0) into the LiDAR at pose n.
    pub lidar_from_map: Vec<Isometry3<f64>>,
    /// `/Cn_T_C0`: the first left camera C0 into the left camera at pose n.
    pub cam_from_cam0: Vec<Isometry3<f64>>,
}

impl PoseGt {
    /// Number of GT poses.
    pub fn len(&self) -> usize {
        self.ts_us.len()
    }

    /// Whether the file holds no pose.
    pub fn is_empty(&self) -> bool {
        self.ts_us.is_empty()
    }

    /// Reads and checks `<seq>_pose_gt.h5`: the four datasets exist, have one length, and the
    /// poses are finite.
    pub fn read(path: &Path) -> Result<Self> {
        let f = H5File::open(path)?;
        let ts_us: Vec<i64> = f.read_1d("/ts")?;
        let ts_event_index: Vec<u64> = f.read_1d("/ts_map_prophesee_left")?;
        let k = ts_us.len();
        let poses = |name: &str| -> Result<Vec<Isometry3<f64>>> {
            let m: Vec<f64> = f.read_nd_shape(name, &[k, 4, 4])?;
            m.chunks_exact(16)
                .enumerate()
                .map(|(n, c)| pose_from_row_major(c).ok_or_else(|| DataError::Frame {
                    path: path.to_path_buf(),
                    frame: n,
                    what: format!("`{name}` is not a finite rigid transform"),
                }))
                .collect()
        };
        let lidar_from_map = poses("/Ln_T_L0")?;
        let cam_from_cam0 = poses("/Cn_T_C0")?;
        if ts_event_index.len() != k {
            return Err(DataError::Invalid {
                path: path.to_path_buf(),
                what: format!("`/ts_map_prophesee_left` has {} entries but `/ts` has {k}", ts_event_index.len()),
            });
        }
        if let Some(n) = ts_us.windows(2).position(|w| w[1] < w[0]) {
            return Err(DataError::Frame { path: path.to_path_buf(), frame: n + 1, what: "`/ts` goes back in time".into() });
        }
        Ok(PoseGt { ts_us, ts_event_index, lidar_from_map, cam_from_cam0 })
    }
}

/// A 4×4 row-major matrix as a pose; `None` unless finite with a bottom row (0, 0, 0, 1) and a
/// rotation block within 1e-3 of orthonormal.
pub fn pose_from_row_major(m: &[f64]) -> Option<Isometry3<f64>> {
    if m.len() != 16 || m.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mat = Matrix4::from_row_slice(m);
    let bottom = [mat[(3, 0)], mat[(3, 1)], mat[(3, 2)], mat[(3, 3)]];
    if bottom.iter().zip([0.0, 0.0, 0.0, 1.0]).any(|(a, b)| (a - b).abs() > 1e-9) {
        return None;
    }
    let r = mat.fixed_view::<3, 3>(0, 0);
    if (r.transpose() * r - nalgebra::Matrix3::identity()).abs().max() > 1e-3 {
        return None;
    }
    Some(isometry_from_matrix4(&mat))
}

fn read_pose(f: &H5File, name: &str) -> Result<Isometry3<f64>> {
    let m: Vec<f64> = f.read_nd_shape(name, &[4, 4])?;
    pose_from_row_major(&m).ok_or_else(|| DataError::Invalid {
        path: f.path().to_path_buf(),
        what: format!("`{name}` is not a finite rigid transform"),
    })
}

/// Reads `/prophesee/<camera>/calib/*` of `<seq>_data.h5` (`/ovc/rgb/calib/*` for the RGB
/// camera).
pub fn read_camera_calib(f: &H5File, camera: Camera) -> Result<CameraCalib> {
    match camera {
        Camera::Rgb => read_calib_group(f, "/ovc/rgb/calib"),
        _ => read_calib_group(f, &format!("/prophesee/{}/calib", camera.name())),
    }
}

/// Reads a camera's calibration group `base` (M3ED's keys: `intrinsics`, `resolution`,
/// `distortion_coeffs`, `T_to_prophesee_left`), for the Prophesee and the OVC cameras alike.
pub fn read_calib_group(f: &H5File, base: &str) -> Result<CameraCalib> {
    let bad = |what: String| DataError::Invalid { path: f.path().to_path_buf(), what };
    let k: Vec<f64> = f.read_1d(&format!("{base}/intrinsics"))?;
    let intrinsics: [f64; 4] = k.as_slice().try_into().map_err(|_| bad(format!("`{base}/intrinsics` has {} values, expected 4", k.len())))?;
    if intrinsics.iter().any(|v| !v.is_finite()) || intrinsics[0] <= 0.0 || intrinsics[1] <= 0.0 {
        return Err(bad(format!("`{base}/intrinsics` = {intrinsics:?} is not a valid (fx, fy, cx, cy)")));
    }
    let r: Vec<i64> = f.read_1d(&format!("{base}/resolution"))?;
    let resolution = match r.as_slice() {
        &[w, h] if w > 0 && h > 0 && w <= u16::MAX as i64 && h <= u16::MAX as i64 => (w as usize, h as usize),
        other => return Err(bad(format!("`{base}/resolution` = {other:?}, expected (width, height)"))),
    };
    let distortion = match f.read_1d::<f64>(&format!("{base}/distortion_coeffs")) {
        Ok(d) => d.as_slice().try_into().unwrap_or([0.0; 4]),
        Err(_) => [0.0; 4],
    };
    let left_from_cam = read_pose(f, &format!("{base}/T_to_prophesee_left"))?;
    Ok(CameraCalib { intrinsics, resolution, distortion, left_from_cam })
}

/// An opened M3ED sequence: calibration, GT poses, the map (L0) and the chosen camera's events.
pub struct M3edSequence {
    /// The files.
    pub files: M3edFiles,
    /// The camera whose frames are built.
    pub camera: Camera,
    /// That camera's calibration.
    pub calib: CameraCalib,
    /// `/ouster/calib/T_to_prophesee_left`: the LiDAR into the left camera.
    pub left_from_lidar: Isometry3<f64>,
    /// The GT poses.
    pub poses: PoseGt,
    /// The global map in L0, finite points only.
    pub map: Vec<Point3<f32>>,
    /// Non-finite map points that were dropped (NaN or ±∞ coordinates).
    pub map_points_dropped: usize,
    /// The chosen camera's events (the left camera's for [`Camera::Rgb`], which has none).
    pub events: H5EventReader,
    /// The left camera's events, which define each frame's time (lear-reference.md §6.2).
    pub left_events: H5EventReader,
    /// The RGB camera's frames, for [`Camera::Rgb`].
    pub rgb: Option<crate::m3ed_rgb::OvcRgb>,
}

impl M3edSequence {
    /// Opens and checks a sequence. The map is read whole (M3ED's maps are 10⁶–10⁷ points).
    /// [`Camera::Rgb`] needs `/ovc/rgb/data` (an error naming the file otherwise).
    pub fn open(files: M3edFiles, camera: Camera) -> Result<Self> {
        let rgb = match camera {
            Camera::Rgb => Some(crate::m3ed_rgb::OvcRgb::open(&files.data)?.ok_or_else(|| DataError::Invalid {
                path: files.data.clone(),
                what: "has no `/ovc/rgb/data`: no RGB camera (`lear simulate --standard-camera-hz` writes one)".into(),
            })?),
            _ => None,
        };
        let data = H5File::open(&files.data)?;
        let calib = read_camera_calib(&data, camera)?;
        // The RGB camera has no events; its frames' times are the left camera's (§6.2).
        let event_camera = if camera == Camera::Rgb { Camera::Left } else { camera };
        let (w, h) = read_camera_calib(&data, event_camera)?.resolution;
        let left_from_lidar = read_pose(&data, "/ouster/calib/T_to_prophesee_left")?;
        drop(data);
        let poses = PoseGt::read(&files.pose_gt)?;
        if poses.is_empty() {
            return Err(DataError::Invalid { path: files.pose_gt.clone(), what: "holds no GT pose".into() });
        }
        let map = lear_depth::read_point_map(&files.global_map)?;
        if map.points.is_empty() {
            return Err(DataError::Invalid { path: files.global_map.clone(), what: "holds no finite point".into() });
        }
        let events = H5EventReader::open(&files.data, Some(event_camera.name()))?.with_size(w as u32, h as u32);
        let left_events = H5EventReader::open(&files.data, Some("left"))?;
        Ok(M3edSequence {
            files,
            camera,
            calib,
            left_from_lidar,
            poses,
            map: map.points,
            map_points_dropped: map.skipped_non_finite,
            events,
            left_events,
            rgb,
        })
    }

    /// The chosen camera from the LiDAR: `cam_from_left · left_from_lidar`.
    pub fn cam_from_lidar(&self) -> Isometry3<f64> {
        self.calib.left_from_cam.inverse() * self.left_from_lidar
    }

    /// The time of GT pose `n`'s frame: the timestamp of left event `ts_map_prophesee_left[n]`
    /// (lear-reference.md §6.2 step 1). Errors name the frame when the pose lies past the end
    /// of the event stream (a pose file longer than the events).
    pub fn frame_time_us(&self, n: usize) -> Result<i64> {
        let frame_err = |what: String| DataError::Frame { path: self.files.pose_gt.clone(), frame: n, what };
        let idx = *self.poses.ts_event_index.get(n).ok_or_else(|| frame_err(format!("only {} GT poses", self.poses.len())))? as usize;
        if idx >= self.left_events.len() {
            return Err(frame_err(format!(
                "`/ts_map_prophesee_left` = {idx} is past the {} left events: the pose file is longer than the event stream",
                self.left_events.len()
            )));
        }
        Ok(self.left_events.read(idx..idx + 1)?.t[0])
    }
}
