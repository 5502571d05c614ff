//! Conv2d constructors with PyTorch's initialisation (lear-reference.md §2.1).
//!
//! burn's `Conv2dConfig` defaults to a Kaiming-uniform init that differs from PyTorch's; these
//! helpers write PyTorch's out so that a model trained from scratch starts like the official one.

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Initializer, PaddingConfig2d};
use burn::tensor::{Device, Tensor};

/// How a convolution is initialised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvInit {
    /// PyTorch's `nn.Conv2d` default: weight and bias uniform in ±1/√fan_in
    /// (`kaiming_uniform_(a=√5)` for the weight).
    PytorchDefault,
    /// RAFT's encoders: weight `kaiming_normal_(mode="fan_out", nonlinearity="relu")`,
    /// bias keeps the PyTorch default (§2.1 "Initialisation").
    KaimingFanOut,
}

/// A 2-D convolution `cin → cout` with a `kernel` (rows, cols), `stride` and symmetric
/// zero `padding` (rows, cols), with a bias, initialised as `init` says.
pub fn conv2d(
    cin: usize,
    cout: usize,
    kernel: [usize; 2],
    stride: usize,
    padding: [usize; 2],
    init: ConvInit,
    device: &Device,
) -> Conv2d {
    let pytorch_default = Initializer::KaimingUniform {
        gain: 1.0 / 3f64.sqrt(),
        fan_out_only: false,
    };
    let mut conv = Conv2dConfig::new([cin, cout], kernel)
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(
            padding[0], padding[1], padding[0], padding[1],
        ))
        .with_initializer(pytorch_default)
        .init(device);
    if init == ConvInit::KaimingFanOut {
        let fan_in = cin * kernel[0] * kernel[1];
        let fan_out = cout * kernel[0] * kernel[1];
        let kaiming = Initializer::KaimingNormal {
            gain: 2f64.sqrt(),
            fan_out_only: true,
        };
        conv.weight = kaiming.init_with(
            [cout, cin, kernel[0], kernel[1]],
            Some(fan_in),
            Some(fan_out),
            device,
        );
    }
    conv
}

/// `conv` applied to `x` ([B, C, H, W]): PyTorch's `nn.Conv2d.forward`.
///
/// Every convolution of the networks goes through here. On plain (non-autodiff) f32 Flex tensors
/// it runs lear-net's tiled im2col + gemm path (faster than burn-flex's own at these sizes:
/// docs/benchmarks.md "Networks"); anything else (training, LibTorch) uses burn's `Conv2d::forward`.
pub fn forward(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    #[cfg(feature = "flex")]
    let x = match crate::kernels::flex::conv::try_conv2d(conv, x) {
        Ok(y) => return y,
        Err(x) => x,
    };
    conv.forward(x)
}

/// `ReLU(conv(x))`: every conv + ReLU pair of the networks (VGG trunk, motion encoder, heads).
/// On Flex the ReLU is applied to each output tile right after its product; on LibTorch in
/// place on the convolution's output; otherwise `relu(conv.forward(x))`.
pub fn forward_relu(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    #[cfg(feature = "flex")]
    let x = match crate::kernels::flex::conv::try_conv2d_relu(conv, x) {
        Ok(y) => return y,
        Err(x) => x,
    };
    #[cfg(feature = "tch")]
    let x = match crate::kernels::libtorch::conv::conv2d_relu(conv, x) {
        Ok(y) => return y,
        Err(x) => x,
    };
    burn::tensor::activation::relu(conv.forward(x))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initialisations_have_pytorchs_scales() {
        let device = crate::test_device();
        let conv = conv2d(64, 128, [3, 3], 1, [1, 1], ConvInit::KaimingFanOut, &device);
        let w: Vec<f32> = conv
            .weight
            .val()
            .into_data()
            .try_into_vec_as::<f32>()
            .unwrap();
        let std = (w.iter().map(|v| v * v).sum::<f32>() / w.len() as f32).sqrt();
        let expected = (2.0f32 / (128.0 * 9.0)).sqrt();
        assert!(
            (std / expected - 1.0).abs() < 0.05,
            "std {std} vs {expected}"
        );
        let bias: Vec<f32> = conv
            .bias
            .unwrap()
            .val()
            .into_data()
            .try_into_vec_as::<f32>()
            .unwrap();
        let bound = 1.0 / (64.0f32 * 9.0).sqrt();
        assert!(bias.iter().all(|b| b.abs() <= bound));

        let conv = conv2d(16, 8, [1, 5], 1, [0, 2], ConvInit::PytorchDefault, &device);
        let w: Vec<f32> = conv
            .weight
            .val()
            .into_data()
            .try_into_vec_as::<f32>()
            .unwrap();
        let bound = 1.0 / 80f32.sqrt();
        assert!(w.iter().all(|v| v.abs() <= bound));
        assert!(w.iter().any(|v| v.abs() > 0.8 * bound));
    }

    /// conv + ReLU on every path (3×3 tiled, 1×5, 1×1 pointwise, stride 2) against
    /// `relu(conv.forward(x))`.
    #[test]
    fn conv_relu_equals_relu_of_the_conv() {
        use burn::tensor::Distribution;
        let device = crate::test_device();
        for (cin, cout, kernel, stride, padding, size) in [
            (32, 8, [3, 3], 1, [1, 1], [45, 40]),
            (9, 5, [1, 5], 1, [0, 2], [13, 11]),
            (6, 4, [1, 1], 1, [0, 0], [13, 11]),
            (5, 6, [3, 3], 2, [1, 1], [13, 11]),
        ] {
            let conv = conv2d(
                cin,
                cout,
                kernel,
                stride,
                padding,
                ConvInit::PytorchDefault,
                &device,
            );
            let x = Tensor::<4>::random(
                [2, cin, size[0], size[1]],
                Distribution::Normal(0.0, 1.0),
                &device,
            );
            let expected = burn::tensor::activation::relu(conv.forward(x.clone()));
            let got = forward_relu(&conv, x);
            let diff = (got - expected).abs().max().into_scalar::<f32>();
            assert!(diff < 1e-4, "{kernel:?} stride {stride}: max |diff| {diff}");
        }
    }
}
