//! PoseLib 2.0.5's `estimate_absolute_pose` with its Python signature, argument names and
//! result fields (pnp.md §2), on lear-pnp's pure-Rust port: a drop-in for
//! `poselib.estimate_absolute_pose(points2D, points3D, camera, ransac_opt, bundle_opt)`.

use lear_pnp::{LmOptions, PnpOptions, RansacOptions, RefineOptions, RobustLoss, estimate_absolute_pose as solve};
use nalgebra::{Isometry3, UnitQuaternion};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyDictMethods, PyTuple};

use crate::convert::{camera_arg, pixels_arg, points3_f64_arg, pose_to_py, vector_to_py};
use crate::error::value_err;

/// A camera pose, world to camera (PoseLib's `CameraPose`): `x_cam = R · x_world + t`.
#[pyclass(module = "lear", from_py_object)]
#[derive(Clone)]
pub struct CameraPose {
    pub(crate) cam_from_world: Isometry3<f64>,
}

#[pymethods]
impl CameraPose {
    /// A pose from a unit quaternion `q` = (w, x, y, z) and a translation `t` (metres), as
    /// PoseLib's `CameraPose(q, t)`; default identity.
    #[new]
    #[pyo3(signature = (q=None, t=None))]
    fn new(q: Option<[f64; 4]>, t: Option<[f64; 3]>) -> PyResult<Self> {
        let [w, x, y, z] = q.unwrap_or([1.0, 0.0, 0.0, 0.0]);
        let quaternion = nalgebra::Quaternion::new(w, x, y, z);
        let norm = quaternion.norm();
        if !(norm.is_finite() && (norm - 1.0).abs() < 1e-6) {
            return Err(value_err(format!("q = {:?}: expected a unit quaternion (w, x, y, z), norm {norm}", [w, x, y, z])));
        }
        let [tx, ty, tz] = t.unwrap_or([0.0; 3]);
        if ![tx, ty, tz].iter().all(|v| v.is_finite()) {
            return Err(value_err(format!("t = {:?} is not finite", [tx, ty, tz])));
        }
        let rotation = UnitQuaternion::new_unchecked(quaternion);
        Ok(CameraPose { cam_from_world: Isometry3::from_parts(nalgebra::Translation3::new(tx, ty, tz), rotation) })
    }

    /// The rotation as a unit quaternion (w, x, y, z).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let q = self.cam_from_world.rotation.quaternion();
        PyArray1::from_vec(py, vec![q.w, q.i, q.j, q.k])
    }

    /// Sets the rotation from a unit quaternion (w, x, y, z), as PoseLib's `pose.q = ...`.
    #[setter(q)]
    fn set_q(&mut self, q: [f64; 4]) -> PyResult<()> {
        let t = self.cam_from_world.translation.vector;
        *self = CameraPose::new(Some(q), Some([t.x, t.y, t.z]))?;
        Ok(())
    }

    /// Sets the translation, metres.
    #[setter(t)]
    fn set_t(&mut self, t: [f64; 3]) -> PyResult<()> {
        if !t.iter().all(|v| v.is_finite()) {
            return Err(value_err(format!("t = {t:?} is not finite")));
        }
        self.cam_from_world.translation.vector = nalgebra::Vector3::from(t);
        Ok(())
    }

    /// The translation, metres.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector_to_py(py, &self.cam_from_world.translation.vector)
    }

    /// The 3×3 rotation matrix.
    #[getter(R)]
    fn rotation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = self.cam_from_world.rotation.to_rotation_matrix();
        let rows: Vec<f64> = (0..3).flat_map(|r| (0..3).map(move |c| m[(r, c)])).collect();
        Ok(PyArray1::from_vec(py, rows).reshape([3, 3])?.into_any())
    }

    /// The 3×4 matrix [R | t].
    #[getter(Rt)]
    fn rt<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = self.cam_from_world.to_homogeneous();
        let rows: Vec<f64> = (0..3).flat_map(|r| (0..4).map(move |c| m[(r, c)])).collect();
        Ok(PyArray1::from_vec(py, rows).reshape([3, 4])?.into_any())
    }

    /// The 4×4 homogeneous matrix, camera from world.
    fn matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        pose_to_py(py, &self.cam_from_world)
    }

    /// The camera centre in the world frame, −Rᵀt, metres.
    fn center<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector_to_py(py, &self.cam_from_world.inverse().translation.vector)
    }

    fn __repr__(&self) -> String {
        let q = self.cam_from_world.rotation.quaternion();
        let t = self.cam_from_world.translation.vector;
        format!("CameraPose(q=[{:.6}, {:.6}, {:.6}, {:.6}], t=[{:.6}, {:.6}, {:.6}])", q.w, q.i, q.j, q.k, t.x, t.y, t.z)
    }
}

/// Reads a float option.
fn float(key: &str, value: &Bound<'_, PyAny>) -> PyResult<f64> {
    let v: f64 = value.extract().map_err(|_| value_err(format!("option {key:?} must be a number")))?;
    if !v.is_finite() {
        return Err(value_err(format!("option {key:?} = {v} is not finite")));
    }
    Ok(v)
}

/// Reads a count option.
fn count(key: &str, value: &Bound<'_, PyAny>) -> PyResult<usize> {
    value.extract().map_err(|_| value_err(format!("option {key:?} must be a non-negative integer")))
}

/// PoseLib's `RansacOptions` from its dict; unknown keys are refused (PoseLib ignores them).
fn ransac_options(dict: Option<&Bound<'_, PyDict>>) -> PyResult<RansacOptions> {
    let mut options = RansacOptions::default();
    for (key, value) in dict.map(|d| d.iter().collect::<Vec<_>>()).unwrap_or_default() {
        let key: String = key.extract()?;
        match key.as_str() {
            "max_reproj_error" => options.max_reproj_error_px = float(&key, &value)?,
            "min_iterations" => options.min_iterations = count(&key, &value)?,
            "max_iterations" => options.max_iterations = count(&key, &value)?,
            "success_prob" => options.success_prob = float(&key, &value)?,
            "dyn_num_trials_mult" => options.dyn_num_trials_mult = float(&key, &value)?,
            "seed" => options.seed = value.extract().map_err(|_| value_err("option \"seed\" must be a non-negative integer"))?,
            "lo_iterations" => options.lo_iterations = count(&key, &value)?,
            // Options of other estimators and of PROSAC, which is off.
            "max_epipolar_error" | "max_prosac_iterations" => {}
            "progressive_sampling" | "real_focal_check" => {
                if value.extract::<bool>().unwrap_or(true) {
                    return Err(value_err(format!("ransac_opt {key:?} = True is not supported (PoseLib's default, False, is)")));
                }
            }
            _ => {
                return Err(value_err(format!(
                    "unknown ransac_opt key {key:?}: expected max_reproj_error, min_iterations, max_iterations, success_prob, dyn_num_trials_mult, seed, lo_iterations"
                )));
            }
        }
    }
    Ok(options)
}

/// PoseLib's `BundleOptions` from its dict, after the binding's rule
/// `loss_scale = 0.5 · max_reproj_error` (pnp.md §2); the loss defaults to CAUCHY.
fn bundle_options(dict: Option<&Bound<'_, PyDict>>, max_reproj_error_px: f64) -> PyResult<RefineOptions> {
    let mut lm = LmOptions::default();
    let (mut loss_type, mut scale) = ("CAUCHY".to_string(), 0.5 * max_reproj_error_px);
    for (key, value) in dict.map(|d| d.iter().collect::<Vec<_>>()).unwrap_or_default() {
        let key: String = key.extract()?;
        match key.as_str() {
            "loss_type" => loss_type = value.extract::<String>().map_err(|_| value_err("bundle_opt \"loss_type\" must be a string"))?.to_ascii_uppercase(),
            "loss_scale" => scale = float(&key, &value)?,
            "max_iterations" => lm.max_iterations = count(&key, &value)?,
            "initial_lambda" => lm.initial_lambda = float(&key, &value)?,
            "min_lambda" => lm.min_lambda = float(&key, &value)?,
            "max_lambda" => lm.max_lambda = float(&key, &value)?,
            "gradient_tol" => lm.gradient_tol = float(&key, &value)?,
            "step_tol" => lm.step_tol = float(&key, &value)?,
            "verbose" => {}
            _ => {
                return Err(value_err(format!(
                    "unknown bundle_opt key {key:?}: expected loss_type, loss_scale, max_iterations, initial_lambda, min_lambda, max_lambda, gradient_tol, step_tol"
                )));
            }
        }
    }
    let loss = match loss_type.as_str() {
        "TRIVIAL" => RobustLoss::Trivial,
        "HUBER" => RobustLoss::Huber(scale),
        "CAUCHY" => RobustLoss::Cauchy(scale),
        "TRUNCATED" => RobustLoss::Truncated(scale),
        other => return Err(value_err(format!("bundle_opt loss_type {other:?}: expected TRIVIAL, HUBER, CAUCHY or TRUNCATED"))),
    };
    Ok(RefineOptions { loss, lm })
}

/// Robust absolute pose from 2D–3D matches, PoseLib 2.0.5's call: `points2D` (N, 2) pixels,
/// `points3D` (N, 3) world points, `camera` PoseLib's dict (`PINHOLE` [fx, fy, cx, cy] or
/// `SIMPLE_PINHOLE` [f, cx, cy]; width and height not needed), `ransac_opt` and `bundle_opt`
/// PoseLib's option dicts. LO-MSAC RANSAC (P3P) then robust Levenberg–Marquardt on the
/// inliers; deterministic for a seed. Returns `(CameraPose, info)` with PoseLib's info keys
/// (`inliers`, `num_inliers`, `inlier_ratio`, `iterations`, `refinements`, `model_score`) and
/// `bundle_iterations` (the final refinement's LM iterations). PoseLib's keys of other
/// estimators (`max_epipolar_error`) and of PROSAC (`max_prosac_iterations`) are accepted and
/// have no effect; unknown keys are refused (PoseLib ignores them silently).
/// LEAR's own call is `ransac_opt={"max_reproj_error": 12}`, `bundle_opt={"loss_type":
/// "HUBER", "loss_scale": 1.0, "gradient_tol": 1e-8}` (lear-reference.md §8.3).
#[pyfunction]
#[pyo3(name = "estimate_absolute_pose", signature = (points2D, points3D, camera, ransac_opt=None, bundle_opt=None))]
#[allow(non_snake_case)] // PoseLib's argument names
pub fn estimate_absolute_pose<'py>(
    py: Python<'py>,
    points2D: &Bound<'py, PyAny>,
    points3D: &Bound<'py, PyAny>,
    camera: &Bound<'py, PyAny>,
    ransac_opt: Option<&Bound<'py, PyDict>>,
    bundle_opt: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyTuple>> {
    let pixels = pixels_arg(points2D, "points2D")?;
    let points = points3_f64_arg(points3D, "points3D")?;
    if pixels.len() != points.len() {
        return Err(value_err(format!("{} 2D points but {} 3D points", pixels.len(), points.len())));
    }
    let camera = camera_arg(camera, false)?.pnp;
    let ransac = ransac_options(ransac_opt)?;
    let refine = bundle_options(bundle_opt, ransac.max_reproj_error_px)?;
    let options = PnpOptions { ransac, refine };
    let pose = py.detach(|| solve(&pixels, &points, &camera, &options)).map_err(crate::error::lear_err)?;
    let info = PyDict::new(py);
    info.set_item("inliers", pose.inliers.clone())?;
    info.set_item("num_inliers", pose.stats.num_inliers)?;
    info.set_item("inlier_ratio", pose.stats.inlier_ratio)?;
    info.set_item("iterations", pose.stats.iterations)?;
    info.set_item("refinements", pose.stats.refinements)?;
    info.set_item("model_score", pose.stats.model_score)?;
    info.set_item("bundle_iterations", pose.refinement.iterations)?;
    let pose = Bound::new(py, CameraPose { cam_from_world: pose.cam_from_world })?;
    PyTuple::new(py, [pose.into_any(), info.into_any()])
}
