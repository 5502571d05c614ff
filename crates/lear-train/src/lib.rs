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
//!
//! The official recipe's learning rates over a run, and the flow sequence loss of two
//! predictions:
//!
//! ```
//! use burn::tensor::{Device, Tensor};
//! use lear_train::TrainConfig;
//! use lear_train::loss::{FlowTargets, flow_sequence_loss};
//! use lear_train::schedule::OneCycle;
//!
//! // 10 000 steps, OneCycle over T = 10 100: from 4e-5 / 25 up to 4e-5 at 5 % of T, then down.
//! let config = TrainConfig::default();
//! let schedule = OneCycle::new(&config.optimizer, config.steps);
//! assert_eq!(schedule.lr(0), 4e-5 / 25.0);
//! assert!((schedule.lr(504) - 4e-5).abs() < 1e-15 && schedule.lr(10_099) < 1e-9);
//! // GT flow (1, 0) px on an 8×8 image; predictions 0 then exact: loss γ·EPE₁ + EPE₂ = 0.8.
//! let device = Device::flex();
//! let gt: Vec<f32> = [vec![1.0; 64], vec![0.0; 64]].concat();
//! let targets = FlowTargets::new(gt, 1, 8, 8, config.loss.max_flow, &device);
//! let preds = [Tensor::<4>::zeros([1, 2, 8, 8], &device), targets.flow.clone()];
//! let (loss, epe) = flow_sequence_loss(&preds, &targets, config.loss.gamma);
//! assert!((loss.into_scalar::<f32>() - 0.8).abs() < 1e-5);
//! assert_eq!(epe.into_scalar::<f32>(), 0.0); // the last prediction's end-point error
//! ```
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
