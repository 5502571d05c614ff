//! Pixel grids and bilinear sampling in pixel coordinates (RAFT `coords_grid`,
//! `bilinear_sampler`; lear-reference.md §2.5, §2.7).

use burn::tensor::ops::{GridSampleOptions, GridSamplePaddingMode, InterpolateMode};
use burn::tensor::{Device, Int, Tensor};

/// The pixel grid [batch, 2, h, w]: channel 0 is x (column), channel 1 is y (row), both in
/// pixels of this grid (RAFT `coords_grid`; §2.2 step 1).
pub fn coords_grid(batch: usize, h: usize, w: usize, device: &Device) -> Tensor<4> {
    let xs = Tensor::<1, Int>::arange(0..w as i64, device)
        .float()
        .reshape([1, 1, 1, w])
        .expand([batch, 1, h, w]);
    let ys = Tensor::<1, Int>::arange(0..h as i64, device)
        .float()
        .reshape([1, 1, h, 1])
        .expand([batch, 1, h, w]);
    Tensor::cat(vec![xs, ys], 1)
}

/// Samples `img` [N, C, H, W] at pixel positions `xy` [N, Ho, Wo, 2] (x, y), bilinearly with
/// align_corners = True and zero padding: RAFT's `bilinear_sampler` (normalises by W − 1, H − 1;
/// `max(·, 1)` guards a 1-pixel side, where the official code divides by zero). → [N, C, Ho, Wo].
pub fn bilinear_sampler(img: Tensor<4>, xy: Tensor<4>) -> Tensor<4> {
    let [_, _, h, w] = img.dims();
    let device = xy.device();
    let sx = 2.0 / (w.max(2) - 1) as f32;
    let sy = 2.0 / (h.max(2) - 1) as f32;
    let scale = Tensor::<1>::from_floats([sx, sy], &device).reshape([1, 1, 1, 2]);
    let grid = xy * scale - 1.0;
    let options = GridSampleOptions::new(InterpolateMode::Bilinear)
        .with_padding_mode(GridSamplePaddingMode::Zeros)
        .with_align_corners(true);
    img.grid_sample_2d(grid, options)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampling_at_the_grid_returns_the_image() {
        let device = crate::test_device();
        let img =
            Tensor::<1>::from_floats([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], &device).reshape([1, 1, 2, 3]);
        let grid = coords_grid(1, 2, 3, &device).permute([0, 2, 3, 1]);
        let out: Vec<f32> = bilinear_sampler(img, grid)
            .into_data()
            .try_into_vec_as()
            .unwrap();
        for (a, b) in out.iter().zip([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]) {
            assert!((a - b).abs() < 1e-6, "{out:?}");
        }
    }

    #[test]
    fn outside_samples_blend_with_zero() {
        let device = crate::test_device();
        let img = Tensor::<4>::ones([1, 1, 2, 2], &device);
        let xy = Tensor::<1>::from_floats([-0.5, 0.0, 1.25, 1.0, 3.0, 0.0], &device)
            .reshape([1, 1, 3, 2]);
        let out: Vec<f32> = bilinear_sampler(img, xy)
            .into_data()
            .try_into_vec_as()
            .unwrap();
        let expected = [0.5, 0.75, 0.0];
        for (a, b) in out.iter().zip(expected) {
            assert!((a - b).abs() < 1e-6, "{out:?}");
        }
    }
}
