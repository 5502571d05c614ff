//! The main job (`lear localize`): an event camera's refined 6-DoF pose for every frame of a
//! sequence, against the sequence's LiDAR map, from initial poses given per frame or from its
//! own previous estimates (closed-loop tracking). Frames are built on the fly from the raw
//! sequence (M3ED layout, real or simulated) through `lear-data`'s sample builder, the one
//! training and `lear eval` use, so no prepare step is needed and the inputs cannot drift from
//! the training inputs (lear-reference.md §4–§9).
//!
//! Module map (one idea per module):
//! - [`model`]: [`Model`], the network from the default model, a model folder or file, or a
//!   training checkpoint, with its [`ModelCard`]; [`export_model`].
//! - [`refine`]: [`FrameRefiner`], one frame from an initial pose to a refined pose.
//! - [`track`]: the constant-velocity model and the lock monitor of closed-loop tracking.
//! - [`run`](mod@run): [`localize`], the job over a sequence; the init-pose sources.
//! - [`tum`]: trajectories in the TUM format.
//! - [`report`]: `refined.tum`, `initial.tum`, `gt.tum`, `errors.csv`, `summary.json`,
//!   `trajectory.png`.
//! - [`error`]: [`LocalizeError`].
//!
//! ```no_run
//! use std::ops::ControlFlow;
//! use lear_localize::{InitPoses, LocalizeRequest, Model, ModelSource, RefineOptions, localize, open_sequence};
//! # fn main() -> lear_localize::error::Result<()> {
//! let device = burn::tensor::Device::flex();
//! let model = Model::load(&ModelSource::Default, &device)?;
//! let request = LocalizeRequest {
//!     sequence: "runs/indoor".into(),
//!     name: None,
//!     camera: lear_data::Camera::Left,
//!     init: InitPoses::Track { start: None, range: Default::default(), seed: 0, lock: Default::default() },
//!     refine: RefineOptions::default(),
//!     keep_iterations_of: Vec::new(),
//! };
//! let frames = open_sequence(&request, &model)?;
//! let output = localize(&model, &frames, &request, "track".as_ref(), &device, &mut |_, _, _| ControlFlow::Continue(()))?;
//! println!("{} frames, lock lost at {:?}", output.frames.len(), output.lost_at);
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod backend;
pub mod error;
pub mod model;
pub mod refine;
pub mod report;
pub mod run;
pub mod track;
pub mod tum;

pub use backend::Backend;
pub use error::LocalizeError;
pub use model::{Model, ModelCard, ModelSource, default_model_dir, export_model};
pub use refine::{FrameInput, FrameRefiner, RefineOptions, Refined, refine_frame};
pub use run::{FrameStatus, InitPoses, LocalizeOutput, LocalizeRequest, LocalizedFrame, localize, open_sequence};
pub use track::{ConstantVelocity, Convergence, LockMonitor, LockOptions, Probe};
