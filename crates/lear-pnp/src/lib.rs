//! Robust absolute pose for LEAR: P3P + LO-MSAC RANSAC + Levenberg–Marquardt, a pure-Rust port of
//! what PoseLib 2.0.5 does for LEAR's call, and LEAR's flow-to-pose (pnp.md; lear-reference.md §8).
//!
//! Module map (one idea per module):
//! - [`camera`]: SIMPLE_PINHOLE / PINHOLE cameras (pnp.md §2.1).
//! - [`sampler`]: PoseLib's splitmix64 sampler (pnp.md §2.3).
//! - [`p3p`]: the minimal solver (pnp.md §2.4).
//! - [`score`]: MSAC scoring, the hot loop (pnp.md §2.5).
//! - [`loss`]: robust losses and IRLS weights (pnp.md §2.6, §2.8).
//! - [`lm`]: 6-DoF Levenberg–Marquardt (pnp.md §2.9).
//! - [`ransac`]: the LO-MSAC driver and `estimate_absolute_pose` (pnp.md §2.2, §2.7, §2.8).
//! - [`flow_pose`]: LEAR's Flow2Pose: warp, z-test, deprojection, PnP, both outputs (§8).
//! - [`anchor`]: the anchor harness's `.pnp` problems, manifest and metrics.
//!
//! LiDAR points seen by the event camera at a known pose, one match corrupted, and the pose
//! recovered with LEAR's PnP call:
//!
//! ```
//! use lear_pnp::{Camera, PnpOptions, estimate_absolute_pose};
//! use nalgebra::{Isometry3, Point2, Point3, Vector2, Vector3};
//! # fn main() -> Result<(), lear_pnp::PnpError> {
//! let camera = Camera::SimplePinhole { f: 500.0, cx: 320.0, cy: 180.0 };
//! let cam_from_world = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.02, -0.05, 0.03));
//! // 30 points 4–8 m ahead and their pixels; the first match is 40 px off.
//! let points3d: Vec<Point3<f64>> = (0..30)
//!     .map(|i| Point3::new((i % 6) as f64 - 2.5, (i / 6) as f64 * 0.5 - 1.0, 4.0 + (i % 5) as f64))
//!     .collect();
//! let mut pixels: Vec<Point2<f64>> = points3d
//!     .iter()
//!     .map(|p| cam_from_world * p)
//!     .map(|c| camera.project_normalised(&Vector2::new(c.x / c.z, c.y / c.z)))
//!     .collect();
//! pixels[0].x += 40.0;
//! // RANSAC (12 px) then Huber-weighted Levenberg–Marquardt on the inliers.
//! let pose = estimate_absolute_pose(&pixels, &points3d, &camera, &PnpOptions::lear_exact())?;
//! assert!(!pose.inliers[0] && pose.stats.num_inliers == 29);
//! let error = pose.cam_from_world.inverse() * cam_from_world;
//! assert!(error.translation.vector.norm() < 1e-6 && error.rotation.angle() < 1e-6);
//! # Ok(()) }
//! ```
#![warn(missing_docs)]
// `!(x > 0.0)` is deliberate throughout: it is true for NaN, so bad values are rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod anchor;
pub mod camera;
pub mod flow_pose;
pub mod lm;
pub mod loss;
pub mod p3p;
pub mod pose;
pub mod ransac;
pub mod sampler;
pub mod score;

pub use camera::Camera;
pub use flow_pose::{FlowMatchMode, FlowPose, FlowPoseError, FlowPoseInput, FlowPoseOutcome, Pixel, flow_to_pose};
pub use lm::{LmOptions, LmReport};
pub use loss::RobustLoss;
pub use pose::CameraPose;
pub use ransac::{AbsolutePose, PnpError, PnpOptions, RansacOptions, RansacStats, RefineOptions, estimate_absolute_pose};
