//! What every Flex fast path needs to read and make plain f32 tensors (inference): the Flex
//! primitive of a tensor that qualifies, its elements in row-major order, and a new tensor
//! written plane by plane without a zero-fill first.

use burn::tensor::{DType, Tensor, TensorData};
use burn_flex::{Flex, FlexTensor};
use rayon::prelude::*;

/// The Flex primitive of a plain f32 tensor, or `None` for any other tensor: another dtype, an
/// autodiff tensor (training: the caller runs burn's differentiable operations) or another
/// backend.
pub(crate) fn plain<const D: usize>(t: &Tensor<D>) -> Option<FlexTensor> {
    if t.dtype() != DType::F32 || t.device().is_autodiff() {
        return None;
    }
    t.clone().try_into_primitive::<Flex>().ok()
}

/// The tensor's elements in row-major order (copied only when the layout is not plain).
pub(crate) fn contiguous_f32(tensor: &FlexTensor) -> std::borrow::Cow<'_, [f32]> {
    match tensor.layout().contiguous_offsets() {
        Some((start, end)) => std::borrow::Cow::Borrowed(&tensor.storage::<f32>()[start..end]),
        None => {
            let plain = tensor.to_contiguous();
            let (start, end) = plain.layout().contiguous_offsets().unwrap_or((0, 0));
            std::borrow::Cow::Owned(plain.storage::<f32>()[start..end].to_vec())
        }
    }
}

/// A Flex tensor of `shape` holding `data` (row-major).
pub(crate) fn from_vec<const D: usize>(data: Vec<f32>, shape: [usize; D]) -> Tensor<D> {
    Tensor::from_primitive::<Flex>(FlexTensor::from_data(TensorData::new(data, shape)))
}

/// A new buffer of `len` elements written plane by plane in parallel: `write(p, out_plane)`
/// must initialise every element of plane `p` (`len` must be a multiple of `plane`). One write
/// pass and no zero-fill first: at these activation sizes the zero-fill of a fresh buffer is a
/// pass of its own.
pub(crate) fn fill_planes(
    len: usize,
    plane: usize,
    write: impl Fn(usize, &mut [std::mem::MaybeUninit<f32>]) + Sync,
) -> Vec<f32> {
    assert!(
        plane > 0 && len.is_multiple_of(plane),
        "fill_planes: {len} elements are not whole planes of {plane}"
    );
    let mut out = Vec::with_capacity(len);
    out.spare_capacity_mut()[..len]
        .par_chunks_mut(plane)
        .enumerate()
        .for_each(|(p, dst)| write(p, dst));
    // SAFETY: the chunks cover the first `len` elements and `write` initialises every element of
    // its chunk (its contract: every caller writes one value per element).
    unsafe { out.set_len(len) };
    out
}
