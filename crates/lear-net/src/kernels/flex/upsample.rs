//! Convex ×8 upsampling (lear-reference.md §2.6) as two loops for plain f32 Flex tensors
//! (inference): the 9-way softmax of the mask once per (sub-pixel, 1/8 pixel), then each band of
//! eight full-resolution rows written straight from the 1/8 flow.
//!
//! Why it exists: the tensor formulation materialises the [N, 1, 9, 8, 8, H, W] weights, the
//! stacked 3×3 neighbourhood, their product and a permuted copy to full resolution; LEAR's test
//! mode upsamples every iteration, and that was ~4.5 % of its Flex forward. Autodiff tensors
//! (training) and other backends keep the tensor formulation in `upsample`.

use burn::tensor::Tensor;
use rayon::prelude::*;

use crate::kernels::flex::tensor::{contiguous_f32, fill_planes, from_vec, plain};

/// `convex_upsample(flow, mask)` on plain f32 Flex tensors, `None` for any other tensors or
/// shapes (the caller runs the tensor formulation, which reports shape errors).
pub(crate) fn convex_upsample(flow: &Tensor<4>, mask: &Tensor<4>) -> Option<Tensor<4>> {
    let [n, channels, h, w] = flow.dims();
    if channels != 2 || mask.dims() != [n, 576, h, w] || h == 0 || w == 0 {
        return None;
    }
    let (flow_prim, mask_prim) = (plain(flow)?, plain(mask)?);
    let (flow, mask) = (contiguous_f32(&flow_prim), contiguous_f32(&mask_prim));
    let hw = h * w;

    // weights[((b·64 + s)·hw + pixel)·9 + k] = softmax over the 9 neighbours k of
    // mask[b, k·64 + s, pixel], s = 8a + c the sub-pixel; max-subtracted, as burn's softmax.
    let mut weights = vec![0f32; n * 64 * hw * 9];
    weights
        .par_chunks_mut(hw * 9)
        .enumerate()
        .for_each(|(bs, out)| {
            let (b, s) = (bs / 64, bs % 64);
            for (pixel, wk) in out.chunks_exact_mut(9).enumerate() {
                let logit = |k: usize| mask[(b * 576 + k * 64 + s) * hw + pixel];
                let max = (0..9).map(logit).fold(f32::NEG_INFINITY, f32::max);
                let mut sum = 0.0;
                for (k, v) in wk.iter_mut().enumerate() {
                    *v = (logit(k) - max).exp();
                    sum += *v;
                }
                wk.iter_mut().for_each(|v| *v /= sum);
            }
        });

    // One plane per (b, channel, 1/8 row r): the eight output rows 8r..8r+8, 8w wide.
    let band = 8 * 8 * w;
    let out = fill_planes(n * 2 * h * band, band, |p, dst| {
        let (bc, r) = (p / h, p % h);
        let b = bc / 2;
        let plane = &flow[bc * hw..(bc + 1) * hw];
        // 8·flow of neighbour k = 3·ky + kx of 1/8 pixel (r, col), zero outside.
        let neighbour = |col: usize, k: usize| {
            let (y, x) = ((r + k / 3) as isize - 1, (col + k % 3) as isize - 1);
            if y < 0 || y >= h as isize || x < 0 || x >= w as isize {
                0.0
            } else {
                plane[y as usize * w + x as usize] * 8.0
            }
        };
        for col in 0..w {
            let nb: [f32; 9] = std::array::from_fn(|k| neighbour(col, k));
            for a in 0..8 {
                for c in 0..8 {
                    let s = 8 * a + c;
                    let wk = &weights[((b * 64 + s) * hw + r * w + col) * 9..][..9];
                    let v = wk.iter().zip(&nb).fold(0.0, |acc, (w, f)| acc + w * f);
                    dst[a * 8 * w + 8 * col + c].write(v);
                }
            }
        }
    });
    Some(from_vec(out, [n, 2, 8 * h, 8 * w]))
}
