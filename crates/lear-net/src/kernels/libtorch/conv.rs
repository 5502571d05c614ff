//! Convolution + ReLU on LibTorch tensors (inference), with a burn `Conv2d`'s geometry and
//! parameters in LibTorch's terms.
//!
//! Why it exists: through burn a ReLU after a convolution allocates and writes a second
//! full-size tensor (38 MB per activation in LEAR's full-resolution VGG trunk); here it runs in
//! place on the convolution's fresh output.
#![allow(deprecated)] // burn-tch is deprecated in burn 0.22 but is our LibTorch (GPU) path

use burn::nn::PaddingConfig2d;
use burn::nn::conv::Conv2d;
use burn::tensor::Tensor;

use crate::kernels::libtorch::tensor::{from_tch, tch_of};

/// Symmetric padding (rows, cols) and stride of `conv`, if LibTorch's conv2d can express it
/// (ungrouped, undilated, explicit symmetric or no padding).
fn geometry(conv: &Conv2d) -> Option<([i64; 2], [i64; 2])> {
    let (top, left, bottom, right) = match conv.padding {
        PaddingConfig2d::Explicit(top, left, bottom, right) => (top, left, bottom, right),
        PaddingConfig2d::Valid => (0, 0, 0, 0),
        PaddingConfig2d::Same => return None,
    };
    if top != bottom || left != right || conv.groups != 1 || conv.dilation != [1, 1] {
        return None;
    }
    Some((
        [top as i64, left as i64],
        [conv.stride[0] as i64, conv.stride[1] as i64],
    ))
}

/// `conv`'s weight and bias as LibTorch tensors.
fn parameters(conv: &Conv2d) -> Option<(tch::Tensor, Option<tch::Tensor>)> {
    let weight = tch_of(&conv.weight.val())?;
    let bias = match &conv.bias {
        Some(b) => Some(tch_of(&b.val())?),
        None => None,
    };
    Some((weight, bias))
}

/// `ReLU(conv(x))` with the ReLU in place, or `Err(x)` when `x` is not a plain LibTorch tensor
/// or the geometry is not LibTorch's.
pub(crate) fn conv2d_relu(conv: &Conv2d, x: Tensor<4>) -> Result<Tensor<4>, Tensor<4>> {
    let (Some(input), Some((padding, stride)), Some((weight, bias))) =
        (tch_of(&x), geometry(conv), parameters(conv))
    else {
        return Err(x);
    };
    let mut y = input.conv2d(&weight, bias.as_ref(), stride, padding, [1, 1], 1);
    Ok(from_tch(y.relu_()))
}
