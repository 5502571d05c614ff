//! The synthetic world from Python: `lear.simulate` writes a complete sequence in the M3ED
//! layout (events, LiDAR map, GT poses, calibration; data-formats.md §5), as `lear simulate`
//! does, through the same function (`lear_sim::simulate_to_folder`).

use std::path::PathBuf;

use lear_sim::{FolderError, Scene, SimConfig, preset, simulate_to_folder};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyDictMethods};

use crate::error::{Interrupt, lear_err, value_err};

/// Simulates a sequence into the folder `out` (created if missing), as `lear simulate`: the
/// `preset` scene ("indoor", "corridor", "outdoor", "forest", varied by `seed`) or a scene
/// TOML file `scene`, for `seconds` of an event camera of `width × height` px (defaults: the
/// simulator's, or those of the settings file `config`), `noise` adds the sensor's noise
/// events, `right_baseline_m` adds a right event camera that many metres to the right (M3ED's
/// stereo layout), `standard_camera_hz` a standard (frame) camera at that rate (M3ED's OVC RGB
/// camera, `/ovc/rgb`), `low_light` puts the rig in low light (a twentieth of the light: the
/// event camera's log floor raised, with 5 Hz background noise; the standard camera at gain 20
/// with a 20 ms exposure). Writes `<name>_data.h5`, `<name>_pose_gt.h5`, `<name>_global.pcd` (M3ED layout),
/// the scene, the resolved settings and a preview PNG, each atomically; `name` defaults to
/// `sim_<scene>_<seed>`. Runs without the GIL; Ctrl-C stops it (KeyboardInterrupt) and leaves
/// none of the sequence's files (events, poses, map, preview) under a final name, but a
/// checkpoint (also saved every `checkpoint_every_s` seconds of wall time) from which the same
/// call goes on. Returns a dict of the paths and counts, `resumed_at_s` (the simulated time of
/// the checkpoint it went on from, None when it started afresh) and `discarded_checkpoint`
/// (why a checkpoint it found was not used, or None).
#[pyfunction]
#[pyo3(signature = (out, preset="indoor", seconds=None, seed=None, width=None, height=None, noise=false, scene=None, name=None, config=None, checkpoint_every_s=30.0, right_baseline_m=None, standard_camera_hz=None, low_light=false))]
#[allow(clippy::too_many_arguments)] // the flags of `lear simulate`
pub fn simulate<'py>(
    py: Python<'py>,
    out: PathBuf,
    preset: &str,
    seconds: Option<f64>,
    seed: Option<u64>,
    width: Option<usize>,
    height: Option<usize>,
    noise: bool,
    scene: Option<PathBuf>,
    name: Option<String>,
    config: Option<PathBuf>,
    checkpoint_every_s: f64,
    right_baseline_m: Option<f64>,
    standard_camera_hz: Option<f64>,
    low_light: bool,
) -> PyResult<Bound<'py, PyDict>> {
    if !(checkpoint_every_s.is_finite() && checkpoint_every_s >= 0.0) {
        return Err(value_err(format!("checkpoint_every_s = {checkpoint_every_s} is not a duration in seconds (≥ 0)")));
    }
    let every = std::time::Duration::try_from_secs_f64(checkpoint_every_s).unwrap_or(std::time::Duration::MAX);
    let mut settings = match &config {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| lear_err(FolderError::Io { path: path.clone(), source: e }))?;
            toml::from_str::<SimConfig>(&text).map_err(|e| value_err(format!("{}: {e}", path.display())))?
        }
        None => SimConfig::default(),
    };
    if let Some(v) = seconds {
        settings.seconds = v;
    }
    if let Some(v) = seed {
        settings.seed = v;
    }
    if let Some(v) = width {
        settings.width = v;
    }
    if let Some(v) = height {
        settings.height = v;
    }
    if let Some(v) = right_baseline_m {
        settings.right_baseline_m = v;
    }
    if noise {
        settings.esim = settings.esim.with_noise();
    }
    if let Some(v) = standard_camera_hz {
        settings.standard_camera.rate_hz = v;
    }
    if low_light {
        settings = settings.low_light();
    }
    let world = match &scene {
        Some(path) => Scene::from_file(path).map_err(lear_err)?,
        None => self::preset_scene(preset, settings.seed)?,
    };
    let name = name.unwrap_or_else(|| format!("sim_{}_{}", world.name, settings.seed));
    let interrupt = Interrupt::default();
    let written = py.detach(|| simulate_to_folder(&out, &name, &world, &settings, every, &mut |_| interrupt.poll()));
    let written = match written {
        Err(FolderError::Stopped) => return Err(interrupt.take().unwrap_or_else(|| lear_err(FolderError::Stopped))),
        other => other.map_err(lear_err)?,
    };
    let dict = PyDict::new(py);
    dict.set_item("name", &name)?;
    dict.set_item("dir", &out)?;
    dict.set_item("data", &written.paths.data)?;
    dict.set_item("pose_gt", &written.paths.pose_gt)?;
    dict.set_item("global_map", &written.paths.global_map)?;
    dict.set_item("preview", &written.preview)?;
    dict.set_item("events", written.events)?;
    dict.set_item("right_events", written.right_events)?;
    dict.set_item("frames", written.frames)?;
    dict.set_item("map_points", written.map_points)?;
    dict.set_item("poses", written.poses)?;
    dict.set_item("resumed_at_s", written.resumed_at_us.map(|t| t as f64 * 1e-6))?;
    dict.set_item("discarded_checkpoint", &written.discarded_checkpoint)?;
    Ok(dict)
}

/// A preset scene, or a `ValueError` listing the presets.
fn preset_scene(name: &str, seed: u64) -> PyResult<Scene> {
    preset(name, seed).map_err(|e| value_err(format!("{e} (presets: {})", lear_sim::PRESETS.join(", "))))
}
