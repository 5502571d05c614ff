//! Trajectories in the TUM RGB-D format (`timestamp tx ty tz qx qy qz qw`, one pose per line),
//! which evo, the TUM tools and most SLAM evaluations read. A pose is written as the camera in
//! the first GT camera's frame C0: the inverse of M3ED's `Cn_T_C0`.

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use crate::error::{LocalizeError, Result, io_err};

/// One line of a TUM file: time (seconds) and `cam_from_cam0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TumPose {
    /// Time, seconds.
    pub t_s: f64,
    /// The camera pose as the transform from C0 into the camera (M3ED's `Cn_T_C0`).
    pub cam_from_cam0: Isometry3<f64>,
}

/// The TUM text of `poses` (a `#` header line first).
pub fn tum_text(poses: &[TumPose]) -> String {
    let mut s = String::from("# timestamp tx ty tz qx qy qz qw (camera in the first GT camera's frame C0)\n");
    for p in poses {
        let cam0_from_cam = p.cam_from_cam0.inverse();
        let t = cam0_from_cam.translation.vector;
        let q = cam0_from_cam.rotation.coords; // (i, j, k, w)
        // `+ 0.0` turns −0 into 0: an inverse's zero components would print as "-0.000000000".
        let v = [t.x, t.y, t.z, q.x, q.y, q.z, q.w].map(|x| x + 0.0);
        let _ = writeln!(s, "{:.6} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9}", p.t_s, v[0], v[1], v[2], v[3], v[4], v[5], v[6]);
    }
    s
}

/// Writes `poses` to `path` atomically.
pub fn write_tum(path: &Path, poses: &[TumPose]) -> Result<()> {
    Ok(lear_train::checkpoint::write_file(path, tum_text(poses).as_bytes())?)
}

/// Reads a TUM file; errors name the file and the line.
pub fn read_tum(path: &Path) -> Result<Vec<TumPose>> {
    let text = std::fs::read_to_string(path).map_err(io_err("read", path))?;
    let mut poses = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let bad = |what: String| LocalizeError::Invalid { path: path.to_path_buf(), what: format!("line {}: {what}", i + 1) };
        let v: Vec<f64> = line.split_whitespace().map(str::parse).collect::<std::result::Result<_, _>>().map_err(|e| bad(format!("{e}")))?;
        let [t_s, tx, ty, tz, qx, qy, qz, qw] = v.as_slice() else { return Err(bad(format!("{} numbers, expected 8", v.len()))) };
        let q = Quaternion::new(*qw, *qx, *qy, *qz);
        if v.iter().any(|x| !x.is_finite()) || (q.norm() - 1.0).abs() > 1e-3 {
            return Err(bad("not a finite pose with a unit quaternion".into()));
        }
        let cam0_from_cam = Isometry3::from_parts(Translation3::new(*tx, *ty, *tz), UnitQuaternion::from_quaternion(q));
        poses.push(TumPose { t_s: *t_s, cam_from_cam0: cam0_from_cam.inverse() });
    }
    Ok(poses)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn tum_writes_the_camera_in_c0_and_reads_back() {
        // A camera 1 m along C0's x, not rotated: Cn_T_C0 has translation −1 along x.
        let cam_from_cam0 = Isometry3::new(Vector3::new(-1.0, 0.0, 0.0), Vector3::zeros());
        let text = tum_text(&[TumPose { t_s: 1.5, cam_from_cam0 }]);
        assert_eq!(text.lines().nth(1).unwrap(), "1.500000 1.000000000 0.000000000 0.000000000 0.000000000 0.000000000 0.000000000 1.000000000");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.tum");
        let pose = Isometry3::new(Vector3::new(0.3, -0.2, 1.0), Vector3::new(0.1, -0.2, 0.3));
        write_tum(&path, &[TumPose { t_s: 2.0, cam_from_cam0: pose }]).unwrap();
        let back = read_tum(&path).unwrap();
        assert_eq!(back.len(), 1);
        assert!((back[0].cam_from_cam0.to_homogeneous() - pose.to_homogeneous()).abs().max() < 1e-8);
        std::fs::write(&path, "1 2 3\n").unwrap();
        let err = read_tum(&path).unwrap_err().to_string();
        assert!(err.contains("t.tum") && err.contains("line 1"), "{err}");
    }
}
