//! `ReLU(norm(x))`, the normalisation + activation pair of every RAFT block (lear-reference.md
//! §2.1 "Norm layers"), and the residual `ReLU(a + b)`, in one pass over the activation where the
//! backend allows it.
//!
//! Why it exists: burn 0.22.1 writes instance norm as a group norm of six tensor operations
//! (mean, subtract, square, mean, add ε, divide) and eval-mode batch norm as five, each a full
//! pass over the activation, plus one more for the ReLU. At the encoders' 1/2 resolution an
//! activation is 9 MiB, so these passes are a visible part of the forward time on both CPU
//! backends (docs/benchmarks.md, "Networks").
//!
//! - **Flex** (plain f32 tensors: inference): the per-channel statistics in f64, then a single
//!   pass `max(x·scale + shift, 0)`.
//! - **LibTorch**: LibTorch's own fused `instance_norm` / `batch_norm` kernels (what the official
//!   PyTorch model calls) and an in-place ReLU.
//! - Anything else (autodiff tensors: training; a norm in training mode; group norm) goes
//!   through burn's modules, so gradients and running-statistic updates are burn's.
//!
//! The results equal burn's composition up to float rounding (tested); the parity tests against
//! the official network run through here.

use burn::nn::norm::Normalization;
use burn::tensor::Tensor;
use burn::tensor::activation::relu;

/// `ReLU(norm(x))` for `x` [N, C, H, W]: instance norm (PyTorch's non-affine `InstanceNorm2d`,
/// per-sample statistics), batch norm (running statistics in inference; batch statistics and a
/// running-statistic update when training on an autodiff device, as burn's `BatchNorm`) or
/// identity, followed by ReLU. Same values as `relu(norm.forward(x))` up to float rounding.
pub fn norm_relu(norm: &Normalization, x: Tensor<4>) -> Tensor<4> {
    #[cfg(feature = "flex")]
    let x = match flex::norm_relu(norm, x) {
        Ok(y) => return y,
        Err(x) => x,
    };
    #[cfg(feature = "tch")]
    let x = match libtorch::norm_relu(norm, x) {
        Ok(y) => return y,
        Err(x) => x,
    };
    relu(norm.forward(x))
}

/// `ReLU(a + b)` for two tensors of the same shape: the residual connection of RAFT's
/// `ResidualBlock` (§2.1), in one pass on Flex and with an in-place ReLU on LibTorch.
pub fn add_relu(a: Tensor<4>, b: Tensor<4>) -> Tensor<4> {
    #[cfg(feature = "flex")]
    let (a, b) = match flex::add_relu(a, b) {
        Ok(y) => return y,
        Err(ab) => ab,
    };
    #[cfg(feature = "tch")]
    let (a, b) = match libtorch::add_relu(a, b) {
        Ok(y) => return y,
        Err(ab) => ab,
    };
    relu(a + b)
}

/// Whether `norm` normalises with fixed per-channel statistics on `x`'s device (batch norm in
/// inference), per-sample statistics (non-affine instance norm), or neither of the two forms
/// the fast paths handle.
enum FastNorm<'a> {
    /// Non-affine instance norm with this ε.
    Instance { epsilon: f64 },
    /// Batch norm with its running statistics (inference).
    Batch(&'a burn::nn::BatchNorm),
    /// Identity: ReLU only.
    Identity,
}

impl<'a> FastNorm<'a> {
    /// The fast form of `norm` for a tensor on a non-autodiff device, if there is one.
    fn of(norm: &'a Normalization) -> Option<Self> {
        match norm {
            Normalization::Instance(n) if !n.affine => {
                Some(FastNorm::Instance { epsilon: n.epsilon })
            }
            // burn's BatchNorm uses running statistics whenever the device is not autodiff.
            Normalization::Batch(n) => Some(FastNorm::Batch(n)),
            Normalization::Identity(_) => Some(FastNorm::Identity),
            _ => None,
        }
    }
}

#[cfg(feature = "flex")]
mod flex {
    use super::FastNorm;
    use burn::nn::norm::Normalization;
    use burn::tensor::Tensor;

    use crate::kernels::flex::tensor::{contiguous_f32, fill_planes, from_vec, plain};
    /// The Flex fast path, or `Err(x)` when it does not apply.
    pub(super) fn norm_relu(norm: &Normalization, x: Tensor<4>) -> Result<Tensor<4>, Tensor<4>> {
        let Some(fast) = FastNorm::of(norm) else {
            return Err(x);
        };
        let Some(input) = plain(&x) else {
            return Err(x);
        };
        let [batch, channels, height, width] = x.dims();
        // Per-channel (scale, shift) of the batch norm, shared by every sample.
        let batch_affine = match fast {
            FastNorm::Batch(bn) => {
                let vals = |t: Tensor<1>| t.into_data().try_to_vec::<f32>().ok();
                let (Some(gamma), Some(beta), Some(mean), Some(var)) = (
                    vals(bn.gamma.val()),
                    vals(bn.beta.val()),
                    vals(bn.running_mean.value()),
                    vals(bn.running_var.value()),
                ) else {
                    return Err(x);
                };
                let affine: Vec<(f32, f32)> = (0..channels)
                    .map(|c| {
                        let scale = gamma[c] as f64 / (var[c] as f64 + bn.epsilon).sqrt();
                        (
                            scale as f32,
                            (beta[c] as f64 - mean[c] as f64 * scale) as f32,
                        )
                    })
                    .collect();
                Some(affine)
            }
            _ => None,
        };
        let input = contiguous_f32(&input);
        let plane = height * width;
        if plane == 0 {
            return Err(x);
        }
        let out = fill_planes(input.len(), plane, |p, dst| {
            let src = &input[p * plane..(p + 1) * plane];
            let (scale, shift) = match (&fast, &batch_affine) {
                (FastNorm::Instance { epsilon }, _) => instance_affine(src, *epsilon),
                (FastNorm::Batch(_), Some(affine)) => affine[p % channels],
                _ => (1.0, 0.0),
            };
            for (d, &s) in dst.iter_mut().zip(src) {
                d.write((s * scale + shift).max(0.0));
            }
        });
        Ok(from_vec(out, [batch, channels, height, width]))
    }

    /// The Flex `ReLU(a + b)`, or `Err((a, b))` when it does not apply.
    #[allow(clippy::type_complexity)]
    pub(super) fn add_relu(
        a: Tensor<4>,
        b: Tensor<4>,
    ) -> Result<Tensor<4>, (Tensor<4>, Tensor<4>)> {
        if a.dims() != b.dims() {
            return Err((a, b));
        }
        let (Some(pa), Some(pb)) = (plain(&a), plain(&b)) else {
            return Err((a, b));
        };
        let shape = a.dims();
        let plane = (shape[2] * shape[3]).max(1);
        let (xa, xb) = (contiguous_f32(&pa), contiguous_f32(&pb));
        if xa.len() % plane != 0 || xa.is_empty() {
            return Err((a, b));
        }
        let out = fill_planes(xa.len(), plane, |p, dst| {
            let (sa, sb) = (&xa[p * plane..][..plane], &xb[p * plane..][..plane]);
            for ((d, &u), &v) in dst.iter_mut().zip(sa).zip(sb) {
                d.write((u + v).max(0.0));
            }
        });
        Ok(from_vec(out, shape))
    }

    /// (1/σ, −μ/σ) of one instance-norm plane, σ = √(biased variance + ε), statistics in f64.
    fn instance_affine(plane: &[f32], epsilon: f64) -> (f32, f32) {
        let n = plane.len().max(1) as f64;
        let mean = plane.iter().map(|&v| v as f64).sum::<f64>() / n;
        let var = plane
            .iter()
            .map(|&v| (v as f64 - mean).powi(2))
            .sum::<f64>()
            / n;
        let inv = 1.0 / (var + epsilon).sqrt();
        (inv as f32, (-mean * inv) as f32)
    }
}

#[cfg(feature = "tch")]
#[allow(deprecated)] // burn-tch is deprecated in burn 0.22 but is our LibTorch (GPU) path
mod libtorch {
    use super::FastNorm;
    use burn::nn::norm::Normalization;
    use burn::tensor::Tensor;

    use crate::kernels::libtorch::tensor::{from_tch, tch_of};

    /// The LibTorch `ReLU(a + b)` (ReLU in place on the fresh sum), or `Err((a, b))`.
    #[allow(clippy::type_complexity)]
    pub(super) fn add_relu(
        a: Tensor<4>,
        b: Tensor<4>,
    ) -> Result<Tensor<4>, (Tensor<4>, Tensor<4>)> {
        if a.dims() != b.dims() {
            return Err((a, b));
        }
        let (Some(ta), Some(tb)) = (tch_of(&a), tch_of(&b)) else {
            return Err((a, b));
        };
        let mut sum = &ta + &tb;
        Ok(from_tch(sum.relu_()))
    }

    /// The LibTorch fast path, or `Err(x)` when it does not apply.
    pub(super) fn norm_relu(norm: &Normalization, x: Tensor<4>) -> Result<Tensor<4>, Tensor<4>> {
        let Some(fast) = FastNorm::of(norm) else {
            return Err(x);
        };
        let param = |t: Tensor<1>| tch_of(&t);
        let batch = match fast {
            FastNorm::Batch(bn) => {
                match (
                    param(bn.gamma.val()),
                    param(bn.beta.val()),
                    param(bn.running_mean.value()),
                    param(bn.running_var.value()),
                ) {
                    (Some(g), Some(b), Some(m), Some(v)) => Some((g, b, m, v, bn.epsilon)),
                    _ => return Err(x),
                }
            }
            _ => None,
        };
        let Some(input) = tch_of(&x) else {
            return Err(x);
        };
        let y = match (&fast, batch) {
            (FastNorm::Instance { epsilon }, _) => tch::Tensor::instance_norm(
                &input,
                None::<tch::Tensor>,
                None::<tch::Tensor>,
                None::<tch::Tensor>,
                None::<tch::Tensor>,
                true,
                0.1,
                *epsilon,
                true,
            ),
            (FastNorm::Batch(_), Some((g, b, m, v, eps))) => tch::Tensor::batch_norm(
                &input,
                Some(g),
                Some(b),
                Some(m),
                Some(v),
                false,
                0.1,
                eps,
                true,
            ),
            _ => input.shallow_clone(),
        };
        // In place: the normalised tensor is ours alone.
        let y = {
            let mut y = y;
            y.relu_()
        };
        Ok(from_tch(y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::norm::NormalizationConfig;
    use burn::nn::{BatchNormConfig, InstanceNormConfig};
    use burn::tensor::{Distribution, TensorData};

    fn max_diff(a: Tensor<4>, b: Tensor<4>) -> f32 {
        let (a, b) = (
            a.into_data().try_to_vec::<f32>().unwrap(),
            b.into_data().try_to_vec::<f32>().unwrap(),
        );
        assert_eq!(a.len(), b.len());
        a.iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max)
    }

    /// The fast path against burn's `relu(norm.forward(x))` for the three norms of the networks,
    /// on an input with a large mean (where a one-pass variance would lose digits).
    #[test]
    fn matches_burns_norm_then_relu() {
        let device = crate::test_device();
        let x = Tensor::<4>::random([2, 5, 9, 13], Distribution::Normal(3.0, 2.0), &device);
        let instance = NormalizationConfig::Instance(
            InstanceNormConfig::new(5)
                .with_affine(false)
                .with_epsilon(1e-5),
        )
        .init(&device);
        let mut batch = NormalizationConfig::Batch(BatchNormConfig::new(5)).init(&device);
        if let Normalization::Batch(bn) = &mut batch {
            let stats = |v: [f32; 5]| Tensor::<1>::from_data(TensorData::from(v), &device);
            bn.gamma = bn.gamma.clone().map(|_| stats([1.5, 0.5, -1.0, 2.0, 1.0]));
            bn.beta = bn.beta.clone().map(|_| stats([0.1, -0.2, 0.3, 0.0, -1.0]));
            bn.running_mean = burn::module::RunningState::new(stats([3.0, 2.5, 3.5, 2.0, 4.0]));
            bn.running_var = burn::module::RunningState::new(stats([4.0, 1.0, 9.0, 0.25, 2.0]));
        }
        let identity = NormalizationConfig::Identity.init(&device);
        for norm in [&instance, &batch, &identity] {
            let expected = relu(norm.forward(x.clone()));
            let got = norm_relu(norm, x.clone());
            let diff = max_diff(got, expected);
            assert!(diff < 1e-5, "{norm:?}: max |diff| {diff}");
        }
    }

    #[test]
    fn add_relu_is_relu_of_the_sum() {
        let device = crate::test_device();
        let a = Tensor::<4>::random([2, 3, 5, 7], Distribution::Normal(0.0, 1.0), &device);
        let b = Tensor::<4>::random([2, 3, 5, 7], Distribution::Normal(0.0, 1.0), &device);
        let diff = max_diff(add_relu(a.clone(), b.clone()), relu(a + b));
        assert_eq!(diff, 0.0);
    }

    /// A constant plane: zero variance, so the output is ReLU(0) = 0 (ε keeps it finite).
    /// Flex's f64 statistics give exactly 0; LibTorch's f32 mean may be an ulp off, which ε
    /// (σ ≥ √ε ≈ 3e-3) magnifies to ~1e-4 at most.
    #[test]
    fn constant_plane_normalises_to_zero() {
        let device = crate::test_device();
        let norm = NormalizationConfig::Instance(InstanceNormConfig::new(1).with_affine(false))
            .init(&device);
        let y = norm_relu(&norm, Tensor::<4>::ones([1, 1, 4, 4], &device) * 7.0);
        let y = y.into_data().try_to_vec::<f32>().unwrap();
        let worst = y.iter().fold(0f32, |m, v| m.max(v.abs()));
        assert!(worst.is_finite() && worst < 1e-3, "max |y| {worst}");
    }
}
