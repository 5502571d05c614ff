//! The localiser from Python: `Localizer(model).refine(...)` on one frame held in memory, and
//! `lear.localize(...)`, the `lear localize` job over a sequence folder with the same files
//! (lear-localize; lear-reference.md §4–§9).

use std::path::PathBuf;
use std::sync::Mutex;

use burn::tensor::Device;
use lear_data::{Camera, event_frame_of};
use lear_geom::{Perturbation, PerturbationRange, read_init_pose_csv_by_id};
use lear_localize::report::{summarise, write_outputs};
use lear_localize::{FrameInput, InitPoses, LocalizeError, LocalizeRequest, LockOptions, Model, ModelSource, RefineOptions, localize as run_localize, open_sequence, refine_frame};
use lear_pnp::FlowMatchMode;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyDictMethods};

use crate::convert::{camera_arg, events_arg, points_arg, pose_arg, pose_to_py};
use crate::error::{Interrupt, lear_err, value_err};

/// The device of a backend name, or of the build's default backend (`ValueError` listing this
/// build's backends).
fn device(backend: Option<&str>) -> PyResult<Device> {
    match backend {
        None => Ok(lear_localize::Backend::default().device()),
        Some(name) => name.parse::<lear_localize::Backend>().map(lear_localize::Backend::device).map_err(value_err),
    }
}

/// The model source of a Python argument: "default" or a path.
fn model_source(model: &str) -> ModelSource {
    if model == "default" { ModelSource::Default } else { ModelSource::Path(PathBuf::from(model)) }
}

/// The refinement options of the keyword arguments.
fn refine_options(iters: Option<usize>, flow2pose: &str, passes: usize, size: Option<(usize, usize)>) -> PyResult<RefineOptions> {
    let flow_match: FlowMatchMode = flow2pose.parse().map_err(value_err)?;
    if passes == 0 {
        return Err(value_err("passes must be at least 1"));
    }
    if iters == Some(0) {
        return Err(value_err("iters must be at least 1"));
    }
    Ok(RefineOptions { iters, flow_match, passes, size, ..RefineOptions::default() })
}

/// A trained network (LEAR or EVLoc) that refines an event camera's pose against a LiDAR map.
/// `model`: "default" (the model shipped with lear; `LEAR_DEFAULT_MODEL` overrides where it is
/// looked for), a model folder of `lear export`, a model file, or a training checkpoint or run
/// folder. `backend`: "flex" (pure Rust, CPU), or "tch" / "tch-cuda" in a LibTorch build; None
/// is the build's default (flex when it has it).
#[pyclass(module = "lear", frozen)]
pub struct Localizer {
    // Boxed: the network's buffers are 64-byte aligned, more than a Python object guarantees.
    model: Box<Mutex<Model>>,
    device: Box<Device>,
    // Read without the lock, so that a refinement in another thread never blocks them.
    arch: String,
    card: lear_localize::ModelCard,
    weights: String,
}

#[pymethods]
impl Localizer {
    #[new]
    #[pyo3(signature = (model="default", backend=None))]
    fn new(py: Python<'_>, model: &str, backend: Option<&str>) -> PyResult<Self> {
        let device = device(backend)?;
        let source = model_source(model);
        let loaded = py.detach(|| Model::load(&source, &device)).map_err(lear_err)?;
        let (arch, card, weights) = (loaded.arch.name().to_string(), loaded.card.clone(), loaded.weights.display().to_string());
        Ok(Localizer { model: Box::new(Mutex::new(loaded)), device: Box::new(device), arch, card, weights })
    }

    /// The architecture ("lear", "evloc", ...).
    #[getter]
    fn arch(&self) -> String {
        self.arch.clone()
    }

    /// The model card: network input size, depth normalisation, iterations, event-frame
    /// settings and provenance, as a dict.
    #[getter]
    fn card<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = toml::to_string(&self.card).map_err(|e| value_err(e.to_string()))?;
        let json = serde_json::to_string(&toml::from_str::<serde_json::Value>(&text).map_err(|e| value_err(e.to_string()))?)
            .map_err(|e| value_err(e.to_string()))?;
        py.import("json")?.call_method1("loads", (json,))
    }

    /// Refines one frame. `events`: the events of the frame's window (dict of columns or
    /// structured array; the official window is the 100 ms before the frame time) on the
    /// sensor `camera` (PoseLib's dict with width and height; M3ED's EVK4 is 1280×720), filtered
    /// and turned into LEAR's event frame with the model's settings (half resolution for the
    /// shipped model). `local_map`: (N, 3) LiDAR points around the camera in the world frame,
    /// metres. `init_pose`: the initial camera pose, 4×4 camera from world. `passes`: each
    /// pass after the first starts from the pose of the one before. `size`: the network input
    /// (width, height), multiples of 8 (default the model's crop). Returns a dict:
    /// `cam_from_world` (4×4, or None when Flow2Pose failed), `failure` (why, or None),
    /// `matches`, `inliers`, `correction_cm` and `correction_deg` (how far the pose moved),
    /// `encode_ms`, `iterate_ms`, `pnp_ms`, `build_ms`.
    #[pyo3(signature = (events, local_map, camera, init_pose, t_us=0, iters=None, flow2pose="official", passes=1, size=None))]
    #[allow(clippy::too_many_arguments)]
    fn refine<'py>(
        &self,
        py: Python<'py>,
        events: &Bound<'py, PyAny>,
        local_map: &Bound<'py, PyAny>,
        camera: &Bound<'py, PyAny>,
        init_pose: &Bound<'py, PyAny>,
        t_us: i64,
        iters: Option<usize>,
        flow2pose: &str,
        passes: usize,
        size: Option<(usize, usize)>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let sensor = camera_arg(camera, true)?.pinhole;
        let events = events_arg(events)?;
        let view = events.as_ref();
        let map = points_arg(local_map, "local_map")?;
        let init = pose_arg(init_pose, "init_pose")?;
        let options = refine_options(iters, flow2pose, passes, size)?;
        let model: &Mutex<Model> = &self.model;
        let device: &Device = &self.device;
        let opts = self.card.events;
        let (width, height) = crate::convert::image_size(sensor.width, sensor.height)?;
        let (event_frame, _) = py.detach(|| event_frame_of(view, width, height, &opts, None)).map_err(|p| value_err(format!("events: {p}")))?;
        let input = FrameInput { camera: opts.frame_camera(&sensor), event_frame, map_world: &map, init_cam_from_world: init, t_us };
        let refined = py
            .detach(|| {
                let model = model.lock().unwrap_or_else(|p| p.into_inner());
                refine_frame(&model, &options, &input, device)
            })
            .map_err(lear_err)?;
        let r = &refined.result;
        let out = PyDict::new(py);
        out.set_item("cam_from_world", r.refined_from_cam0.as_ref().map(|p| pose_to_py(py, p)).transpose()?)?;
        out.set_item("failure", r.failure.clone())?;
        out.set_item("matches", r.matches)?;
        out.set_item("inliers", r.inliers)?;
        out.set_item("correction_cm", r.refined.as_ref().map(|e| e.translation_cm))?;
        out.set_item("correction_deg", r.refined.as_ref().map(|e| e.rotation_deg))?;
        out.set_item("encode_ms", r.encode_ms)?;
        out.set_item("iterate_ms", r.iterate_ms)?;
        out.set_item("pnp_ms", r.pnp_ms)?;
        out.set_item("build_ms", refined.build_ms)?;
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!("Localizer(arch={:?}, weights={:?})", self.arch, self.weights)
    }
}

/// Parses `(frame, tx, ty, tz, rx, ry, rz)`.
fn single_init(pose: &[f64]) -> PyResult<(usize, Perturbation)> {
    let [frame, tx, ty, tz, rx, ry, rz] = pose else {
        return Err(value_err(format!("init_pose has {} values, expected (frame, tx, ty, tz, rx, ry, rz): metres and radians", pose.len())));
    };
    if frame.fract() != 0.0 || *frame < 0.0 || ![tx, ty, tz, rx, ry, rz].iter().all(|v| v.is_finite()) {
        return Err(value_err(format!("init_pose {pose:?}: frame must be a GT pose index and the rest finite")));
    }
    Ok((*frame as usize, Perturbation { tx: *tx, ty: *ty, tz: *tz, rx: *rx, ry: *ry, rz: *rz }))
}

/// `lear localize` from Python: refines the event camera's pose for every frame of the
/// sequence folder `sequence` (M3ED layout, real or `lear.simulate`'s) and writes the command's
/// files into `out` (`refined.tum`, `initial.tum`, `gt.tum`, `errors.csv`, `summary.json`,
/// `trajectory.png`). Initial poses: `init_poses` (a CSV `id,tx,ty,tz,rx,ry,rz`, the official
/// perturbations of GT pose `id`), `init_pose` (one frame: `(frame, tx, ty, tz, rx, ry, rz)`),
/// or `track=True` (closed-loop tracking from a perturbed first frame drawn with `seed` within
/// `max_r_deg` / `max_t` m, or from `init_pose`). Ctrl-C stops it between frames
/// (KeyboardInterrupt; nothing is written). The other arguments are the command's flags of
/// the same names: `size` (width, height) is `--size`, `epe` builds the GT flow for the EPE,
/// `gt_flow` refines with it (no network), `probe_*` and `max_contraction` set tracking's
/// convergence probe, `figure_frames` the GT ids whose per-iteration figures are drawn;
/// `camera` is `"left"`, `"right"` or `"rgb"` (the RGB camera, for a model on RGB frames),
/// by default the model's (left for an event model, rgb for an RGB one). Returns
/// `summary.json` as a dict.
#[pyfunction]
#[pyo3(signature = (sequence, out, model="default", init_poses=None, init_pose=None, track=false, seed=0, max_r_deg=5.0, max_t=0.5, iters=None, flow2pose="official", passes=1, camera=None, name=None, backend=None, size=None, epe=false, gt_flow=false, probe_every=LockOptions::default().probe_every, probe_deg=LockOptions::default().probe_deg, probe_m=LockOptions::default().probe_m, max_contraction=LockOptions::default().max_contraction, figure_frames=Vec::new()))]
#[allow(clippy::too_many_arguments)] // the flags of `lear localize`
pub fn localize<'py>(
    py: Python<'py>,
    sequence: PathBuf,
    out: PathBuf,
    model: &str,
    init_poses: Option<PathBuf>,
    init_pose: Option<Vec<f64>>,
    track: bool,
    seed: u64,
    max_r_deg: f64,
    max_t: f64,
    iters: Option<usize>,
    flow2pose: &str,
    passes: usize,
    camera: Option<&str>,
    name: Option<String>,
    backend: Option<&str>,
    size: Option<(usize, usize)>,
    epe: bool,
    gt_flow: bool,
    probe_every: usize,
    probe_deg: f64,
    probe_m: f64,
    max_contraction: f64,
    figure_frames: Vec<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let device = device(backend)?;
    let mut refine = refine_options(iters, flow2pose, passes, size)?;
    refine.gt_flow = epe;
    if gt_flow {
        refine.flow_source = lear_train::eval::FlowSource::GroundTruth;
    }
    if track && init_poses.is_some() {
        return Err(value_err("track=True and init_poses exclude each other (a track starts from init_pose or a seeded draw)"));
    }
    if init_poses.is_some() && init_pose.is_some() {
        return Err(value_err("init_poses and init_pose exclude each other"));
    }
    for (name, v) in [("probe_deg", probe_deg), ("probe_m", probe_m), ("max_contraction", max_contraction), ("max_r_deg", max_r_deg), ("max_t", max_t)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(value_err(format!("{name} = {v}: expected a positive number")));
        }
    }
    let camera: Option<Camera> = camera.map(|c| c.parse().map_err(|e: String| value_err(e))).transpose()?;
    let single = init_pose.as_deref().map(single_init).transpose()?;
    let (init, source) = if track {
        let range = PerturbationRange { max_r_deg, max_t };
        let lock = LockOptions { probe_every, probe_deg, probe_m, max_contraction, ..LockOptions::default() };
        (InitPoses::Track { start: single, range, seed, lock }, PathBuf::from("track"))
    } else if let Some(path) = &init_poses {
        let rows = read_init_pose_csv_by_id(path).map_err(lear_err)?;
        if rows.is_empty() {
            return Err(value_err(format!("{}: no rows", path.display())));
        }
        (InitPoses::Rows(rows.into_iter().map(|r| (r.id, r.perturbation)).collect()), path.clone())
    } else if let Some(one) = single {
        (InitPoses::Rows(vec![one]), PathBuf::from("init_pose"))
    } else {
        return Err(value_err("no initial poses: give init_poses (CSV), init_pose (frame, tx, ty, tz, rx, ry, rz) or track=True"));
    };
    let tracking = track;
    let source_model = model_source(model);
    let interrupt = Interrupt::default();
    let summary = py.detach(|| -> Result<String, LocalizeError> {
        let model = Model::load(&source_model, &device)?;
        let camera = camera.unwrap_or(Camera::for_image(model.image()));
        let request = LocalizeRequest { sequence, name, camera, init, refine, keep_iterations_of: figure_frames };
        let frames = open_sequence(&request, &model)?;
        let output = run_localize(&model, &frames, &request, &source, &device, &mut |_, _, _| interrupt.poll())?;
        let summary = summarise(&output, &model.weights.display().to_string(), model.arch.name(), tracking);
        write_outputs(&out, &output, &summary)?;
        serde_json::to_string(&summary).map_err(|e| LocalizeError::Argument { what: e.to_string() })
    });
    let summary = match (summary, interrupt.take()) {
        (Err(LocalizeError::Stopped { .. }), Some(keyboard)) => return Err(keyboard),
        (other, _) => other.map_err(lear_err)?,
    };
    py.import("json")?.call_method1("loads", (summary,))
}
