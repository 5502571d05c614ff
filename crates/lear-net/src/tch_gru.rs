//! One SepConvGRU pass (lear-reference.md §2.4) on LibTorch tensors (inference), written
//! against LibTorch directly so that the gate arithmetic runs in place: the update and reset
//! gates as one convolution with stacked weights and one in-place sigmoid, tanh in place on
//! the candidate, and the blend h + z·(q − h) as three in-place updates of the candidate.
//!
//! Why it exists: through burn each of those steps allocates and writes a full-size
//! temporary; the official PyTorch model allocates them too, so here LibTorch does strictly less
//! memory traffic than the reference for the same convolutions. Autodiff tensors (training)
//! take the tensor formulation in `update`.
#![allow(deprecated)] // burn-tch is deprecated in burn 0.22 but is our LibTorch (GPU) path

use burn::nn::conv::Conv2d;
use burn::tensor::Tensor;

use crate::tch_conv::{geometry, parameters};
use crate::tch_tensor::{from_tch, tch_of};

/// One GRU pass `h ← (1 − z)·h + z·q` with z = σ(convz[h, x]), r = σ(convr[h, x]),
/// q = tanh(convq[r·h, x]); `None` when the tensors are not plain LibTorch tensors or a
/// convolution's geometry is not LibTorch's (the caller runs the tensor formulation).
pub(crate) fn gru_pass(
    convz: &Conv2d,
    convr: &Conv2d,
    convq: &Conv2d,
    h: &Tensor<4>,
    x: &Tensor<4>,
) -> Option<Tensor<4>> {
    let (th, tx) = (tch_of(h)?, tch_of(x)?);
    let (gates_geometry, q_geometry) = (geometry(convz)?, geometry(convq)?);
    if geometry(convr)? != gates_geometry {
        return None;
    }
    let ((wz, bz), (wr, br), (wq, bq)) =
        (parameters(convz)?, parameters(convr)?, parameters(convq)?);
    let stacked_bias = match (bz, br) {
        (Some(bz), Some(br)) => Some(tch::Tensor::cat(&[bz, br], 0)),
        (None, None) => None,
        _ => return None,
    };
    let hidden = th.size()[1];
    let hx = tch::Tensor::cat(&[&th, &tx], 1);
    let (padding, stride) = gates_geometry;
    let mut gates = hx.conv2d(
        &tch::Tensor::cat(&[wz, wr], 0),
        stacked_bias.as_ref(),
        stride,
        padding,
        [1, 1],
        1,
    );
    let gates = gates.sigmoid_();
    let (z, r) = (gates.narrow(1, 0, hidden), gates.narrow(1, hidden, hidden));
    let rhx = tch::Tensor::cat(&[&r * &th, tx], 1);
    let (padding, stride) = q_geometry;
    let mut q = rhx.conv2d(&wq, bq.as_ref(), stride, padding, [1, 1], 1);
    // h + z·(q − h), the tensor formulation's order, in the candidate's buffer.
    let mut q = q.tanh_();
    let mut q = q.g_sub_(&th);
    let mut q = q.g_mul_(&z);
    let out = q.g_add_(&th);
    Some(from_tch(out))
}
