//! One frame, refined: the initial pose's local map and depth input, the event frame, the
//! network's flow and Flow2Pose's pose (lear-reference.md §4–§8), built on the fly from a raw
//! sequence through `lear-data`'s sample builder, the one that training and `lear eval` use.
//!
//! The local map is cropped around the *initial* pose (`M3edFrames::local_map_around`), so
//! nothing a frame's input holds depends on the ground truth; the GT pose only scores the result.

use std::time::Instant;

use burn::tensor::Device;
use lear_data::{Frame, M3edFrames, Targets, build_sample};
use lear_depth::CropWindow;
use lear_geom::{Perturbation, PinholeCamera};
use lear_pnp::{FlowMatchMode, PnpOptions};
use lear_train::eval::FlowSource;
use lear_train::{EvalOptions, FrameIterations, FrameResult, evaluate_sample};
use nalgebra::{Isometry3, Point3};

use crate::error::{LocalizeError, Result};
use crate::model::Model;

/// How frames are refined.
#[derive(Clone, Debug)]
pub struct RefineOptions {
    /// Flow iterations [default: the model card's].
    pub iters: Option<usize>,
    /// Network input size (width, height) [default: the model card's crop].
    pub size: Option<(usize, usize)>,
    /// Flow2Pose's PnP settings.
    pub pnp: PnpOptions,
    /// Also build the GT flow, for the EPE (costs a second projection per frame).
    pub gt_flow: bool,
    /// How Flow2Pose turns the flow into observations.
    pub flow_match: FlowMatchMode,
    /// Whose flow Flow2Pose reads: the network's, or the GT flow (the upper bound of
    /// Flow2Pose and of tracking; the network is not run, and the GT flow is built).
    pub flow_source: FlowSource,
    /// Refinement passes: every pass after the first starts from the pose of the one before,
    /// with the local map, the depth input (and the GT flow) rebuilt there. 1 is the paper's
    /// single pass; the official code's multi-pass network was removed (lear-reference.md §2).
    pub passes: usize,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions {
            iters: None,
            size: None,
            pnp: PnpOptions::lear_exact(),
            gt_flow: false,
            flow_match: FlowMatchMode::default(),
            flow_source: FlowSource::Network,
            passes: 1,
        }
    }
}

/// One refined frame.
#[derive(Clone, Debug)]
pub struct Refined {
    /// Everything measured (pose, errors against the GT, matches, inliers, stage times).
    pub result: FrameResult,
    /// The GT pose's time (`/ts`), µs.
    pub ts_us: i64,
    /// Building the input (local map, sample; the event frame is built ahead), ms.
    pub build_ms: f64,
    /// Per-iteration flows and edge maps, when asked for.
    pub iterations: Option<FrameIterations>,
}

/// Refines frames of one sequence with one model.
pub struct FrameRefiner<'a> {
    model: &'a Model,
    frames: &'a M3edFrames,
    device: Device,
    setup: Setup,
    passes: usize,
}

impl<'a> FrameRefiner<'a> {
    /// A refiner of `frames` with `model` on `device`. Errors when the network input does not
    /// fit the sequence's event frames.
    pub fn new(model: &'a Model, frames: &'a M3edFrames, options: &RefineOptions, device: &Device) -> Result<Self> {
        let setup = Setup::new(model, options, frames.camera(), &frames.sequence.files.sequence)?;
        Ok(FrameRefiner { model, frames, device: device.clone(), setup, passes: options.passes })
    }

    /// The network input size (width, height).
    pub fn size(&self) -> (usize, usize) {
        self.setup.size
    }

    /// Refines GT pose `n` seen from `init_from_cam0` (the initial camera pose, from the first
    /// GT camera C0), given the frame's time and raw event frame (`M3edFrames::event_frame`).
    /// `keep` keeps the per-iteration outputs (of the first pass). With several passes the
    /// result is the last pass that gave a pose, scored against the first pass's initial pose;
    /// the EPE, F1 and figures are the first pass's (the network against the initial pose's GT
    /// flow, as the paper reports them), the times the sum over passes.
    pub fn refine(&self, n: usize, init_from_cam0: &Isometry3<f64>, t_us: i64, event_frame: lear_events::Frame, keep: bool) -> Result<Refined> {
        if self.passes == 1 {
            return self.refine_once(n, init_from_cam0, t_us, event_frame, keep);
        }
        let mut first = self.refine_once(n, init_from_cam0, t_us, event_frame.clone(), keep)?;
        let Some(mut pose) = first.result.refined_from_cam0 else { return Ok(first) };
        let mut last = None;
        for _ in 1..self.passes {
            let next = self.refine_once(n, &pose, t_us, event_frame.clone(), false)?;
            first.build_ms += next.build_ms;
            first.result.encode_ms += next.result.encode_ms;
            first.result.iterate_ms += next.result.iterate_ms;
            first.result.pnp_ms += next.result.pnp_ms;
            match next.result.refined_from_cam0 {
                Some(p) => pose = p,
                None => break, // the pose of the pass before stands
            }
            last = Some(next);
        }
        if let Some(last) = last {
            let r = &mut first.result;
            (r.matches, r.inliers) = (last.result.matches, last.result.inliers);
            let est = pose * r.init_from_cam0.inverse();
            let truth = r.cam_from_cam0 * r.init_from_cam0.inverse();
            r.refined = Some(lear_geom::pose_errors(&est, &truth));
            r.pose_score = lear_train::eval::frame_score(&est, &truth);
            r.refined_from_cam0 = Some(pose);
        }
        Ok(first)
    }

    /// One pass of [`FrameRefiner::refine`].
    fn refine_once(&self, n: usize, init_from_cam0: &Isometry3<f64>, t_us: i64, event_frame: lear_events::Frame, keep: bool) -> Result<Refined> {
        let started = Instant::now();
        let gt_from_cam0 = self.frames.cam_from_cam0(n);
        let init_from_gt = init_from_cam0 * gt_from_cam0.inverse();
        let points = self.frames.local_map_around(n, &init_from_gt);
        let frame = self.frames.assemble(n, t_us, event_frame, points);
        let perturbation = Perturbation::from_gt_from_init(&init_from_gt.inverse());
        let (result, iterations, build_ms) = self.setup.run(self.model, &frame, &perturbation, keep, started, &self.device)?;
        Ok(Refined { result, ts_us: self.frames.sequence.poses.ts_us[n], build_ms, iterations })
    }
}

/// What every refinement shares: the evaluation options, the input size, whether the GT flow
/// is built.
struct Setup {
    eval: EvalOptions,
    size: (usize, usize),
    gt_flow: bool,
}

impl Setup {
    /// Checks the input size against the event frames of `camera` (`what` names them in errors).
    fn new(model: &Model, options: &RefineOptions, camera: PinholeCamera, what: &str) -> Result<Self> {
        let size = options.size.unwrap_or((model.card.crop_width, model.card.crop_height));
        if size.0 % 8 != 0 || size.1 % 8 != 0 || size.0 > camera.width || size.1 > camera.height {
            return Err(LocalizeError::Argument {
                what: format!(
                    "network input {}×{} must be multiples of 8 that fit the {}×{} frames of {what}",
                    size.0, size.1, camera.width, camera.height
                ),
            });
        }
        let mut eval = EvalOptions::new(options.iters.unwrap_or(model.card.iters), f64::from(model.card.max_depth_m));
        eval.pnp = options.pnp;
        eval.flow_match = options.flow_match;
        eval.flow_source = options.flow_source;
        let gt_flow = options.gt_flow || options.flow_source == FlowSource::GroundTruth;
        if options.passes == 0 {
            return Err(LocalizeError::Argument { what: "passes must be at least 1".into() });
        }
        Ok(Setup { eval, size, gt_flow })
    }

    /// The sample of `frame` from `perturbation`, through the network and Flow2Pose; with the
    /// ms spent building the input since `started`.
    fn run(
        &self,
        model: &Model,
        frame: &Frame,
        perturbation: &Perturbation,
        keep: bool,
        started: Instant,
        device: &Device,
    ) -> Result<(FrameResult, Option<FrameIterations>, f64)> {
        let camera = frame.camera;
        let crop = CropWindow::centre_test(camera.width, camera.height, self.size.0, self.size.1)
            .map_err(|e| LocalizeError::Frame { sequence: frame.sequence.clone(), frame: frame.index, what: e.to_string() })?;
        let targets = if self.gt_flow { Targets::Training } else { Targets::None };
        let sample = build_sample(frame, perturbation, crop, &model.sample_options(), targets)?;
        let build_ms = started.elapsed().as_secs_f64() * 1e3;
        let infer = |d, e, iters, keep_all| model.infer(d, e, iters, keep_all);
        let (result, iterations) = evaluate_sample(&infer, model.arch, &sample, &self.eval, keep, device)?;
        Ok((result, iterations, build_ms))
    }
}

/// One frame held in memory, for [`refine_frame`]: no sequence on disk and no ground truth.
#[derive(Clone, Debug)]
pub struct FrameInput<'a> {
    /// Intrinsics and size of the event frame (for M3ED's half-resolution frames, the
    /// sensor's intrinsics / 2 and 640×360).
    pub camera: PinholeCamera,
    /// The raw 2×H×W event frame (`lear_data::event_frame_of`), not normalised.
    pub event_frame: lear_events::Frame,
    /// The LiDAR map around the camera, in the world frame, metres (the official local-map
    /// crop of §7.1 is the caller's; points behind or outside the view are dropped anyway).
    pub map_world: &'a [Point3<f32>],
    /// The initial camera pose, camera from world.
    pub init_cam_from_world: Isometry3<f64>,
    /// The frame time, µs (reported only).
    pub t_us: i64,
}

/// Refines one in-memory frame from its initial pose: the map moved into the initial camera's
/// frame is the depth input, and the correction Flow2Pose finds is applied to the initial pose
/// (one pass per `options.passes`, each from the pose of the one before). The returned
/// [`FrameResult`] treats the initial pose as its reference: `refined_from_cam0` is the refined
/// camera-from-world pose, `refined`'s errors are the size of the correction, and EPE and the
/// GT flow are not available (`options.gt_flow` and a GT flow source are refused).
pub fn refine_frame(model: &Model, options: &RefineOptions, input: &FrameInput<'_>, device: &Device) -> Result<Refined> {
    if options.gt_flow || options.flow_source == FlowSource::GroundTruth {
        return Err(LocalizeError::Argument { what: "an in-memory frame has no ground truth: no GT flow or EPE".into() });
    }
    if input.event_frame.channels != model.image().channels() {
        return Err(LocalizeError::Argument {
            what: format!("the model reads {}-channel frames ({}), the given frame has {} channels", model.image().channels(), model.image().name(), input.event_frame.channels),
        });
    }
    let setup = Setup::new(model, options, input.camera, "the given frame")?;
    let mut pose = input.init_cam_from_world;
    let mut total: Option<Refined> = None;
    for _ in 0..options.passes {
        let started = Instant::now();
        let points: Vec<Point3<f32>> = input.map_world.iter().map(|p| (pose * p.cast::<f64>()).cast::<f32>()).collect();
        let frame = Frame {
            sequence: "in-memory".into(),
            camera_side: lear_data::Camera::Left,
            index: 0,
            t_us: input.t_us,
            camera: input.camera,
            points,
            event_frame: input.event_frame.clone(),
            cam_from_cam0: pose,
        };
        let (result, _, build_ms) = setup.run(model, &frame, &Perturbation::from_gt_from_init(&Isometry3::identity()), false, started, device)?;
        let next = result.refined_from_cam0;
        match &mut total {
            None => total = Some(Refined { result, ts_us: input.t_us, build_ms, iterations: None }),
            Some(t) => {
                t.build_ms += build_ms;
                t.result.encode_ms += result.encode_ms;
                t.result.iterate_ms += result.iterate_ms;
                t.result.pnp_ms += result.pnp_ms;
                if next.is_some() {
                    (t.result.matches, t.result.inliers) = (result.matches, result.inliers);
                }
            }
        }
        match next {
            Some(p) => pose = p,
            None => break, // the pose of the pass before stands (or none, after the first)
        }
    }
    let mut refined = total.expect("passes ≥ 1 was checked");
    if refined.result.refined_from_cam0.is_some() {
        let correction = pose * input.init_cam_from_world.inverse();
        refined.result.refined = Some(lear_geom::pose_errors(&correction, &Isometry3::identity()));
        refined.result.refined_from_cam0 = Some(pose);
    }
    Ok(refined)
}
