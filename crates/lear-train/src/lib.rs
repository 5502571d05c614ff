//! Training and evaluation of EVLoc, LEAR and the ablations (lear-reference.md §3, §9, §10):
//! the losses, the optimiser recipe, a training loop that stops and resumes at any step, the
//! evaluation metrics with the official translation metric's bias fixed beside it, and the
//! figures.
//!
//! Module map (one idea per module):
//! - [`config`]: [`TrainConfig`], the run's TOML file; every default the official one.
//! - [`loss`]: the flow sequence loss and the edge sequence loss (§3), the total.
//! - [`schedule`]: PyTorch's linear OneCycle in closed form (§10).
//! - [`clip`]: global gradient-norm clipping (`clip_grad_norm_`).
//! - [`batch`]: samples as network tensors and loss targets.
//! - [`model`]: [`FlowNet`], what training and evaluation need of each network.
//! - [`checkpoint`]: the run folder, atomic checkpoints, the best checkpoint.
//! - [`metrics_log`]: the per-step and per-validation CSV logs.
//! - [`train`](mod@train): the loop.
//! - [`eval`]: per-frame metrics, Flow2Pose, the summary (§9).
//! - [`report`]: `frames.csv`, `summary.json` and the Table I layout.
//! - [`eval_run`]: `lear eval`'s job: checkpoint, split, evaluation, files.
//! - [`eval_figures`]: an evaluation's figures.
//! - [`figures`]: trajectory, flow and edge maps per iteration, training curves (PNG).
//! - [`ablation`]: `lear ablation`, the Table II analogue.
//! - [`bench_step`]: the training-step benchmark.
//! - [`error`]: [`TrainError`].
//!
//! Choices against burn (style.md §3): burn's `AdamW` is PyTorch's AdamW (same decoupled decay
//! and ε placement; the tests check one update against the formula) and is used with every
//! hyper-parameter written out (burn's ε default is 1e-5). Its `GradientClipping::Norm` clips
//! each parameter separately, so [`clip`] implements the global norm. Its sequential linear
//! scheduler cannot end the warm-up at PyTorch's fractional step, so [`schedule`] is the closed
//! form (equal to burn's where the step is whole). burn-train's `Learner` resumes only at epoch
//! boundaries; [`train`](mod@train) explains the loop written instead.
#![warn(missing_docs)]

pub mod ablation;
pub mod batch;
pub mod bench_step;
pub mod checkpoint;
pub mod clip;
pub mod config;
pub mod error;
pub mod eval;
pub mod eval_figures;
pub mod eval_run;
pub mod figures;
pub mod loss;
pub mod metrics_log;
pub mod model;
pub mod report;
pub mod schedule;
pub mod train;

pub use config::{Arch, EdgeLossKind, NetSize, TrainConfig};
pub use error::TrainError;
pub use eval::{EvalOptions, FlowSource, FrameIterations, FrameResult, Summary, evaluate, evaluate_sample, summarise};
pub use model::FlowNet;
pub use train::{Event, StepStats, TrainOutcome, train};
