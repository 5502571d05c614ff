//! What every LibTorch fast path needs: the LibTorch tensor behind a burn tensor that
//! qualifies (inference), and a burn tensor around a LibTorch result.
#![allow(deprecated)] // burn-tch is deprecated in burn 0.22 but is our LibTorch (GPU) path

use burn::backend::LibTorch;
use burn::backend::libtorch::TchTensor;
use burn::tensor::Tensor;

/// The LibTorch tensor behind a plain burn tensor, or `None` for an autodiff tensor (training:
/// the caller runs burn's differentiable operations) or another backend.
pub(crate) fn tch_of<const D: usize>(t: &Tensor<D>) -> Option<tch::Tensor> {
    if t.device().is_autodiff() {
        return None;
    }
    t.clone()
        .try_into_primitive::<LibTorch>()
        .ok()
        .map(|p| p.tensor)
}

/// A burn tensor around a LibTorch tensor.
pub(crate) fn from_tch<const D: usize>(t: tch::Tensor) -> Tensor<D> {
    Tensor::from_primitive::<LibTorch>(TchTensor::new(t))
}
