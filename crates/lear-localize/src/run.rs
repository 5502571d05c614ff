//! `lear localize`'s job on one raw sequence (M3ED layout, real or simulated): choose the
//! frames and their initial poses (an init-pose CSV, one frame, or closed-loop tracking),
//! refine each, and write the trajectories, the errors and the figure.
//!
//! Event frames depend only on time, so a background thread builds them ahead while the
//! network runs; the local map and the depth input depend on the initial pose and are built
//! when it is known (in tracking, only after the previous frame is refined).

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Instant;

use burn::tensor::Device;
use lear_data::{Camera, EventFrameOptions, M3edFiles, M3edFrames, M3edSequence};
use lear_geom::{Perturbation, PerturbationRange};
use nalgebra::Isometry3;
use rand::SeedableRng;
use serde::Serialize;

use crate::error::{LocalizeError, Result};
use crate::model::Model;
use crate::refine::{FrameRefiner, RefineOptions, Refined};
use crate::track::{ConstantVelocity, Convergence, FrameVerdict, LockMonitor, LockOptions, Probe};

/// Where the initial poses come from.
#[derive(Clone, Debug)]
pub enum InitPoses {
    /// Rows `(GT pose id, perturbation H_s)` with the official semantics (lear-reference.md
    /// §5): the initial camera is H_s⁻¹ · the GT camera. Frames without a row are skipped.
    Rows(Vec<(usize, Perturbation)>),
    /// Closed-loop tracking from the first frame on (or from `start`'s frame, with its
    /// perturbation): every later initial pose is the constant-velocity prediction.
    Track {
        /// The first frame and its perturbation; `None`: the sequence's first frame with a
        /// perturbation drawn from `range` with `seed`.
        start: Option<(usize, Perturbation)>,
        /// The draw's range.
        range: PerturbationRange,
        /// The draw's seed.
        seed: u64,
        /// When a refinement is trusted.
        lock: LockOptions,
    },
}

/// What to localise and how.
#[derive(Clone, Debug)]
pub struct LocalizeRequest {
    /// The sequence folder (M3ED layout: `<seq>_data.h5`, `<seq>_pose_gt.h5`, `<seq>_global.pcd`).
    pub sequence: PathBuf,
    /// The sequence's name, when the folder holds several.
    pub name: Option<String>,
    /// The camera: the left or right event camera, or the RGB camera for a model on RGB frames.
    pub camera: Camera,
    /// The initial poses.
    pub init: InitPoses,
    /// Refinement settings.
    pub refine: RefineOptions,
    /// Frames (GT ids) whose per-iteration flows and edge maps are kept for figures.
    pub keep_iterations_of: Vec<usize>,
}

/// How the job judged a frame.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FrameStatus {
    /// Flow2Pose gave a pose (given initial poses).
    Refined,
    /// Flow2Pose gave none (given initial poses): the reason.
    Failed(String),
    /// Tracking: the refinement was trusted.
    Locked,
    /// Tracking: not trusted; the prediction stands in (the reason).
    Coasting(String),
    /// Tracking: the lock was lost here and tracking stopped (the reason).
    Lost(String),
}

impl FrameStatus {
    /// One word for CSV files.
    pub fn word(&self) -> &'static str {
        match self {
            FrameStatus::Refined => "refined",
            FrameStatus::Failed(_) => "failed",
            FrameStatus::Locked => "locked",
            FrameStatus::Coasting(_) => "coasting",
            FrameStatus::Lost(_) => "lost",
        }
    }

    /// The reason, if any.
    pub fn reason(&self) -> &str {
        match self {
            FrameStatus::Failed(r) | FrameStatus::Coasting(r) | FrameStatus::Lost(r) => r,
            FrameStatus::Refined | FrameStatus::Locked => "",
        }
    }
}

/// One frame of the job's output.
#[derive(Clone, Debug)]
pub struct LocalizedFrame {
    /// The refinement (with its errors against the GT).
    pub refined: Refined,
    /// How it was judged.
    pub status: FrameStatus,
    /// The job's pose of the frame, `cam_from_cam0`: the refined pose, or in tracking the
    /// prediction where the refinement was not trusted; `None` for a failed frame.
    pub pose: Option<Isometry3<f64>>,
    /// Tracking: what the convergence probe measured, when the frame was probed and both
    /// refinements gave a pose.
    pub convergence: Option<Convergence>,
    /// Time of the probe's second refinement, ms (0 when not probed).
    pub probe_ms: f64,
}

/// Everything the job produced.
#[derive(Debug)]
pub struct LocalizeOutput {
    /// The sequence's name.
    pub sequence: String,
    /// The network input size (width, height).
    pub size: (usize, usize),
    /// Flow iterations.
    pub iters: usize,
    /// Flow2Pose's matching.
    pub flow_match: lear_pnp::FlowMatchMode,
    /// Every frame, in processing order.
    pub frames: Vec<LocalizedFrame>,
    /// Wall time of the loop over the frames (built and refined), seconds.
    pub seconds: f64,
    /// Tracking: the GT id where the lock was lost.
    pub lost_at: Option<usize>,
    /// Tracking: the lock test's settings.
    pub lock: Option<LockOptions>,
}

/// Opens the sequence of `request` with the model card's map crop and event frames.
pub fn open_sequence(request: &LocalizeRequest, model: &Model) -> Result<M3edFrames> {
    let files = match &request.name {
        Some(name) => M3edFiles::named(&request.sequence, name)?,
        None => M3edFiles::in_dir(&request.sequence)?,
    };
    let image = request.camera.image_kind();
    if image != model.image() {
        return Err(LocalizeError::Invalid {
            path: model.weights.clone(),
            what: format!(
                "the model reads {}s, the job was given the {} camera's {}s (`--input {}`)",
                model.image().frame_name(),
                request.camera.name(),
                image.frame_name(),
                model.image().name()
            ),
        });
    }
    let events: EventFrameOptions = model.card.events;
    Ok(M3edFrames::new(M3edSequence::open(files, request.camera)?, model.card.range, events))
}

/// The frames (GT ids) of `init` in processing order, each with its given perturbation (none
/// past the first in tracking). Ids outside the frames the sequence can build are an error
/// naming `source`.
fn plan(frames: &M3edFrames, init: &InitPoses, source: &Path) -> Result<Vec<(usize, Option<Perturbation>)>> {
    // GT poses 1..=N−2: the first has no event window before it, the last none after.
    let valid = 1..=frames.len().saturating_sub(2);
    let check = |id: usize, what: &str| {
        if valid.contains(&id) {
            Ok(())
        } else {
            Err(LocalizeError::Invalid {
                path: source.to_path_buf(),
                what: format!(
                    "{what} {id} is not a frame of `{}`: frames are GT pose ids {}..={} ({} GT poses; the first and last have no event window)",
                    frames.sequence.files.sequence,
                    valid.start(),
                    valid.end(),
                    frames.len()
                ),
            })
        }
    };
    if valid.is_empty() {
        return Err(LocalizeError::Invalid { path: frames.sequence.files.pose_gt.clone(), what: format!("only {} GT poses: no frame to localise", frames.len()) });
    }
    match init {
        InitPoses::Rows(rows) => {
            for (id, _) in rows {
                check(*id, "id")?;
            }
            Ok(rows.iter().map(|(id, p)| (*id, Some(*p))).collect())
        }
        InitPoses::Track { start, range, seed, .. } => {
            let (first, p) = match start {
                Some((id, p)) => {
                    check(*id, "start frame")?;
                    (*id, *p)
                }
                None => (*valid.start(), Perturbation::sample(range, &mut rand_pcg::Pcg64Mcg::seed_from_u64(*seed))),
            };
            Ok(std::iter::once((first, Some(p))).chain((first + 1..=*valid.end()).map(|id| (id, None))).collect())
        }
    }
}

/// Runs the job. `on_frame(done, total, frame)` sees each frame as it is finished and may stop
/// the job ([`ControlFlow::Break`]: [`LocalizeError::Stopped`]); `source` names where the
/// initial poses came from (for errors).
pub fn localize(
    model: &Model,
    frames: &M3edFrames,
    request: &LocalizeRequest,
    init_source: &Path,
    device: &Device,
    on_frame: &mut dyn FnMut(usize, usize, &LocalizedFrame) -> ControlFlow<()>,
) -> Result<LocalizeOutput> {
    let refiner = FrameRefiner::new(model, frames, &request.refine, device)?;
    let planned = plan(frames, &request.init, init_source)?;
    let total = planned.len();
    let started = Instant::now();
    let mut out = Vec::with_capacity(total);
    let mut lost_at = None;
    let tracking = match &request.init {
        InitPoses::Track { lock, .. } => Some(*lock),
        InitPoses::Rows(_) => None,
    };
    let mut motion = ConstantVelocity::new();
    let mut monitor = tracking.map(LockMonitor::new);

    std::thread::scope(|scope| -> Result<()> {
        // Event frames ahead of the network, two in flight.
        let (tx, rx) = mpsc::sync_channel(2);
        let ids: Vec<usize> = planned.iter().map(|(id, _)| *id).collect();
        scope.spawn(move || {
            for id in ids {
                if tx.send((id, frames.event_frame(id))).is_err() {
                    break; // the consumer stopped
                }
            }
        });
        for (k, (id, given)) in planned.iter().enumerate() {
            let (got, event) = rx.recv().map_err(|_| LocalizeError::Argument { what: "the event-frame thread stopped".into() })?;
            debug_assert_eq!(got, *id);
            let (t_us, event_frame, _) = event?;
            let gt = frames.cam_from_cam0(*id);
            let init_from_cam0 = match given {
                Some(p) => p.init_from_gt() * gt,
                None => motion.predict(frames.sequence.poses.ts_us[*id]).expect("tracking starts with a given pose"),
            };
            let keep = request.keep_iterations_of.contains(id);
            // The probe needs the event frame a second time, and only when the first
            // refinement gave a pose.
            let probed = tracking.is_some_and(|lock| lock.probes(k));
            let probe_events = probed.then(|| event_frame.clone());
            let refined = refiner.refine(*id, &init_from_cam0, t_us, event_frame, keep)?;
            let r = &refined.result;
            let probe_started = Instant::now();
            let probe = match (tracking, probe_events, &r.refined_from_cam0) {
                (Some(lock), Some(events), Some(first)) => {
                    let offset = lock.probe_offset(*id);
                    let second = refiner.refine(*id, &(offset * init_from_cam0), t_us, events, false)?;
                    match (&second.result.refined_from_cam0, &second.result.failure) {
                        (Some(pose), _) => Probe::Measured(Convergence::measure(first, pose, &offset)),
                        (None, reason) => Probe::Failed(reason.clone().unwrap_or_else(|| "Flow2Pose found no pose".into())),
                    }
                }
                _ => Probe::Skipped,
            };
            let probe_ms = if matches!(probe, Probe::Skipped) { 0.0 } else { probe_started.elapsed().as_secs_f64() * 1e3 };
            let convergence = match &probe {
                Probe::Measured(c) => Some(*c),
                _ => None,
            };
            let (status, pose) = match monitor.as_mut() {
                None => match &r.failure {
                    None => (FrameStatus::Refined, r.refined_from_cam0),
                    Some(reason) => (FrameStatus::Failed(reason.clone()), None),
                },
                Some(m) => match m.judge(&init_from_cam0, r.refined_from_cam0.as_ref(), r.failure.as_deref(), r.matches, r.inliers, &probe) {
                    FrameVerdict::Locked => (FrameStatus::Locked, r.refined_from_cam0),
                    FrameVerdict::Coasting(reason) => (FrameStatus::Coasting(reason), Some(init_from_cam0)),
                    FrameVerdict::Lost(reason) => (FrameStatus::Lost(reason), Some(init_from_cam0)),
                },
            };
            if let (Some(_), Some(p)) = (tracking, pose) {
                motion.accept(refined.ts_us, p);
            }
            let lost = matches!(status, FrameStatus::Lost(_));
            let frame = LocalizedFrame { refined, status, pose, convergence, probe_ms };
            let flow = on_frame(k + 1, total, &frame);
            out.push(frame);
            if flow.is_break() {
                return Err(LocalizeError::Stopped { done: k + 1, total });
            }
            if lost {
                lost_at = Some(*id);
                break;
            }
        }
        Ok(())
    })?;
    Ok(LocalizeOutput {
        sequence: frames.sequence.files.sequence.clone(),
        size: refiner.size(),
        iters: request.refine.iters.unwrap_or(model.card.iters),
        flow_match: request.refine.flow_match,
        frames: out,
        seconds: started.elapsed().as_secs_f64(),
        lost_at,
        lock: tracking,
    })
}
