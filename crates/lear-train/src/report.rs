//! What `lear eval` writes: `frames.csv` (one row per frame), `summary.json` and the table in
//! the layout of the paper's Table I (per sequence and over all frames: median translation
//! and rotation, initial and refined, with the correct and the official translation metric).

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use crate::checkpoint::write_file;
use crate::error::{Result, TrainError};
use crate::eval::{FrameResult, Summary, camera_centre, summarise};
use crate::metrics_log::cell;

/// The columns of `frames.csv`.
pub const FRAME_COLUMNS: [&str; 28] = [
    "sequence",
    "index",
    "epe",
    "gt_pixels",
    "outliers",
    "depth_pixels",
    "matches",
    "inliers",
    "failure",
    "init_trans_cm",
    "init_rot_deg",
    "trans_cm",
    "rot_deg",
    "legacy_trans_cm",
    "centre_cm",
    "encode_ms",
    "iterate_ms",
    "pnp_ms",
    "pose_score",
    "gt_x",
    "gt_y",
    "gt_z",
    "refined_x",
    "refined_y",
    "refined_z",
    "zero_flow_epe",
    "flow_gain",
    "flow_correlation",
];

/// Writes `frames.csv` to `path`.
pub fn write_frames_csv(path: &Path, frames: &[FrameResult]) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let csv_err = |source| TrainError::Csv { path: path.to_path_buf(), source };
    w.write_record(FRAME_COLUMNS).map_err(csv_err)?;
    for f in frames {
        let r = f.refined.as_ref();
        let opt = |v: Option<f64>| v.map_or(String::new(), cell);
        let gt = camera_centre(&f.cam_from_cam0);
        let refined = f.refined_from_cam0.as_ref().map(camera_centre);
        w.write_record([
            f.sequence.clone(),
            f.index.to_string(),
            cell(f.epe),
            f.gt_pixels.to_string(),
            f.outliers.to_string(),
            f.depth_pixels.to_string(),
            f.matches.to_string(),
            f.inliers.to_string(),
            f.failure.clone().unwrap_or_default(),
            cell(f.initial.translation_cm),
            cell(f.initial.rotation_deg),
            opt(r.map(|e| e.translation_cm)),
            opt(r.map(|e| e.rotation_deg)),
            opt(r.map(|e| e.legacy.translation_cm)),
            opt(r.map(|e| e.camera_centre_cm)),
            cell(f.encode_ms),
            cell(f.iterate_ms),
            cell(f.pnp_ms),
            cell(f.pose_score),
            cell(gt.x),
            cell(gt.y),
            cell(gt.z),
            opt(refined.map(|c| c.x)),
            opt(refined.map(|c| c.y)),
            opt(refined.map(|c| c.z)),
            cell(f.zero_flow_epe),
            cell(f.flow_gain),
            cell(f.flow_correlation),
        ])
        .map_err(csv_err)?;
    }
    let bytes = w.into_inner().map_err(|e| TrainError::Invalid { path: path.to_path_buf(), what: e.to_string() })?;
    write_file(path, &bytes)
}

/// `summary.json`: the summary of all frames, what was evaluated, and per sequence.
#[derive(Debug, Serialize)]
pub struct SummaryFile<'a> {
    /// Over all frames.
    #[serde(flatten)]
    pub all: &'a Summary,
    /// The checkpoint folder evaluated.
    pub checkpoint: String,
    /// Its architecture.
    pub arch: String,
    /// The split.
    pub split: String,
    /// Flow iterations.
    pub iters: usize,
    /// Flow2Pose's matching: `official` (truncated flow) or `subpixel`.
    pub flow2pose: String,
    /// Whose flow Flow2Pose read: `network` or `ground truth` (the upper bound).
    pub flow: String,
    /// The process's peak resident memory, MiB (Linux; NaN elsewhere).
    pub peak_rss_mib: f64,
    /// Per sequence.
    pub sequences: Vec<(String, Summary)>,
}

/// Writes `summary.json`.
pub fn write_summary_json(path: &Path, file: &SummaryFile) -> Result<()> {
    // serde_json writes NaN as null, which is what a reader should see for "no value".
    let text = serde_json::to_string_pretty(file).map_err(|e| TrainError::Invalid { path: path.to_path_buf(), what: e.to_string() })?;
    write_file(path, text.as_bytes())
}

/// The frames of each sequence, in first-seen order, with their summaries.
pub fn per_sequence(frames: &[FrameResult]) -> Vec<(String, Summary)> {
    let mut names: Vec<String> = Vec::new();
    for f in frames {
        if !names.contains(&f.sequence) {
            names.push(f.sequence.clone());
        }
    }
    names
        .into_iter()
        .map(|n| {
            let of: Vec<FrameResult> = frames.iter().filter(|f| f.sequence == n).cloned().collect();
            (n, summarise(&of))
        })
        .collect()
}

/// The table in the layout of the paper's Table I (median errors; mean beside them as in its
/// Table II), one row per sequence and one over all frames, as Markdown, under the heading
/// `label` (what was evaluated: the network and Flow2Pose's mode). Beside the EPE stands the
/// EPE a zero flow would have (the GT flow's length): a network's flow helps only below it.
pub fn table(label: &str, sequences: &[(String, Summary)], all: &Summary) -> String {
    let f = |v: f64, p: usize| if v.is_finite() { format!("{v:.p$}") } else { "–".into() };
    let mut out = String::new();
    let _ = writeln!(out, "{label}: median (mean) errors; t = ‖t̂ − T_s‖, official t = the code's biased metric (lear-reference §9)\n");
    let _ = writeln!(out, "| sequence | frames | failed | initial t (cm) / R (°) | t (cm) / R (°) | mean t / R | official t (cm) | EPE (px) | zero-flow EPE (px) | F1 (%) | flow gain / correlation |");
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|---|");
    let row = |out: &mut String, name: &str, s: &Summary| {
        let _ = writeln!(
            out,
            "| {name} | {} | {} | {} / {} | {} / {} | {} / {} | {} | {} | {} | {} | {} / {} |",
            s.frames,
            s.failures,
            f(s.init_median_trans_cm, 2),
            f(s.init_median_rot_deg, 2),
            f(s.median_trans_cm, 2),
            f(s.median_rot_deg, 2),
            f(s.mean_trans_cm, 2),
            f(s.mean_rot_deg, 2),
            f(s.legacy_median_trans_cm, 2),
            f(s.epe_median, 2),
            f(s.zero_flow_epe_median, 2),
            f(s.f1_percent, 1),
            f(s.flow_gain_median, 2),
            f(s.flow_correlation_median, 2),
        );
    };
    for (name, s) in sequences {
        row(&mut out, name, s);
    }
    if sequences.len() != 1 {
        row(&mut out, "all", all);
    }
    let _ = writeln!(
        out,
        "\nruntime per frame: encoding {} ms, flow iterations {} ms, Flow2Pose {} ms; inlier rate {}",
        f(all.encode_ms, 1),
        f(all.iterate_ms, 1),
        f(all.pnp_ms, 1),
        f(all.inlier_rate, 3)
    );
    out
}

/// The process's peak resident set (VmHWM), MiB; NaN where /proc is not available.
pub fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find_map(|l| l.strip_prefix("VmHWM:").map(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())))
        .flatten()
        .map_or(f64::NAN, |kb| kb / 1024.0)
}
