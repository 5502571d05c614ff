//! The z-buffer depth image with its point-index image (`visibility.depth_image`,
//! lear-reference.md §4.3, §12 item 3).
//!
//! Official behaviour: depth initialised to 1000, atomic float minimum per pixel, then pixels
//! still at 1000 set to 0. The official kernel writes the point index **unconditionally**, so the
//! last writer wins, which is a race and not necessarily the nearest point (§11.2 item 4). Here
//! the index is deterministic: the nearest point wins, and among equal depths the lower index.

use rayon::prelude::*;

use crate::image::{DepthImage, IndexImage, NO_POINT};
use crate::projection::PixelDepth;

/// The official initial depth, metres: points at this depth or beyond never enter the image.
pub const ZBUFFER_INIT_DEPTH: f32 = 1000.0;

/// A depth image (metres, 0 = empty) and the index image of the point that owns each pixel
/// ([`NO_POINT`] = none). Both have the same size.
#[derive(Clone, Debug, PartialEq)]
pub struct ZBuffer {
    /// Per-pixel depth, metres; 0 where no point landed.
    pub depth: DepthImage,
    /// Per-pixel owner index; [`NO_POINT`] where no point landed.
    pub index: IndexImage,
}

impl ZBuffer {
    /// An empty `width × height` buffer (depth 0, no owners).
    pub fn empty(width: usize, height: usize) -> Self {
        ZBuffer {
            depth: DepthImage::new(width, height, 0.0),
            index: IndexImage::new(width, height, NO_POINT),
        }
    }

    /// Image width.
    pub fn width(&self) -> usize {
        self.depth.width
    }

    /// Image height.
    pub fn height(&self) -> usize {
        self.depth.height
    }

    /// Gives both images the size `width × height`, keeping their buffers (contents
    /// unspecified until overwritten).
    pub(crate) fn set_size(&mut self, width: usize, height: usize) {
        (self.depth.width, self.depth.height) = (width, height);
        (self.index.width, self.index.height) = (width, height);
        self.depth.data.resize(width * height, 0.0);
        self.index.data.resize(width * height, NO_POINT);
    }
}

/// Sort key: depth bits (monotone for positive floats) high, signed index (offset to unsigned)
/// low, so `min` picks the nearest point and then the lower index.
#[inline(always)]
fn key(depth: f32, index: i32) -> u64 {
    ((depth.to_bits() as u64) << 32) | (index as i64 - i32::MIN as i64) as u64
}

const EMPTY_KEY: u64 = u64::MAX;

/// Below this many points per thread the z-buffer runs on one thread (one key image).
const MIN_POINTS_PER_THREAD: usize = 64 * 1024;

/// Reusable buffers of [`render_zbuffer_into`]: one private key image (depth bits and index
/// packed in a `u64`) per rayon thread. Start with `ZBufferScratch::default()`; the contents
/// between calls carry no meaning.
#[derive(Clone, Debug, Default)]
pub struct ZBufferScratch {
    keys: Vec<Vec<u64>>,
}

impl ZBufferScratch {
    /// Splits `len` points into one chunk per rayon thread (at least
    /// [`MIN_POINTS_PER_THREAD`] each) and readies one empty key image of `pixels` pixels per
    /// chunk. Returns the chunk length and the key images.
    pub(crate) fn ready(&mut self, len: usize, pixels: usize) -> (usize, &mut [Vec<u64>]) {
        let threads = rayon::current_num_threads().max(1);
        let chunk = len.div_ceil(threads).max(MIN_POINTS_PER_THREAD);
        let chunks = len.div_ceil(chunk).max(1);
        self.keys.resize_with(chunks, Vec::new);
        self.keys[..chunks].par_iter_mut().for_each(|keys| {
            keys.clear();
            keys.resize(pixels, EMPTY_KEY);
        });
        (chunk, &mut self.keys[..chunks])
    }
}

/// Enters one point into a key image of `width × height` (§4.3): kept when the pixel is inside
/// and the depth is a number in (0, 1000) m ([`ZBUFFER_INIT_DEPTH`]); the pixel keeps the
/// smallest (depth, index).
#[inline(always)]
pub(crate) fn scatter(
    keys: &mut [u64],
    width: usize,
    height: usize,
    row: usize,
    col: usize,
    depth: f32,
    index: i32,
) {
    let bad_depth = depth.is_nan() || depth <= 0.0 || depth >= ZBUFFER_INIT_DEPTH;
    if row >= height || col >= width || bad_depth {
        return;
    }
    let slot = &mut keys[row * width + col];
    *slot = (*slot).min(key(depth, index));
}

/// Merges the per-thread key images by minimum (order-independent, so deterministic whatever
/// the split) and decodes them into `out`'s depth and index images.
pub(crate) fn resolve(keys: &[Vec<u64>], width: usize, height: usize, out: &mut ZBuffer) {
    out.set_size(width, height);
    const PIXELS_PER_TASK: usize = 16 * 1024;
    out.depth
        .data
        .par_chunks_mut(PIXELS_PER_TASK)
        .zip(out.index.data.par_chunks_mut(PIXELS_PER_TASK))
        .enumerate()
        .for_each(|(task, (depth, index))| {
            let base = task * PIXELS_PER_TASK;
            for (i, (d, idx)) in depth.iter_mut().zip(index.iter_mut()).enumerate() {
                let k = keys.iter().fold(EMPTY_KEY, |k, buf| k.min(buf[base + i]));
                (*d, *idx) = if k == EMPTY_KEY {
                    (0.0, NO_POINT)
                } else {
                    (
                        f32::from_bits((k >> 32) as u32),
                        ((k & 0xffff_ffff) as i64 + i32::MIN as i64) as i32,
                    )
                };
            }
        });
}

/// Renders the z-buffer of `points` into a `width × height` image (§4.3). Deterministic and
/// independent of the point order: each pixel gets the smallest depth, and the index of the
/// point with that depth (ties: lower index). Points outside the image, with depth ≤ 0 or NaN,
/// or at ≥ 1000 m ([`ZBUFFER_INIT_DEPTH`]) are ignored. Runs on all rayon threads (one private
/// buffer per chunk of points, merged by minimum). Allocates its buffers; a loop over many
/// images should use [`render_zbuffer_into`].
pub fn render_zbuffer(width: usize, height: usize, points: &[PixelDepth]) -> ZBuffer {
    let mut out = ZBuffer::empty(0, 0);
    render_zbuffer_into(
        width,
        height,
        points,
        &mut ZBufferScratch::default(),
        &mut out,
    );
    out
}

/// [`render_zbuffer`] writing into `out` (resized, old contents replaced) and reusing
/// `scratch`: no allocation once both have held an image of this size.
pub fn render_zbuffer_into(
    width: usize,
    height: usize,
    points: &[PixelDepth],
    scratch: &mut ZBufferScratch,
    out: &mut ZBuffer,
) {
    let (chunk, keys) = scratch.ready(points.len(), width * height);
    points
        .par_chunks(chunk)
        .zip(keys.par_iter_mut())
        .for_each(|(pts, keys)| {
            for (i, p) in pts.iter().enumerate() {
                // The key image is larger than the L2 cache and the pixels are random: ask for the
                // slot of a point a little ahead, so its cache miss overlaps this point's work.
                if let Some(ahead) = pts.get(i + PREFETCH_DISTANCE) {
                    prefetch(keys, ahead.row as usize * width + ahead.col as usize);
                }
                scatter(
                    keys,
                    width,
                    height,
                    p.row as usize,
                    p.col as usize,
                    p.depth,
                    p.index,
                );
            }
        });
    resolve(keys, width, height, out);
}

/// How many points ahead [`prefetch`] is asked for (measured: 16–32 work alike here).
pub(crate) const PREFETCH_DISTANCE: usize = 24;

/// A cache prefetch hint for `keys[slot]`; nothing for a slot outside `keys` (such a point is
/// skipped by [`scatter`]) or on targets without one.
#[inline(always)]
pub(crate) fn prefetch(keys: &[u64], slot: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(k) = keys.get(slot) {
        // SAFETY: a prefetch has no effect on memory or program state; the pointer is valid.
        unsafe {
            std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                (k as *const u64).cast(),
            )
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (keys, slot);
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn pd(row: u32, col: u32, depth: f32, index: i32) -> PixelDepth {
        PixelDepth {
            row,
            col,
            depth,
            index,
        }
    }

    #[test]
    fn nearest_wins_and_ties_go_to_the_lower_index() {
        let points = [
            pd(1, 2, 5.0, 0),
            pd(1, 2, 3.0, 1), // nearer: wins
            pd(1, 2, 4.0, 2),
            pd(0, 0, 7.0, 9), // tie at 7 m: index 4 wins over 9 whatever the order
            pd(0, 0, 7.0, 4),
            pd(0, 0, 7.0, 6),
            pd(2, 3, 2.0, 1), // same dummy index for several points (depth input, §4.5 step 6)
            pd(2, 3, 1.5, 1),
        ];
        let zb = render_zbuffer(4, 3, &points);
        assert_eq!((zb.depth[(1, 2)], zb.index[(1, 2)]), (3.0, 1));
        assert_eq!((zb.depth[(0, 0)], zb.index[(0, 0)]), (7.0, 4));
        assert_eq!((zb.depth[(2, 3)], zb.index[(2, 3)]), (1.5, 1));
        assert_eq!((zb.depth[(0, 1)], zb.index[(0, 1)]), (0.0, NO_POINT));
        let mut reversed = points;
        reversed.reverse();
        assert_eq!(render_zbuffer(4, 3, &reversed), zb);
    }

    /// The official init of 1000: points at or beyond 1000 m leave the pixel empty (0), like
    /// pixels that no point reaches; invalid depths are ignored.
    #[test]
    fn far_and_invalid_points_leave_pixels_empty() {
        let points = [
            pd(0, 0, 1000.0, 0),
            pd(0, 1, 1500.0, 1),
            pd(0, 2, f32::NAN, 2),
            pd(0, 3, -1.0, 3),
            pd(5, 0, 1.0, 4),
        ];
        let zb = render_zbuffer(4, 1, &points);
        assert_eq!(zb, ZBuffer::empty(4, 1));
        assert_eq!(render_zbuffer(0, 0, &points), ZBuffer::empty(0, 0));
        assert_eq!(render_zbuffer(3, 2, &[]), ZBuffer::empty(3, 2));
    }

    /// The chunked parallel path (many points, any number of threads and so of chunks) equals
    /// a sequential minimum, with the scratch reused across thread counts and sizes.
    #[test]
    fn parallel_chunks_match_a_sequential_minimum() {
        let n = 300_000u32;
        // A fixed pseudo-random pattern: many points per pixel, repeated depths for ties,
        // and some points outside the image or with invalid depths.
        let points: Vec<PixelDepth> = (0..n)
            .map(|i| {
                let h = i.wrapping_mul(2_654_435_761);
                let depth = match h % 97 {
                    0 => f32::NAN,
                    1 => -2.0,
                    2 => 1000.0,
                    _ => 1.0 + ((h >> 16) % 50) as f32 * 0.25,
                };
                pd(h % 39, (h >> 8) % 55, depth, (i % 1000) as i32)
            })
            .collect();
        let (w, h) = (53, 37);
        let mut sequential = ZBuffer::empty(w, h);
        for p in &points {
            let (row, col) = (p.row as usize, p.col as usize);
            if row >= h || col >= w || !(p.depth > 0.0 && p.depth < ZBUFFER_INIT_DEPTH) {
                continue;
            }
            let k = row * w + col;
            let (d, i) = (&mut sequential.depth.data[k], &mut sequential.index.data[k]);
            if *i == NO_POINT || p.depth < *d || (p.depth == *d && p.index < *i) {
                (*d, *i) = (p.depth, p.index);
            }
        }
        assert!(sequential.index.data.iter().all(|&i| i != NO_POINT));
        let mut scratch = ZBufferScratch::default();
        let mut out = ZBuffer::empty(0, 0);
        for threads in [1, 2, 3, 5] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool");
            pool.install(|| {
                assert_eq!(
                    render_zbuffer(w, h, &points),
                    sequential,
                    "{threads} threads"
                );
                render_zbuffer_into(w, h, &points, &mut scratch, &mut out);
                assert_eq!(out, sequential, "{threads} threads, reused scratch");
                render_zbuffer_into(7, 3, &points, &mut scratch, &mut out);
            });
        }
    }

    proptest! {
        /// The result is the per-pixel minimum (depth, index) of a sequential reference.
        #[test]
        fn matches_a_sequential_minimum(
            pts in proptest::collection::vec((0u32..5, 0u32..4, 1u32..6, 0i32..20), 0..200)
        ) {
            let points: Vec<PixelDepth> = pts.iter().map(|&(r, c, d, i)| pd(r, c, d as f32 * 0.5, i)).collect();
            let zb = render_zbuffer(4, 5, &points);
            let mut best = vec![None::<(f32, i32)>; 20];
            for p in &points {
                let slot = &mut best[p.row as usize * 4 + p.col as usize];
                let cand = (p.depth, p.index);
                if slot.is_none_or(|b| cand.0 < b.0 || (cand.0 == b.0 && cand.1 < b.1)) {
                    *slot = Some(cand);
                }
            }
            for (k, b) in best.iter().enumerate() {
                let (d, i) = b.unwrap_or((0.0, NO_POINT));
                prop_assert_eq!((zb.depth.data[k], zb.index.data[k]), (d, i));
            }
        }
    }
}
