//! EVLoc and LEAR networks in burn 0.22 (backend-free `Tensor`/`Device` API), official
//! checkpoint import and formula weights for parity tests.
//!
//! Module map (one idea per module; each cites the lear-reference.md section it implements):
//! - [`config`]: [`NetConfig`], every width and count (defaults = the paper's), input checks (§2.9).
//! - [`conv`]: Conv2d constructors with PyTorch's initialisation (§2.1).
//! - [`extractor`]: [`ResidualBlock`], [`BasicEncoder`] with instance / batch / no norm (§2.1).
//! - [`corr`]: all-pairs correlation, pyramid and the fast windowed lookup (§2.5).
//! - [`update`]: motion encoder, [`SepConvGRU`], flow head, mask head, [`BasicUpdateBlock`] (§2.4).
//! - [`upsample`]: convex ×8 upsampling (§2.6).
//! - [`warp`]: validity-masked backward warp (§2.7).
//! - [`sampling`]: `coords_grid` and RAFT's `bilinear_sampler`.
//! - [`evloc`]: [`BackboneEvent`], the EVLoc network, its inference API (§2.2).
//! - [`formula`]: the parity fixture's formula weights, applied to any module by name.
//! - [`import`]: official `.pth` import through burn's `PytorchStore` (§2.11 key mapping).
//! - [`weights`]: our own model files (burnpack + architecture and config metadata).
//! - [`error`]: [`NetError`].
#![warn(missing_docs)]

pub mod config;
pub mod conv;
pub mod corr;
pub mod error;
pub mod evloc;
pub mod extractor;
pub mod formula;
pub mod import;
pub mod sampling;
pub mod update;
pub mod upsample;
pub mod warp;
pub mod weights;

pub use config::NetConfig;
pub use corr::CorrPyramid;
pub use error::NetError;
pub use evloc::{BackboneEvent, Encoded, FlowOutput, IterOutput, IterState, Recurrence};
pub use formula::{apply_formula, formula_values};
pub use import::{EVLOC_KEYS, ImportReport, KeyMapping, evloc_official_key, import_pytorch};
pub use weights::{load_evloc, save_evloc};
pub use extractor::{BasicEncoder, BasicEncoderConfig, NormFn, ResidualBlock, ResidualBlockConfig};
pub use sampling::{bilinear_sampler, coords_grid};
pub use update::{BasicMotionEncoder, BasicUpdateBlock, FlowHead, MaskHead, SepConvGRU, SepConvGRUConfig, UpdateOutput};
pub use upsample::convex_upsample;
pub use warp::warp;
