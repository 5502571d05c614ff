//! Point maps, z-buffer depth images, the occlusion filter, GT flow and GT edges of LEAR
#![warn(missing_docs)]
