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

use burn::tensor::Tensor;

use crate::gru_input::{Offset, PassOperands};
use crate::kernels::libtorch::tensor::{from_tch, tch_of};

/// `weight` ∗ `x` + `offset` (stride 1, symmetric `padding`) in LibTorch, the map offset added
/// in place; `None` when an operand is not a plain LibTorch tensor.
fn conv_offset(
    x: &tch::Tensor,
    weight: &Tensor<4>,
    offset: &Offset,
    padding: [usize; 2],
) -> Option<tch::Tensor> {
    let weight = tch_of(weight)?;
    let padding = [padding[0] as i64, padding[1] as i64];
    match offset {
        Offset::Bias(bias) => {
            let bias = match bias {
                Some(b) => Some(tch_of(b)?),
                None => None,
            };
            Some(x.conv2d(&weight, bias.as_ref(), [1, 1], padding, [1, 1], 1))
        }
        Offset::Map(map) => {
            let map = tch_of(map)?;
            let mut y = x.conv2d::<&tch::Tensor>(&weight, None, [1, 1], padding, [1, 1], 1);
            if y.size() != map.size() {
                return None;
            }
            Some(y.g_add_(&map))
        }
    }
}

/// One GRU pass `h ← (1 − z)·h + z·q` with [z, r] = σ(gates ∗ [h, x] + offset),
/// q = tanh(q ∗ [r·h, x] + offset) (`pass`); `None` when the tensors are not plain LibTorch
/// tensors (the caller runs the tensor formulation).
pub(crate) fn gru_pass(pass: &PassOperands, h: &Tensor<4>, x: &Tensor<4>) -> Option<Tensor<4>> {
    let (th, tx) = (tch_of(h)?, tch_of(x)?);
    let hidden = th.size()[1];
    let hx = tch::Tensor::cat(&[&th, &tx], 1);
    let mut gates = conv_offset(&hx, &pass.gates_weight, &pass.gates_offset, pass.padding)?;
    let gates = gates.sigmoid_();
    let (z, r) = (gates.narrow(1, 0, hidden), gates.narrow(1, hidden, hidden));
    let rhx = tch::Tensor::cat(&[&r * &th, tx], 1);
    let mut q = conv_offset(&rhx, &pass.q_weight, &pass.q_offset, pass.padding)?;
    // h + z·(q − h), the tensor formulation's order, in the candidate's buffer.
    let mut q = q.tanh_();
    let mut q = q.g_sub_(&th);
    let mut q = q.g_mul_(&z);
    let out = q.g_add_(&th);
    Some(from_tch(out))
}
