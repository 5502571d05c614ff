//! The occlusion filter of the official code (`visibility.visibility2`, "visibility_kernel2",
//! from CMRNet / I2D-Loc), exactly as lear-reference.md §4.4 (§12 item 4).
//!
//! A pixel is removed when each of its four quadrant windows holds a neighbour lying almost
//! straight towards the camera from it: the sum of the four maximum cosines must reach the
//! threshold (3.0, i.e. an average cosine ≥ 0.75). Neighbours are read from the unfiltered
//! input, so the result does not depend on the evaluation order; rows run in parallel.
//!
//! The official "break" semantics are kept: scanning a quadrant row, the first neighbour outside
//! the image ends that row. For the left quadrants the scan starts at column y − r, so pixels
//! less than r columns from the **left** border lose those quadrants entirely and are never
//! removed (§11.2 item 13, kept on purpose to match the official ground truth).
//!
//! How it is computed (`kernel`): every pixel is back-projected once into a NaN-padded
//! structure-of-arrays ray image ([`OcclusionScratch`]), then blocks of 8 or 16 neighbouring
//! pixels of a row are decided together with explicit SIMD (pulp, runtime-dispatched). Before
//! that, a depth bound (`bound`) proves most kept pixels kept from their nearest neighbours'
//! depths alone, so their windows are not scanned; it never changes a decision.

use lear_geom::PinholeCamera;
use rayon::prelude::*;

use crate::zbuffer::ZBuffer;

mod bound;
mod kernel;

/// Parameters of the occlusion filter (`occlusion_kernel`, `occlusion_threshold`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OcclusionParams {
    /// Quadrant window radius r, pixels (official: 5).
    pub radius: usize,
    /// Threshold τ on the sum of the four quadrant maxima (official: 3.0).
    pub threshold: f32,
}

impl Default for OcclusionParams {
    /// The official values: r = 5, τ = 3.0.
    fn default() -> Self {
        OcclusionParams {
            radius: 5,
            threshold: 3.0,
        }
    }
}

/// Reusable buffers of [`occlusion_filter_into`]: the back-projected input pixels (§4.4 step 1,
/// camera frame, metres) as three coordinate planes with a NaN border, so that the filter
/// allocates nothing when called again on an image of the same size. Start with
/// `OcclusionScratch::default()`; the contents between calls carry no meaning.
#[derive(Clone, Debug, Default)]
pub struct OcclusionScratch {
    rays: kernel::RayImage,
    nearest: bound::NearestDepths,
}

/// Applies the occlusion filter to a z-buffer (§4.4) and returns the filtered copy: occluded
/// pixels get depth 0 and index [`NO_POINT`](crate::NO_POINT), every other pixel is copied
/// unchanged. `camera` gives the intrinsics (fx, fy, cx, cy) of the uncropped image the buffer
/// was rendered with; the image size is the buffer's. Allocates its buffers; a loop over many
/// images should use [`occlusion_filter_into`].
pub fn occlusion_filter(
    input: &ZBuffer,
    camera: &PinholeCamera,
    params: &OcclusionParams,
) -> ZBuffer {
    let mut output = ZBuffer::empty(0, 0);
    occlusion_filter_into(
        input,
        camera,
        params,
        &mut OcclusionScratch::default(),
        &mut output,
    );
    output
}

/// [`occlusion_filter`] writing into `output` (resized to the input's size, its old contents
/// replaced) and reusing `scratch`: no allocation once both have held an image of this size.
///
/// Decisions (see `kernel` for the arithmetic): the quadrant maximum is taken over the signed
/// squared cosine s = (c·ŵ)·|c·ŵ| / ‖c‖² (one division, no square root per neighbour), which is
/// monotone in the cosine, and the cosine sign(s)·√|s| of each maximum enters the sum. They
/// agree with a direct transcription of the kernel (tested) up to float rounding in exact
/// near-ties, where the CUDA kernel's own rounding already differs; they are bit-identical to
/// the scalar implementation this replaced (tested).
pub fn occlusion_filter_into(
    input: &ZBuffer,
    camera: &PinholeCamera,
    params: &OcclusionParams,
    scratch: &mut OcclusionScratch,
    output: &mut ZBuffer,
) {
    filter_with(
        kernel::Backend::Best,
        true,
        input,
        camera,
        params,
        scratch,
        output,
    );
}

/// [`occlusion_filter_into`] on the given instruction set, with or without the depth bound
/// (where it applies: `bound::keep_ratio`).
fn filter_with(
    backend: kernel::Backend,
    use_bound: bool,
    input: &ZBuffer,
    camera: &PinholeCamera,
    params: &OcclusionParams,
    scratch: &mut OcclusionScratch,
    output: &mut ZBuffer,
) {
    let (width, height) = (input.width(), input.height());
    output.set_size(width, height);
    if width == 0 || height == 0 {
        return;
    }
    scratch.rays.fill(&input.depth, camera, params.radius);
    let ratio = bound::keep_ratio(camera, params).filter(|_| use_bound);
    if let Some(ratio) = ratio {
        let lanes = kernel::MAX_LANES;
        scratch
            .nearest
            .fill(&input.depth, params.radius, lanes, ratio);
    }
    let nearest = ratio.map(|_| &scratch.nearest);
    let rays = &scratch.rays;
    output
        .depth
        .data
        .par_chunks_mut(width)
        .zip(output.index.data.par_chunks_mut(width))
        .enumerate()
        .for_each(|(row, (depth_out, index_out))| {
            kernel::filter_row(
                backend,
                rays,
                nearest,
                params,
                row,
                input.depth.row(row),
                input.index.row(row),
                depth_out,
                index_out,
            );
        });
}

#[cfg(test)]
mod tests;
