//! The PnP anchor harness's problem files and metrics (`fixtures/pnp-anchor/README.md`): the
//! `.pnp` binary format (version 1), the `problems.csv` manifest, and the rotation / camera-centre
//! errors of the results CSV.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::{Isometry3, Matrix3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::camera::Camera;
use crate::ransac::{AbsolutePose, PnpError, PnpOptions, estimate_absolute_pose};

/// Magic bytes of a `.pnp` file.
pub const MAGIC: &[u8; 8] = b"PNPPROB1";
const HEADER_SIZE: usize = 184;

/// One anchor problem (README "Problem file format").
#[derive(Debug, Clone, PartialEq)]
pub struct AnchorProblem {
    /// Seed the problem was generated from.
    pub seed: u64,
    /// Image width, px.
    pub width: f64,
    /// Image height, px.
    pub height: f64,
    /// Intrinsics `(fx, fy, cx, cy)`, px.
    pub calib: [f64; 4],
    /// Inlier noise σ per axis, px.
    pub sigma_px: f64,
    /// Nominal outlier ratio.
    pub outlier_ratio: f64,
    /// Ground truth `cam_from_world`.
    pub gt_cam_from_world: Isometry3<f64>,
    /// Observed pixels `(u, v)`.
    pub points2d: Vec<Point2<f64>>,
    /// World points, metres.
    pub points3d: Vec<Point3<f64>>,
    /// Generated inlier mask.
    pub inlier_mask: Vec<bool>,
}

/// One row of `problems.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct ManifestEntry {
    /// E.g. `n2000_o80_s3_007`.
    pub problem_id: String,
    /// File name relative to the manifest's folder.
    pub file: String,
}

/// Errors reading the anchor files; each names the file (and field / line).
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)] // fields are described by the messages
pub enum AnchorError {
    #[error("cannot read {path}")]
    Io { path: PathBuf, #[source] source: std::io::Error },
    #[error("{path}: field `{field}`: {reason}")]
    Format { path: PathBuf, field: &'static str, reason: String },
    #[error("{path}:{line}: {reason}")]
    Manifest { path: PathBuf, line: usize, reason: String },
}

/// Parses a `.pnp` file's bytes; `path` is only used in errors.
pub fn parse_problem(path: &Path, buf: &[u8]) -> Result<AnchorProblem, AnchorError> {
    let err = |field, reason: String| AnchorError::Format { path: path.to_path_buf(), field, reason };
    if buf.len() < HEADER_SIZE {
        return Err(err("header", format!("file has {} bytes, the header alone needs {HEADER_SIZE}", buf.len())));
    }
    if &buf[0..8] != MAGIC {
        return Err(err("magic", format!("expected {:?}, got {:?}", MAGIC, &buf[0..8])));
    }
    let u32_at = |o: usize| u32::from_le_bytes([buf[o], buf[o + 1], buf[o + 2], buf[o + 3]]);
    let u64_at = |o: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&buf[o..o + 8]);
        u64::from_le_bytes(b)
    };
    let f64_at = |o: usize| f64::from_bits(u64_at(o));
    let version = u32_at(8);
    if version != 1 {
        return Err(err("version", format!("unsupported version {version}, expected 1")));
    }
    let n = u32_at(12) as usize;
    let expected = n.checked_mul(41).and_then(|b| b.checked_add(HEADER_SIZE));
    if expected != Some(buf.len()) {
        return Err(err("n", format!("n = {n} needs {expected:?} bytes, file has {}", buf.len())));
    }
    let r = Matrix3::from_fn(|i, j| f64_at(88 + 8 * (3 * i + j)));
    let t = Vector3::new(f64_at(160), f64_at(168), f64_at(176));
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let o2 = HEADER_SIZE;
    let o3 = o2 + 16 * n;
    let om = o3 + 24 * n;
    Ok(AnchorProblem {
        seed: u64_at(16),
        width: f64_at(24),
        height: f64_at(32),
        calib: [f64_at(40), f64_at(48), f64_at(56), f64_at(64)],
        sigma_px: f64_at(72),
        outlier_ratio: f64_at(80),
        gt_cam_from_world: Isometry3::from_parts(Translation3::from(t), rotation),
        points2d: (0..n).map(|i| Point2::new(f64_at(o2 + 16 * i), f64_at(o2 + 16 * i + 8))).collect(),
        points3d: (0..n)
            .map(|i| Point3::new(f64_at(o3 + 24 * i), f64_at(o3 + 24 * i + 8), f64_at(o3 + 24 * i + 16)))
            .collect(),
        inlier_mask: buf[om..om + n].iter().map(|&b| b != 0).collect(),
    })
}

/// Reads a `.pnp` file.
pub fn read_problem(path: &Path) -> Result<AnchorProblem, AnchorError> {
    let buf = std::fs::read(path).map_err(|source| AnchorError::Io { path: path.to_path_buf(), source })?;
    parse_problem(path, &buf)
}

/// Reads `problems.csv` (header `problem_id,file,…`; plain comma-separated, no quoting).
pub fn read_manifest(path: &Path) -> Result<Vec<ManifestEntry>, AnchorError> {
    let text = std::fs::read_to_string(path).map_err(|source| AnchorError::Io { path: path.to_path_buf(), source })?;
    let mut lines = text.lines().enumerate();
    let bad = |line: usize, reason: String| AnchorError::Manifest { path: path.to_path_buf(), line, reason };
    let Some((_, header)) = lines.next() else { return Err(bad(1, "empty file".into())) };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |name: &str| cols.iter().position(|c| *c == name).ok_or_else(|| bad(1, format!("no column `{name}` in the header")));
    let (id_col, file_col) = (col("problem_id")?, col("file")?);
    let mut out = Vec::new();
    for (k, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        let get = |c: usize, name: &str| {
            fields.get(c).map(|s| s.trim().to_string()).ok_or_else(|| bad(k + 1, format!("missing field `{name}`")))
        };
        out.push(ManifestEntry { problem_id: get(id_col, "problem_id")?, file: get(file_col, "file")? });
    }
    Ok(out)
}

/// Rotation error of the harness, degrees: the angle of `R_est·R_gtᵀ` via
/// `atan2(‖vee(Rr − Rrᵀ)‖/2, (tr Rr − 1)/2)`.
pub fn rotation_error_deg(est: &Isometry3<f64>, gt: &Isometry3<f64>) -> f64 {
    let rr = est.rotation.to_rotation_matrix().into_inner() * gt.rotation.to_rotation_matrix().into_inner().transpose();
    let c = (rr.trace() - 1.0) / 2.0;
    let s = 0.5 * Vector3::new(rr[(2, 1)] - rr[(1, 2)], rr[(0, 2)] - rr[(2, 0)], rr[(1, 0)] - rr[(0, 1)]).norm();
    s.atan2(c).to_degrees()
}

/// Camera-centre error of the harness, cm: `100·‖C_est − C_gt‖` with `C = −Rᵀt`.
pub fn centre_error_cm(est: &Isometry3<f64>, gt: &Isometry3<f64>) -> f64 {
    let centre = |p: &Isometry3<f64>| p.inverse().translation.vector;
    100.0 * (centre(est) - centre(gt)).norm()
}

/// The rotation as `(w, x, y, z)` with `w ≥ 0` (the harness's quaternion columns).
pub fn quaternion_wxyz(pose: &Isometry3<f64>) -> [f64; 4] {
    let q = pose.rotation.quaternion();
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [s * q.w, s * q.i, s * q.j, s * q.k]
}

/// Header of the harness's results CSV (README "Results CSV"), columns in order.
pub const RESULTS_HEADER: &str = "solver,problem_id,n,outlier_ratio,sigma_px,ok,time_ms,time_ms_min,repeats,\
rot_err_deg,trans_err_cm,num_inliers,inlier_precision,inlier_recall,iterations,refinements,qw,qx,qy,qz,tx,ty,tz";

/// One problem solved `repeats` times (the harness's rule: up to `repeats` runs, stopping once
/// they have used `max_repeat_s` seconds); only the solve call is timed.
#[derive(Debug, Clone)]
pub struct TimedSolve {
    /// The first run's result (every run is compared with it).
    pub result: Result<AbsolutePose, PnpError>,
    /// Wall time of each run, ms.
    pub times_ms: Vec<f64>,
    /// False if a later run gave a different result.
    pub deterministic: bool,
}

/// Solves `problem` with `camera` and `options` up to `repeats` times (at least once).
pub fn solve_timed(problem: &AnchorProblem, camera: &Camera, options: &PnpOptions, repeats: usize, max_repeat_s: f64) -> TimedSolve {
    let mut times_ms = Vec::with_capacity(repeats.max(1));
    let mut first: Option<Result<AbsolutePose, PnpError>> = None;
    let mut deterministic = true;
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        let result = estimate_absolute_pose(&problem.points2d, &problem.points3d, camera, options);
        times_ms.push(start.elapsed().as_secs_f64() * 1e3);
        match &first {
            None => first = Some(result),
            Some(f) => deterministic &= *f == result,
        }
        if times_ms.iter().sum::<f64>() > 1e3 * max_repeat_s {
            break;
        }
    }
    let result = first.unwrap_or(Err(PnpError::TooFewMatches { got: 0 }));
    TimedSolve { result, times_ms, deterministic }
}

fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    match v.len() {
        0 => f64::NAN,
        len if len % 2 == 1 => v[m],
        _ => 0.5 * (v[m - 1] + v[m]),
    }
}

/// One line of the results CSV (with its newline) for `solver` on `problem`. Floats are written
/// so that they round-trip; a failed solve writes `ok = 0` and `nan` poses, as the harness does.
pub fn results_row(solver: &str, problem_id: &str, problem: &AnchorProblem, solve: &TimedSolve) -> String {
    let times = &solve.times_ms;
    let min = times.iter().copied().fold(f64::INFINITY, f64::min);
    let mut row = format!(
        "{solver},{problem_id},{},{:?},{:?},",
        problem.points2d.len(),
        problem.outlier_ratio,
        problem.sigma_px
    );
    let timing = format!("{:.4},{min:.4},{}", median(times), times.len());
    match &solve.result {
        Err(_) => row += &format!("0,{timing},nan,nan,0,nan,nan,-1,-1,nan,nan,nan,nan,nan,nan,nan\n"),
        Ok(r) => {
            let est = &r.cam_from_world;
            let n_est = r.inliers.iter().filter(|&&b| b).count();
            let tp = r.inliers.iter().zip(&problem.inlier_mask).filter(|(a, b)| **a && **b).count();
            let n_gt = problem.inlier_mask.iter().filter(|&&b| b).count();
            let ratio = |num: usize, den: usize| if den > 0 { format!("{:.6}", num as f64 / den as f64) } else { "nan".into() };
            let q = quaternion_wxyz(est);
            let t = est.translation.vector;
            row += &format!(
                "1,{timing},{:?},{:?},{n_est},{},{},{},{},{:?},{:?},{:?},{:?},{:?},{:?},{:?}\n",
                rotation_error_deg(est, &problem.gt_cam_from_world),
                centre_error_cm(est, &problem.gt_cam_from_world),
                ratio(tp, n_est),
                ratio(tp, n_gt),
                r.stats.iterations,
                r.stats.refinements,
                q[0],
                q[1],
                q[2],
                q[3],
                t[0],
                t[1],
                t[2],
            );
        }
    }
    row
}

/// Keeps the first `limit` problems of each cell (the id without its `_kkk` suffix); 0 keeps all.
pub fn limit_per_cell(manifest: &mut Vec<ManifestEntry>, limit: usize) {
    if limit == 0 {
        return;
    }
    let mut seen = std::collections::HashMap::<String, usize>::new();
    manifest.retain(|m| {
        let cell = m.problem_id.rsplit_once('_').map_or(m.problem_id.as_str(), |(c, _)| c).to_string();
        let k = seen.entry(cell).or_insert(0);
        *k += 1;
        *k <= limit
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn encode(p: &AnchorProblem) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&1u32.to_le_bytes());
        b.extend_from_slice(&(p.points2d.len() as u32).to_le_bytes());
        b.extend_from_slice(&p.seed.to_le_bytes());
        for v in [p.width, p.height, p.calib[0], p.calib[1], p.calib[2], p.calib[3], p.sigma_px, p.outlier_ratio] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        let r = p.gt_cam_from_world.rotation.to_rotation_matrix().into_inner();
        for i in 0..3 {
            for j in 0..3 {
                b.extend_from_slice(&r[(i, j)].to_le_bytes());
            }
        }
        for v in p.gt_cam_from_world.translation.vector.iter() {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for q in &p.points2d {
            b.extend_from_slice(&q.x.to_le_bytes());
            b.extend_from_slice(&q.y.to_le_bytes());
        }
        for q in &p.points3d {
            for v in q.coords.iter() {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
        b.extend(p.inlier_mask.iter().map(|&m| u8::from(m)));
        b
    }

    fn sample() -> AnchorProblem {
        AnchorProblem {
            seed: 7,
            width: 512.0,
            height: 288.0,
            calib: [350.0, 350.0, 256.0, 144.0],
            sigma_px: 1.0,
            outlier_ratio: 0.5,
            gt_cam_from_world: Isometry3::from_parts(
                Translation3::new(1.0, 2.0, 3.0),
                UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
            ),
            points2d: vec![Point2::new(1.0, 2.0), Point2::new(3.0, 4.0)],
            points3d: vec![Point3::new(1.0, 2.0, 3.0), Point3::new(4.0, 5.0, 6.0)],
            inlier_mask: vec![true, false],
        }
    }

    #[test]
    fn round_trip() {
        let p = sample();
        let back = parse_problem(Path::new("x.pnp"), &encode(&p)).expect("valid file");
        assert_eq!(back.points2d, p.points2d);
        assert_eq!(back.points3d, p.points3d);
        assert_eq!(back.inlier_mask, p.inlier_mask);
        assert!(rotation_error_deg(&back.gt_cam_from_world, &p.gt_cam_from_world) < 1e-10);
        assert!(centre_error_cm(&back.gt_cam_from_world, &p.gt_cam_from_world) < 1e-10);
    }

    #[test]
    fn truncated_and_corrupt_files_are_errors() {
        let bytes = encode(&sample());
        for cut in [0, 10, 183, bytes.len() - 1] {
            let e = parse_problem(Path::new("cut.pnp"), &bytes[..cut]).expect_err("truncated");
            assert!(e.to_string().contains("cut.pnp"), "{e}");
        }
        let mut bad = bytes.clone();
        bad[0] = b'X';
        assert!(parse_problem(Path::new("m.pnp"), &bad).unwrap_err().to_string().contains("magic"));
        let mut bad = bytes;
        bad[12] = 0xff; // n no longer matches the size
        assert!(parse_problem(Path::new("n.pnp"), &bad).unwrap_err().to_string().contains("`n`"));
    }

    #[test]
    fn metrics() {
        let gt = sample().gt_cam_from_world;
        let turned = Isometry3::from_parts(gt.translation, gt.rotation * UnitQuaternion::from_euler_angles(0.0, 0.0, 0.01));
        assert!((rotation_error_deg(&turned, &gt) - 0.01f64.to_degrees()).abs() < 1e-9);
        let q = quaternion_wxyz(&gt);
        assert!(q[0] >= 0.0);
    }

    #[test]
    fn manifest() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("problems.csv");
        std::fs::write(&path, "problem_id,file,n\nn500_o20_s1_000,n500_o20_s1_000.pnp,500\n\n").expect("write");
        let m = read_manifest(&path).expect("manifest");
        assert_eq!(m, vec![ManifestEntry { problem_id: "n500_o20_s1_000".into(), file: "n500_o20_s1_000.pnp".into() }]);
        std::fs::write(&path, "id,file\n").expect("write");
        assert!(read_manifest(&path).unwrap_err().to_string().contains("problem_id"));
    }
}
