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
