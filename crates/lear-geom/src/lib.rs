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
