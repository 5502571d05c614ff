//! `lear localize` (the main job), `lear export` (a checkpoint as a model folder) and their
//! shared printing (lear-localize).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use lear_data::{Camera, ImageKind};
use lear_geom::{Perturbation, PerturbationRange, read_init_pose_csv_by_id};
use lear_localize::report::{LocalizeSummary, summarise, write_outputs};
use lear_localize::{InitPoses, LocalizeOutput, LocalizeRequest, LockOptions, Model, ModelSource, RefineOptions, localize, open_sequence};

use crate::bench_net::backend_arg;
use lear_localize::Backend;
use crate::train::parse_size;

/// Flags of `lear localize`.
#[derive(clap::Args, Debug)]
pub struct LocalizeArgs {
    /// `default` (the shipped model), a model folder or file (`lear export`, `lear import`),
    /// or a training checkpoint or run folder.
    #[arg(long, default_value = "default")]
    pub model: ModelSource,
    /// The sequence folder, M3ED layout (`<seq>_data.h5`, `<seq>_pose_gt.h5`, `<seq>_global.pcd`).
    #[arg(long)]
    pub sequence: PathBuf,
    /// The sequence's name, when the folder holds several.
    #[arg(long)]
    pub name: Option<String>,
    /// The camera: the event camera left or right, or rgb (the same as `--input rgb`).
    #[arg(long, default_value = "left")]
    pub camera: Camera,
    /// The frames to localise: `events` (the event camera of --camera) or `rgb` (the sequence's
    /// RGB camera, `/ovc/rgb`, for a model trained on RGB frames such as `i2dloc`) [default:
    /// what the model reads].
    #[arg(long)]
    pub input: Option<ImageKind>,
    /// Initial poses: CSV `id,tx,ty,tz,rx,ry,rz` (metres, radians; official semantics), `id` the
    /// GT pose index in `<seq>_pose_gt.h5`; frames without a row are skipped.
    #[arg(long, conflicts_with = "init_pose")]
    pub init_poses: Option<PathBuf>,
    /// One frame's initial pose: FRAME,tx,ty,tz,rx,ry,rz (with --track: where tracking starts).
    #[arg(long, allow_hyphen_values = true)]
    pub init_pose: Option<String>,
    /// Closed-loop tracking: each refined pose, moved on by a constant-velocity model, is the
    /// next frame's initial pose; the first frame starts from a seeded draw or --init-pose.
    #[arg(long, conflicts_with = "init_poses")]
    pub track: bool,
    /// Seed of the first frame's draw in tracking.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Largest rotation of the first frame's draw, degrees.
    #[arg(long, default_value_t = 5.0)]
    pub max_r: f64,
    /// Largest translation of the first frame's draw, metres (z capped at 0.1).
    #[arg(long, default_value_t = 0.5)]
    pub max_t: f64,
    /// Tracking: run the convergence probe (a second refinement from a start moved by
    /// --probe-deg / --probe-m; a refinement that does not bring both starts together is not
    /// trusted) on every Nth frame; 0 turns it off.
    #[arg(long, default_value_t = LockOptions::default().probe_every)]
    pub probe_every: usize,
    /// Tracking: the probe's rotation offset, degrees.
    #[arg(long, default_value_t = LockOptions::default().probe_deg)]
    pub probe_deg: f64,
    /// Tracking: the probe's translation offset, metres.
    #[arg(long, default_value_t = LockOptions::default().probe_m)]
    pub probe_m: f64,
    /// Tracking: the largest separation of the probe's two refined poses, as a fraction of its
    /// offset, of a trusted frame.
    #[arg(long, default_value_t = LockOptions::default().max_contraction)]
    pub max_contraction: f64,
    /// Where refined.tum, initial.tum, gt.tum, errors.csv, summary.json and trajectory.png go.
    #[arg(long)]
    pub out: PathBuf,
    /// Flow iterations [default: the model's].
    #[arg(long)]
    pub iters: Option<usize>,
    /// Network input WIDTHxHEIGHT, a centre crop of the event frame [default: the model's].
    #[arg(long)]
    pub size: Option<String>,
    /// Also build the GT flow of every frame and report the EPE.
    #[arg(long)]
    pub epe: bool,
    /// Refinement passes per frame: each after the first starts from the pose of the one
    /// before, its local map and depth input rebuilt there (1: the paper's single pass).
    #[arg(long, default_value_t = 1)]
    pub passes: usize,
    /// Refine with the ground-truth flow instead of the network's (no network is run): the
    /// upper bound of Flow2Pose and of tracking on this sequence.
    #[arg(long)]
    pub gt_flow: bool,
    /// Flow2Pose's matching: official (the flow truncated to whole pixels) or subpixel.
    #[arg(long, default_value_t = lear_pnp::FlowMatchMode::default(), value_parser = crate::train::parse_flow2pose)]
    pub flow2pose: lear_pnp::FlowMatchMode,
    /// GT ids whose per-iteration flow and edge maps are drawn (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub figure_frames: Vec<usize>,
    /// Backend and device: flex, or tch / tch-cuda in a LibTorch build.
    #[arg(long, value_parser = backend_arg, default_value_t = Backend::default())]
    pub backend: Backend,
}

/// `FRAME,tx,ty,tz,rx,ry,rz`.
fn parse_init_pose(text: &str) -> anyhow::Result<(usize, Perturbation)> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [frame, values @ ..] = parts.as_slice() else { bail!("--init-pose {text:?}: expected FRAME,tx,ty,tz,rx,ry,rz") };
    if values.len() != 6 {
        bail!("--init-pose {text:?}: expected FRAME and six numbers (tx,ty,tz in metres, rx,ry,rz in radians), got {} numbers", values.len());
    }
    let frame: usize = frame.parse().with_context(|| format!("--init-pose {text:?}: FRAME {frame:?} is not a GT pose index"))?;
    let mut v = [0.0f64; 6];
    for (slot, (name, s)) in v.iter_mut().zip(["tx", "ty", "tz", "rx", "ry", "rz"].iter().zip(values)) {
        *slot = s.parse::<f64>().ok().filter(|x| x.is_finite()).with_context(|| format!("--init-pose {text:?}: {name} = {s:?} is not a finite number"))?;
    }
    let [tx, ty, tz, rx, ry, rz] = v;
    Ok((frame, Perturbation { tx, ty, tz, rx, ry, rz }))
}

/// The init-pose source of the flags, and what to name in errors about it.
fn init_source(args: &LocalizeArgs) -> anyhow::Result<(InitPoses, PathBuf)> {
    let single = args.init_pose.as_deref().map(parse_init_pose).transpose()?;
    if args.track {
        let range = PerturbationRange { max_r_deg: args.max_r, max_t: args.max_t };
        for (name, v) in [("--probe-deg", args.probe_deg), ("--probe-m", args.probe_m), ("--max-contraction", args.max_contraction)] {
            if !(v.is_finite() && v > 0.0) {
                bail!("{name} {v}: expected a positive number");
            }
        }
        let lock = LockOptions {
            probe_every: args.probe_every,
            probe_deg: args.probe_deg,
            probe_m: args.probe_m,
            max_contraction: args.max_contraction,
            ..LockOptions::default()
        };
        return Ok((InitPoses::Track { start: single, range, seed: args.seed, lock }, PathBuf::from("--track")));
    }
    if let Some(path) = &args.init_poses {
        let rows = read_init_pose_csv_by_id(path)?;
        if rows.is_empty() {
            bail!("{}: no rows", path.display());
        }
        return Ok((InitPoses::Rows(rows.into_iter().map(|r| (r.id, r.perturbation)).collect()), path.clone()));
    }
    match single {
        Some(one) => Ok((InitPoses::Rows(vec![one]), PathBuf::from("--init-pose"))),
        None => bail!("no initial poses: give --init-poses CSV, --init-pose FRAME,tx,ty,tz,rx,ry,rz or --track"),
    }
}

/// Runs `lear localize`.
pub fn run(args: LocalizeArgs) -> anyhow::Result<()> {
    let (init, source) = init_source(&args)?;
    let device = args.backend.device();
    let model = Model::load(&args.model, &device).context("loading the model")?;
    let refine = RefineOptions { iters: args.iters, size: args.size.as_deref().map(parse_size).transpose()?, gt_flow: args.epe,
        flow_match: args.flow2pose,
        passes: args.passes,
        flow_source: if args.gt_flow { lear_train::eval::FlowSource::GroundTruth } else { lear_train::eval::FlowSource::Network },
        ..RefineOptions::default()
    };
    let tracking = matches!(init, InitPoses::Track { .. });
    // `--camera rgb` is `--input rgb`; a model of the other input is refused when the
    // sequence is opened, naming its weights.
    let camera = match (args.input, args.camera) {
        (Some(ImageKind::Rgb), Camera::Right) => bail!("--input rgb reads the RGB camera: --camera right is for event frames"),
        (Some(ImageKind::Events), Camera::Rgb) => bail!("--input events with --camera rgb: the RGB camera has no events (--camera left or right)"),
        (Some(ImageKind::Rgb), _) | (None, Camera::Rgb) => Camera::Rgb,
        (Some(ImageKind::Events), c) => c,
        (None, c) if model.image() == ImageKind::Rgb && c == Camera::Left => Camera::Rgb,
        (None, c) => c,
    };
    let request = LocalizeRequest { sequence: args.sequence.clone(), name: args.name.clone(), camera, init, refine, keep_iterations_of: args.figure_frames.clone() };
    let (output, summary) = run_request(&model, &request, &source, &args.out, tracking, &device)?;
    print_summary(&output, &summary);
    Ok(())
}

/// Opens, localises with a progress bar, writes the files; shared with `lear demo`.
pub(crate) fn run_request(
    model: &Model,
    request: &LocalizeRequest,
    source: &Path,
    out: &Path,
    tracking: bool,
    device: &burn::tensor::Device,
) -> anyhow::Result<(LocalizeOutput, LocalizeSummary)> {
    let opened = std::time::Instant::now();
    let frames = open_sequence(request, model).with_context(|| format!("opening the sequence in {}", request.sequence.display()))?;
    tracing::info!(
        sequence = %frames.sequence.files.sequence,
        map_points = frames.map().len(),
        poses = frames.len(),
        seconds = opened.elapsed().as_secs_f64(),
        arch = %model.arch,
        model = %model.weights.display(),
        "opened"
    );
    let progress = if std::io::stderr().is_terminal() {
        ProgressBar::new(0).with_style(ProgressStyle::with_template("{bar:30} {pos}/{len} frames {msg} [{elapsed_precise}, eta {eta}]")?)
    } else {
        ProgressBar::hidden()
    };
    let started = std::time::Instant::now();
    let output = localize(model, &frames, request, source, device, &mut |done, total, f| {
        progress.set_length(total as u64);
        progress.set_position(done as u64);
        let fps = done as f64 / started.elapsed().as_secs_f64();
        progress.set_message(format!("{fps:.2} fps, frame {} {}", f.refined.result.index, f.status.word()));
        if progress.is_hidden() && (done % 10 == 0 || done == total) {
            eprintln!("{done}/{total} frames, {fps:.2} fps");
        }
        std::ops::ControlFlow::Continue(())
    })?;
    progress.finish_and_clear();
    let summary = summarise(&output, &model.weights.display().to_string(), model.arch.name(), tracking);
    let files = write_outputs(out, &output, &summary)?;
    for f in &files {
        println!("wrote {}", f.display());
    }
    Ok((output, summary))
}

/// Prints the run's numbers.
pub(crate) fn print_summary(output: &LocalizeOutput, s: &LocalizeSummary) {
    println!(
        "{}: {} frames at {}×{}, {} iterations, {}, Flow2Pose {} ({} failed or coasting)",
        s.sequence, s.frames, s.size.0, s.size.1, s.iters, s.arch, s.flow2pose, s.failures
    );
    println!("                 median trans  median rot   mean trans   mean rot");
    println!("  initial        {:>9.2} cm {:>9.3}° {:>9.2} cm {:>9.3}°", s.init_median_trans_cm, s.init_median_rot_deg, s.init_mean_trans_cm, s.init_mean_rot_deg);
    println!("  refined        {:>9.2} cm {:>9.3}° {:>9.2} cm {:>9.3}°", s.median_trans_cm, s.median_rot_deg, s.mean_trans_cm, s.mean_rot_deg);
    if s.epe_median.is_finite() {
        println!(
            "  EPE (median of frame means) {:.2} px; a zero flow's {:.2} px; flow gain {:.2}, correlation {:.2} against the GT flow",
            s.epe_median, s.zero_flow_epe_median, s.flow_gain_median, s.flow_correlation_median
        );
    }
    println!(
        "  {:.2} frames/s over {:.1} s; per frame: input {:.0} ms, encoding {:.0} ms, iterations {:.0} ms, Flow2Pose {:.0} ms",
        s.fps, output.seconds, s.stages.input_ms, s.stages.encode_ms, s.stages.iterate_ms, s.stages.pnp_ms
    );
    if let Some(c) = s.median_contraction {
        println!(
            "  convergence probe: median contraction {c:.2} (0: both starts refine to one pose, 1: left apart); {:.0} ms per frame",
            s.stages.probe_ms
        );
    }
    if let Some(locked) = s.locked {
        match (locked, s.lost_at) {
            (true, _) => println!("  tracking: locked over all {} frames; largest error {:.2} cm / {:.3}°", s.frames, s.max_trans_cm, s.max_rot_deg),
            (false, Some(at)) => {
                let reason = output.frames.last().map(|f| f.status.reason().to_string()).unwrap_or_default();
                println!("  tracking: LOCK LOST at frame {at} ({reason}) after {} frames", s.frames)
            }
            (false, None) => println!("  tracking: lock lost"),
        }
    }
}

/// Flags of `lear export`.
#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// A checkpoint folder, or a run folder (its best checkpoint, else its latest).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// The model folder to write (`model.bpk`, `model.toml`).
    #[arg(long)]
    pub out: PathBuf,
    /// Provenance written into the model card (data, command).
    #[arg(long, default_value = "")]
    pub trained_on: String,
}

/// Runs `lear export`.
pub fn run_export(args: ExportArgs) -> anyhow::Result<()> {
    let device = Backend::default().device();
    let dir = lear_localize::export_model(&args.checkpoint, &args.out, &args.trained_on, &device)?;
    println!("exported {} into {}", dir.display(), args.out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn init_pose_flag_parses_and_names_what_is_wrong() {
        let (frame, p) = parse_init_pose("12,0.1,-0.2,0.05,0.01,-0.02,0.03").unwrap();
        assert_eq!(frame, 12);
        assert_eq!((p.tx, p.ty, p.tz, p.rx, p.ry, p.rz), (0.1, -0.2, 0.05, 0.01, -0.02, 0.03));
        let e = parse_init_pose("12,0.1,0.2").unwrap_err().to_string();
        assert!(e.contains("six numbers"), "{e}");
        let e = format!("{:#}", parse_init_pose("x,0,0,0,0,0,0").unwrap_err());
        assert!(e.contains("FRAME"), "{e}");
        let e = format!("{:#}", parse_init_pose("3,0,0,nan,0,0,0").unwrap_err());
        assert!(e.contains("tz"), "{e}");
    }
}
