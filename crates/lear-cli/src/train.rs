//! `lear train`, `lear eval`: training and evaluation (lear-train's `train`, `eval_run`).

use std::io::IsTerminal;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use lear_data::Split;
use lear_train::checkpoint::RunDir;
use lear_train::config::{Arch, NetSize};
use lear_train::eval_run::{EvalRequest, run_eval};
use lear_train::{Event, TrainConfig, train};

// Training and evaluation run on the benchmarks' backends (one enum for the whole CLI).
use crate::bench_net::backend_arg;
use lear_localize::Backend;
use lear_pnp::FlowMatchMode;

/// Flags of `lear train`; each overrides the config key of the same name.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// The run configuration (TOML, lear-train's `TrainConfig`); with `--resume` and no
    /// `--config`, the run folder's own `config.toml`.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The prepared dataset folder (`lear prepare --out`).
    #[arg(long)]
    data: Option<PathBuf>,
    /// The dataset description (TOML) [default: every prepared sequence, temporal split].
    #[arg(long)]
    description: Option<PathBuf>,
    /// The network: evloc, lear, cff, direct-mask, oracle, or i2dloc (EVLoc on RGB frames).
    #[arg(long)]
    arch: Option<Arch>,
    /// The frames trained on: events, or rgb (the RGB camera's prepared files, `<seq>_rgb.h5`,
    /// from `lear prepare m3ed --camera rgb`) [default: the arch's: rgb for i2dloc].
    #[arg(long)]
    image: Option<lear_data::ImageKind>,
    /// The network widths: paper, small, small-3-levels, tiny.
    #[arg(long, value_parser = parse_net)]
    net: Option<NetSize>,
    /// The crop, WIDTHxHEIGHT px (multiples of 8), e.g. 512x288.
    #[arg(long)]
    size: Option<String>,
    /// Training steps.
    #[arg(long)]
    steps: Option<usize>,
    /// The run folder (checkpoints, metrics.csv, val.csv).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run in `--out` from its latest checkpoint.
    #[arg(long)]
    resume: bool,
    /// Loader threads.
    #[arg(long)]
    workers: Option<usize>,
    /// Start from these weights (a checkpoint or run folder of the same network, a model
    /// folder of `lear export`, a model file of `lear import`); a fresh optimiser and schedule.
    #[arg(long)]
    init_weights: Option<PathBuf>,
    /// Stop this invocation at the first checkpoint at or after step N (the schedule stays
    /// that of `steps`; `--resume` continues): a long run split into sittings.
    #[arg(long)]
    stop_at: Option<usize>,
    /// Backend and device: flex, or tch / tch-cuda in a LibTorch build.
    #[arg(long, value_parser = backend_arg, default_value_t = Backend::default())]
    backend: Backend,
}

fn parse_net(s: &str) -> Result<NetSize, String> {
    match s {
        "paper" => Ok(NetSize::Paper),
        "small" => Ok(NetSize::Small),
        "small-3-levels" => Ok(NetSize::SmallThreeLevels),
        "tiny" => Ok(NetSize::Tiny),
        other => Err(format!("net `{other}`: expected paper, small, small-3-levels or tiny")),
    }
}

pub(crate) fn parse_flow2pose(s: &str) -> Result<FlowMatchMode, String> {
    s.parse()
}

pub(crate) fn parse_size(text: &str) -> anyhow::Result<(usize, usize)> {
    text.split_once('x').and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?))).with_context(|| format!("--size {text:?}: expected WIDTHxHEIGHT, e.g. 512x288"))
}

fn bar(len: u64, template: &str) -> anyhow::Result<ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return Ok(ProgressBar::hidden());
    }
    Ok(ProgressBar::new(len).with_style(ProgressStyle::with_template(template)?))
}

/// Runs `lear train`.
pub fn run_train(args: TrainArgs) -> anyhow::Result<()> {
    let config_path = match (&args.config, &args.out, args.resume) {
        (Some(p), _, _) => Some(p.clone()),
        (None, Some(out), true) => Some(RunDir::new(out).config()),
        _ => None,
    };
    let mut config = match &config_path {
        Some(p) => TrainConfig::read(p)?,
        None => TrainConfig::default(),
    };
    if let Some(v) = args.data {
        config.data = Some(v);
    }
    if let Some(v) = args.description {
        config.description = Some(v);
    }
    if let Some(v) = args.image {
        config.image = Some(v);
    }
    if let Some(v) = args.arch {
        config.arch = v;
    }
    if let Some(v) = args.net {
        config.net = v;
    }
    if let Some(v) = &args.size {
        (config.crop_width, config.crop_height) = parse_size(v)?;
    }
    if let Some(v) = args.steps {
        config.steps = v;
    }
    if let Some(v) = args.workers {
        config.workers = v;
    }
    if let Some(v) = args.out {
        config.out = Some(v);
    }
    if let Some(v) = args.init_weights {
        config.init_weights = Some(v);
    }
    let Some(out) = config.out.clone() else { bail!("no run folder: give --out DIR (or `out = ...` in the config)") };
    let source = config_path.unwrap_or_else(|| PathBuf::from("the flags"));
    config.validate(&source)?;
    let run = RunDir::new(&out);
    let device = args.backend.device();
    let template = "{bar:30} {pos}/{len} {msg} [{elapsed_precise}, eta {eta}]";
    let progress = bar(config.steps as u64, template)?;
    let started = Instant::now();
    let mut first = 0;
    let outcome = train(&config, &run, args.resume, &device, &mut |event| {
        match event {
        Event::Started { first_step, steps, train_frames, val_frames } => {
            first = first_step;
            progress.set_position(first_step as u64);
            tracing::info!(arch = %config.arch, first_step, steps, train_frames, val_frames, run = %out.display(), "training");
        }
        Event::Step(s) => {
            progress.set_position(s.step as u64);
            let rate = (s.step - first) as f64 / started.elapsed().as_secs_f64();
            let edge = if s.edge_loss.is_finite() { format!(" edge {:.4}", s.edge_loss) } else { String::new() };
            progress.set_message(format!("loss {:.3} epe {:.2}{edge} lr {:.2e} {rate:.2} it/s", s.loss, s.epe, s.lr));
            if progress.is_hidden() && (s.step % 10 == 0 || s.step == config.steps) {
                eprintln!("step {}/{}: loss {:.4} epe {:.3}{edge} lr {:.3e} |g| {:.3} ({:.0} ms)", s.step, config.steps, s.loss, s.epe, s.lr, s.grad_norm, s.forward_ms + s.backward_ms + s.optim_ms);
            }
        }
        Event::Validated { step, summary, best } => {
            progress.suspend(|| {
                eprintln!(
                    "validation at step {step}: {} frames, {} failed, median {:.2} cm / {:.2}° (initial {:.2} cm / {:.2}°), EPE {:.2} px, score {:.4}{}",
                    summary.frames,
                    summary.failures,
                    summary.median_trans_cm,
                    summary.median_rot_deg,
                    summary.init_median_trans_cm,
                    summary.init_median_rot_deg,
                    summary.epe_median,
                    summary.pose_score,
                    if best { " (best)" } else { "" }
                )
            });
        }
            Event::Checkpoint { step, path } => {
                tracing::debug!(step, path = %path.display(), "checkpoint");
                if args.stop_at.is_some_and(|n| step >= n) {
                    progress.suspend(|| eprintln!("stopping at the checkpoint of step {step} (--stop-at); continue with --resume"));
                    return ControlFlow::Break(());
                }
            }
        }
        ControlFlow::Continue(())
    })?;
    progress.finish_and_clear();
    let best = outcome.best.map_or("no validation".to_string(), |(score, step)| format!("best validation score {score:.4} at step {step}"));
    println!("trained {} steps ({} this run) into {}; {best}; edge term skipped on {} batches", outcome.steps, outcome.ran, out.display(), outcome.edge_skipped);
    Ok(())
}

/// Flags of `lear eval`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// A checkpoint folder, or a run folder (its best checkpoint, else its latest).
    #[arg(long)]
    checkpoint: PathBuf,
    /// The prepared dataset [default: the run's].
    #[arg(long)]
    data: Option<PathBuf>,
    /// The dataset description [default: the run's].
    #[arg(long)]
    description: Option<PathBuf>,
    /// The split: test, val or train.
    #[arg(long, default_value = "test")]
    split: Split,
    /// Initial poses: a folder of official CSVs (`lear init-poses generate`), or one CSV when
    /// the test split has one sequence [default: seeded draws from the run's range].
    #[arg(long)]
    init_poses: Option<PathBuf>,
    /// Seed of the draws without CSVs.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Flow iterations [default: the run's test_iters, 24].
    #[arg(long)]
    iters: Option<usize>,
    /// At most this many frames, evenly spaced (0 = all).
    #[arg(long, default_value_t = 0)]
    max_frames: usize,
    /// Frames whose per-iteration flow and edge maps are drawn.
    #[arg(long, default_value_t = 2)]
    figure_frames: usize,
    /// Where frames.csv, summary.json, table.md and the figures go.
    #[arg(long)]
    out: PathBuf,
    /// Loader threads.
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// Flow2Pose's matching: official (the flow truncated to whole pixels) or subpixel.
    #[arg(long, default_value_t = FlowMatchMode::default(), value_parser = parse_flow2pose)]
    flow2pose: FlowMatchMode,
    /// Run Flow2Pose on the ground-truth flow (its upper bound; no network), on the pixels
    /// that have one.
    #[arg(long)]
    gt_flow: bool,
    /// Run Flow2Pose on a zero flow: the baseline that keeps the initial poses, whose EPE is
    /// the GT flow's own size (what the network's EPE is read against).
    #[arg(long, conflicts_with = "gt_flow")]
    zero_flow: bool,
    /// Backend and device: flex, or tch / tch-cuda in a LibTorch build.
    #[arg(long, value_parser = backend_arg, default_value_t = Backend::default())]
    backend: Backend,
}

/// Runs `lear eval`.
pub fn run_eval_command(args: EvalArgs) -> anyhow::Result<()> {
    let request = EvalRequest {
        checkpoint: args.checkpoint,
        data: args.data,
        description: args.description,
        split: args.split,
        init_poses: args.init_poses,
        seed: args.seed,
        iters: args.iters,
        max_frames: args.max_frames,
        figure_frames: args.figure_frames,
        out: args.out,
        workers: args.workers,
        flow_match: args.flow2pose,
        flow_source: match (args.gt_flow, args.zero_flow) {
            (true, _) => lear_train::eval::FlowSource::GroundTruth,
            (_, true) => lear_train::eval::FlowSource::Zero,
            _ => lear_train::eval::FlowSource::Network,
        },
    };
    let progress = bar(0, "{bar:30} {pos}/{len} frames [{elapsed_precise}, eta {eta}]")?;
    let output = run_eval(&request, &args.backend.device(), &mut |done, n, _| {
        progress.set_length(n as u64);
        progress.set_position(done as u64);
    })?;
    progress.finish_and_clear();
    println!("{}", output.table);
    println!("checkpoint {}", output.checkpoint.display());
    for f in &output.files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// Flags of `lear bench train`.
#[derive(clap::Args, Debug)]
pub struct BenchTrainArgs {
    /// The network.
    #[arg(long, default_value = "evloc")]
    arch: Arch,
    /// The network widths: paper, small, small-3-levels, tiny.
    #[arg(long, value_parser = parse_net, default_value = "paper")]
    net: NetSize,
    /// Input WIDTHxHEIGHT, px (multiples of 8).
    #[arg(long, default_value = "512x288")]
    size: String,
    /// Samples per batch.
    #[arg(long, default_value_t = 2)]
    batch: usize,
    /// Training iterations.
    #[arg(long, default_value_t = 12)]
    iters: usize,
    /// Untimed steps first.
    #[arg(long, default_value_t = 1)]
    warmup: usize,
    /// Timed steps (the median is reported).
    #[arg(long, default_value_t = 3)]
    steps: usize,
    /// Backend and device: flex, or tch / tch-cuda in a LibTorch build.
    #[arg(long, value_parser = backend_arg, default_value_t = Backend::default())]
    backend: Backend,
}

/// Runs `lear bench train`.
pub fn run_bench_train(args: BenchTrainArgs) -> anyhow::Result<()> {
    let options = lear_train::bench_step::StepBenchOptions {
        arch: args.arch,
        net: args.net,
        size: parse_size(&args.size)?,
        batch: args.batch,
        iters: args.iters,
        warmup: args.warmup,
        steps: args.steps.max(1),
    };
    let r = lear_train::bench_step::bench_train_step(&options, &args.backend.device())?;
    println!(
        "train step {} ({:?}, {} params) {} batch {} iters {} on {:?}, {} threads: median {:.0} ms (forward+loss {:.0}, backward {:.0}, clip+AdamW {:.0}), min {:.0} ms over {} steps; peak RSS {:.0} MiB",
        args.arch,
        args.net,
        r.params,
        args.size,
        args.batch,
        args.iters,
        args.backend,
        rayon::current_num_threads(),
        r.median_ms,
        r.forward_ms,
        r.backward_ms,
        r.optim_ms,
        r.min_ms,
        r.steps_ms.len(),
        r.peak_rss_mib
    );
    Ok(())
}

/// Flags of `lear ablation`.
#[derive(clap::Args, Debug)]
pub struct AblationArgs {
    /// The ablation file (lear-train's `AblationConfig`: `archs`, `out`, `[base]`).
    #[arg(long)]
    config: PathBuf,
    /// Backend and device: flex, or tch / tch-cuda in a LibTorch build.
    #[arg(long, value_parser = backend_arg, default_value_t = Backend::default())]
    backend: Backend,
}

/// Runs `lear ablation`.
pub fn run_ablation_command(args: AblationArgs) -> anyhow::Result<()> {
    let config = lear_train::ablation::AblationConfig::read(&args.config)?;
    let rows = lear_train::ablation::run_ablation(&config, &args.backend.device(), &mut |arch, event| {
        match event {
            Event::Started { first_step, steps, .. } => eprintln!("{arch}: training from step {first_step} of {steps}"),
            Event::Validated { step, summary, best } => {
                eprintln!("{arch}: validation at step {step}: median {:.2} cm / {:.2}°, EPE {:.2}{}", summary.median_trans_cm, summary.median_rot_deg, summary.epe_median, if best { " (best)" } else { "" })
            }
            _ => {}
        }
        ControlFlow::Continue(())
    })?;
    print!("{}", lear_train::ablation::table(&rows));
    println!("wrote {}", config.out.join("ablation.md").display());
    Ok(())
}
