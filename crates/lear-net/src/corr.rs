//! RAFT's all-pairs correlation, its pyramid and the windowed lookup (lear-reference.md §2.5).
//!
//! The lookup has two implementations that give the same numbers:
//! - [`CorrPyramid::lookup`], the fast one: the (2r+1)² samples of a source pixel share one
//!   fractional offset, so a level's window is one (2r+2)² integer gather blended with four
//!   weights. It is built from differentiable tensor ops (gather, multiply, slice), so it has a
//!   backward on every backend, to the correlation volume and to the coordinates.
//! - [`CorrPyramid::lookup_grid_sample`], the reference: RAFT's `grid_sample` formulation.

use burn::tensor::module::avg_pool2d;
use burn::tensor::ops::AvgPoolOptions;
use burn::tensor::{Int, Tensor};

use crate::sampling::bilinear_sampler;

/// The correlation pyramid of two feature maps: level l holds, for every source pixel of
/// `fmap1`, the correlations with all targets of `fmap2`, 2×2-average-pooled l times over the
/// target dimensions (§2.5 "Pyramid").
///
/// The levels are stored side by side in one [B·H·W, Σ H_l·W_l] matrix, so that the lookup of
/// all levels is a single gather (and its backward a single scatter).
#[derive(Debug, Clone)]
pub struct CorrPyramid {
    /// [B·H·W, Σ_l H_l·W_l]: row = source pixel, then level l's targets row-major at `starts[l]`.
    flat: Tensor<2>,
    /// The same levels, one [B·H·W, H_l·W_l] matrix each, for LibTorch's native grid sampling
    /// (`kernels::libtorch::lookup`; ~28 MB at EVLoc's size, kept only in builds with the `tch` feature).
    #[cfg(feature = "tch")]
    levels: Vec<Tensor<2>>,
    sizes: Vec<[usize; 2]>,
    starts: Vec<usize>,
    batch: usize,
    height: usize,
    width: usize,
}

impl CorrPyramid {
    /// All-pairs correlation C(i, j) = ⟨f1(i), f2(j)⟩ / √C in float32, then `num_levels` levels
    /// of 2×2 stride-2 average pooling (floor) over the targets.
    /// `fmap1`, `fmap2`: [B, C, H, W] (F_D and F_EV at 1/8).
    pub fn new(fmap1: Tensor<4>, fmap2: Tensor<4>, num_levels: usize) -> Self {
        let [b, c, h, w] = fmap1.dims();
        let n = b * h * w;
        let f1 = fmap1.reshape([b, c, h * w]).swap_dims(1, 2);
        let f2 = fmap2.reshape([b, c, h * w]);
        let corr = f1.matmul(f2) / (c as f32).sqrt();
        let mut level = corr.reshape([n, 1, h, w]);
        let (mut parts, mut sizes, mut starts) = (Vec::new(), Vec::new(), Vec::new());
        let mut start = 0;
        for l in 0..num_levels {
            if l > 0 {
                level = avg_pool2d(level, AvgPoolOptions::new([2, 2]).with_stride([2, 2]));
            }
            let [_, _, hl, wl] = level.dims();
            parts.push(level.clone().reshape([n, hl * wl]));
            sizes.push([hl, wl]);
            starts.push(start);
            start += hl * wl;
        }
        Self {
            #[cfg(feature = "tch")]
            levels: parts.clone(),
            flat: Tensor::cat(parts, 1),
            sizes,
            starts,
            batch: b,
            height: h,
            width: w,
        }
    }

    /// Number of pyramid levels.
    pub fn num_levels(&self) -> usize {
        self.sizes.len()
    }

    /// Target size (H_l, W_l) of each level.
    pub fn level_sizes(&self) -> Vec<[usize; 2]> {
        self.sizes.clone()
    }

    /// Level l as [B·H·W, H_l, W_l].
    fn level(&self, l: usize) -> Tensor<3> {
        let [hl, wl] = self.sizes[l];
        let n = self.batch * self.height * self.width;
        self.flat
            .clone()
            .slice([0..n, self.starts[l]..self.starts[l] + hl * wl])
            .reshape([n, hl, wl])
    }

    /// Windowed lookup at `coords` [B, 2, H, W] (x, y in 1/8 pixels): for each level l, the
    /// (2r+1)² bilinear samples (align_corners = True, zero outside) around coords / 2^l.
    /// → [B, levels·(2r+1)², H, W], level-major; inside a level channel (2r+1)·a + b has
    /// x offset a − r and y offset b − r (RAFT's order: the outer index is the x offset).
    ///
    /// Implementation: one gather of the (2r+2)² integer positions from ⌊coords/2^l⌋ − r of every
    /// level, zeroed outside the level, blended with the four weights of the fractional offset
    /// that all samples of a (pixel, level) share. Differentiable in the volume and in `coords`.
    ///
    /// On plain f32 Flex tensors (inference) the same arithmetic runs as one loop
    /// (`kernels::flex::lookup`), bit-identical to the tensor formulation; on LibTorch tensors (inference)
    /// as LibTorch's native grid sampling (`kernels::libtorch::lookup`), as the official code does it.
    pub fn lookup(&self, coords: Tensor<4>, radius: usize) -> Tensor<4> {
        #[cfg(feature = "flex")]
        let coords = {
            let layout = crate::kernels::flex::lookup::PyramidLayout {
                sizes: &self.sizes,
                starts: &self.starts,
                batch: self.batch,
                height: self.height,
                width: self.width,
            };
            match crate::kernels::flex::lookup::lookup(&layout, &self.flat, coords, radius) {
                Ok(window) => return window,
                Err(coords) => coords,
            }
        };
        #[cfg(feature = "tch")]
        let coords = match crate::kernels::libtorch::lookup::lookup(
            &self.levels,
            &self.sizes,
            [self.batch, self.height, self.width],
            coords,
            radius,
        ) {
            Ok(window) => return window,
            Err(coords) => coords,
        };
        self.lookup_tensor_ops(coords, radius)
    }

    /// [`lookup`](Self::lookup) in differentiable tensor operations (every backend; training).
    fn lookup_tensor_ops(&self, coords: Tensor<4>, radius: usize) -> Tensor<4> {
        let (b, h, w) = (self.batch, self.height, self.width);
        let (n, nl) = (b * h * w, self.sizes.len());
        let device = coords.device();
        let (k, win) = (2 * radius + 2, 2 * radius + 1);
        let per_level = |f: &dyn Fn(usize) -> i64| -> Tensor<3, Int> {
            let v: Vec<i64> = (0..nl).map(f).collect();
            Tensor::<1, Int>::from_ints(v.as_slice(), &device).reshape([1, nl, 1])
        };
        let widths = per_level(&|l| self.sizes[l][1] as i64);
        let heights = per_level(&|l| self.sizes[l][0] as i64);
        let starts = per_level(&|l| self.starts[l] as i64);
        let scales: Vec<f32> = (0..nl).map(|l| 1.0 / (1u32 << l) as f32).collect();
        let scales = Tensor::<1>::from_floats(scales.as_slice(), &device).reshape([1, nl, 1]);

        let centre = coords.permute([0, 2, 3, 1]).reshape([n, 1, 2]) * scales; // [n, L, 2], exact
        let base = centre.clone().floor();
        let frac = centre - base.clone();
        let base = base.int();
        let offsets = Tensor::<1, Int>::arange(-(radius as i64)..(radius as i64 + 2), &device)
            .reshape([1, 1, k]);
        let ix = base.clone().slice([0..n, 0..nl, 0..1]) + offsets.clone(); // [n, L, k]
        let iy = base.slice([0..n, 0..nl, 1..2]) + offsets;
        let inside = |i: Tensor<3, Int>, size: Tensor<3, Int>| {
            let upper = i.clone().lower(size.expand([n, nl, k])).int();
            i.greater_equal_elem(0).int() * upper
        };
        let valid_x = inside(ix.clone(), widths.clone());
        let valid_y = inside(iy.clone(), heights);
        let valid = valid_y.reshape([n, nl, k, 1]) * valid_x.reshape([n, nl, 1, k]); // [n, L, k, k]
        let index = starts.reshape([1, nl, 1, 1])
            + iy.reshape([n, nl, k, 1]) * widths.reshape([1, nl, 1, 1])
            + ix.reshape([n, nl, 1, k]);
        // Outside positions read element 0 and are zeroed by the mask.
        let index = (index * valid.clone()).reshape([n, nl * k * k]);
        let patch = self.flat.clone().gather(1, index).reshape([n, nl, k, k]) * valid.float();
        let fx = frac
            .clone()
            .slice([0..n, 0..nl, 0..1])
            .reshape([n, nl, 1, 1]);
        let fy = frac.slice([0..n, 0..nl, 1..2]).reshape([n, nl, 1, 1]);
        // Blend rows (y) then columns (x): window[n, l, y, x].
        let top = patch.clone().slice([0..n, 0..nl, 0..win, 0..k]);
        let bottom = patch.slice([0..n, 0..nl, 1..k, 0..k]);
        let rows = top.clone() + (bottom - top) * fy;
        let left = rows.clone().slice([0..n, 0..nl, 0..win, 0..win]);
        let right = rows.slice([0..n, 0..nl, 0..win, 1..k]);
        let window = left.clone() + (right - left) * fx;
        let channels = nl * win * win;
        window
            .swap_dims(2, 3)
            .reshape([b, h, w, channels])
            .permute([0, 3, 1, 2])
    }

    /// The same lookup as [`lookup`](Self::lookup) written as RAFT writes it: one
    /// `grid_sample` per level over a (2r+1)² grid of pixel positions. Kept as the reference
    /// the fast lookup is tested and benchmarked against.
    pub fn lookup_grid_sample(&self, coords: Tensor<4>, radius: usize) -> Tensor<4> {
        let (b, h, w) = (self.batch, self.height, self.width);
        let n = b * h * w;
        let device = coords.device();
        let win = 2 * radius + 1;
        let d = Tensor::<1, Int>::arange(-(radius as i64)..(radius as i64 + 1), &device).float();
        // delta[i, j] = (d[i], d[j]) used as (x, y): the outer index i is the x offset.
        let dx = d.clone().reshape([win, 1, 1]).expand([win, win, 1]);
        let dy = d.reshape([1, win, 1]).expand([win, win, 1]);
        let delta = Tensor::cat(vec![dx, dy], 2).reshape([1, win, win, 2]);
        let centres = coords.permute([0, 2, 3, 1]).reshape([n, 1, 1, 2]);
        let mut out = Vec::with_capacity(self.sizes.len());
        for (l, &[hl, wl]) in self.sizes.iter().enumerate() {
            let xy = centres.clone() / (1u32 << l) as f32 + delta.clone();
            let sampled = bilinear_sampler(self.level(l).reshape([n, 1, hl, wl]), xy);
            out.push(sampled.reshape([n, win * win]));
        }
        let channels = self.sizes.len() * win * win;
        Tensor::cat(out, 1)
            .reshape([b, h, w, channels])
            .permute([0, 3, 1, 2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::coords_grid;
    use burn::tensor::Distribution;

    fn max_abs_diff(a: Tensor<4>, b: Tensor<4>) -> f32 {
        (a - b).abs().max().into_scalar::<f32>()
    }

    #[test]
    fn pyramid_sizes_floor() {
        let device = crate::test_device();
        let f = Tensor::<4>::random([1, 8, 9, 11], Distribution::Normal(0.0, 1.0), &device);
        let p = CorrPyramid::new(f.clone(), f, 4);
        assert_eq!(p.level_sizes(), vec![[9, 11], [4, 5], [2, 2], [1, 1]]);
    }

    #[test]
    fn correlation_is_the_scaled_dot_product() {
        let device = crate::test_device();
        let f1 = Tensor::<4>::random([1, 4, 2, 3], Distribution::Normal(0.0, 1.0), &device);
        let f2 = Tensor::<4>::random([1, 4, 2, 3], Distribution::Normal(0.0, 1.0), &device);
        let p = CorrPyramid::new(f1.clone(), f2.clone(), 1);
        // Source (row 1, col 2) = index 5, target (row 0, col 1).
        let got = p.level(0).slice([5..6, 0..1, 1..2]).into_scalar::<f32>();
        let a = f1.slice([0..1, 0..4, 1..2, 2..3]).reshape([4]);
        let bb = f2.slice([0..1, 0..4, 0..1, 1..2]).reshape([4]);
        let expected = (a * bb).sum().into_scalar::<f32>() / 2.0;
        assert!((got - expected).abs() < 1e-5);
    }

    #[test]
    fn fast_lookup_equals_grid_sample_lookup() {
        let device = crate::test_device();
        // Every level keeps ≥ 2 rows and columns (8×10, 4×5, 2×2), as the model guarantees:
        // on a 1-pixel side RAFT's normalisation divides by zero.
        let (h, w) = (8, 10);
        let f1 = Tensor::<4>::random([2, 8, h, w], Distribution::Normal(0.0, 1.0), &device);
        let f2 = Tensor::<4>::random([2, 8, h, w], Distribution::Normal(0.0, 1.0), &device);
        let p = CorrPyramid::new(f1, f2, 3);
        // Positions inside, on the border, and far outside (zero padding).
        let flow = Tensor::<4>::random([2, 2, h, w], Distribution::Uniform(-9.0, 9.0), &device);
        let coords = coords_grid(2, h, w, &device) + flow;
        for radius in [1, 4] {
            let fast = p.lookup(coords.clone(), radius);
            let slow = p.lookup_grid_sample(coords.clone(), radius);
            assert_eq!(fast.dims(), [2, 3 * (2 * radius + 1).pow(2), h, w]);
            let d = max_abs_diff(fast, slow);
            assert!(d < 1e-5, "radius {radius}: max diff {d}");
        }
        // Integer positions (fraction 0) and exact borders.
        let coords = coords_grid(2, h, w, &device);
        let d = max_abs_diff(p.lookup(coords.clone(), 4), p.lookup_grid_sample(coords, 4));
        assert!(d < 1e-5, "integer positions: max diff {d}");
    }

    /// The inference paths against the tensor formulation they replace: Flex's loop gives the
    /// same bits, LibTorch's grid sampler the same values to 1e-5; positions inside, on the
    /// borders and far outside every level, with a batch of 2.
    #[test]
    fn inference_loop_equals_the_tensor_formulation() {
        let device = crate::test_device();
        let exact = format!("{device:?}").to_lowercase().contains("flex");
        let (h, w) = (8, 10);
        let f1 = Tensor::<4>::random([2, 8, h, w], Distribution::Normal(0.0, 1.0), &device);
        let f2 = Tensor::<4>::random([2, 8, h, w], Distribution::Normal(0.0, 1.0), &device);
        let p = CorrPyramid::new(f1, f2, 3);
        let flow = Tensor::<4>::random([2, 2, h, w], Distribution::Uniform(-12.0, 12.0), &device);
        for coords in [
            coords_grid(2, h, w, &device) + flow,
            coords_grid(2, h, w, &device),
        ] {
            for radius in [1, 4] {
                let fast: Vec<f32> = p
                    .lookup(coords.clone(), radius)
                    .into_data()
                    .try_into_vec_as()
                    .unwrap();
                let ops: Vec<f32> = p
                    .lookup_tensor_ops(coords.clone(), radius)
                    .into_data()
                    .try_into_vec_as()
                    .unwrap();
                assert_eq!(fast.len(), ops.len());
                // Flex's loop repeats the tensor arithmetic (same bits); LibTorch's grid
                // sampler computes the same bilinear weights in its own order.
                let tolerance = if exact { 0.0 } else { 1e-5 };
                let differ = fast
                    .iter()
                    .zip(&ops)
                    .filter(|(a, b)| a.to_bits() != b.to_bits() && (*a - *b).abs() > tolerance)
                    .count();
                assert_eq!(
                    differ,
                    0,
                    "radius {radius}: {differ} of {} values differ",
                    fast.len()
                );
            }
        }
    }

    #[test]
    fn channel_order_has_the_x_offset_outer() {
        // One target pixel set: correlation with source (0,0) is 1 at target (row 0, col 1) only.
        let device = crate::test_device();
        let mut f2 = vec![0.0f32; 3 * 3];
        f2[1] = 1.0; // row 0, col 1
        let f1 = Tensor::<4>::ones([1, 1, 3, 3], &device);
        let f2 = Tensor::<1>::from_floats(f2.as_slice(), &device).reshape([1, 1, 3, 3]);
        let p = CorrPyramid::new(f1, f2, 1);
        let out = p.lookup(coords_grid(1, 3, 3, &device), 1);
        // Source (0,0): target offset (dx=+1, dy=0) → channel 3·(1+1) + (0+1) = 7.
        let v: Vec<f32> = out
            .slice([0..1, 0..9, 0..1, 0..1])
            .into_data()
            .try_into_vec_as()
            .unwrap();
        let hot: Vec<usize> = v
            .iter()
            .enumerate()
            .filter(|(_, x)| **x > 0.5)
            .map(|(i, _)| i)
            .collect();
        assert_eq!(hot, vec![7], "{v:?}");
    }

    #[test]
    fn fast_lookup_gradients_equal_grid_sample_gradients() {
        let device = crate::test_device().autodiff();
        let (h, w) = (4, 6);
        let f1 = Tensor::<4>::random([1, 4, h, w], Distribution::Normal(0.0, 1.0), &device)
            .require_grad();
        let f2 = Tensor::<4>::random([1, 4, h, w], Distribution::Normal(0.0, 1.0), &device);
        let flow = Tensor::<4>::random([1, 2, h, w], Distribution::Uniform(-3.0, 3.0), &device);
        let coords = (coords_grid(1, h, w, &device) + flow)
            .detach()
            .require_grad();
        let weights =
            Tensor::<4>::random([1, 2 * 25, h, w], Distribution::Normal(0.0, 1.0), &device);
        let grads = |fast: bool| {
            let p = CorrPyramid::new(f1.clone(), f2.clone(), 2);
            let out = if fast {
                p.lookup(coords.clone(), 2)
            } else {
                p.lookup_grid_sample(coords.clone(), 2)
            };
            let g = (out * weights.clone()).sum().backward();
            (f1.grad(&g).unwrap(), coords.grad(&g).unwrap())
        };
        let (gf_fast, gc_fast) = grads(true);
        let (gf_ref, gc_ref) = grads(false);
        let d1 = (gf_fast - gf_ref).abs().max().into_scalar::<f32>();
        let d2 = (gc_fast - gc_ref).abs().max().into_scalar::<f32>();
        assert!(d1 < 1e-4, "feature gradient differs by {d1}");
        assert!(d2 < 1e-3, "coordinate gradient differs by {d2}");
    }
}
