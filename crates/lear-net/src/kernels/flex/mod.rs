//! Fast paths on plain f32 Flex tensors (inference); see [`crate::kernels`].

pub(crate) mod conv;
pub(crate) mod gru;
pub(crate) mod lookup;
pub(crate) mod tensor;
pub(crate) mod upsample;
