//! The training loop (lear-reference.md §10): AdamW, the OneCycle schedule, global-norm
//! clipping, the sequence losses, validation on the validation split (never the test split),
//! the best checkpoint by validation pose score, and exact resume.
//!
//! Why our own loop and not burn-train's `Learner`: the Learner checkpoints and resumes at
//! epoch boundaries and draws batches through burn's dataset API, while a run here must stop
//! and resume at any step (sessions end; epochs of a large dataset are hours long) with the
//! batches of [`lear_data::Loader`], whose draws are a function of (seed, epoch, sample). The
//! loop is short; what it relies on is burn's: `AdamWConfig` (checked against PyTorch's update
//! in the tests), `GradientsParams`, burnpack records with parameter ids.

use std::collections::HashMap;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::Instant;

use burn::optim::{AdamWConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::Device;
use lear_data::{Camera, Dataset, DatasetDescription, Draw, FrameRef, Loader, LoaderConfig, SequenceSplit, Targets};
use lear_net::{BackboneEdge, BackboneEdgeFF, BackboneEvent};

use crate::batch::make_batch;
use crate::checkpoint::{CheckpointState, RunDir, STATE_FORMAT, load_optimizer, read_checkpoint_config, read_state, write_checkpoint, write_file};
use crate::clip::clip_grad_norm;
use crate::config::{Arch, TrainConfig};
use crate::error::{Result, TrainError};
use crate::eval::{EvalOptions, Summary, evaluate, summarise};
use crate::loss::{EdgeSkip, step_loss};
use crate::metrics_log::{CsvLog, cell};
use crate::model::{FlowNet, load_weights};
use crate::schedule::OneCycle;

/// The columns of `metrics.csv`.
pub const METRICS_COLUMNS: [&str; 12] =
    ["step", "epoch", "loss", "flow_loss", "edge_loss", "epe", "lr", "grad_norm", "forward_ms", "backward_ms", "optim_ms", "edge_skipped"];

/// The columns of `val.csv`.
pub const VAL_COLUMNS: [&str; 13] = [
    "step",
    "frames",
    "failures",
    "epe_median",
    "median_trans_cm",
    "median_rot_deg",
    "mean_trans_cm",
    "mean_rot_deg",
    "legacy_median_trans_cm",
    "init_median_trans_cm",
    "init_median_rot_deg",
    "pose_score",
    "best",
];

/// Seed offset of the validation draws (fixed per run, so every validation sees the same
/// initial poses).
const VAL_SEED: u64 = 0x5641_4C00;

/// One training step's numbers.
#[derive(Clone, Debug)]
pub struct StepStats {
    /// Steps completed, this one included.
    pub step: usize,
    /// The epoch the step's batch came from.
    pub epoch: usize,
    /// Total loss.
    pub loss: f64,
    /// Flow sequence loss.
    pub flow_loss: f64,
    /// ℓ_N of the edge loss (NaN without an edge term).
    pub edge_loss: f64,
    /// Training EPE of the last iteration, px.
    pub epe: f64,
    /// Learning rate the step ran at.
    pub lr: f64,
    /// Gradient norm before clipping.
    pub grad_norm: f64,
    /// Forward pass and losses, ms.
    pub forward_ms: f64,
    /// Backward pass, ms.
    pub backward_ms: f64,
    /// Clipping and the AdamW update, ms.
    pub optim_ms: f64,
    /// Why the edge term was left out, if it was.
    pub edge_skipped: Option<EdgeSkip>,
    /// Why the weights were not updated (a loss or gradient norm that is not finite), if so.
    pub nonfinite: Option<String>,
}

/// What the loop reports as it goes.
pub enum Event<'a> {
    /// The loop starts at `first_step` of `steps`.
    Started {
        /// Steps already done (a resumed run).
        first_step: usize,
        /// The run's length.
        steps: usize,
        /// Training frames.
        train_frames: usize,
        /// Validation frames used.
        val_frames: usize,
    },
    /// A step finished.
    Step(&'a StepStats),
    /// A validation finished.
    Validated {
        /// After this many steps.
        step: usize,
        /// Its numbers.
        summary: &'a Summary,
        /// Whether it is the best so far.
        best: bool,
    },
    /// A checkpoint was written.
    Checkpoint {
        /// After this many steps.
        step: usize,
        /// Its folder.
        path: &'a std::path::Path,
    },
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainOutcome {
    /// Steps completed (the run's length).
    pub steps: usize,
    /// Steps this call ran (fewer after a resume).
    pub ran: usize,
    /// The best validation pose score and its step.
    pub best: Option<(f64, usize)>,
    /// Batches whose edge term was skipped over the whole run.
    pub edge_skipped: u64,
}

/// Opens the run's dataset: `data` under `description`, or every prepared sequence of `data`
/// split temporally; the event camera's files, or the RGB camera's for a run on RGB frames.
pub fn open_dataset(config: &TrainConfig) -> Result<Dataset> {
    let data = config
        .data
        .as_ref()
        .ok_or_else(|| TrainError::Field { path: "config".into(), field: "data".into(), what: "no prepared dataset given (`data = ...` or --data DIR)".into() })?;
    let image = config.image();
    let description = match &config.description {
        Some(path) => DatasetDescription::read(path)?,
        None => DatasetDescription::all_in_camera(data, SequenceSplit::Temporal, Camera::for_image(image))?,
    };
    Ok(Dataset::open_images(data, description, image)?)
}

/// At most `n` frames of `frames`, evenly spaced (all when `n` is 0 or not smaller).
pub fn spread(frames: &[FrameRef], n: usize) -> Vec<FrameRef> {
    if n == 0 || n >= frames.len() {
        return frames.to_vec();
    }
    (0..n).map(|i| frames[i * frames.len() / n]).collect()
}

/// The loader of the validation frames: centre crop, seeded initial poses, GT.
pub fn val_loader(dataset: &Dataset, frames: &[FrameRef], config: &TrainConfig) -> Result<Loader> {
    let loader = LoaderConfig {
        batch_size: 1,
        seed: config.seed ^ VAL_SEED,
        epoch: 0,
        workers: config.workers,
        prefetch: 2,
        sample: config.sample_options(),
        targets: Targets::Training,
        draw: Draw::Eval { init_poses: HashMap::new(), fallback: config.perturbation.range() },
    };
    Ok(Loader::new(dataset, frames, loader)?)
}

/// Trains `config.arch` into the run folder `run` on `device` (a plain device; the loop runs
/// on its autodiff twin). With `resume`, continues from the latest checkpoint (a run folder
/// without one starts afresh); without it, a folder that already has checkpoints is refused.
///
/// `on_event` sees every step, validation and checkpoint; returning `ControlFlow::Break` stops
/// the run there (as a kill would: what is not checkpointed is redone by a resume).
pub fn train(config: &TrainConfig, run: &RunDir, resume: bool, device: &Device, on_event: &mut dyn FnMut(Event) -> ControlFlow<()>) -> Result<TrainOutcome> {
    config.validate(&run.config())?;
    match config.arch {
        Arch::Evloc | Arch::Oracle | Arch::I2dloc => train_with::<BackboneEvent>(config, run, resume, device, on_event),
        Arch::Lear | Arch::Cff => train_with::<BackboneEdgeFF>(config, run, resume, device, on_event),
        Arch::DirectMask => train_with::<BackboneEdge>(config, run, resume, device, on_event),
    }
}

/// The configuration keys a resumed run must share with the original: all but where the data
/// is, where the run is, how many loader threads build it (none changes a result) and the
/// initial weights (the checkpoint holds the weights now).
fn resume_identity(config: &TrainConfig) -> TrainConfig {
    // `image` absent is the arch's image: a run resumed with it spelled out is the same run.
    TrainConfig { data: None, description: None, out: None, workers: 1, init_weights: None, max_nonfinite_steps: 0, image: Some(config.image()), ..config.clone() }
}

fn adamw(config: &TrainConfig) -> ModuleOptimizer {
    let o = &config.optimizer;
    AdamWConfig::new()
        .with_beta_1(o.beta1 as f32)
        .with_beta_2(o.beta2 as f32)
        .with_epsilon(o.epsilon as f32)
        .with_weight_decay(o.weight_decay as f32)
        .init()
}

fn train_with<M: FlowNet>(config: &TrainConfig, run: &RunDir, resume: bool, device: &Device, on_event: &mut dyn FnMut(Event) -> ControlFlow<()>) -> Result<TrainOutcome> {
    let dataset = open_dataset(config)?;
    let train_frames = dataset.frames(lear_data::Split::Train).to_vec();
    if train_frames.is_empty() {
        return Err(TrainError::Invalid { path: config.data.clone().unwrap_or_default(), what: "the dataset has no training frames".into() });
    }
    let val_frames = spread(dataset.frames(lear_data::Split::Val), config.val_frames);
    if val_frames.is_empty() {
        tracing::warn!("the dataset has no validation frames: no validation, no best checkpoint");
    }
    std::fs::create_dir_all(&run.root).map_err(crate::error::io_err("create the run folder", &run.root))?;
    let ad = device.clone().autodiff();

    let latest = run.latest()?;
    let (first_step, model, optim, mut state) = match (resume, latest) {
        (true, Some((step, dir))) => {
            run.recover_best()?;
            let saved = read_checkpoint_config(&dir)?;
            if resume_identity(&saved) != resume_identity(config) {
                return Err(TrainError::Invalid {
                    path: dir.join("config.toml"),
                    what: "the checkpoint was trained with another configuration; resume with the run's own config.toml (only data, description, out and workers may change)".into(),
                });
            }
            let state = read_state(&dir)?;
            if state.step != step {
                return Err(TrainError::Field { path: dir.join("state.toml"), field: "step".into(), what: format!("{} in a folder named for step {step}", state.step) });
            }
            let model = load_weights::<M>(config.arch, config.net, config.image(), &dir.join("model.bpk"), &ad)?;
            let optim = load_optimizer(&dir, adamw(config))?;
            (step, model, optim, state)
        }
        (false, Some((step, _))) => {
            return Err(TrainError::Invalid {
                path: run.root.clone(),
                what: format!("the run folder already has checkpoints (up to step {step}): pass --resume to continue it, or choose another --out"),
            });
        }
        (_, None) => {
            let mut fresh = Trainer::<M>::new(config, device)?;
            if let Some(path) = &config.init_weights {
                fresh.model = crate::checkpoint::load_initial_weights(fresh.model, config, path)?;
                tracing::info!(from = %path.display(), "initial weights loaded");
            }
            (0, fresh.model, fresh.optim, CheckpointState { format: STATE_FORMAT.into(), step: 0, best: None, edge_skipped: 0, nonfinite_skipped: 0 })
        }
    };
    write_file(&run.config(), config.to_toml().as_bytes())?;
    let keep = (first_step > 0).then_some(first_step);
    let mut metrics = CsvLog::open(&run.metrics(), &METRICS_COLUMNS, keep.or(Some(0)))?;
    let mut val_log = CsvLog::open(&run.val(), &VAL_COLUMNS, keep.or(Some(0)))?;
    if on_event(Event::Started { first_step, steps: config.steps, train_frames: train_frames.len(), val_frames: val_frames.len() }).is_break() {
        return Ok(TrainOutcome { steps: first_step, ran: 0, best: state.best, edge_skipped: state.edge_skipped });
    }

    let mut trainer = Trainer { model, optim, config: config.clone(), schedule: OneCycle::new(&config.optimizer, config.steps), device: ad.clone(), last_checkpoint: first_step };
    let per_epoch = train_frames.len().div_ceil(config.batch_size);
    let mut loader: Option<(usize, Loader)> = None;
    for s in first_step..config.steps {
        let (epoch, b) = (s / per_epoch, s % per_epoch);
        if loader.as_ref().is_none_or(|(e, _)| *e != epoch) {
            let loader_config = LoaderConfig {
                batch_size: config.batch_size,
                seed: config.seed,
                epoch: epoch as u64,
                workers: config.workers,
                prefetch: 2,
                sample: config.sample_options(),
                targets: Targets::Training,
                draw: Draw::Train { perturbation: config.perturbation.range(), ramp: config.perturbation.ramp(), augment: config.augment },
            };
            loader = Some((epoch, Loader::starting_at(&dataset, &train_frames, loader_config, b)?));
        }
        let samples = loader
            .as_mut()
            .expect("just made")
            .1
            .next()
            .ok_or_else(|| TrainError::Invalid { path: "loader".into(), what: format!("epoch {epoch} ended before batch {b}") })??;

        let stats = trainer.step(&samples, s, epoch)?;
        if let Some(why) = &stats.nonfinite {
            state.nonfinite_skipped += 1;
            let frames: Vec<String> = samples.iter().map(|x| format!("{} frame {}", x.sequence, x.index)).collect();
            if state.nonfinite_skipped > config.max_nonfinite_steps as u64 {
                return Err(TrainError::Invalid {
                    path: run.root.clone(),
                    what: format!(
                        "{why} at step {} (batch: {}); {} such step(s) in this run, max_nonfinite_steps = {}; the weights were not updated, and the last checkpoint is step {}",
                        s + 1,
                        frames.join(", "),
                        state.nonfinite_skipped,
                        config.max_nonfinite_steps,
                        trainer.last_checkpoint
                    ),
                });
            }
            tracing::warn!(step = s + 1, batch = frames.join(", "), total = state.nonfinite_skipped, "{why}: step skipped, weights not updated");
        }
        if stats.edge_skipped.is_some() {
            state.edge_skipped += 1;
            tracing::warn!(step = s + 1, skip = ?stats.edge_skipped, total = state.edge_skipped, "edge loss skipped for this batch");
        }
        let lr = stats.lr;
        let (grad_norm, forward_ms, backward_ms, optim_ms) = (stats.grad_norm, stats.forward_ms, stats.backward_ms, stats.optim_ms);
        metrics.row(&[
            stats.step.to_string(),
            epoch.to_string(),
            cell(stats.loss),
            cell(stats.flow_loss),
            cell(stats.edge_loss),
            cell(stats.epe),
            format!("{lr:e}"),
            cell(grad_norm),
            format!("{forward_ms:.1}"),
            format!("{backward_ms:.1}"),
            format!("{optim_ms:.1}"),
            stats.edge_skipped.map_or(String::new(), |k| format!("{k:?}")),
        ])?;
        let stop = on_event(Event::Step(&stats)).is_break();

        let done = s + 1;
        state.step = done;
        let last = done == config.steps;
        if !val_frames.is_empty() && (done % config.val_every == 0 || last) {
            let eval_model = trainer.model.valid();
            let options = EvalOptions::new(config.test_iters, f64::from(config.max_depth_m));
            let (frames, _) = evaluate(&eval_model, config.arch, val_loader(&dataset, &val_frames, config)?, &options, device, &mut |_| {})?;
            let summary = summarise(&frames);
            let new_best = summary.pose_score.is_finite() && state.best.is_none_or(|(score, _)| summary.pose_score < score);
            if new_best {
                state.best = Some((summary.pose_score, done));
            }
            val_log.row(&[
                done.to_string(),
                summary.frames.to_string(),
                summary.failures.to_string(),
                cell(summary.epe_median),
                cell(summary.median_trans_cm),
                cell(summary.median_rot_deg),
                cell(summary.mean_trans_cm),
                cell(summary.mean_rot_deg),
                cell(summary.legacy_median_trans_cm),
                cell(summary.init_median_trans_cm),
                cell(summary.init_median_rot_deg),
                cell(summary.pose_score),
                u8::from(new_best).to_string(),
            ])?;
            if new_best {
                write_checkpoint(&run.best(), &trainer.model, &trainer.optim, &state, config)?;
            }
            if on_event(Event::Validated { step: done, summary: &summary, best: new_best }).is_break() {
                return Ok(TrainOutcome { steps: done, ran: done - first_step, best: state.best, edge_skipped: state.edge_skipped });
            }
        }
        if stop {
            return Ok(TrainOutcome { steps: done, ran: done - first_step, best: state.best, edge_skipped: state.edge_skipped });
        }
        if done % config.checkpoint_every == 0 || last {
            let dir = run.checkpoint(done);
            write_checkpoint(&dir, &trainer.model, &trainer.optim, &state, config)?;
            trainer.last_checkpoint = done;
            let all = run.list()?;
            for (_, old) in all.iter().take(all.len().saturating_sub(config.keep_checkpoints.max(1))) {
                std::fs::remove_dir_all(old).map_err(crate::error::io_err("remove the old checkpoint", old))?;
            }
            if on_event(Event::Checkpoint { step: done, path: &dir }).is_break() {
                return Ok(TrainOutcome { steps: done, ran: done - first_step, best: state.best, edge_skipped: state.edge_skipped });
            }
        }
    }
    Ok(TrainOutcome { steps: config.steps, ran: config.steps.saturating_sub(first_step), best: state.best, edge_skipped: state.edge_skipped })
}

/// One training step's machinery: the model on the autodiff device, AdamW, the schedule.
pub struct Trainer<M: FlowNet> {
    /// The network being trained.
    pub model: M,
    /// AdamW with its moments.
    pub optim: ModuleOptimizer,
    /// The run's configuration.
    pub config: TrainConfig,
    /// The learning-rate schedule.
    pub schedule: OneCycle,
    /// The autodiff device.
    pub device: Device,
    /// The step of the last checkpoint written (for error messages).
    pub last_checkpoint: usize,
}

impl<M: FlowNet> Trainer<M> {
    /// A fresh network (weights from `config.seed`) and optimiser on `device`'s autodiff twin.
    pub fn new(config: &TrainConfig, device: &Device) -> Result<Self> {
        let ad = device.clone().autodiff();
        ad.seed(config.seed);
        let model = M::build(config.arch, config.net, config.image(), &ad)?;
        Ok(Trainer { model, optim: adamw(config), config: config.clone(), schedule: OneCycle::new(&config.optimizer, config.steps), device: ad, last_checkpoint: 0 })
    }

    /// Step `s` (0-based) on `samples`: forward with `train_iters` iterations, the losses,
    /// backward, global-norm clipping, AdamW at the schedule's rate for `s`. A loss or gradient
    /// norm that is not finite leaves the weights as they were and says so in
    /// [`StepStats::nonfinite`] (the run decides whether to go on).
    pub fn step(&mut self, samples: &[lear_data::Sample], s: usize, epoch: usize) -> Result<StepStats> {
        let t0 = Instant::now();
        let batch = make_batch(samples, self.config.arch, self.config.loss.max_flow, &self.device)?;
        let mut stats = self.step_batch(&batch, s, epoch)?;
        stats.forward_ms = t0.elapsed().as_secs_f64() * 1e3 - stats.backward_ms - stats.optim_ms;
        Ok(stats)
    }

    /// [`Trainer::step`] on a batch already on the autodiff device (`forward_ms` excludes
    /// building it).
    pub fn step_batch(&mut self, batch: &crate::batch::Batch, s: usize, epoch: usize) -> Result<StepStats> {
        let config = &self.config;
        let lr = self.schedule.lr(s);
        let t0 = Instant::now();
        let predictions = self.model.predict(batch.depth.clone(), batch.event.clone(), config.train_iters)?;
        let flow_targets = batch.flow.as_ref().ok_or_else(|| TrainError::Invalid { path: "batch".into(), what: "training samples need GT".into() })?;
        let edge_targets = if config.arch.has_edges() { batch.edges.as_ref() } else { None };
        let loss = step_loss(&predictions.flows, &predictions.edges, flow_targets, edge_targets, &config.loss);
        let loss_value = f64::from(loss.total.clone().into_scalar::<f32>());
        let forward_ms = t0.elapsed().as_secs_f64() * 1e3;
        let scalar = |t: burn::tensor::Tensor<1>| f64::from(t.into_scalar::<f32>());
        if !loss_value.is_finite() {
            return Ok(StepStats {
                step: s + 1,
                epoch,
                loss: loss_value,
                flow_loss: scalar(loss.flow),
                edge_loss: loss.edge_last.map_or(f64::NAN, scalar),
                epe: scalar(loss.epe),
                lr,
                grad_norm: f64::NAN,
                forward_ms,
                backward_ms: 0.0,
                optim_ms: 0.0,
                edge_skipped: loss.edge_skipped,
                nonfinite: Some(format!("the loss is {loss_value} (lr {lr:.3e})")),
            });
        }
        let t1 = Instant::now();
        let mut grads = GradientsParams::from_grads(loss.total.backward(), &self.model);
        let backward_ms = t1.elapsed().as_secs_f64() * 1e3;
        let t2 = Instant::now();
        let grad_norm = clip_grad_norm(&self.model, &mut grads, config.optimizer.clip_norm);
        // A gradient with NaN or ∞ in it would poison every weight AdamW touches: drop it.
        let nonfinite = (!grad_norm.is_finite()).then(|| format!("the gradient norm is {grad_norm} (loss {loss_value:.4}, lr {lr:.3e})"));
        if nonfinite.is_none() {
            self.model = self.optim.step(lr, self.model.clone(), grads);
        }
        let optim_ms = t2.elapsed().as_secs_f64() * 1e3;
        Ok(StepStats {
            step: s + 1,
            epoch,
            loss: loss_value,
            flow_loss: f64::from(loss.flow.into_scalar::<f32>()),
            edge_loss: loss.edge_last.map_or(f64::NAN, |e| f64::from(e.into_scalar::<f32>())),
            epe: f64::from(loss.epe.into_scalar::<f32>()),
            lr,
            grad_norm,
            forward_ms,
            backward_ms,
            optim_ms,
            edge_skipped: loss.edge_skipped,
            nonfinite,
        })
    }
}

/// The checkpoint folder a path names: a checkpoint itself (it has `state.toml`), or a run
/// folder's `best/`, or else its latest checkpoint.
pub fn resolve_checkpoint(path: &std::path::Path) -> Result<PathBuf> {
    if path.join("state.toml").is_file() {
        return Ok(path.to_path_buf());
    }
    let run = RunDir::new(path);
    run.recover_best()?;
    if run.best().join("state.toml").is_file() {
        return Ok(run.best());
    }
    match run.latest()? {
        Some((_, dir)) => Ok(dir),
        None => Err(TrainError::Invalid { path: path.to_path_buf(), what: "neither a checkpoint (state.toml) nor a run folder with one".into() }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Param;
    use burn::nn::{Linear, LinearConfig};
    use burn::tensor::{Tensor, TensorData};

    /// Two AdamW steps of burn with the run's settings equal PyTorch's AdamW update written out:
    /// p ← p·(1 − lr·wd); m, v moments; p ← p − lr·m̂/(√v̂ + ε).
    #[test]
    fn adamw_is_pytorchs_update() {
        let device = Device::flex().autodiff();
        let config = TrainConfig { optimizer: crate::config::OptimizerConfig { weight_decay: 0.1, ..Default::default() }, ..TrainConfig::default() };
        let mut optim = adamw(&config);
        let mut layer: Linear = LinearConfig::new(2, 1).with_bias(false).init(&device);
        layer.weight = Param::from_tensor(Tensor::from_data(TensorData::new(vec![0.5f32, -0.25], [2, 1]), &device));
        let x = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 2.0], [1, 2]), &device);
        let (lr, wd, eps, b1, b2) = (1e-2f64, 0.1f64, 1e-8f64, 0.9f64, 0.999f64);
        let (mut p, mut m, mut v) = ([0.5f64, -0.25], [0.0f64; 2], [0.0f64; 2]);
        for t in 1..=2 {
            // loss = (w·x)² → grad = 2(w·x)·x.
            let y = layer.forward(x.clone());
            let grads = GradientsParams::from_grads(y.square().sum().backward(), &layer);
            layer = optim.step(lr, layer, grads);
            let wx = p[0] * 1.0 + p[1] * 2.0;
            for (i, xi) in [1.0, 2.0].into_iter().enumerate() {
                let g = 2.0 * wx * xi;
                p[i] *= 1.0 - lr * wd;
                m[i] = b1 * m[i] + (1.0 - b1) * g;
                v[i] = b2 * v[i] + (1.0 - b2) * g * g;
                let (mh, vh) = (m[i] / (1.0 - b1.powi(t)), v[i] / (1.0 - b2.powi(t)));
                p[i] -= lr * mh / (vh.sqrt() + eps);
            }
            let got = layer.weight.val().into_data().try_into_vec_as::<f32>().unwrap();
            for i in 0..2 {
                assert!((f64::from(got[i]) - p[i]).abs() < 1e-6, "step {t}: {got:?} vs {p:?}");
            }
        }
    }

    #[test]
    fn spread_picks_evenly() {
        let frames: Vec<FrameRef> = (0..10).map(|row| FrameRef { sequence: 0, row }).collect();
        assert_eq!(spread(&frames, 3).iter().map(|f| f.row).collect::<Vec<_>>(), vec![0, 3, 6]);
        assert_eq!(spread(&frames, 0).len(), 10);
        assert_eq!(spread(&frames, 20).len(), 10);
    }
}
