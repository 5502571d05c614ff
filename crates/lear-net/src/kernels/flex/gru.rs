//! One SepConvGRU pass (lear-reference.md §2.4) for plain f32 Flex tensors (inference), with
//! the gate arithmetic fused around the two convolutions:
//!
//! 1. `[h, v]` is written once and convolved by the stacked update/reset gates;
//! 2. `[σ(r)·h, v]` is written in one pass from the gate output, and convolved by the candidate;
//! 3. `h + σ(z)·(tanh(q) − h)` is written in one pass.
//!
//! v is the GRU input or, for a prepared GRU, its varying part (`gru_input`); the convolutions
//! start from their offsets (bias or the fixed input's precomputed contribution).
//!
//! Why it exists: as tensor operations the pass is eleven full-size temporaries (two concats, the
//! gate slices, two sigmoids, a product, tanh and the blend), 5–6 % of an EVLoc forward on Flex.
//! The activations are burn-flex's own formulas (its numerically stable sigmoid, `f32::tanh`).
//! Autodiff tensors (training) and other backends take the tensor formulation in `update`.

use burn::tensor::Tensor;

use crate::kernels::flex::conv::try_conv2d_offset;
use crate::kernels::flex::tensor::{contiguous_f32, fill_planes, from_vec, plain};
use crate::gru_input::PassOperands;

/// burn-flex's sigmoid: 1/(1 + e^−x) for x ≥ 0, e^x/(1 + e^x) below (no overflow either side).
#[inline]
fn sigmoid(x: f32) -> f32 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

/// Writes plane (sample b, channel c < hidden) of a `[first, x]` concatenation.
type FirstPlanes<'a> = dyn Fn(usize, usize, &mut [std::mem::MaybeUninit<f32>]) + Sync + 'a;

/// One GRU pass `h ← (1 − z)·h + z·q` with [z, r] = σ(gates ∗ [h, x] + offset),
/// q = tanh(q ∗ [r·h, x] + offset) (`pass`); `None` when the tensors are not plain f32 Flex
/// tensors (the caller runs the tensor formulation).
pub(crate) fn gru_pass(pass: &PassOperands, h: &Tensor<4>, x: &Tensor<4>) -> Option<Tensor<4>> {
    let (h_prim, x_prim) = (plain(h)?, plain(x)?);
    let (hs, xs) = (contiguous_f32(&h_prim), contiguous_f32(&x_prim));
    let [batch, hidden, height, width] = h.dims();
    let [_, inputs, _, _] = x.dims();
    let plane = height * width;
    if plane == 0 || x.dims() != [batch, inputs, height, width] {
        return None;
    }
    let cat = hidden + inputs;
    // [h, x] per sample: plane c < hidden from h, the rest from x.
    let concat = |first: &FirstPlanes| {
        fill_planes(batch * cat * plane, plane, |p, dst| {
            let (b, c) = (p / cat, p % cat);
            if c < hidden {
                first(b, c, dst);
            } else {
                let src = &xs[(b * inputs + c - hidden) * plane..][..plane];
                dst.iter_mut().zip(src).for_each(|(d, &s)| _ = d.write(s));
            }
        })
    };
    let hx = concat(&|b, c, dst| {
        let src = &hs[(b * hidden + c) * plane..][..plane];
        dst.iter_mut().zip(src).for_each(|(d, &s)| _ = d.write(s));
    });
    let gates = try_conv2d_offset(
        pass.padding,
        pass.gates_weight.clone(),
        &pass.gates_offset,
        from_vec(hx, [batch, cat, height, width]),
    )
    .ok()?;
    if gates.dims() != [batch, 2 * hidden, height, width] {
        return None;
    }
    let gates_prim = plain(&gates)?;
    let gates = contiguous_f32(&gates_prim); // [B, 2·hidden, H, W]: z planes, then r planes
    let gate = |b: usize, c: usize| &gates[(b * 2 * hidden + c) * plane..][..plane];
    let rhx = concat(&|b, c, dst| {
        let (r, hv) = (
            gate(b, hidden + c),
            &hs[(b * hidden + c) * plane..][..plane],
        );
        for ((d, &r), &hv) in dst.iter_mut().zip(r).zip(hv) {
            d.write(sigmoid(r) * hv);
        }
    });
    let q = try_conv2d_offset(
        pass.padding,
        pass.q_weight.clone(),
        &pass.q_offset,
        from_vec(rhx, [batch, cat, height, width]),
    )
    .ok()?;
    let q_prim = plain(&q)?;
    let q = contiguous_f32(&q_prim);
    let out = fill_planes(batch * hidden * plane, plane, |p, dst| {
        let (b, c) = (p / hidden, p % hidden);
        let (z, hv, q) = (
            gate(b, c),
            &hs[p * plane..][..plane],
            &q[p * plane..][..plane],
        );
        for (((d, &z), &hv), &q) in dst.iter_mut().zip(z).zip(hv).zip(q) {
            // (1 − z)·h + z·q as h + z·(q − h), the tensor formulation's order.
            d.write(hv + sigmoid(z) * (q.tanh() - hv));
        }
    });
    Some(from_vec(out, [batch, hidden, height, width]))
}
