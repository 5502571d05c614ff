//! The files of a localisation: `refined.tum`, `initial.tum` and `gt.tum` (the job's poses,
//! the initial poses and the ground truth, TUM format), `errors.csv` (one row per frame),
//! `summary.json` (the numbers of the whole run) and `trajectory.png` (the paper's Fig. 6:
//! ground truth green, initial blue, refined red), plus `iterations_<id>.png` and
//! `gt_flow_<id>.png` for frames whose iterations were kept. Every file is written to a
//! temporary name and renamed, so a killed run leaves no half-written file.

use std::path::{Path, PathBuf};

use lear_geom::{PoseErrors, pose_errors};
use lear_train::eval::{camera_centre, mean, median};
use lear_train::figures::{iteration_figures, trajectory_png};
use nalgebra::Isometry3;
use serde::Serialize;

use crate::error::{LocalizeError, Result, io_err};
use crate::run::{FrameStatus, LocalizeOutput, LocalizedFrame};
use crate::tum::{TumPose, write_tum};

/// The errors of the job's pose of a frame against its GT pose: the correction it applied to
/// the initial pose scored against the true one, exactly as `lear eval` scores a frame
/// (lear-reference.md §9; correct and legacy translation metrics). `None` without a pose.
pub fn output_errors(frame: &LocalizedFrame) -> Option<PoseErrors> {
    let r = &frame.refined.result;
    let pose = frame.pose?;
    let init_from_cam0 = r.init_from_cam0;
    Some(pose_errors(&(pose * init_from_cam0.inverse()), &(r.cam_from_cam0 * init_from_cam0.inverse())))
}

/// Mean time per frame of each stage, ms.
#[derive(Clone, Debug, Serialize)]
pub struct StageTimes {
    /// The frame's input from its initial pose: local map, depth input (and the GT flow when
    /// asked for). The event frame is built ahead on another thread and is not counted.
    pub input_ms: f64,
    /// Feature and context encoding.
    pub encode_ms: f64,
    /// Flow iterations.
    pub iterate_ms: f64,
    /// Flow2Pose (matches, RANSAC, LM).
    pub pnp_ms: f64,
    /// Tracking: the convergence probe's second refinement (0 on frames not probed).
    pub probe_ms: f64,
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct LocalizeSummary {
    /// The sequence.
    pub sequence: String,
    /// The model's weights file.
    pub model: String,
    /// Its architecture.
    pub arch: String,
    /// Network input (width, height).
    pub size: (usize, usize),
    /// Flow iterations.
    pub iters: usize,
    /// `rows` (given initial poses) or `track`.
    pub mode: String,
    /// Flow2Pose's matching: `official` (the flow truncated to whole pixels) or `subpixel`.
    pub flow2pose: String,
    /// Frames processed.
    pub frames: usize,
    /// Frames without a pose (Flow2Pose failed), or in tracking, not trusted (coasting).
    pub failures: usize,
    /// Frames per second of the whole loop (inputs, network, PnP).
    pub fps: f64,
    /// Mean time per frame of each stage.
    pub stages: StageTimes,
    /// Median initial translation error over all frames, cm.
    pub init_median_trans_cm: f64,
    /// Median initial rotation error, degrees.
    pub init_median_rot_deg: f64,
    /// Mean initial translation error, cm.
    pub init_mean_trans_cm: f64,
    /// Mean initial rotation error, degrees.
    pub init_mean_rot_deg: f64,
    /// Median error of the job's poses (frames with one), cm.
    pub median_trans_cm: f64,
    /// Median rotation error, degrees.
    pub median_rot_deg: f64,
    /// Mean translation error, cm.
    pub mean_trans_cm: f64,
    /// Mean rotation error, degrees.
    pub mean_rot_deg: f64,
    /// Largest translation error of a job's pose, cm (the bound a track held).
    pub max_trans_cm: f64,
    /// Largest rotation error, degrees.
    pub max_rot_deg: f64,
    /// Median camera-centre error, cm.
    pub median_centre_cm: f64,
    /// Median over frames of the mean EPE, px (NaN unless the GT flow was built).
    pub epe_median: f64,
    /// The same median for a zero flow (the GT flow's own length), px: the EPE baseline.
    pub zero_flow_epe_median: f64,
    /// Median of the frames' flow gain against the GT flow (lear-train's `FrameResult::flow_gain`).
    pub flow_gain_median: f64,
    /// Median of the frames' flow correlation with the GT flow.
    pub flow_correlation_median: f64,
    /// Tracking: whether the lock held over every frame.
    pub locked: Option<bool>,
    /// Tracking: the GT id where the lock was lost.
    pub lost_at: Option<usize>,
    /// Tracking: the median over probed frames of the convergence probe's larger ratio
    /// (0: both starts refined to one pose; 1: the refinement left them apart).
    pub median_contraction: Option<f64>,
    /// Tracking: the lock test's settings.
    pub lock: Option<crate::track::LockOptions>,
}

/// The summary of `output` with model `model` (its weights path) and `arch`.
pub fn summarise(output: &LocalizeOutput, model: &str, arch: &str, tracking: bool) -> LocalizeSummary {
    let contractions: Vec<f64> = output.frames.iter().filter_map(|f| f.convergence.map(|c| c.worst())).collect();
    let frames = &output.frames;
    let errors: Vec<PoseErrors> = frames.iter().filter_map(output_errors).collect();
    let init = |get: fn(&PoseErrors) -> f64| frames.iter().map(|f| get(&f.refined.result.initial)).collect::<Vec<f64>>();
    let out = |get: fn(&PoseErrors) -> f64| errors.iter().map(get).collect::<Vec<f64>>();
    let max = |v: Vec<f64>| v.into_iter().filter(|x| x.is_finite()).fold(f64::NAN, f64::max);
    let failures = frames.iter().filter(|f| !matches!(f.status, FrameStatus::Refined | FrameStatus::Locked)).count();
    let stage = |get: fn(&LocalizedFrame) -> f64| mean(&frames.iter().map(get).collect::<Vec<_>>());
    LocalizeSummary {
        sequence: output.sequence.clone(),
        model: model.to_string(),
        arch: arch.to_string(),
        size: output.size,
        iters: output.iters,
        mode: if tracking { "track" } else { "rows" }.into(),
        flow2pose: output.flow_match.name().into(),
        frames: frames.len(),
        failures,
        fps: if output.seconds > 0.0 { frames.len() as f64 / output.seconds } else { f64::NAN },
        stages: StageTimes {
            input_ms: stage(|f| f.refined.build_ms),
            encode_ms: stage(|f| f.refined.result.encode_ms),
            iterate_ms: stage(|f| f.refined.result.iterate_ms),
            pnp_ms: stage(|f| f.refined.result.pnp_ms),
            probe_ms: stage(|f| f.probe_ms),
        },
        init_median_trans_cm: median(&init(|e| e.translation_cm)),
        init_median_rot_deg: median(&init(|e| e.rotation_deg)),
        init_mean_trans_cm: mean(&init(|e| e.translation_cm)),
        init_mean_rot_deg: mean(&init(|e| e.rotation_deg)),
        median_trans_cm: median(&out(|e| e.translation_cm)),
        median_rot_deg: median(&out(|e| e.rotation_deg)),
        mean_trans_cm: mean(&out(|e| e.translation_cm)),
        mean_rot_deg: mean(&out(|e| e.rotation_deg)),
        max_trans_cm: max(out(|e| e.translation_cm)),
        max_rot_deg: max(out(|e| e.rotation_deg)),
        median_centre_cm: median(&out(|e| e.camera_centre_cm)),
        epe_median: median(&frames.iter().map(|f| f.refined.result.epe).collect::<Vec<_>>()),
        zero_flow_epe_median: median(&frames.iter().map(|f| f.refined.result.zero_flow_epe).collect::<Vec<_>>()),
        flow_gain_median: median(&frames.iter().map(|f| f.refined.result.flow_gain).collect::<Vec<_>>()),
        flow_correlation_median: median(&frames.iter().map(|f| f.refined.result.flow_correlation).collect::<Vec<_>>()),
        locked: tracking.then_some(output.lost_at.is_none()),
        lost_at: output.lost_at,
        median_contraction: (!contractions.is_empty()).then(|| median(&contractions)),
        lock: output.lock,
    }
}

/// The columns of `errors.csv`.
pub const ERROR_COLUMNS: [&str; 22] = [
    "id",
    "timestamp_s",
    "status",
    "reason",
    "init_trans_cm",
    "init_rot_deg",
    "trans_cm",
    "rot_deg",
    "legacy_trans_cm",
    "centre_cm",
    "matches",
    "inliers",
    "epe",
    "flow_gain",
    "flow_correlation",
    "input_ms",
    "encode_ms",
    "iterate_ms",
    "pnp_ms",
    "probe_rot_ratio",
    "probe_trans_ratio",
    "probe_ms",
];

fn cell(v: f64) -> String {
    if v.is_finite() { format!("{v:.6}") } else { String::new() }
}

fn csv_err(path: &Path) -> impl Fn(csv::Error) -> LocalizeError + '_ {
    move |e| LocalizeError::Invalid { path: path.to_path_buf(), what: e.to_string() }
}

/// Writes `errors.csv`: one row per frame, ordered by GT id.
pub fn write_errors_csv(path: &Path, frames: &[&LocalizedFrame]) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(ERROR_COLUMNS).map_err(csv_err(path))?;
    for f in frames {
        let r = &f.refined.result;
        let e = output_errors(f);
        let opt = |get: fn(&PoseErrors) -> f64| e.as_ref().map_or(String::new(), |e| cell(get(e)));
        w.write_record([
            r.index.to_string(),
            format!("{:.6}", f.refined.ts_us as f64 * 1e-6),
            f.status.word().to_string(),
            f.status.reason().to_string(),
            cell(r.initial.translation_cm),
            cell(r.initial.rotation_deg),
            opt(|e| e.translation_cm),
            opt(|e| e.rotation_deg),
            opt(|e| e.legacy.translation_cm),
            opt(|e| e.camera_centre_cm),
            r.matches.to_string(),
            r.inliers.to_string(),
            cell(r.epe),
            cell(r.flow_gain),
            cell(r.flow_correlation),
            cell(f.refined.build_ms),
            cell(r.encode_ms),
            cell(r.iterate_ms),
            cell(r.pnp_ms),
            f.convergence.map_or(String::new(), |c| cell(c.rotation_ratio)),
            f.convergence.map_or(String::new(), |c| cell(c.translation_ratio)),
            cell(f.probe_ms),
        ])
        .map_err(csv_err(path))?;
    }
    let bytes = w.into_inner().map_err(|e| LocalizeError::Invalid { path: path.to_path_buf(), what: e.to_string() })?;
    Ok(lear_train::checkpoint::write_file(path, &bytes)?)
}

/// Writes every file of `output` into `out` (created if missing); returns the paths.
pub fn write_outputs(out: &Path, output: &LocalizeOutput, summary: &LocalizeSummary) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).map_err(io_err("create", out))?;
    // Parts a killed run left under names this run may not write again.
    lear_io::remove_stale_parts(out).map_err(io_err("clean", out))?;
    let mut frames: Vec<&LocalizedFrame> = output.frames.iter().collect();
    frames.sort_by_key(|f| f.refined.result.index);
    let t_s = |f: &LocalizedFrame| f.refined.ts_us as f64 * 1e-6;
    let mut files = Vec::new();
    let mut tum = |name: &str, poses: Vec<TumPose>| -> Result<()> {
        let path = out.join(name);
        write_tum(&path, &poses)?;
        files.push(path);
        Ok(())
    };
    tum("refined.tum", frames.iter().filter_map(|f| f.pose.map(|p| TumPose { t_s: t_s(f), cam_from_cam0: p })).collect())?;
    tum("initial.tum", frames.iter().map(|f| TumPose { t_s: t_s(f), cam_from_cam0: f.refined.result.init_from_cam0 }).collect())?;
    tum("gt.tum", frames.iter().map(|f| TumPose { t_s: t_s(f), cam_from_cam0: f.refined.result.cam_from_cam0 }).collect())?;

    let errors = out.join("errors.csv");
    write_errors_csv(&errors, &frames)?;
    files.push(errors);

    let json = out.join("summary.json");
    let text = serde_json::to_string_pretty(summary).map_err(|e| LocalizeError::Invalid { path: json.clone(), what: e.to_string() })?;
    lear_train::checkpoint::write_file(&json, text.as_bytes())?;
    files.push(json);

    let xyz = |p: &Isometry3<f64>| {
        let c = camera_centre(p);
        [c.x, c.y, c.z]
    };
    let gt: Vec<[f64; 3]> = frames.iter().map(|f| xyz(&f.refined.result.cam_from_cam0)).collect();
    let initial: Vec<[f64; 3]> = frames.iter().map(|f| xyz(&f.refined.result.init_from_cam0)).collect();
    let refined: Vec<[f64; 3]> = frames.iter().filter_map(|f| f.pose.as_ref().map(xyz)).collect();
    let trajectory = out.join("trajectory.png");
    write_png_atomically(&trajectory, |tmp| trajectory_png(tmp, &output.sequence, &gt, &initial, &refined).map_err(Into::into))?;
    files.push(trajectory);

    for f in &frames {
        let Some(it) = &f.refined.iterations else { continue };
        let [h, w] = it.size;
        let path = out.join(format!("iterations_{:05}.png", it.index));
        let gt_path = out.join(format!("gt_flow_{:05}.png", it.index));
        // The GT flow (with --epe) sets the colour scale of both.
        let (strip, gt) = iteration_figures(&path, &it.flows, &it.edges, &it.gt_flow, h, w).map_err(lear_train::TrainError::from)?;
        for (image, path) in [(Some(strip), path), (gt, gt_path)] {
            let Some(image) = image else { continue };
            write_png_atomically(&path, |tmp| image.save(tmp).map_err(|e| LocalizeError::Invalid { path: tmp.to_path_buf(), what: e.to_string() }))?;
            files.push(path);
        }
    }
    Ok(files)
}

/// Runs `write(part)` on lear-io's part name beside `path`, then renames it into place.
fn write_png_atomically(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    lear_io::write_with_mapped(path, write, io_err("write", path))
}

impl From<lear_train::figures::FigureError> for LocalizeError {
    fn from(e: lear_train::figures::FigureError) -> Self {
        LocalizeError::Train(e.into())
    }
}
