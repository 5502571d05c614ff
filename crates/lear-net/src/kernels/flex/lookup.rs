//! The correlation lookup (lear-reference.md §2.5) as one loop for plain f32 Flex tensors
//! (inference): per source pixel and level, the (2r+2)² integer window is read straight from the
//! pyramid row and blended with the two fractional weights, with the f32 operations of
//! [`CorrPyramid::lookup`](crate::CorrPyramid::lookup) in the same order, so both give the same
//! bits (tested).
//!
//! Why it exists: the tensor formulation builds about fifteen [B·H·W, levels, 10, 10]
//! intermediates (indices, masks, gathered patch, row blend, column blend) and permutes the
//! result to NCHW; at EVLoc's 1/8 grid that was ~4 % of a forward on Flex. Autodiff tensors
//! (training) and other backends keep the tensor formulation and its backward.

use burn::tensor::Tensor;
use rayon::prelude::*;

use crate::kernels::flex::tensor::{contiguous_f32, fill_planes, from_vec, plain};

/// The pyramid's layout, as [`CorrPyramid`](crate::CorrPyramid) stores it.
pub(crate) struct PyramidLayout<'a> {
    /// Target size (H_l, W_l) per level.
    pub sizes: &'a [[usize; 2]],
    /// Column of level l's first target in a pyramid row.
    pub starts: &'a [usize],
    /// Batch, and the source grid (H, W).
    pub batch: usize,
    pub height: usize,
    pub width: usize,
}

/// The lookup of `coords` [B, 2, H, W] in the pyramid matrix `flat` [B·H·W, Σ H_l·W_l] with
/// window radius `radius`, as [B, levels·(2r+1)², H, W]; `Err(coords)` (untouched) when either
/// tensor is not a plain f32 Flex tensor.
pub(crate) fn lookup(
    layout: &PyramidLayout<'_>,
    flat: &Tensor<2>,
    coords: Tensor<4>,
    radius: usize,
) -> Result<Tensor<4>, Tensor<4>> {
    let (Some(flat), Some(coords_prim)) = (plain(flat), plain(&coords)) else {
        return Err(coords);
    };
    let flat = contiguous_f32(&flat);
    let xy = contiguous_f32(&coords_prim);
    let PyramidLayout {
        sizes,
        starts,
        batch,
        height,
        width,
    } = *layout;
    let pixels = height * width;
    let row_len = flat.len() / (batch * pixels).max(1);
    let (k, win) = (2 * radius + 2, 2 * radius + 1);
    let channels = sizes.len() * win * win;

    // Pixel-major windows [B·H·W, channels], then transposed to NCHW.
    let mut windows = vec![0f32; batch * pixels * channels];
    windows
        .par_chunks_mut(channels * 64)
        .enumerate()
        .for_each(|(chunk, out)| {
            let mut patch = vec![0f32; k * k];
            let mut rows = vec![0f32; win * k];
            for (i, out) in out.chunks_mut(channels).enumerate() {
                let n = chunk * 64 + i;
                let (b, pixel) = (n / pixels, n % pixels);
                let (cx, cy) = (
                    xy[(2 * b) * pixels + pixel],
                    xy[(2 * b + 1) * pixels + pixel],
                );
                let row = &flat[n * row_len..(n + 1) * row_len];
                for (l, (&[hl, wl], &start)) in sizes.iter().zip(starts).enumerate() {
                    let scale = 1.0 / (1u32 << l) as f32;
                    let (x, y) = (cx * scale, cy * scale);
                    let (bx, by) = (x.floor(), y.floor());
                    let (fx, fy) = (x - bx, y - by);
                    let (x0, y0) = (bx as i64 - radius as i64, by as i64 - radius as i64);
                    for (dy, patch_row) in patch.chunks_mut(k).enumerate() {
                        let iy = y0 + dy as i64;
                        let inside_y = iy >= 0 && iy < hl as i64;
                        for (dx, v) in patch_row.iter_mut().enumerate() {
                            let ix = x0 + dx as i64;
                            *v = if inside_y && ix >= 0 && ix < wl as i64 {
                                row[start + iy as usize * wl + ix as usize]
                            } else {
                                0.0
                            };
                        }
                    }
                    // Rows (y) then columns (x), as the tensor formulation blends.
                    for y in 0..win {
                        for x in 0..k {
                            let (top, bottom) = (patch[y * k + x], patch[(y + 1) * k + x]);
                            rows[y * k + x] = top + (bottom - top) * fy;
                        }
                    }
                    let level_out = &mut out[l * win * win..(l + 1) * win * win];
                    for y in 0..win {
                        for x in 0..win {
                            let (left, right) = (rows[y * k + x], rows[y * k + x + 1]);
                            // Channel (2r+1)·(x offset) + (y offset): RAFT's order.
                            level_out[x * win + y] = left + (right - left) * fx;
                        }
                    }
                }
            }
        });
    let out = fill_planes(batch * channels * pixels, pixels, |p, plane| {
        let (b, c) = (p / channels, p % channels);
        let src = &windows[b * pixels * channels..(b + 1) * pixels * channels];
        for (pixel, d) in plane.iter_mut().enumerate() {
            d.write(src[pixel * channels + c]);
        }
    });
    Ok(from_vec(out, [batch, channels, height, width]))
}
