//! Point maps, z-buffer depth images, the occlusion filter, GT flow and GT edges of LEAR
//!
//! Module map (each cites the section of lear-reference.md it implements):
//! - [`image`]: row-major depth, index and flow images (§0).
//! - [`pointmap`]: point maps from PCD / PLY / npy, binary PCD writing.
//! - [`projection`]: points to visible integer pixels (§4.2).
//! - [`zbuffer`]: the deterministic z-buffer depth and index images (§4.3).
//! - [`occlusion`]: the CMRNet / I2D-Loc occlusion filter (§4.4).
//! - [`workload`]: the depth benchmark's image and timed cases (`lear bench depth`).
//! - [`render`]: projection → z-buffer → occlusion for one view (§4.2–§4.4), and the
//!   [`DepthRenderer`] that keeps its buffers between views.
//! - [`gt_flow`](mod@gt_flow): the GT flow and the network's depth input (§4.5).
//! - [`crop`]: the train / test crops and the principal-point shift (§4.8).
//! - [`synthetic`]: seeded synthetic point maps for benchmarks.
//! - [`depth_io`]: colour-mapped PNG and float32 npy depth writers.
//! - [`densify`]: IP-Basic `sparse_to_dense` (§4.6).
//! - [`edges`]: the GT edge mask I_ED (§4.6) and the oracle masked depth (§4.7).
//! - `opencv_filters` (crate-private): OpenCV-equivalent float32 morphology, median and
//!   bilateral filters used by `densify` (§4.6).
//!
//! A point map seen through the event camera: its z-buffered, occlusion-filtered depth image
//! and the GT flow of a perturbed initial view:
//!
//! ```
//! use lear_depth::{OcclusionParams, gt_flow, render_view};
//! use lear_geom::PinholeCamera;
//! use nalgebra::{Isometry3, Point3};
//!
//! // fx = fy = 100 px, principal point (32, 24), 64×48; a wall 10 m ahead, a point every 2nd pixel.
//! let camera = PinholeCamera::new(100.0, 100.0, 32.0, 24.0, 64, 48);
//! let points_gt: Vec<Point3<f32>> = (0..48).step_by(2)
//!     .flat_map(|row| (0..64).step_by(2).map(move |col| (row, col)))
//!     .map(|(row, col)| camera.backproject_continuous(col as f64 + 0.5, row as f64 + 0.5, 10.0).cast())
//!     .collect();
//! let occlusion = OcclusionParams::default(); // r = 5, τ = 3.0
//! let view = render_view(&camera, &Isometry3::identity(), &points_gt, Some(&occlusion));
//! assert_eq!(view.depth[(24, 32)], 10.0);
//! // X_init = H_s⁻¹·X_gt shifted 0.3 m in x: pixels move fx·tx/Z = 3 px, the GT flow is -3 px.
//! let init_from_gt = Isometry3::translation(0.3, 0.0, 0.0);
//! let gt = gt_flow(&camera, &points_gt, &init_from_gt, &occlusion);
//! assert_eq!(gt.owners, gt.common_points); // a single wall hides nothing
//! assert_eq!(gt.flow[(24, 35)], [-3.0, 0.0]);
//! ```
#![warn(missing_docs)]
pub mod crop;
pub mod densify;
pub mod depth_io;
pub mod edges;
pub mod gt_flow;
pub mod image;
pub mod occlusion;
mod opencv_filters;
pub mod pointmap;
pub mod projection;
pub mod render;
pub mod synthetic;
pub mod workload;
pub mod zbuffer;

pub use crop::{CropError, CropWindow};
pub use densify::{DensifyError, SPARSE_TO_DENSE_MAX_DEPTH, sparse_to_dense};
pub use edges::{
    EdgeError, GtEdges, Mask, event_activity_mask, gt_edge_mask, gt_edge_mask_from_depth,
    gt_view_depth, oracle_masked_depth,
};
pub use gt_flow::{GtFlow, depth_input, gt_flow};
pub use image::{DepthImage, FlowImage, Image, IndexImage, NO_POINT, ShapeError};
pub use occlusion::{OcclusionParams, OcclusionScratch, occlusion_filter, occlusion_filter_into};
pub use pointmap::{
    PcdAttributes, PcdFields, PointMap, PointMapError, read_npy, read_pcd, read_ply,
    read_point_map, write_pcd_binary,
};
pub use projection::{PixelDepth, project_points, visibility_mask};
pub use render::{DepthRenderer, render_view};
pub use zbuffer::{
    ZBUFFER_INIT_DEPTH, ZBuffer, ZBufferScratch, render_zbuffer, render_zbuffer_into,
};
