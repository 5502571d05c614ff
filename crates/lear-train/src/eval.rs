//! Evaluation of a network on a split (lear-reference.md §9), with the official metric's flaws
//! fixed beside it: per frame the EPE over the non-zero-GT pixels, the F1 outliers, Flow2Pose's
//! pose and its errors, both correct (‖t̂ − T_s‖) and legacy (`err_Pose` with §8.4's
//! prediction, biased by ‖(I − R_s)T_s‖), the inlier rate and the time split of Table III.
//! [`summarise`] gives the paper's numbers: median EPE over frames, mean and median errors over
//! the frames Flow2Pose did not flag.

use std::time::Instant;

use burn::tensor::{Device, Tensor};
use lear_data::Sample;
use lear_geom::{PoseErrors, pose_errors};
use lear_pnp::{FlowMatchMode, FlowPoseInput, FlowPoseOutcome, PnpOptions, flow_to_pose};
use nalgebra::{Isometry3, Vector3};
use serde::Serialize;

use crate::batch::make_batch;
use crate::config::Arch;
use crate::error::{Result, TrainError};
use crate::model::{FlowNet, Inference};
use lear_net::NetError;

/// How frames are evaluated.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    /// Flow iterations (24 in the official test).
    pub iters: usize,
    /// Depth normalisation, metres (back-projection in Flow2Pose).
    pub max_depth_m: f64,
    /// The PnP options ([`PnpOptions::lear_exact`] by default).
    pub pnp: PnpOptions,
    /// Positions (in evaluation order) of the frames whose per-iteration flows and edge maps
    /// are kept for figures.
    pub keep_iterations_of: Vec<usize>,
    /// How Flow2Pose turns the flow into observations (official truncation or sub-pixel).
    pub flow_match: FlowMatchMode,
    /// Whose flow Flow2Pose reads.
    pub flow_source: FlowSource,
}

/// Whose flow Flow2Pose reads in an evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FlowSource {
    /// The network's final flow.
    #[default]
    Network,
    /// The sample's ground-truth flow (§4.5), Flow2Pose's upper bound: the network is not run,
    /// and only the pixels with a GT flow are matched (elsewhere the GT says nothing, and a zero
    /// flow there would be a false match).
    GroundTruth,
    /// No flow at all: the baseline whose EPE is the GT flow's own size, what the network's
    /// EPE is to be read against. Sub-pixel Flow2Pose gives back the initial pose; the official
    /// matching makes no match of a pixel that does not move (§8.1), so there it fails.
    Zero,
}

impl FlowSource {
    /// `network` or `ground truth` (files, tables).
    pub fn name(self) -> &'static str {
        match self {
            FlowSource::Network => "network",
            FlowSource::GroundTruth => "ground truth",
            FlowSource::Zero => "zero",
        }
    }
}

impl EvalOptions {
    /// The official test settings with `iters` iterations.
    pub fn new(iters: usize, max_depth_m: f64) -> Self {
        EvalOptions { iters, max_depth_m, pnp: PnpOptions::lear_exact(), keep_iterations_of: Vec::new(), flow_match: FlowMatchMode::default(), flow_source: FlowSource::Network }
    }
}

/// Everything measured on one frame.
#[derive(Clone, Debug)]
pub struct FrameResult {
    /// The sequence.
    pub sequence: String,
    /// Its GT pose index.
    pub index: usize,
    /// Mean EPE over the pixels with a non-zero GT flow, px (NaN if there is none).
    pub epe: f64,
    /// Mean length of the GT flow over the same pixels, px: the EPE of a zero flow, the
    /// baseline [`FrameResult::epe`] is read against.
    pub zero_flow_epe: f64,
    /// The least-squares factor of the GT flow in the flow, Σ f·g / Σ g·g over the same
    /// pixels (1: the flow's component along the GT is all of it; 0: none; NaN without GT).
    pub flow_gain: f64,
    /// The cosine of the flow and the GT flow over the same pixels, Σ f·g / (‖f‖ ‖g‖).
    /// A gain near 1 with a low correlation is a flow of the right size and the wrong shape
    /// (docs/localize.md: a spatially coherent error moves the pose).
    pub flow_correlation: f64,
    /// Pixels with a non-zero GT flow.
    pub gt_pixels: usize,
    /// Of those, F1 outliers: EPE > 3 px and EPE/‖g‖ > 5 %.
    pub outliers: usize,
    /// Pixels of the depth input with a point.
    pub depth_pixels: usize,
    /// 2D–3D matches given to PnP.
    pub matches: usize,
    /// RANSAC inliers.
    pub inliers: usize,
    /// Why no pose was evaluated (None = a pose).
    pub failure: Option<String>,
    /// The errors of the initial pose (no correction).
    pub initial: PoseErrors,
    /// The errors of the refined pose.
    pub refined: Option<PoseErrors>,
    /// Encoding time, ms (NaN where the network does not split it).
    pub encode_ms: f64,
    /// Flow iterations, ms.
    pub iterate_ms: f64,
    /// Flow2Pose (matches + PnP), ms.
    pub pnp_ms: f64,
    /// Σ SmoothL1(t̂ − T_s) (m) + rotation error (rad) of the refined pose, or of the initial
    /// one where there is none: the validation criterion (lower is better).
    pub pose_score: f64,
    /// GT pose `Cn_T_C0`: the frame's camera from the first GT camera.
    pub cam_from_cam0: Isometry3<f64>,
    /// The initial pose, camera from the first GT camera.
    pub init_from_cam0: Isometry3<f64>,
    /// The refined pose, camera from the first GT camera.
    pub refined_from_cam0: Option<Isometry3<f64>>,
}

/// Per-iteration outputs of one frame, for figures.
#[derive(Clone, Debug)]
pub struct FrameIterations {
    /// Position of the frame in the evaluation.
    pub position: usize,
    /// The frame's sequence and GT index.
    pub sequence: String,
    /// GT pose index.
    pub index: usize,
    /// Crop height and width.
    pub size: [usize; 2],
    /// Each iteration's flow, 2×H×W channel-first (px).
    pub flows: Vec<Vec<f32>>,
    /// Each edge map, H×W (probability).
    pub edges: Vec<Vec<f32>>,
    /// The GT flow, 2×H×W (empty for a sample without GT).
    pub gt_flow: Vec<f32>,
    /// The depth input, H×W.
    pub depth: Vec<f32>,
}

/// The centre of a camera given its pose `cam_from_cam0`, in the first camera's frame (metres).
pub fn camera_centre(cam_from_cam0: &Isometry3<f64>) -> Vector3<f64> {
    cam_from_cam0.inverse().translation.vector
}

/// Evaluates `model` (in eval mode, on a plain device) on `samples`, one frame at a time as the
/// official test does (batch 1). `on_frame` sees each result as it is made.
pub fn evaluate<M: FlowNet>(
    model: &M,
    arch: Arch,
    samples: impl Iterator<Item = lear_data::error::Result<Vec<Sample>>>,
    options: &EvalOptions,
    device: &Device,
    on_frame: &mut dyn FnMut(&FrameResult),
) -> Result<(Vec<FrameResult>, Vec<FrameIterations>)> {
    let mut results = Vec::new();
    let mut kept = Vec::new();
    for batch in samples {
        for sample in batch? {
            let position = results.len();
            let keep = options.keep_iterations_of.contains(&position);
            let infer = |d, e, iters, keep_all| model.infer(d, e, iters, keep_all);
            let (result, iterations) = evaluate_sample(&infer, arch, &sample, options, keep, device)?;
            on_frame(&result);
            results.push(result);
            if let Some(mut it) = iterations {
                it.position = position;
                kept.push(it);
            }
        }
    }
    Ok((results, kept))
}

/// A network's inference pass, as [`FlowNet::infer`]: depth, events, iterations, keep every
/// iteration. `lear localize` passes its own model type through it.
pub type InferFn<'a> = dyn Fn(Tensor<4>, Tensor<4>, usize, bool) -> std::result::Result<Inference, NetError> + 'a;

/// Refines one sample and measures everything [`FrameResult`] holds; `keep` keeps its
/// per-iteration outputs. The pose errors come from the sample's perturbation (the true
/// correction). A sample without GT flow gets a NaN EPE and still goes through Flow2Pose; one
/// with GT flow but no non-zero GT pixel is flagged, as the official test skips it. With
/// [`FlowSource::GroundTruth`] the network is not run (its times are NaN) and Flow2Pose reads
/// the GT flow on the GT pixels; with [`FlowSource::Zero`] neither runs the network.
pub fn evaluate_sample(
    infer: &InferFn<'_>,
    arch: Arch,
    sample: &Sample,
    options: &EvalOptions,
    keep: bool,
    device: &Device,
) -> Result<(FrameResult, Option<FrameIterations>)> {
    let bad = |what: String| TrainError::Frame { sequence: sample.sequence.clone(), frame: sample.index, what };
    let batch = make_batch(std::slice::from_ref(sample), arch, f32::INFINITY, device)?;
    let [h, w] = batch.size;
    let read = |t: burn::tensor::Tensor<4>| t.into_data().try_into_vec_as::<f32>().map_err(|e| bad(format!("reading the flow: {e:?}")));
    // (final flow, every iteration's flow and edge map when kept, encode and iterate ms)
    let (flow, kept_flows, kept_edges, encode_ms, iterate_ms) = match options.flow_source {
        FlowSource::GroundTruth => {
            let gt = sample.gt.as_ref().ok_or_else(|| bad("the ground-truth flow was asked for, but the sample has no GT".into()))?;
            let flow = channel_first(&gt.flow.data);
            let kept = if keep { vec![flow.clone()] } else { Vec::new() };
            (flow, kept, Vec::new(), f64::NAN, f64::NAN)
        }
        FlowSource::Zero => {
            let flow = vec![0.0f32; 2 * h * w];
            let kept = if keep { vec![flow.clone()] } else { Vec::new() };
            (flow, kept, Vec::new(), f64::NAN, f64::NAN)
        }
        FlowSource::Network => {
            let inference = infer(batch.depth.clone(), batch.event.clone(), options.iters, keep)?;
            let flow = read(inference.flow)?;
            let (flows, edges) = if keep {
                (inference.flows.into_iter().map(read).collect::<Result<Vec<_>>>()?, inference.edges.into_iter().map(read).collect::<Result<Vec<_>>>()?)
            } else {
                (Vec::new(), Vec::new())
            };
            (flow, flows, edges, inference.encode_ms, inference.iterate_ms)
        }
    };

    // EPE and F1 over the pixels with a non-zero (integer) GT flow (§9).
    let hw = h * w;
    let (mut sum, mut gt_length, mut gt_pixels, mut outliers) = (0.0f64, 0.0f64, 0usize, 0usize);
    let (mut fg, mut gg, mut ff) = (0.0f64, 0.0f64, 0.0f64);
    let no_flow = Vec::new();
    let gt_flow_data = sample.gt.as_ref().map_or(&no_flow, |gt| &gt.flow.data);
    for (i, g) in gt_flow_data.iter().enumerate() {
        if g[0] != 0.0 || g[1] != 0.0 {
            let (du, dv) = (f64::from(flow[i] - g[0]), f64::from(flow[hw + i] - g[1]));
            let (fu, fv, gu, gv) = (f64::from(flow[i]), f64::from(flow[hw + i]), f64::from(g[0]), f64::from(g[1]));
            fg += fu * gu + fv * gv;
            gg += gu * gu + gv * gv;
            ff += fu * fu + fv * fv;
            let epe = (du * du + dv * dv).sqrt();
            let mag = f64::from(g[0]).hypot(f64::from(g[1]));
            sum += epe;
            gt_length += mag;
            gt_pixels += 1;
            outliers += usize::from(epe > 3.0 && epe / mag > 0.05);
        }
    }
    let epe = if gt_pixels > 0 { sum / gt_pixels as f64 } else { f64::NAN };
    let zero_flow_epe = if gt_pixels > 0 { gt_length / gt_pixels as f64 } else { f64::NAN };
    let flow_gain = if gg > 0.0 { fg / gg } else { f64::NAN };
    // A zero flow has no direction: its correlation is 0, not NaN.
    let flow_correlation = if gg > 0.0 { if ff > 0.0 { fg / (ff * gg).sqrt() } else { 0.0 } } else { f64::NAN };
    let depth_pixels = batch.depth_values.iter().filter(|&&d| d > 0.0).count();

    let true_gt_from_init = sample.perturbation.gt_from_init();
    let initial = pose_errors(&Isometry3::identity(), &true_gt_from_init);
    let init_from_cam0 = sample.perturbation.init_from_gt() * sample.cam_from_cam0;
    let cam = &sample.full_camera;
    let t_pnp = Instant::now();
    let (mut matches, mut inliers, mut failure, mut refined, mut refined_from_cam0) = (0, 0, None, None, None);
    let mut pose_score = frame_score(&Isometry3::identity(), &true_gt_from_init);
    let nonfinite_flow = flow.iter().filter(|v| !v.is_finite()).count();
    if nonfinite_flow > 0 {
        // Flow2Pose would cast NaN to pixel 0 and match nonsense: the frame fails instead.
        failure = Some(format!("the flow has {nonfinite_flow} values that are not finite (NaN or ∞)"));
    } else if sample.gt.is_some() && gt_pixels == 0 {
        failure = Some("no GT flow pixel (NaN EPE)".to_string());
    } else {
        let gt_masked_depth: Vec<f32>;
        let depth = if options.flow_source == FlowSource::GroundTruth {
            gt_masked_depth = batch.depth_values.iter().zip(gt_flow_data).map(|(&d, g)| if g[0] != 0.0 || g[1] != 0.0 { d } else { 0.0 }).collect();
            &gt_masked_depth
        } else {
            &batch.depth_values
        };
        let input = FlowPoseInput {
            flow: &flow,
            depth,
            mode: options.flow_match,
            height: h,
            width: w,
            calib: [cam.fx, cam.fy, cam.cx, cam.cy],
            crop_row: sample.crop.row_off as f64,
            crop_col: sample.crop.col_off as f64,
            max_depth: options.max_depth_m,
        };
        match flow_to_pose(&input, &options.pnp).map_err(|e| bad(format!("Flow2Pose: {e}")))? {
            FlowPoseOutcome::Pose(pose) => {
                matches = pose.num_matches;
                inliers = pose.inlier_pixels.len();
                refined = Some(pose_errors(&pose.est_from_init, &true_gt_from_init));
                refined_from_cam0 = Some(pose.est_from_init * init_from_cam0);
                pose_score = frame_score(&pose.est_from_init, &true_gt_from_init);
            }
            FlowPoseOutcome::TooFewMatches { matches: m } => {
                matches = m;
                failure = Some(format!("{m} matches (fewer than 4)"));
            }
            FlowPoseOutcome::NoPose { matches: m, num_inliers } => {
                matches = m;
                inliers = num_inliers;
                failure = Some(format!("RANSAC found no pose ({num_inliers} inliers of {m} matches)"));
            }
        }
    }
    let pnp_ms = t_pnp.elapsed().as_secs_f64() * 1e3;
    let iterations = if keep {
        let (flows, edges) = (kept_flows, kept_edges);
        let gt_flow = channel_first(gt_flow_data);
        Some(FrameIterations { position: 0, sequence: sample.sequence.clone(), index: sample.index, size: [h, w], flows, edges, gt_flow, depth: batch.depth_values.clone() })
    } else {
        None
    };
    Ok((
        FrameResult {
            sequence: sample.sequence.clone(),
            index: sample.index,
            epe,
            zero_flow_epe,
            flow_gain,
            flow_correlation,
            gt_pixels,
            outliers,
            depth_pixels,
            matches,
            inliers,
            failure,
            initial,
            refined,
            encode_ms,
            iterate_ms,
            pnp_ms,
            pose_score,
            cam_from_cam0: sample.cam_from_cam0,
            init_from_cam0,
            refined_from_cam0,
        },
        iterations,
    ))
}

/// A per-pixel (Δu, Δv) image as the network's channel-first layout: every Δu, then every Δv.
fn channel_first(flow: &[[f32; 2]]) -> Vec<f32> {
    flow.iter().map(|g| g[0]).chain(flow.iter().map(|g| g[1])).collect()
}

/// The numbers of a set of frames (`summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Frames evaluated.
    pub frames: usize,
    /// Frames without a pose (NaN EPE or Flow2Pose flagged), excluded from the pose statistics.
    pub failures: usize,
    /// Median over all frames of the initial translation error, cm.
    pub init_median_trans_cm: f64,
    /// Median over all frames of the initial rotation error, degrees.
    pub init_median_rot_deg: f64,
    /// Mean initial translation error, cm.
    pub init_mean_trans_cm: f64,
    /// Mean initial rotation error, degrees.
    pub init_mean_rot_deg: f64,
    /// Median refined translation error ‖t̂ − T_s‖, cm (the correct metric).
    pub median_trans_cm: f64,
    /// Median refined rotation error, degrees.
    pub median_rot_deg: f64,
    /// Mean refined translation error, cm.
    pub mean_trans_cm: f64,
    /// Mean refined rotation error, degrees.
    pub mean_rot_deg: f64,
    /// Median of the official, biased translation metric, cm (§11.2 item 1).
    pub legacy_median_trans_cm: f64,
    /// Mean of the official translation metric, cm.
    pub legacy_mean_trans_cm: f64,
    /// Median camera-centre error of the refined pose, cm.
    pub median_centre_cm: f64,
    /// Median over frames of the per-frame mean EPE, px (the paper's EPE).
    pub epe_median: f64,
    /// The same median for a zero flow (the GT flow's own length), px.
    pub zero_flow_epe_median: f64,
    /// Median over frames of [`FrameResult::flow_gain`].
    pub flow_gain_median: f64,
    /// Median over frames of [`FrameResult::flow_correlation`].
    pub flow_correlation_median: f64,
    /// F1: outlier percentage over all GT pixels of all frames.
    pub f1_percent: f64,
    /// Mean over frames of inliers / depth pixels.
    pub inlier_rate: f64,
    /// Mean encoding time per frame, ms.
    pub encode_ms: f64,
    /// Mean flow-iteration time per frame, ms.
    pub iterate_ms: f64,
    /// Mean Flow2Pose time per frame, ms.
    pub pnp_ms: f64,
    /// The validation score: mean over all frames of Σ SmoothL1(t̂ − T_s) (m) + rotation (rad),
    /// a failed frame scoring its initial error (lower is better).
    pub pose_score: f64,
}

/// The median of `v` (NaN for none; the mean of the two middle values for an even count).
pub fn median(v: &[f64]) -> f64 {
    let mut v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// The mean of the finite values of `v` (NaN for none).
pub fn mean(v: &[f64]) -> f64 {
    let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if f.is_empty() { f64::NAN } else { f.iter().sum::<f64>() / f.len() as f64 }
}

fn smooth_l1(x: f64) -> f64 {
    if x.abs() < 1.0 { 0.5 * x * x } else { x.abs() - 0.5 }
}

/// The pose score of an estimated correction against the true one ([`FrameResult::pose_score`]):
/// the official `ProposedLoss(1, 1)` form with the correct translation difference.
pub fn frame_score(est_gt_from_init: &Isometry3<f64>, true_gt_from_init: &Isometry3<f64>) -> f64 {
    let delta = est_gt_from_init.translation.vector - true_gt_from_init.translation.vector;
    let rotation = est_gt_from_init.rotation.angle_to(&true_gt_from_init.rotation);
    delta.iter().map(|&x| smooth_l1(x)).sum::<f64>() + rotation
}

/// Summarises `frames`.
pub fn summarise(frames: &[FrameResult]) -> Summary {
    let ok: Vec<&FrameResult> = frames.iter().filter(|f| f.refined.is_some()).collect();
    let refined = |get: fn(&PoseErrors) -> f64| ok.iter().map(|f| get(f.refined.as_ref().expect("filtered"))).collect::<Vec<f64>>();
    let initial = |get: fn(&PoseErrors) -> f64| frames.iter().map(|f| get(&f.initial)).collect::<Vec<f64>>();
    let (gt_pixels, outliers) = frames.iter().fold((0usize, 0usize), |(g, o), f| (g + f.gt_pixels, o + f.outliers));
    Summary {
        frames: frames.len(),
        failures: frames.len() - ok.len(),
        init_median_trans_cm: median(&initial(|e| e.translation_cm)),
        init_median_rot_deg: median(&initial(|e| e.rotation_deg)),
        init_mean_trans_cm: mean(&initial(|e| e.translation_cm)),
        init_mean_rot_deg: mean(&initial(|e| e.rotation_deg)),
        median_trans_cm: median(&refined(|e| e.translation_cm)),
        median_rot_deg: median(&refined(|e| e.rotation_deg)),
        mean_trans_cm: mean(&refined(|e| e.translation_cm)),
        mean_rot_deg: mean(&refined(|e| e.rotation_deg)),
        legacy_median_trans_cm: median(&refined(|e| e.legacy.translation_cm)),
        legacy_mean_trans_cm: mean(&refined(|e| e.legacy.translation_cm)),
        median_centre_cm: median(&refined(|e| e.camera_centre_cm)),
        epe_median: median(&frames.iter().map(|f| f.epe).collect::<Vec<_>>()),
        zero_flow_epe_median: median(&frames.iter().map(|f| f.zero_flow_epe).collect::<Vec<_>>()),
        flow_gain_median: median(&frames.iter().map(|f| f.flow_gain).collect::<Vec<_>>()),
        flow_correlation_median: median(&frames.iter().map(|f| f.flow_correlation).collect::<Vec<_>>()),
        f1_percent: if gt_pixels > 0 { 100.0 * outliers as f64 / gt_pixels as f64 } else { f64::NAN },
        inlier_rate: mean(&frames.iter().map(|f| if f.depth_pixels > 0 { f.inliers as f64 / f.depth_pixels as f64 } else { 0.0 }).collect::<Vec<_>>()),
        encode_ms: mean(&frames.iter().map(|f| f.encode_ms).collect::<Vec<_>>()),
        iterate_ms: mean(&frames.iter().map(|f| f.iterate_ms).collect::<Vec<_>>()),
        pnp_ms: mean(&frames.iter().map(|f| f.pnp_ms).collect::<Vec<_>>()),
        pose_score: mean(&frames.iter().map(|f| f.pose_score).collect::<Vec<_>>()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_mean_skip_non_finite_values() {
        assert_eq!(median(&[3.0, 1.0, f64::NAN, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&[]).is_nan());
        assert_eq!(mean(&[1.0, f64::NAN, 3.0]), 2.0);
    }

    #[test]
    fn the_score_is_smooth_l1_plus_radians() {
        let truth = Isometry3::new(Vector3::new(0.3, -0.2, 0.05), Vector3::new(0.0, 0.0, 0.04));
        assert!(frame_score(&truth, &truth).abs() < 1e-12);
        let est = Isometry3::new(Vector3::new(0.4, -0.2, 2.05), Vector3::new(0.0, 0.0, 0.04 + 0.5));
        // x off by 0.1 m (0.5·0.01), z by 2 m (2 − 0.5), 0.5 rad about z.
        assert!((frame_score(&est, &truth) - (0.005 + 1.5 + 0.5)).abs() < 1e-9);
    }
}
