//! SE(3), pinhole camera, Euler/quaternion conventions, perturbations and pose errors of LEAR.
//!
//! Module map (each cites the section of `lear-reference.md` it implements):
//! - [`rotation`]: mathutils Euler 'XYZ' (Rz·Ry·Rx), (w, x, y, z) Hamilton quaternions (§0, §9).
//! - [`se3`]: T(t)·R(q) poses on `Isometry3<f64>`: compose, invert, decompose (§0, §4.1).
//! - [`camera`]: the pinhole camera, the visibility rule, truncation, back-projection,
//!   scaling and crop offsets (§0, §4.2, §4.8, §8.2).
//! - [`perturbation`]: the seeded sampler of H_s (§5.1).
//! - [`init_pose_csv`]: the `id,tx,ty,tz,rx,ry,rz` test CSVs (§5.2).
//! - [`pose_error`]: the correct pose errors and the legacy `err_Pose` side by side (§9).
//!
//! A seeded perturbation H_s of a ground-truth pose, a correction estimated 1 cm off, and its
//! errors both ways:
//!
//! ```
//! use lear_geom::{Perturbation, PerturbationRange, pose_errors};
//! use nalgebra::{Isometry3, Translation3};
//! use rand::SeedableRng;
//!
//! // H_s drawn as the official loader does: up to 5° per axis, 0.5 m in x, y and 0.1 m in z.
//! let h_s = Perturbation::sample(&PerturbationRange::default(), &mut rand_pcg::Pcg64::seed_from_u64(7));
//! assert!(h_s.rz.abs().to_degrees() <= 5.0 && h_s.tz.abs() <= 0.1);
//! // The initial pose T_init = T_gt·H_s; a correction P 1 cm off in x; the refined T_init·P⁻¹.
//! let t_gt = Isometry3::translation(1.0, 2.0, 0.5);
//! let t_init = t_gt * h_s.gt_from_init();
//! let p = Translation3::new(0.01, 0.0, 0.0) * h_s.gt_from_init();
//! let t_est = t_init * p.inverse();
//! let errors = pose_errors(&p, &h_s.gt_from_init());
//! assert!((errors.translation_cm - 1.0).abs() < 1e-9 && errors.rotation_deg < 1e-6);
//! let centre_cm = 100.0 * (t_est.translation.vector - t_gt.translation.vector).norm();
//! assert!((centre_cm - errors.camera_centre_cm).abs() < 1e-9);
//! ```
#![warn(missing_docs)]

pub mod camera;
pub mod init_pose_csv;
pub mod perturbation;
pub mod pose_error;
pub mod rotation;
pub mod se3;

pub use camera::{MIN_UV, PinholeCamera, Pixel, Projection};
pub use init_pose_csv::{InitPoseCsvError, InitPoseRow, read_init_pose_csv, read_init_pose_csv_by_id, write_init_pose_csv};
pub use perturbation::{LEGACY_PI, MAX_TZ, Perturbation, PerturbationRange};
pub use pose_error::{
    CorrectionError, LegacyPoseError, PoseErrors, correction_error, legacy_err_pose,
    legacy_prediction, pose_errors,
};
pub use rotation::{Quat, euler_xyz_to_matrix, matrix_to_euler_xyz, unit_quaternion_from_matrix};
pub use se3::{
    compose, decompose, invert, isometry_from_matrix_translation, isometry_from_matrix4,
    isometry_from_quat_translation, matrix4_from_isometry,
};
