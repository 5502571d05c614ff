//! Point maps, z-buffer depth images, the occlusion filter, GT flow and GT edges of LEAR
//!
//! Module map (each cites the section of lear-reference.md it implements):
//! - [`image`]: row-major depth, index and flow images (§0).
//! - [`pointmap`]: point maps from PCD / PLY / npy, binary PCD writing.
//! - [`projection`]: points to visible integer pixels (§4.2).
//! - [`zbuffer`]: the deterministic z-buffer depth and index images (§4.3).
//! - [`occlusion`]: the CMRNet / I2D-Loc occlusion filter (§4.4).
#![warn(missing_docs)]
pub mod image;
pub mod occlusion;
pub mod pointmap;
pub mod projection;
pub mod zbuffer;

pub use image::{DepthImage, FlowImage, Image, IndexImage, NO_POINT, ShapeError};
pub use occlusion::{OcclusionParams, occlusion_filter};
pub use pointmap::{
    PcdAttributes, PcdFields, PointMap, PointMapError, read_npy, read_pcd, read_ply, read_point_map, write_pcd_binary,
};
pub use projection::{PixelDepth, project_points, visibility_mask};
pub use zbuffer::{ZBUFFER_INIT_DEPTH, ZBuffer, render_zbuffer};
