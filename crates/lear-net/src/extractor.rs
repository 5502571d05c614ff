//! RAFT's feature extractor: `ResidualBlock` and `BasicEncoder` (lear-reference.md §2.1).
//!
//! Field names are the official state-dict names (`conv1`, `norm1`, `layer1.0.conv2`, …) so a
//! checkpoint imports with a few remaps (§2.11): the official 1×1 shortcut
//! `downsample = Sequential(conv, norm3)` is stored here as `downsample` (the conv) plus `norm3`.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::Conv2d;
use burn::nn::norm::{Normalization, NormalizationConfig};
use burn::nn::{BatchNormConfig, InstanceNormConfig};

use crate::norm_act::{add_relu, norm_relu};
use burn::tensor::{Device, Tensor};

use crate::conv::{self, ConvInit, conv2d};

/// Normalisation of a RAFT block (§2.1 "Norm layers").
#[derive(Config, Debug, Copy, PartialEq, Eq)]
pub enum NormFn {
    /// PyTorch `InstanceNorm2d` default: non-affine, no running statistics, eps 1e-5;
    /// per-sample statistics in train and eval mode.
    Instance,
    /// PyTorch `BatchNorm2d`: affine, eps 1e-5, momentum 0.1; batch statistics when training
    /// (autodiff device and training flag on), running statistics otherwise.
    Batch,
    /// No normalisation (identity).
    None,
}

impl NormFn {
    /// Builds the norm layer for `channels` channels.
    pub fn init(self, channels: usize, device: &Device) -> Normalization {
        let config = match self {
            NormFn::Instance => NormalizationConfig::Instance(
                InstanceNormConfig::new(channels)
                    .with_affine(false)
                    .with_epsilon(1e-5),
            ),
            NormFn::Batch => NormalizationConfig::Batch(
                BatchNormConfig::new(channels)
                    .with_epsilon(1e-5)
                    .with_momentum(0.1),
            ),
            NormFn::None => NormalizationConfig::Identity,
        };
        config.init(device)
    }
}

/// Configuration of a [`ResidualBlock`].
#[derive(Config, Debug)]
pub struct ResidualBlockConfig {
    /// Input channels.
    pub in_planes: usize,
    /// Output channels.
    pub planes: usize,
    /// Normalisation.
    pub norm_fn: NormFn,
    /// Stride of the first conv (1 or 2); stride ≠ 1 adds the 1×1 shortcut projection.
    #[config(default = 1)]
    pub stride: usize,
}

impl ResidualBlockConfig {
    /// Builds the block with RAFT's init (Kaiming-normal fan_out weights, default biases).
    ///
    /// Panics if `stride == 1` and `in_planes != planes`: the official block has no
    /// projection then (§2.1), so such a block cannot exist in a checkpoint.
    pub fn init(&self, device: &Device) -> ResidualBlock {
        assert!(
            self.stride != 1 || self.in_planes == self.planes,
            "a stride-1 ResidualBlock needs in_planes == planes (no projection, §2.1)"
        );
        let (cin, cout, s) = (self.in_planes, self.planes, self.stride);
        let init = ConvInit::KaimingFanOut;
        let projected = s != 1;
        ResidualBlock {
            conv1: conv2d(cin, cout, [3, 3], s, [1, 1], init, device),
            conv2: conv2d(cout, cout, [3, 3], 1, [1, 1], init, device),
            norm1: self.norm_fn.init(cout, device),
            norm2: self.norm_fn.init(cout, device),
            norm3: projected.then(|| self.norm_fn.init(cout, device)),
            downsample: projected.then(|| conv2d(cin, cout, [1, 1], s, [0, 0], init, device)),
        }
    }
}

/// conv3×3(stride) → norm → ReLU → conv3×3 → norm → ReLU, plus an identity shortcut, or
/// for stride ≠ 1 a 1×1 conv `downsample` followed by `norm3`; output ReLU(shortcut + main)
/// (§2.1 "ResidualBlock").
#[derive(Module, Debug)]
pub struct ResidualBlock {
    /// First 3×3 conv (carries the stride).
    pub conv1: Conv2d,
    /// Second 3×3 conv.
    pub conv2: Conv2d,
    /// Norm after `conv1`.
    pub norm1: Normalization,
    /// Norm after `conv2`.
    pub norm2: Normalization,
    /// Norm of the shortcut projection (official `norm3`, aliased as `downsample.1`).
    pub norm3: Option<Normalization>,
    /// 1×1 shortcut projection (official `downsample.0`), present iff stride ≠ 1.
    pub downsample: Option<Conv2d>,
}

impl ResidualBlock {
    /// `x`: [N, in_planes, H, W] → [N, planes, ⌈H/stride⌉, ⌈W/stride⌉].
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let y = norm_relu(&self.norm1, conv::forward(&self.conv1, x.clone()));
        let y = norm_relu(&self.norm2, conv::forward(&self.conv2, y));
        let shortcut = match (&self.downsample, &self.norm3) {
            (Some(down), Some(norm)) => norm.forward(conv::forward(down, x)),
            (Some(down), None) => conv::forward(down, x),
            (None, _) => x,
        };
        add_relu(shortcut, y)
    }
}

/// Configuration of a [`BasicEncoder`] (§2.1).
#[derive(Config, Debug)]
pub struct BasicEncoderConfig {
    /// Input channels (1 for depth, 2 for the event frame).
    pub in_channels: usize,
    /// Output channels of the final 1×1 conv (256 officially).
    pub out_channels: usize,
    /// Normalisation of every block.
    pub norm_fn: NormFn,
    /// Widths of the stem/layer1, layer2 and layer3 (official 64, 96, 128).
    #[config(default = "[64, 96, 128]")]
    pub widths: [usize; 3],
}

impl BasicEncoderConfig {
    /// Builds the encoder with RAFT's init (Kaiming-normal fan_out conv weights, default
    /// conv biases, norm weight 1 / bias 0).
    pub fn init(&self, device: &Device) -> BasicEncoder {
        let [w1, w2, w3] = self.widths;
        let norm = self.norm_fn;
        let block = |cin, cout, stride| {
            ResidualBlockConfig::new(cin, cout, norm)
                .with_stride(stride)
                .init(device)
        };
        BasicEncoder {
            conv1: conv2d(
                self.in_channels,
                w1,
                [7, 7],
                2,
                [3, 3],
                ConvInit::KaimingFanOut,
                device,
            ),
            norm1: norm.init(w1, device),
            layer1: vec![block(w1, w1, 1), block(w1, w1, 1)],
            layer2: vec![block(w1, w2, 2), block(w2, w2, 1)],
            layer3: vec![block(w2, w3, 2), block(w3, w3, 1)],
            conv2: conv2d(
                w3,
                self.out_channels,
                [1, 1],
                1,
                [0, 0],
                ConvInit::KaimingFanOut,
                device,
            ),
        }
    }
}

/// RAFT's BasicEncoder: conv7×7/2 → norm → ReLU (1/2), layer1 (1/2), layer2 (1/4), layer3 (1/8),
/// conv1×1 (§2.1). Each stage is public so that LEAR's CFF encoder can run them one by one
/// (its `flow_layer1..5` are exactly [`stem`](Self::stem), [`layer1`](Self::forward_layer1),
/// [`layer2`](Self::forward_layer2), [`layer3`](Self::forward_layer3), [`head`](Self::head)).
#[derive(Module, Debug)]
pub struct BasicEncoder {
    /// 7×7 stride-2 stem conv.
    pub conv1: Conv2d,
    /// Stem norm.
    pub norm1: Normalization,
    /// Two stride-1 blocks at width 0.
    pub layer1: Vec<ResidualBlock>,
    /// Stride-2 block to width 1, then a stride-1 block.
    pub layer2: Vec<ResidualBlock>,
    /// Stride-2 block to width 2, then a stride-1 block.
    pub layer3: Vec<ResidualBlock>,
    /// Final 1×1 conv to the output channels.
    pub conv2: Conv2d,
}

impl BasicEncoder {
    /// Stem: `x` [N, in, H, W] → ReLU(norm1(conv1(x))) [N, w0, H/2, W/2].
    pub fn stem(&self, x: Tensor<4>) -> Tensor<4> {
        norm_relu(&self.norm1, conv::forward(&self.conv1, x))
    }

    /// layer1: [N, w0, H/2, W/2] → [N, w0, H/2, W/2].
    pub fn forward_layer1(&self, x: Tensor<4>) -> Tensor<4> {
        self.layer1.iter().fold(x, |x, b| b.forward(x))
    }

    /// layer2: [N, w0, H/2, W/2] → [N, w1, H/4, W/4].
    pub fn forward_layer2(&self, x: Tensor<4>) -> Tensor<4> {
        self.layer2.iter().fold(x, |x, b| b.forward(x))
    }

    /// layer3: [N, w1, H/4, W/4] → [N, w2, H/8, W/8].
    pub fn forward_layer3(&self, x: Tensor<4>) -> Tensor<4> {
        self.layer3.iter().fold(x, |x, b| b.forward(x))
    }

    /// Head: conv2 (1×1), [N, w2, H/8, W/8] → [N, out, H/8, W/8].
    pub fn head(&self, x: Tensor<4>) -> Tensor<4> {
        conv::forward(&self.conv2, x)
    }

    /// Whole encoder: [N, in, H, W] → [N, out, H/8, W/8] (H, W multiples of 8).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let x = self.stem(x);
        let x = self.forward_layer1(x);
        let x = self.forward_layer2(x);
        let x = self.forward_layer3(x);
        self.head(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Module;

    fn count(m: &impl Module) -> usize {
        m.num_params()
    }

    #[test]
    fn parameter_counts_match_the_reference() {
        // lear-reference.md §2.10 (BatchNorm γ/β included, running statistics excluded).
        let device = crate::test_device();
        let event = BasicEncoderConfig::new(2, 256, NormFn::Instance).init(&device);
        assert_eq!(count(&event), 1_063_712);
        let lidar = BasicEncoderConfig::new(1, 256, NormFn::Instance).init(&device);
        assert_eq!(count(&lidar), 1_060_576);
        let cnet = BasicEncoderConfig::new(1, 256, NormFn::Batch).init(&device);
        // burn counts BatchNorm running mean and variance too: 2 × 1,440 BN channels.
        assert_eq!(count(&cnet), 1_063_456 + 2 * 1_440);
    }

    #[test]
    fn batch_norm_uses_batch_statistics_only_when_training() {
        // style.md §2: batch statistics iff the input is on an autodiff device and the layer's
        // training flag is on; running statistics otherwise. InstanceNorm always per sample.
        let ad = crate::test_device().autodiff();
        let norm = NormFn::Batch.init(2, &ad);
        let x = Tensor::<4>::random(
            [3, 2, 4, 4],
            burn::tensor::Distribution::Uniform(5.0, 6.0),
            &ad,
        );
        let train = norm.forward(x.clone()).mean().into_scalar::<f32>();
        assert!(train.abs() < 1e-3, "training output mean {train}");
        // One training step moved the running mean to 0.1·5.5 and the variance to ≈ 0.9:
        // evaluation normalises with those, so the output stays near (5.5 − 0.55)/√0.9 ≈ 5.2.
        let eval = norm.valid();
        let plain = Tensor::<4>::from_data(x.clone().into_data(), &crate::test_device());
        let eval_mean = eval.forward(plain).mean().into_scalar::<f32>();
        assert!(
            (eval_mean - 5.2).abs() < 0.2,
            "evaluation output mean {eval_mean}"
        );
        let inst = NormFn::Instance.init(2, &crate::test_device());
        let plain = Tensor::<4>::from_data(x.into_data(), &crate::test_device());
        assert!(inst.forward(plain).mean().into_scalar::<f32>().abs() < 1e-4);
    }

    #[test]
    fn shapes_follow_the_strides() {
        let device = crate::test_device();
        let enc = BasicEncoderConfig::new(1, 16, NormFn::Batch)
            .with_widths([4, 6, 8])
            .init(&device);
        let x = Tensor::<4>::ones([2, 1, 32, 48], &device);
        let s = enc.stem(x.clone());
        assert_eq!(s.dims(), [2, 4, 16, 24]);
        let l2 = enc.forward_layer2(enc.forward_layer1(s));
        assert_eq!(l2.dims(), [2, 6, 8, 12]);
        assert_eq!(enc.forward(x).dims(), [2, 16, 4, 6]);
    }

    #[test]
    fn residual_block_is_relu_of_shortcut_plus_main() {
        // With zero conv weights and biases and no norm, the main path is 0, so a stride-1 block
        // is ReLU(x).
        let device = crate::test_device();
        let mut block = ResidualBlockConfig::new(3, 3, NormFn::None).init(&device);
        let zero = |c: &mut Conv2d| {
            c.weight = c.weight.clone().map(|w| w.zeros_like());
            c.bias = c.bias.clone().map(|b| b.map(|b| b.zeros_like()));
        };
        zero(&mut block.conv1);
        zero(&mut block.conv2);
        let x = Tensor::<4>::from_floats([[[[-1.0, 2.0]], [[3.0, -4.0]], [[0.5, 0.0]]]], &device);
        let y: Vec<f32> = block.forward(x).into_data().try_into_vec_as().unwrap();
        assert_eq!(y, vec![0.0, 2.0, 3.0, 0.0, 0.5, 0.0]);
    }
}
