//! numpy arrays in and out: event columns, point maps, poses, cameras and images.
//!
//! Inputs are borrowed without a copy when they already have the Rust layout (a C-contiguous
//! array of the column's dtype); any other integer array is converted once, with every value
//! checked against the column's range. Outputs hand their Rust buffers to numpy without a copy.

use lear_events::pixel_state::MAX_ABS_T_US;
use lear_events::{Events, EventsRef};
use lear_geom::PinholeCamera;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyDictMethods};

use crate::error::value_err;

/// One input column: borrowed from numpy, or converted.
pub(crate) enum Column<'py, T: numpy::Element> {
    Borrowed(PyReadonlyArray1<'py, T>),
    Owned(Vec<T>),
}

impl<T: numpy::Element> Column<'_, T> {
    pub(crate) fn as_slice(&self) -> &[T] {
        match self {
            // A borrowed column was checked to be contiguous when it was taken.
            Column::Borrowed(array) => array.as_slice().unwrap_or(&[]),
            Column::Owned(values) => values,
        }
    }
}

/// The four columns of an event stream: t (µs), x, y (px), p (0 = OFF, 1 = ON).
pub(crate) struct EventsArg<'py> {
    t: Column<'py, i64>,
    x: Column<'py, u16>,
    y: Column<'py, u16>,
    p: Column<'py, u8>,
}

impl EventsArg<'_> {
    /// The columns as the Rust crates' view (lengths checked by the callee).
    pub(crate) fn as_ref(&self) -> EventsRef<'_> {
        EventsRef { t: self.t.as_slice(), x: self.x.as_slice(), y: self.y.as_slice(), p: self.p.as_slice() }
    }
}

/// Reads `events[name]` as a column of `T`; `range` names the allowed values in errors.
fn column<'py, T>(events: &Bound<'py, PyAny>, name: &str, range: &str) -> PyResult<Column<'py, T>>
where
    T: numpy::Element + TryFrom<i64> + Copy + Send,
{
    let py = events.py();
    let item = events
        .get_item(name)
        .map_err(|_| value_err(format!("events have no column {name:?}: expected a dict (or structured array) with t (µs), x, y (px) and p (0/1)")))?;
    if let Ok(array) = item.cast::<PyArray1<T>>() {
        if let Ok(readonly) = array.try_readonly() {
            // `as_slice` also checks the alignment.
            if readonly.as_slice().is_ok() {
                return Ok(Column::Borrowed(readonly));
            }
        }
    }
    let numpy = py.import("numpy")?;
    let array = numpy.call_method1("asarray", (item,))?;
    let ndim: usize = array.getattr("ndim")?.extract()?;
    if ndim != 1 {
        return Err(value_err(format!("events[{name:?}] has {ndim} dimensions, expected 1")));
    }
    let dtype = array.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "i" | "u" | "b") {
        let hint = if name == "t" { " (timestamps are integer µs: (t_seconds * 1e6).astype(np.int64))" } else { "" };
        return Err(value_err(format!("events[{name:?}] has dtype {}, expected integers{hint}", dtype.str()?)));
    }
    let itemsize: usize = dtype.getattr("itemsize")?.extract()?;
    let size: usize = array.getattr("size")?.extract()?;
    if kind == "u" && itemsize == 8 && size > 0 {
        // numpy's cast to int64 would wrap values from 2⁶³ on.
        let largest: u64 = array.call_method0("max")?.extract()?;
        if largest > i64::MAX as u64 {
            return Err(value_err(format!("events[{name:?}] holds {largest}, outside {range}")));
        }
    }
    let wide = numpy.call_method1("require", (array, "int64", ("C", "A")))?;
    let wide: PyReadonlyArray1<i64> = wide.extract()?;
    let values = wide.as_slice().map_err(|e| value_err(format!("events[{name:?}]: {e}")))?;
    let narrowed = py.detach(|| -> Result<Vec<T>, (usize, i64)> {
        values.iter().enumerate().map(|(i, &v)| T::try_from(v).map_err(|_| (i, v))).collect()
    });
    narrowed.map(Column::Owned).map_err(|(i, v)| value_err(format!("events[{name:?}][{i}] = {v} is outside {range}")))
}

/// An event stream from a dict of columns (what [`events_to_py`] returns) or a numpy
/// structured array with fields t, x, y, p; polarities must be 0 or 1 and |t| within the
/// filters' bound (`MAX_ABS_T_US`, 2⁵⁹ µs), so the representations' time differences cannot
/// overflow.
pub(crate) fn events_arg<'py>(events: &Bound<'py, PyAny>) -> PyResult<EventsArg<'py>> {
    let arg = EventsArg {
        t: column(events, "t", "int64 µs")?,
        x: column(events, "x", "0..=65535 px")?,
        y: column(events, "y", "0..=65535 px")?,
        p: column(events, "p", "0..=1")?,
    };
    let lens = [arg.t.as_slice().len(), arg.x.as_slice().len(), arg.y.as_slice().len(), arg.p.as_slice().len()];
    if lens.iter().any(|&l| l != lens[0]) {
        return Err(value_err(format!("event columns t, x, y, p have different lengths {lens:?}")));
    }
    let (t, p) = (arg.t.as_slice(), arg.p.as_slice());
    let bad = events.py().detach(|| (p.iter().position(|&v| v > 1), t.iter().position(|v| v.unsigned_abs() > MAX_ABS_T_US as u64)));
    if let (Some(i), _) = bad {
        return Err(value_err(format!("events[\"p\"][{i}] = {}: polarities are 0 (OFF) or 1 (ON)", p[i])));
    }
    if let (_, Some(i)) = bad {
        return Err(value_err(format!("events[\"t\"][{i}] = {} µs is outside ±2⁵⁹ µs", t[i])));
    }
    Ok(arg)
}

/// A sensor or image size from Python: both sides in 1..=65 535 px (the event columns' range)
/// and at most 2²⁶ pixels (an 8192 × 8192 image), so that no allocation is sized by a typo.
pub(crate) fn image_size(width: usize, height: usize) -> PyResult<(u32, u32)> {
    const MAX_PIXELS: usize = 1 << 26;
    if width == 0 || height == 0 || width > 65_535 || height > 65_535 || width * height > MAX_PIXELS {
        return Err(value_err(format!("image size {width}×{height}: each side must be 1..=65535 px and the image at most {MAX_PIXELS} px")));
    }
    Ok((width as u32, height as u32))
}

/// Events as a dict of numpy columns: t int64 µs, x and y uint16 px, p uint8 (0 = OFF, 1 = ON).
pub(crate) fn events_to_py(py: Python<'_>, events: Events) -> PyResult<Bound<'_, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("t", PyArray1::from_vec(py, events.t))?;
    dict.set_item("x", PyArray1::from_vec(py, events.x))?;
    dict.set_item("y", PyArray1::from_vec(py, events.y))?;
    dict.set_item("p", PyArray1::from_vec(py, events.p))?;
    Ok(dict)
}

/// A float array of shape `shape` (None = any length) as C-contiguous f64 values, checked
/// finite.
fn float_array(obj: &Bound<'_, PyAny>, name: &str, shape: &[Option<usize>]) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let numpy = obj.py().import("numpy")?;
    let array = numpy.call_method1("require", (obj, "float64", ("C", "A"))).map_err(|e| value_err(format!("{name}: not a float array ({e})")))?;
    let array = array.cast_into::<numpy::PyArrayDyn<f64>>().map_err(|e| value_err(format!("{name}: {e}")))?;
    let dims = array.shape().to_vec();
    let fits = dims.len() == shape.len() && dims.iter().zip(shape).all(|(d, s)| s.is_none_or(|s| s == *d));
    if !fits {
        let want: Vec<String> = shape.iter().map(|s| s.map_or("N".into(), |s| s.to_string())).collect();
        return Err(value_err(format!("{name} has shape {dims:?}, expected ({})", want.join(", "))));
    }
    let readonly = array.readonly();
    let slice = readonly.as_slice().map_err(|e| value_err(format!("{name}: {e}")))?;
    let (values, bad) = obj.py().detach(|| (slice.to_vec(), slice.iter().position(|v| !v.is_finite())));
    if let Some(i) = bad {
        return Err(value_err(format!("{name}: value {i} (flat index) is {}, not finite", values[i])));
    }
    Ok((dims, values))
}

/// An (N, 3) array of points, metres.
pub(crate) fn points_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<Point3<f32>>> {
    let (_, values) = float_array(obj, name, &[None, Some(3)])?;
    Ok(values.chunks_exact(3).map(|p| Point3::new(p[0] as f32, p[1] as f32, p[2] as f32)).collect())
}

/// An (N, 2) array of pixels.
pub(crate) fn pixels_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<nalgebra::Point2<f64>>> {
    let (_, values) = float_array(obj, name, &[None, Some(2)])?;
    Ok(values.chunks_exact(2).map(|p| nalgebra::Point2::new(p[0], p[1])).collect())
}

/// An (N, 3) array of points as f64 (PnP's 3D points).
pub(crate) fn points3_f64_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<Point3<f64>>> {
    let (_, values) = float_array(obj, name, &[None, Some(3)])?;
    Ok(values.chunks_exact(3).map(|p| Point3::new(p[0], p[1], p[2])).collect())
}

/// A rigid transform from a 4×4 (or 3×4) matrix `[R | t]`; R must be a rotation to 1e-6.
pub(crate) fn pose_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Isometry3<f64>> {
    let rows: usize = obj.py().import("numpy")?.call_method1("shape", (obj,))?.get_item(0)?.extract().unwrap_or(0);
    let (_, m) = float_array(obj, name, &[Some(if rows == 3 { 3 } else { 4 }), Some(4)])?;
    if rows == 4 && (m[12] != 0.0 || m[13] != 0.0 || m[14] != 0.0 || m[15] != 1.0) {
        return Err(value_err(format!("{name}: the last row of a 4×4 pose must be [0, 0, 0, 1], got {:?}", &m[12..16])));
    }
    let r = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    let error = (r.transpose() * r - Matrix3::identity()).abs().max();
    if error > 1e-6 || r.determinant() < 0.0 {
        return Err(value_err(format!("{name}: the 3×3 block is not a rotation (|RᵀR − I| = {error:.2e}, det {:.6})", r.determinant())));
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Isometry3::from_parts(Translation3::new(m[3], m[7], m[11]), rotation))
}

/// A pose as a 4×4 numpy matrix.
pub(crate) fn pose_to_py<'py>(py: Python<'py>, pose: &Isometry3<f64>) -> PyResult<Bound<'py, PyAny>> {
    let m = pose.to_homogeneous();
    let rows: Vec<f64> = (0..4).flat_map(|r| (0..4).map(move |c| m[(r, c)])).collect();
    Ok(PyArray1::from_vec(py, rows).reshape([4, 4])?.into_any())
}

/// A `Vector3` as a numpy array of 3.
pub(crate) fn vector_to_py<'py>(py: Python<'py>, v: &Vector3<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, vec![v.x, v.y, v.z])
}

/// A camera in PoseLib's dict form: `{"model": "PINHOLE", "width": W, "height": H, "params":
/// [fx, fy, cx, cy]}` or `"SIMPLE_PINHOLE"` with `[f, cx, cy]`; pixels, with (0, 0) the
/// centre of the top-left pixel as in OpenCV.
pub(crate) struct CameraArg {
    pub(crate) pinhole: PinholeCamera,
    pub(crate) pnp: lear_pnp::Camera,
}

/// Reads a [`CameraArg`]; `need_size` requires width and height (images), PnP does not.
pub(crate) fn camera_arg(obj: &Bound<'_, PyAny>, need_size: bool) -> PyResult<CameraArg> {
    let get = |key: &str| obj.get_item(key).ok();
    let model: String = get("model")
        .ok_or_else(|| value_err("camera: no \"model\" (expected a dict like {\"model\": \"PINHOLE\", \"width\": W, \"height\": H, \"params\": [fx, fy, cx, cy]})"))?
        .extract()?;
    let params: Vec<f64> = get("params").ok_or_else(|| value_err("camera: no \"params\""))?.extract()?;
    let size = |key: &str| -> PyResult<usize> {
        match get(key) {
            Some(v) => v.extract::<usize>().map_err(|_| value_err(format!("camera[{key:?}] must be a positive integer"))),
            None if need_size => Err(value_err(format!("camera: no {key:?} (the image size is needed here)"))),
            None => Ok(0),
        }
    };
    let (width, height) = (size("width")?, size("height")?);
    if need_size {
        image_size(width, height).map_err(|e| value_err(format!("camera: {e}")))?;
    }
    let (fx, fy, cx, cy, pnp) = match (model.as_str(), params.as_slice()) {
        ("SIMPLE_PINHOLE", &[f, cx, cy]) => (f, f, cx, cy, lear_pnp::Camera::SimplePinhole { f, cx, cy }),
        ("PINHOLE", &[fx, fy, cx, cy]) => (fx, fy, cx, cy, lear_pnp::Camera::Pinhole { fx, fy, cx, cy }),
        ("SIMPLE_PINHOLE" | "PINHOLE", _) => {
            return Err(value_err(format!("camera: {model} takes {} params, got {}", if model == "PINHOLE" { 4 } else { 3 }, params.len())));
        }
        _ => return Err(value_err(format!("camera model {model:?}: expected \"PINHOLE\" or \"SIMPLE_PINHOLE\""))),
    };
    if ![fx, fy, cx, cy].iter().all(|v| v.is_finite()) || fx <= 0.0 || fy <= 0.0 {
        return Err(value_err(format!("camera params {params:?}: focal lengths must be positive and all values finite")));
    }
    Ok(CameraArg { pinhole: PinholeCamera::new(fx, fy, cx, cy, width, height), pnp })
}

/// A C×H×W image as a numpy array of that shape, without a copy.
pub(crate) fn frame_to_py(py: Python<'_>, frame: lear_events::Frame) -> PyResult<Bound<'_, PyAny>> {
    let shape = [frame.channels, frame.height, frame.width];
    Ok(PyArray1::from_vec(py, frame.data).reshape(shape)?.into_any())
}

/// An H×W(×K) image from row-major values, without a copy.
pub(crate) fn image_to_py<'py, T: numpy::Element>(py: Python<'py>, data: Vec<T>, shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, data).reshape(shape.to_vec())?.into_any())
}
