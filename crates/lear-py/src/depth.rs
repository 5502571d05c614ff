//! LiDAR maps seen by the camera from Python: the z-buffered depth image with the CMRNet /
//! I2D-Loc occlusion filter (lear-reference.md §4.2–§4.4; the official code needs a CUDA
//! extension for it) and LEAR's ground-truth flow between an initial and the true view (§4.5).

use lear_depth::{OcclusionParams, render_view};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyDictMethods, PyTuple};

use crate::convert::{camera_arg, image_to_py, points_arg, pose_arg};
use crate::error::value_err;

/// The occlusion filter's parameters, or none when `occlusion` is false.
fn occlusion_params(occlusion: bool, radius: usize, threshold: f32) -> PyResult<Option<OcclusionParams>> {
    if !(threshold.is_finite() && threshold > 0.0) || radius == 0 {
        return Err(value_err(format!("occlusion radius {radius} px and threshold {threshold}: both must be positive")));
    }
    Ok(occlusion.then_some(OcclusionParams { radius, threshold }))
}

/// The depth image of `points` (an (N, 3) array in frame b, metres) seen by `camera` (PoseLib's
/// dict, with width and height) at `cam_from_world` (4×4, camera from frame b; default
/// identity: points already in the camera frame). Points are projected to integer pixels,
/// the nearest kept per pixel (ties: the lower index), then occlusion-filtered (radius r,
/// threshold τ; the official values 5 px and 3.0) unless `occlusion=False`. Returns
/// `(depth, index)`: float32 (H, W) metres (0 = no point) and int32 (H, W) index into
/// `points` (−1 = none).
#[pyfunction]
#[pyo3(signature = (points, camera, cam_from_world=None, occlusion=true, radius=5, threshold=3.0))]
pub fn depth_image<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    camera: &Bound<'py, PyAny>,
    cam_from_world: Option<&Bound<'py, PyAny>>,
    occlusion: bool,
    radius: usize,
    threshold: f32,
) -> PyResult<Bound<'py, PyTuple>> {
    let camera = camera_arg(camera, true)?.pinhole;
    let points = points_arg(points, "points")?;
    let pose = cam_from_world.map(|p| pose_arg(p, "cam_from_world")).transpose()?.unwrap_or_else(nalgebra::Isometry3::identity);
    let params = occlusion_params(occlusion, radius, threshold)?;
    let view = py.detach(|| render_view(&camera, &pose, &points, params.as_ref()));
    let shape = [view.depth.height, view.depth.width];
    let depth = image_to_py(py, view.depth.data, &shape)?;
    let index = image_to_py(py, view.index.data, &shape)?;
    PyTuple::new(py, [depth, index])
}

/// LEAR's ground-truth flow (lear-reference.md §4.5) of `points_gt` (an (N, 3) array in the
/// true camera frame, metres) between the initial view `init_from_gt` (4×4) and the true view,
/// both occlusion-filtered: per initial-view pixel the integer flow (Δu, Δv) to the true-view
/// pixel of the same point, (0, 0) where no point owns the pixel in both views. Returns a dict:
/// `flow` float32 (H, W, 2), `common_points` (visible in both views), `owners` (points that
/// wrote a flow).
#[pyfunction]
#[pyo3(signature = (points_gt, camera, init_from_gt, radius=5, threshold=3.0))]
pub fn gt_flow<'py>(
    py: Python<'py>,
    points_gt: &Bound<'py, PyAny>,
    camera: &Bound<'py, PyAny>,
    init_from_gt: &Bound<'py, PyAny>,
    radius: usize,
    threshold: f32,
) -> PyResult<Bound<'py, PyDict>> {
    let camera = camera_arg(camera, true)?.pinhole;
    let points = points_arg(points_gt, "points_gt")?;
    let pose = pose_arg(init_from_gt, "init_from_gt")?;
    let params = occlusion_params(true, radius, threshold)?.unwrap_or_default();
    let gt = py.detach(|| lear_depth::gt_flow(&camera, &points, &pose, &params));
    let shape = [gt.flow.height, gt.flow.width, 2];
    let flat: Vec<f32> = gt.flow.data.iter().flat_map(|f| *f).collect();
    let out = PyDict::new(py);
    out.set_item("flow", image_to_py(py, flat, &shape)?)?;
    out.set_item("common_points", gt.common_points)?;
    out.set_item("owners", gt.owners)?;
    Ok(out)
}
