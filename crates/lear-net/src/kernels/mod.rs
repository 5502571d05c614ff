//! The backend fast paths of inference: the hot operations of the networks written directly on
//! one backend's tensors, each bit-identical to (or, for the convolution, a re-summed form of)
//! the generic burn operation it replaces. The model blocks call them on plain (not autodiff)
//! tensors of their backend and fall back to burn's generic operation otherwise (training,
//! another backend), so gradients always come from burn.
//!
//! - [`flex`]: pure-Rust Flex tensors: im2col convolution, the SepConvGRU pass, the correlation
//!   lookup, convex upsampling, and the tensor access they share.
//! - [`libtorch`]: LibTorch tensors (the `tch` feature): fused convolution + ReLU, the in-place
//!   SepConvGRU pass, LibTorch's grid-sample lookup, and the tensor access they share.

#[cfg(feature = "flex")]
pub(crate) mod flex;
#[cfg(feature = "tch")]
pub(crate) mod libtorch;
