//! The operands of one SepConvGRU pass (lear-reference.md §2.4), and their split at the part of
//! the GRU input that no iteration changes.
//!
//! Both GRUs read an input whose first channels are fixed for the whole recurrence: the flow
//! GRU's x = [inp, motion] starts with the context features inp (§2.2), the edge GRU's
//! x = [c_ED, warp(F_EV)] with the context half of e4 (§2.3.3 step 4). A convolution is linear
//! in its input channels (zero padding is per channel), so
//!
//! conv_W([h, fixed, varying]) + b = conv_{W_h,v}([h, varying]) + (conv_{W_fixed}(fixed) + b),
//!
//! and the bracket can be computed once per forward instead of at every iteration. That removes
//! a third of the flow GRU's multiply-adds (128 of 384 input channels) and of the edge GRU's
//! (256 of 768), which the official code recomputes 12 or 24 times. The results differ from the
//! unsplit convolution only by float summation order.

use burn::nn::PaddingConfig2d;
use burn::nn::conv::Conv2d;
use burn::tensor::Tensor;
use burn::tensor::module::conv2d as conv2d_op;
use burn::tensor::ops::ConvOptions;

/// What is added to a GRU convolution's product: its bias (per output channel), or a full map
/// [N, C_out, H, W] (a fixed input's contribution plus the bias).
#[derive(Clone, Debug)]
pub(crate) enum Offset {
    /// The convolution's own bias, if any.
    Bias(Option<Tensor<1>>),
    /// A precomputed map of the output's shape.
    Map(Tensor<4>),
}

/// The convolutions of one GRU pass as the pass runs them: the update and reset gates as one
/// stacked weight (z rows first) over [h, v], the candidate's weight over [r·h, v], each with
/// what is added to its product. v is the whole GRU input ([`PassOperands::whole`]) or its
/// varying part ([`PassOperands::split`]).
#[derive(Clone, Debug)]
pub(crate) struct PassOperands {
    /// [2·hidden, hidden + v channels, kh, kw].
    pub gates_weight: Tensor<4>,
    pub gates_offset: Offset,
    /// [hidden, hidden + v channels, kh, kw].
    pub q_weight: Tensor<4>,
    pub q_offset: Offset,
    /// Zero padding (rows, cols), the same on both sides; stride 1.
    pub padding: [usize; 2],
}

/// Symmetric padding (rows, cols) of a GRU convolution. The GRUs are built with explicit
/// symmetric padding and stride 1 ([`crate::SepConvGRUConfig`]); anything else is a
/// programming error.
fn padding_of(conv: &Conv2d) -> [usize; 2] {
    let padding = match conv.padding {
        PaddingConfig2d::Explicit(top, left, bottom, right) if top == bottom && left == right => {
            [top, left]
        }
        PaddingConfig2d::Valid => [0, 0],
        ref other => panic!("a GRU convolution with padding {other:?}"),
    };
    assert!(
        conv.stride == [1, 1] && conv.dilation == [1, 1] && conv.groups == 1,
        "a GRU convolution must have stride 1, no dilation, one group"
    );
    padding
}

/// Stride 1, symmetric zero `padding` (rows, cols): every GRU convolution's options.
fn conv_options([ph, pw]: [usize; 2]) -> ConvOptions<2> {
    ConvOptions::new_with_padding([1, 1], [(ph, ph), (pw, pw)], [1, 1], 1)
}

impl PassOperands {
    /// The pass over the whole input: stacked weights, the biases as offsets.
    pub fn whole(convz: &Conv2d, convr: &Conv2d, convq: &Conv2d) -> Self {
        let padding = padding_of(convz);
        assert!(
            padding_of(convr) == padding && padding_of(convq) == padding,
            "the three convolutions of a GRU pass must have the same padding"
        );
        let bias = |c: &Conv2d| c.bias.as_ref().map(|b| b.val());
        let gates_bias = match (bias(convz), bias(convr)) {
            (Some(z), Some(r)) => Some(Tensor::cat(vec![z, r], 0)),
            (None, None) => None,
            _ => panic!("the update and reset gates must both have a bias or neither"),
        };
        PassOperands {
            gates_weight: Tensor::cat(vec![convz.weight.val(), convr.weight.val()], 0),
            gates_offset: Offset::Bias(gates_bias),
            q_weight: convq.weight.val(),
            q_offset: Offset::Bias(bias(convq)),
            padding,
        }
    }

    /// The pass over [h, fixed, v] with `fixed` [N, F, H, W] known: the weights keep their h
    /// and v input channels, and the offsets become conv(W_fixed, fixed) + bias.
    pub fn split(convz: &Conv2d, convr: &Conv2d, convq: &Conv2d, fixed: Tensor<4>) -> Self {
        let whole = Self::whole(convz, convr, convq);
        let [_, cin, _, _] = whole.q_weight.dims();
        let hidden = whole.q_weight.dims()[0];
        let fixed_channels = fixed.dims()[1];
        assert!(
            hidden + fixed_channels <= cin,
            "the fixed input ({fixed_channels} channels) does not fit the GRU input"
        );
        let padding = whole.padding;
        let part = |w: &Tensor<4>, from: usize, to: usize| {
            let [o, _, kh, kw] = w.dims();
            w.clone().slice([0..o, from..to, 0..kh, 0..kw])
        };
        let varying = |w: &Tensor<4>| {
            Tensor::cat(
                vec![part(w, 0, hidden), part(w, hidden + fixed_channels, cin)],
                1,
            )
        };
        let offset = |w: &Tensor<4>, bias: Offset| {
            let Offset::Bias(bias) = bias else {
                unreachable!("whole() gives biases")
            };
            Offset::Map(conv2d_op(
                fixed.clone(),
                part(w, hidden, hidden + fixed_channels),
                bias,
                conv_options(padding),
            ))
        };
        PassOperands {
            gates_offset: offset(&whole.gates_weight, whole.gates_offset.clone()),
            gates_weight: varying(&whole.gates_weight),
            q_offset: offset(&whole.q_weight, whole.q_offset.clone()),
            q_weight: varying(&whole.q_weight),
            padding,
        }
    }

    /// `weight` ∗ `x` + `offset` with this pass's padding, as burn tensor operations
    /// (differentiable; every backend).
    pub fn conv(&self, x: Tensor<4>, weight: Tensor<4>, offset: &Offset) -> Tensor<4> {
        let options = conv_options(self.padding);
        match offset {
            Offset::Bias(bias) => conv2d_op(x, weight, bias.clone(), options),
            Offset::Map(map) => conv2d_op(x, weight, None, options) + map.clone(),
        }
    }
}

/// A SepConvGRU prepared for an input whose first channels are fixed: both passes split
/// (`PassOperands::split`). Made by [`crate::SepConvGRU::prepare`], used by
/// [`crate::SepConvGRU::forward_prepared`] at every iteration.
#[derive(Clone, Debug)]
pub struct PreparedGru {
    pub(crate) passes: [PassOperands; 2],
    /// Channels of the fixed input.
    pub(crate) fixed_channels: usize,
}

impl PreparedGru {
    /// Channels of the fixed part of the input it was prepared for.
    pub fn fixed_channels(&self) -> usize {
        self.fixed_channels
    }
}
