//! Convex ×8 upsampling of the 1/8 flow with the learned mask (lear-reference.md §2.6).

use burn::tensor::Tensor;
use burn::tensor::activation::softmax;
use burn::tensor::ops::PadMode;

/// Full-resolution flow from the 1/8 flow and the update block's mask.
///
/// `flow` [N, 2, H, W] (1/8 px), `mask` [N, 576, H, W] (channel k·64 + a·8 + b, k = 3·ky + kx
/// the 3×3 neighbour, (a, b) the sub-pixel) → [N, 2, 8H, 8W] in full-resolution px: output
/// pixel (8r + a, 8c + b) = Σ_k softmax_k(mask) · 8·flow(neighbour k of (r, c)), zero outside.
///
/// On plain f32 Flex tensors (inference) this runs as two loops (`kernels::flex::upsample`).
pub fn convex_upsample(flow: Tensor<4>, mask: Tensor<4>) -> Tensor<4> {
    #[cfg(feature = "flex")]
    if let Some(up) = crate::kernels::flex::upsample::convex_upsample(&flow, &mask) {
        return up;
    }
    convex_upsample_tensor_ops(flow, mask)
}

/// [`convex_upsample`] in differentiable tensor operations (every backend; training).
fn convex_upsample_tensor_ops(flow: Tensor<4>, mask: Tensor<4>) -> Tensor<4> {
    let [n, _, h, w] = flow.dims();
    let weights = softmax(mask.reshape([n, 1, 9, 8, 8, h, w]), 2);
    // The 3×3 zero-padded neighbourhood of 8·flow, neighbour-major as F.unfold orders it.
    let padded = (flow * 8.0).pad([(0, 0), (0, 0), (1, 1), (1, 1)], PadMode::Constant(0.0));
    let mut neighbours = Vec::with_capacity(9);
    for ky in 0..3 {
        for kx in 0..3 {
            neighbours.push(padded.clone().slice([0..n, 0..2, ky..ky + h, kx..kx + w]));
        }
    }
    let neighbours: Tensor<5> = Tensor::stack(neighbours, 2);
    let neighbours: Tensor<7> = neighbours.reshape([n, 2, 9, 1, 1, h, w]);
    let up = (weights * neighbours).sum_dim(2); // [n, 2, 1, 8, 8, h, w]
    let up: Tensor<6> = up.reshape([n, 2, 8, 8, h, w]);
    up.permute([0, 1, 4, 2, 5, 3]).reshape([n, 2, 8 * h, 8 * w])
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    #[test]
    fn uniform_mask_of_a_constant_interior_flow_is_eight_times_it() {
        let device = crate::test_device();
        let flow = Tensor::<4>::ones([1, 2, 3, 4], &device) * 0.5;
        let up = convex_upsample(flow, Tensor::<4>::zeros([1, 576, 3, 4], &device));
        assert_eq!(up.dims(), [1, 2, 24, 32]);
        // Interior 1/8 pixel (1, 1) has all 9 neighbours: mean of 8·0.5 = 4.
        let v = up.clone().slice([0..1, 0..1, 8..16, 8..16]);
        assert!((v - 4.0).abs().max().into_scalar::<f32>() < 1e-6);
        // Corner pixel (0, 0) has 4 of 9 neighbours inside: 4 · 4/9.
        let c = up.slice([0..1, 0..1, 0..1, 0..1]).into_scalar::<f32>();
        assert!((c - 16.0 / 9.0).abs() < 1e-5, "{c}");
    }

    /// The inference loops against the tensor formulation: batch 2, borders, large logits.
    #[test]
    fn inference_loops_equal_the_tensor_formulation() {
        let device = crate::test_device();
        let flow = Tensor::<4>::random([2, 2, 5, 7], Distribution::Normal(0.0, 3.0), &device);
        let mask = Tensor::<4>::random([2, 576, 5, 7], Distribution::Normal(0.0, 20.0), &device);
        let fast = convex_upsample(flow.clone(), mask.clone());
        let ops = convex_upsample_tensor_ops(flow, mask);
        assert_eq!(fast.dims(), [2, 2, 40, 56]);
        let diff = (fast - ops).abs().max().into_scalar::<f32>();
        assert!(diff < 1e-4, "max |diff| {diff}");
    }

    #[test]
    fn a_peaked_mask_copies_the_chosen_neighbour() {
        // Put all weight on neighbour k = 5 (ky = 1, kx = 2: the right neighbour) for sub-pixel
        // (a, b) = (3, 6): output (8r + 3, 8c + 6) = 8·flow(r, c + 1).
        let device = crate::test_device();
        let flow = Tensor::<4>::random([1, 2, 2, 3], Distribution::Normal(0.0, 1.0), &device);
        let mut m = vec![0.0f32; 576 * 6];
        for p in 0..6 {
            m[(5 * 64 + 3 * 8 + 6) * 6 + p] = 100.0;
        }
        let mask = Tensor::<1>::from_floats(m.as_slice(), &device).reshape([1, 576, 2, 3]);
        let up = convex_upsample(flow.clone(), mask);
        let got = up.slice([0..1, 0..2, 3..4, 6..7]).reshape([2]);
        let want = flow.slice([0..1, 0..2, 0..1, 1..2]).reshape([2]) * 8.0;
        assert!((got - want).abs().max().into_scalar::<f32>() < 1e-4);
    }
}
