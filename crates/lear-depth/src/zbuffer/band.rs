//! The z-buffer scatter split by image rows (lear-reference.md §4.3).
//!
//! Thread t owns the rows of band t and streams **all** points, keeping those that land in its
//! band. Its key image (a band of `u64` (depth bits, index) keys) is then about 1/T of the
//! image, small enough to stay in the core's L2 cache while the point list streams past, where
//! a private full-size image per chunk of points (the previous scheme) did not fit and needed a
//! merge. Each band is decoded by its thread straight into its rows of the output, so nothing
//! is merged and nothing is cleared twice. The keys are those of the single-buffer z-buffer, so
//! the result is the same whatever the number of bands.

use pulp::{Simd, WithSimd};
use rayon::prelude::*;

use super::{EMPTY_KEY, ZBUFFER_INIT_DEPTH, ZBuffer, key};
use crate::image::NO_POINT;
use crate::projection::PixelDepth;

/// Below this many points per band the z-buffer runs as one band on one thread: every band
/// reads every point, so a band must have enough points to be worth a thread.
pub(super) const MIN_POINTS_PER_BAND: usize = 64 * 1024;

/// Renders `points` into `out` (resized to `width × height`) in row bands, one per rayon
/// thread (one band for few points), with `keys` holding one reusable key image per band.
pub(crate) fn render_bands(
    width: usize,
    height: usize,
    points: &[PixelDepth],
    keys: &mut Vec<Vec<u64>>,
    out: &mut ZBuffer,
) {
    out.set_size(width, height);
    if width == 0 || height == 0 {
        return;
    }
    let threads = if points.len() < 2 * MIN_POINTS_PER_BAND {
        1
    } else {
        rayon::current_num_threads().max(1)
    };
    // Slots within a band are u32 (half the width of usize in the vectorised map): a band
    // holds at most 2^32 pixels, one row at least (a row wider than that cannot be allocated).
    let max_band_rows = (u32::MAX as usize / width).max(1);
    let band_rows = height.div_ceil(threads.min(height)).min(max_band_rows);
    let bands = height.div_ceil(band_rows);
    keys.resize_with(bands, Vec::new);
    let band_pixels = band_rows * width;
    out.depth
        .data
        .par_chunks_mut(band_pixels)
        .zip(out.index.data.par_chunks_mut(band_pixels))
        .zip(keys[..bands].par_iter_mut())
        .enumerate()
        .for_each(|(band, ((depth, index), keys))| {
            keys.clear();
            keys.resize(depth.len(), EMPTY_KEY);
            let first_row = band * band_rows;
            // (No u32 row reaches a band that starts beyond u32::MAX.)
            if first_row <= u32::MAX as usize {
                pulp::Arch::new().dispatch(BandScatter {
                    keys,
                    width,
                    first_row,
                    points,
                });
            }
            decode(keys, depth, index);
        });
}

/// Points per block of [`BandScatter`]: the block's slots and keys stay in L1.
const BLOCK: usize = 512;

/// Enters every point of rows `first_row ..` (as many rows as `keys` holds) into the band's
/// key image; the pixel keeps the smallest (depth, index). Kept: inside the image and a depth
/// in (0, 1000) m ([`ZBUFFER_INIT_DEPTH`]; NaN fails both comparisons).
///
/// Every band reads every point, so the per-point test is the cost: it runs in blocks, first
/// a branch-free map of each point to its slot and key (which the compiler vectorises, with
/// the widest instruction set pulp finds at run time), then the read-modify-writes.
struct BandScatter<'a> {
    keys: &'a mut [u64],
    width: usize,
    first_row: usize,
    points: &'a [PixelDepth],
}

impl WithSimd for BandScatter<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) {
        let BandScatter {
            keys,
            width,
            first_row,
            points,
        } = self;
        let rows = keys.len() / width;
        // Points of other bands still do a read-modify-write, of a neutral key (the empty key
        // never wins a minimum), into one of the first few slots: no branch, which would be
        // mispredicted on random points; the slot varies with the column so that these writes
        // do not form one chain of store-to-load dependencies through a single slot.
        let spare_slots: u32 = if keys.len() >= 16 { 15 } else { 0 };
        let (rows32, width32) = (rows as u32, width as u32);
        let mut slots = [0u32; BLOCK];
        let mut new = [0u64; BLOCK];
        for block in points.chunks(BLOCK) {
            for ((p, slot), new) in block.iter().zip(&mut slots).zip(&mut new) {
                // Rows are u32 and `first_row` < 2^32 (u32 slots, see `render_bands`); the
                // column is compared in 64 bits, exact for any width.
                let band_row = p.row.wrapping_sub(first_row as u32);
                // `&`, not `&&`: one mask, no branches.
                let kept = (band_row < rows32)
                    & ((p.col as u64) < width as u64)
                    & (p.depth > 0.0)
                    & (p.depth < ZBUFFER_INIT_DEPTH);
                *slot = if kept {
                    band_row.wrapping_mul(width32).wrapping_add(p.col)
                } else {
                    p.col & spare_slots
                };
                *new = if kept {
                    key(p.depth, p.index)
                } else {
                    EMPTY_KEY
                };
            }
            for (&slot, &new) in slots.iter().zip(&new).take(block.len()) {
                let k = &mut keys[slot as usize];
                *k = (*k).min(new);
            }
        }
    }
}

/// Decodes a band of keys into its depth (0 = empty) and index ([`NO_POINT`] = empty) rows.
fn decode(keys: &[u64], depth: &mut [f32], index: &mut [i32]) {
    for ((&k, d), i) in keys.iter().zip(depth.iter_mut()).zip(index.iter_mut()) {
        (*d, *i) = if k == EMPTY_KEY {
            (0.0, NO_POINT)
        } else {
            (
                f32::from_bits((k >> 32) as u32),
                ((k & 0xffff_ffff) as i64 + i32::MIN as i64) as i32,
            )
        };
    }
}
