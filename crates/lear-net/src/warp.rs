//! The validity-masked backward feature warp of LEAR's IFR (lear-reference.md §2.7).

use burn::tensor::Tensor;

use crate::sampling::{bilinear_sampler, coords_grid};

/// warp(x, f)(p) = bilinear sample of `x` at p + f(p) (align_corners = True, zero padding),
/// times a validity mask: a ones image sampled the same way, set to 0 below 0.9999 and to 1
/// otherwise, i.e. 1 exactly when the sample lies (up to 1e-4) within [0, W−1]×[0, H−1].
///
/// `x` [N, C, H, W], `flow` [N, 2, H, W] (x, y in pixels of this grid) → [N, C, H, W].
/// The mask is computed on one channel and broadcast (the official code samples a ones
/// tensor of x's full size; every channel gives the same mask).
pub fn warp(x: Tensor<4>, flow: Tensor<4>) -> Tensor<4> {
    let [n, _, h, w] = x.dims();
    let device = x.device();
    let positions = (coords_grid(n, h, w, &device) + flow).permute([0, 2, 3, 1]);
    let output = bilinear_sampler(x, positions.clone());
    let coverage = bilinear_sampler(Tensor::<4>::ones([n, 1, h, w], &device), positions.detach());
    let mask = coverage.greater_equal_elem(0.9999).float();
    output * mask
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shifts_and_masks_out_of_range_samples() {
        let device = crate::test_device();
        let x =
            Tensor::<1>::from_floats([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], &device).reshape([1, 1, 2, 3]);
        // Flow +1 px in x: each pixel reads its right neighbour, the last column falls outside.
        let flow = Tensor::cat(
            vec![
                Tensor::<4>::ones([1, 1, 2, 3], &device),
                Tensor::zeros([1, 1, 2, 3], &device),
            ],
            1,
        );
        let out: Vec<f32> = warp(x.clone(), flow).into_data().try_into_vec_as().unwrap();
        assert_eq!(out, vec![2.0, 3.0, 0.0, 5.0, 6.0, 0.0]);
        // A half-pixel shift past the border is masked even though bilinear gives a value.
        let flow = Tensor::cat(
            vec![
                Tensor::<4>::ones([1, 1, 2, 3], &device) * 0.5,
                Tensor::zeros([1, 1, 2, 3], &device),
            ],
            1,
        );
        let out: Vec<f32> = warp(x, flow).into_data().try_into_vec_as().unwrap();
        assert_eq!(out, vec![1.5, 2.5, 0.0, 4.5, 5.5, 0.0]);
    }
}
