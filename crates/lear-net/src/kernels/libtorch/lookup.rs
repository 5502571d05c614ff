//! The correlation lookup (lear-reference.md §2.5) on LibTorch tensors (inference), as the
//! official RAFT code does it: one native `grid_sampler` call per level over the (2r+1)² grid of
//! positions around each source pixel (bilinear, zero padding, align_corners = True).
//!
//! Why it exists: burn-tch 0.22.1 has no native grid sampling (burn composes it from gathers),
//! and the gather formulation of [`CorrPyramid::lookup`](crate::CorrPyramid::lookup) is some
//! fifteen LibTorch calls on [B·H·W, levels, 10, 10] tensors; at EVLoc's 1/8 grid both cost
//! 2–3× PyTorch's lookup, every iteration. Autodiff tensors (training) keep the gather
//! formulation and its backward.
#![allow(deprecated)] // burn-tch is deprecated in burn 0.22 but is our LibTorch (GPU) path

use burn::tensor::Tensor;

use crate::kernels::libtorch::tensor::{from_tch, tch_of};

/// The lookup of `coords` [B, 2, H, W] (x, y in 1/8 pixels) in the per-level correlation
/// matrices `levels[l]` [B·H·W, H_l·W_l] of sizes `sizes`, radius `radius`:
/// [B, levels·(2r+1)², H, W] in RAFT's channel order (x offset outer). `Err(coords)` when the
/// tensors are not plain LibTorch tensors.
pub(crate) fn lookup(
    levels: &[Tensor<2>],
    sizes: &[[usize; 2]],
    grid: [usize; 3],
    coords: Tensor<4>,
    radius: usize,
) -> Result<Tensor<4>, Tensor<4>> {
    let Some(xy) = tch_of(&coords) else {
        return Err(coords);
    };
    let Some(tch_levels) = levels.iter().map(tch_of).collect::<Option<Vec<_>>>() else {
        return Err(coords);
    };
    let [b, h, w] = grid;
    let (n, win) = ((b * h * w) as i64, (2 * radius + 1) as i64);
    let centres = xy.permute([0, 2, 3, 1]).reshape([n, 1, 1, 2]);
    // delta[i, j] = (d[i], d[j]) as (x, y): the outer index i is the x offset (RAFT's order).
    let d = tch::Tensor::arange_start(
        -(radius as i64),
        radius as i64 + 1,
        (xy.kind(), xy.device()),
    );
    let dx = d.view([win, 1, 1]).expand([win, win, 1], false);
    let dy = d.view([1, win, 1]).expand([win, win, 1], false);
    let delta = tch::Tensor::cat(&[dx, dy], 2).view([1, win, win, 2]);
    let mut sampled = Vec::with_capacity(levels.len());
    for (l, (level, &[hl, wl])) in tch_levels.iter().zip(sizes).enumerate() {
        // align_corners = True normalisation of RAFT's bilinear_sampler (sampling.rs).
        let (sx, sy) = (2.0 / (wl.max(2) - 1) as f64, 2.0 / (hl.max(2) - 1) as f64);
        let scale = tch::Tensor::from_slice(&[sx as f32, sy as f32])
            .to_device(xy.device())
            .view([1, 1, 1, 2]);
        let positions = centres.shallow_clone() / (1u32 << l) as f64 + &delta;
        let grid = positions * scale - 1.0;
        let image = level.view([n, 1, hl as i64, wl as i64]);
        sampled.push(tch::Tensor::grid_sampler(&image, &grid, 0, 0, true).view([n, win * win]));
    }
    let channels = levels.len() as i64 * win * win;
    let out = tch::Tensor::cat(&sampled, 1)
        .view([b as i64, h as i64, w as i64, channels])
        .permute([0, 3, 1, 2])
        .contiguous();
    Ok(from_tch(out))
}
