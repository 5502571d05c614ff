//! `lear eval`'s job: resolve a checkpoint (or a run folder's best), open the split, evaluate
//! every frame, write `frames.csv`, `summary.json`, `table.md` and the figures.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use burn::tensor::Device;
use lear_data::{Dataset, Draw, Loader, LoaderConfig, Split, Targets};
use lear_net::{BackboneEdge, BackboneEdgeFF, BackboneEvent};

use crate::checkpoint::{load_checkpoint_model, read_checkpoint_config};
use crate::config::{Arch, TrainConfig};
use crate::error::{Result, TrainError};
use crate::eval::{EvalOptions, FlowSource, FrameIterations, FrameResult, Summary, evaluate, summarise};
use crate::model::FlowNet;
use crate::report::{SummaryFile, peak_rss_mib, per_sequence, table, write_frames_csv, write_summary_json};
use crate::train::{open_dataset, resolve_checkpoint};

/// What to evaluate.
#[derive(Clone, Debug)]
pub struct EvalRequest {
    /// A checkpoint folder, or a run folder (its best checkpoint, else its latest).
    pub checkpoint: PathBuf,
    /// The prepared dataset [default: the run's].
    pub data: Option<PathBuf>,
    /// The dataset description [default: the run's].
    pub description: Option<PathBuf>,
    /// The split.
    pub split: Split,
    /// The initial poses: a folder of official CSVs, or one CSV for a single test sequence;
    /// without, seeded draws from the run's perturbation range.
    pub init_poses: Option<PathBuf>,
    /// Seed of the draws without init-pose CSVs.
    pub seed: u64,
    /// Flow iterations [default: the run's `test_iters`].
    pub iters: Option<usize>,
    /// At most this many frames, evenly spaced (0 = all).
    pub max_frames: usize,
    /// Frames (evenly spaced) whose per-iteration flows and edge maps are drawn.
    pub figure_frames: usize,
    /// Where the results go.
    pub out: PathBuf,
    /// Loader threads.
    pub workers: usize,
    /// Flow2Pose's matching.
    pub flow_match: lear_pnp::FlowMatchMode,
    /// Whose flow Flow2Pose reads (the ground truth: its upper bound, no network).
    pub flow_source: FlowSource,
}

/// What an evaluation produced.
#[derive(Debug)]
pub struct EvalOutput {
    /// The checkpoint evaluated.
    pub checkpoint: PathBuf,
    /// Its configuration.
    pub config: TrainConfig,
    /// Every frame.
    pub frames: Vec<FrameResult>,
    /// All frames.
    pub summary: Summary,
    /// Per sequence.
    pub sequences: Vec<(String, Summary)>,
    /// The Table I layout, Markdown.
    pub table: String,
    /// The per-iteration outputs of the figure frames.
    pub iterations: Vec<FrameIterations>,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// The initial poses of `split`: the CSVs of `init_poses` (test split only), else none (the
/// loader draws them, seeded).
fn init_poses(dataset: &Dataset, split: Split, path: Option<&Path>, config: &TrainConfig) -> Result<HashMap<String, Vec<lear_geom::Perturbation>>> {
    let Some(path) = path else { return Ok(HashMap::new()) };
    if split != Split::Test {
        return Err(TrainError::Invalid { path: path.to_path_buf(), what: format!("init-pose CSVs are for the test split, not `{split:?}`") });
    }
    let range = config.perturbation.range();
    if path.is_dir() {
        return Ok(lear_data::init_poses::read_test_csvs(dataset, &range, path)?);
    }
    let per_sequence = dataset.test_frames_by_sequence();
    let [(name, frames)] = per_sequence.as_slice() else {
        return Err(TrainError::Invalid {
            path: path.to_path_buf(),
            what: format!("one CSV given, but the test split has {} sequences: give the folder of their CSVs", per_sequence.len()),
        });
    };
    let rows = lear_geom::read_init_pose_csv(path).map_err(|e| TrainError::Invalid { path: path.to_path_buf(), what: e.to_string() })?;
    if rows.len() != frames.len() {
        return Err(TrainError::Invalid { path: path.to_path_buf(), what: format!("{} rows, but `{name}` has {} test frames", rows.len(), frames.len()) });
    }
    Ok(HashMap::from([(name.clone(), rows.into_iter().map(|r| r.perturbation).collect())]))
}

/// Runs the evaluation of `request` on `device` (plain, not autodiff).
pub fn run_eval(request: &EvalRequest, device: &Device, on_frame: &mut dyn FnMut(usize, usize, &FrameResult)) -> Result<EvalOutput> {
    let checkpoint = resolve_checkpoint(&request.checkpoint)?;
    let config = read_checkpoint_config(&checkpoint)?;
    match config.arch {
        Arch::Evloc | Arch::Oracle | Arch::I2dloc => run_with::<BackboneEvent>(request, checkpoint, config, device, on_frame),
        Arch::Lear | Arch::Cff => run_with::<BackboneEdgeFF>(request, checkpoint, config, device, on_frame),
        Arch::DirectMask => run_with::<BackboneEdge>(request, checkpoint, config, device, on_frame),
    }
}

fn run_with<M: FlowNet>(
    request: &EvalRequest,
    checkpoint: PathBuf,
    config: TrainConfig,
    device: &Device,
    on_frame: &mut dyn FnMut(usize, usize, &FrameResult),
) -> Result<EvalOutput> {
    let (model, _) = load_checkpoint_model::<M>(&checkpoint, device)?;
    let model = model.valid();
    let data_config = TrainConfig {
        data: request.data.clone().or(config.data.clone()),
        description: request.description.clone().or(config.description.clone()),
        ..config.clone()
    };
    let dataset = open_dataset(&data_config)?;
    let frames = crate::train::spread(dataset.frames(request.split), request.max_frames);
    if frames.is_empty() {
        return Err(TrainError::Invalid { path: data_config.data.clone().unwrap_or_default(), what: format!("the `{:?}` split has no frames", request.split) });
    }
    let loader = Loader::new(
        &dataset,
        &frames,
        LoaderConfig {
            batch_size: 1,
            seed: request.seed,
            epoch: 0,
            workers: request.workers.max(1),
            prefetch: 2,
            sample: config.sample_options(),
            targets: Targets::Training,
            draw: Draw::Eval { init_poses: init_poses(&dataset, request.split, request.init_poses.as_deref(), &config)?, fallback: config.perturbation.range() },
        },
    )?;
    let iters = request.iters.unwrap_or(config.test_iters);
    let mut options = EvalOptions::new(iters, f64::from(config.max_depth_m));
    options.flow_match = request.flow_match;
    options.flow_source = request.flow_source;
    let n = frames.len();
    options.keep_iterations_of = (0..request.figure_frames.min(n)).map(|k| k * n / request.figure_frames.min(n).max(1)).collect();
    let mut done = 0;
    let (results, iterations) = evaluate(&model, config.arch, loader, &options, device, &mut |f| {
        done += 1;
        on_frame(done, n, f);
    })?;
    let summary = summarise(&results);
    let sequences = per_sequence(&results);
    let label = match request.flow_source {
        FlowSource::Network => format!("{}, Flow2Pose {}", config.arch.name(), request.flow_match),
        FlowSource::GroundTruth => format!("ground-truth flow, Flow2Pose {}", request.flow_match),
        FlowSource::Zero => format!("zero flow (the initial poses), Flow2Pose {}", request.flow_match),
    };
    let table = table(&label, &sequences, &summary);

    let out = &request.out;
    std::fs::create_dir_all(out).map_err(crate::error::io_err("create", out))?;
    // Parts a killed run left under names this run may not write again.
    lear_io::remove_stale_parts(out).map_err(crate::error::io_err("clean", out))?;
    let mut files = Vec::new();
    let frames_csv = out.join("frames.csv");
    write_frames_csv(&frames_csv, &results)?;
    files.push(frames_csv);
    let summary_json = out.join("summary.json");
    write_summary_json(
        &summary_json,
        &SummaryFile {
            all: &summary,
            checkpoint: checkpoint.display().to_string(),
            arch: config.arch.name().into(),
            split: format!("{:?}", request.split).to_lowercase(),
            iters,
            flow2pose: request.flow_match.name().into(),
            flow: request.flow_source.name().into(),
            peak_rss_mib: peak_rss_mib(),
            sequences: sequences.clone(),
        },
    )?;
    files.push(summary_json);
    let table_md = out.join("table.md");
    crate::checkpoint::write_file(&table_md, table.as_bytes())?;
    files.push(table_md);
    files.extend(crate::eval_figures::write_figures(out, &checkpoint, &results, &iterations)?);
    Ok(EvalOutput { checkpoint, config, frames: results, summary, sequences, table, iterations, files })
}
