//! EVLoc and LEAR networks in burn 0.22 (backend-free `Tensor`/`Device` API), official
//! checkpoint import and formula weights for parity tests.
//!
//! Module map (one idea per module; each cites the lear-reference.md section it implements):
//! - [`config`]: [`NetConfig`], every width and count (defaults = the paper's), input checks (§2.9).
//! - [`conv`]: Conv2d constructors with PyTorch's initialisation (§2.1).
//! - [`norm_act`]: ReLU(norm(x)) and the residual ReLU(a + b), fused per backend (§2.1).
//! - [`extractor`]: [`ResidualBlock`], [`BasicEncoder`] with instance / batch / no norm (§2.1).
//! - [`corr`]: all-pairs correlation, pyramid and the fast windowed lookup (§2.5).
//! - [`update`]: motion encoder, [`SepConvGRU`], flow head, mask head, [`BasicUpdateBlock`] (§2.4).
//! - [`gru_input`]: a GRU pass's operands, and their split at the input no iteration changes
//!   ([`PreparedGru`]: the context's share of every GRU convolution computed once per forward).
//! - [`upsample`]: convex ×8 upsampling (§2.6).
//! - [`warp`](mod@warp): validity-masked backward warp (§2.7).
//! - [`sampling`]: `coords_grid` and RAFT's `bilinear_sampler`.
//! - [`edge`]: the HED VGG trunk, [`DecoderEdge`] (with its fixed side maps reused over the
//!   iterations) and HEAD's [`EdgeDetector`] (§2.3.1, §2.3.4, §2.8).
//! - [`fusion`]: [`EncoderEdgeFusion`], LEAR's CFF depth encoder (§2.3.1).
//! - [`lear`]: [`BackboneEdgeFF`], the LEAR network with IFR, and the CFF-only ablation (§2.3, §1.3).
//! - [`ablation`]: [`BackboneEdge`], the HED-in-front baselines: Direct Mask and HEAD's edge concat (§1.3, §2.8).
//! - [`evloc`]: [`BackboneEvent`], the EVLoc network, its inference API (§2.2).
//! - [`formula`]: the parity fixture's formula weights, applied to any module by name.
//! - [`import`]: official `.pth` import through burn's `PytorchStore` (§2.11 key mapping).
//! - [`weights`]: our own model files (burnpack + architecture and config metadata).
//! - [`error`]: the crate's error type, [`NetError`].
//!
//! Backend fast paths (private; inference only, i.e. tensors that are not on an autodiff
//! device; training and every other case use the differentiable tensor formulation beside them,
//! which the unit tests compare them with):
//! - Flex (`flex` feature): `kernels::flex::conv` (tiled im2col + gemm convolution), `kernels::flex::gru` (the fused
//!   SepConvGRU pass), `kernels::flex::lookup` (the correlation lookup, bit-identical), `kernels::flex::upsample`
//!   (convex upsampling), all on `kernels::flex::tensor`'s plain-tensor helpers, [`conv::forward_relu`] (ReLU on each output tile); [`norm_act`] (norm + ReLU, residual + ReLU in one pass).
//! - LibTorch (`tch` feature): `kernels::libtorch::conv` (convolution + in-place ReLU), `kernels::libtorch::lookup` (native grid sampling, as the official code),
//!   `kernels::libtorch::gru` (in-place gate arithmetic), on `kernels::libtorch::tensor`'s helpers; [`norm_act`] (LibTorch's fused norm kernels).
//!
//! The tiny EVLoc on the Flex CPU backend, one inference pass on a 64×48 depth input and event
//! frame:
//!
//! ```
//! use burn::tensor::{Device, Tensor};
//! use lear_net::{BackboneEvent, NetConfig};
//! # fn main() -> Result<(), lear_net::NetError> {
//! let device = Device::flex();
//! let model = BackboneEvent::new(&NetConfig::tiny(), &device)?; // random initial weights
//! // Depth input [B, 1, H, W] (Z / max depth) and event frame [B, 2, H, W] (ON, OFF), in [0, 1].
//! let depth = Tensor::<4>::zeros([1, 1, 48, 64], &device);
//! let event = Tensor::<4>::zeros([1, 2, 48, 64], &device);
//! // 24 update iterations, as at test time; keep only the last flow.
//! let output = model.forward(depth, event, 24, false)?;
//! assert_eq!(output.flow_up.dims(), [1, 2, 48, 64]); // (Δu, Δv) per depth pixel, px
//! assert_eq!(output.flow8.dims(), [1, 2, 6, 8]); // the 1/8-resolution flow
//! # Ok(()) }
//! ```
#![warn(missing_docs)]
// The backend fast paths return `Err(input)` to hand the untouched input tensor back to the
// generic path; boxing it would cost an allocation on every call of the hot path.
#![allow(clippy::result_large_err)]

pub mod ablation;
pub mod config;
pub mod conv;
pub mod corr;
pub mod edge;
pub mod error;
pub mod evloc;
pub mod extractor;
pub mod formula;
pub mod fusion;
pub mod gru_input;
pub mod import;
mod kernels;
pub mod lear;
pub mod norm_act;
pub mod sampling;
pub mod update;
pub mod upsample;
pub mod warp;
pub mod weights;

pub use ablation::{BackboneEdge, EdgeGuidance, EdgeGuidedOutput};
pub use config::{ImageInput, NetConfig};
pub use corr::CorrPyramid;
pub use edge::{
    DecoderEdge, DecoderEdgeConfig, EdgeDetector, EdgeDetectorConfig, EdgeFeatures,
    FixedSideOutputs,
};
pub use error::NetError;
pub use evloc::{BackboneEvent, Encoded, FlowOutput, IterOutput, IterState, Recurrence};
pub use extractor::{BasicEncoder, BasicEncoderConfig, NormFn, ResidualBlock, ResidualBlockConfig};
pub use formula::{apply_formula, formula_values};
pub use fusion::EncoderEdgeFusion;
pub use gru_input::PreparedGru;
pub use import::{EVLOC_KEYS, ImportReport, KeyMapping, evloc_official_key, import_pytorch};
pub use lear::{
    BackboneEdgeFF, EdgeUpdateBlock, LearConfig, LearEncoded, LearIterOutput, LearOutput,
    LEAR_ARCH, LearRecurrence, LearState, import_lear, load_lear, save_lear,
};
pub use sampling::{bilinear_sampler, coords_grid};
pub use update::{
    BasicMotionEncoder, BasicUpdateBlock, FlowHead, MaskHead, SepConvGRU, SepConvGRUConfig,
    UpdateOutput,
};
pub use upsample::convex_upsample;
pub use warp::warp;
pub use weights::{load_evloc, save_evloc};

/// The device the unit tests run on: Flex by default; LibTorch on the CPU when built with
/// `tch` and `LEAR_TEST_DEVICE=tch` (or when Flex is not built).
#[cfg(test)]
pub(crate) fn test_device() -> burn::tensor::Device {
    #[cfg(feature = "tch")]
    if std::env::var("LEAR_TEST_DEVICE").as_deref() == Ok("tch") || cfg!(not(feature = "flex")) {
        #[allow(deprecated)] // burn-tch is deprecated in 0.22 but is our GPU path
        return burn::tensor::Device::libtorch();
    }
    #[cfg(feature = "flex")]
    return burn::tensor::Device::flex();
    #[cfg(not(feature = "flex"))]
    unreachable!("lear-net needs the `flex` or the `tch` feature")
}
