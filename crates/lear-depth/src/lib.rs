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
