//! Fast paths on LibTorch tensors (inference, the `tch` feature); see [`crate::kernels`].

pub(crate) mod conv;
pub(crate) mod gru;
pub(crate) mod lookup;
pub(crate) mod tensor;
