//! Events from Python: the readers (M3ED, DSEC and MVSEC HDF5, CSV, npy), the STC and Trail
//! filters, and the representations (LEAR's deblurred time surface, the plain time surface,
//! the voxel grid, the event-count image) of lear-reference.md §6.
//!
//! Every function takes events as a dict of columns `t` (int64 µs), `x`, `y` (px, column and
//! row at the sensor's resolution) and `p` (0 = OFF, 1 = ON), the form `read_events` returns,
//! or a numpy structured array with those fields; outputs are numpy arrays the Rust buffers
//! were handed to (no copy). The work runs with the GIL released.

use std::path::PathBuf;

use lear_data::EventFrameOptions;
use lear_events::count::count_image;
use lear_events::time_surface as surfaces;
use lear_events::{Events, FilterChain, Stc, Trail, half_resolution, voxel};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{events_arg, events_to_py, frame_to_py, image_size};
use crate::error::{LearError, lear_err, value_err};

/// Events per read of an HDF5 file, between which Ctrl-C is honoured.
const READ_CHUNK: usize = 10_000_000;

/// Rows `start..stop` of `davis/<camera>/events` of MVSEC: (x, y, t in s, p in ±1).
fn read_mvsec(file: &lear_h5::H5File, dataset: &str, path: &std::path::Path, start: usize, stop: Option<usize>) -> PyResult<Events> {
    let shape = file.shape(dataset).map_err(lear_err)?;
    if shape.len() != 2 || shape[1] != 4 {
        return Err(LearError::new_err(format!("{}: `{dataset}` has shape {shape:?}, expected (N, 4) rows of x, y, t, p", path.display())));
    }
    let end = stop.unwrap_or(shape[0]).min(shape[0]);
    let start = start.min(end);
    let rows: Vec<f64> = file.read_rows_2d(dataset, start, end).map_err(lear_err)?;
    let mut events = Events::with_capacity(shape[0]);
    for (i, row) in rows.chunks_exact(4).enumerate() {
        let pixel = |v: f64| (v.fract() == 0.0 && (0.0..65536.0).contains(&v)).then_some(v as u16);
        let t_us = row[2] * 1e6;
        match (pixel(row[0]), pixel(row[1]), t_us.is_finite() && t_us.abs() < 9e18, row[3].is_finite()) {
            (Some(x), Some(y), true, true) => events.push(t_us.round() as i64, x, y, u8::from(row[3] > 0.0)),
            _ => {
                return Err(LearError::new_err(format!(
                    "{}: `{dataset}` row {} = {row:?} is not an event (integer pixel, finite t and p)",
                    path.display(),
                    start + i
                )));
            }
        }
    }
    Ok(events)
}

/// Reads an event stream: an M3ED `<seq>_data.h5` (`camera` = "left" or "right"), a DSEC
/// `events.h5` (absolute µs: `t + t_offset`), an MVSEC `*_data.hdf5` (`davis/<camera>/events`,
/// t in µs of ROS time, p ±1 → 1/0), a `t,x,y,p` CSV or an (N, 4) npy file. `start`, `stop`:
/// the row range for HDF5 files (default all), read in chunks of 10 M events between which
/// Ctrl-C stops the read. Returns a dict of columns t (int64 µs), x, y (uint16 px), p (uint8).
#[pyfunction]
#[pyo3(signature = (path, camera=None, start=0, stop=None))]
pub fn read_events<'py>(py: Python<'py>, path: PathBuf, camera: Option<String>, start: usize, stop: Option<usize>) -> PyResult<Bound<'py, PyDict>> {
    let extension = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let events = py.detach(|| -> PyResult<Events> {
        match extension.as_str() {
            "csv" | "txt" => lear_events::text_io::read_csv(&path).map_err(lear_err),
            "npy" => lear_events::text_io::read_npy(&path).map_err(lear_err),
            _ => {
                let file = lear_h5::H5File::open(&path).map_err(lear_err)?;
                let side = camera.clone().unwrap_or_else(|| "left".into());
                let mvsec = format!("/davis/{side}/events");
                if file.exists(&mvsec) {
                    return read_mvsec(&file, &mvsec, &path, start, stop);
                }
                drop(file);
                let reader = lear_events::h5_layout::H5EventReader::open(&path, camera.as_deref()).map_err(lear_err)?;
                let end = stop.unwrap_or(reader.len()).min(reader.len());
                let start = start.min(end);
                // In chunks, so that Ctrl-C stops the read of a multi-gigabyte file.
                let mut events = Events::with_capacity(end - start);
                for from in (start..end).step_by(READ_CHUNK) {
                    Python::attach(|py| py.check_signals())?;
                    let chunk = reader.read(from..(from + READ_CHUNK).min(end)).map_err(lear_err)?;
                    // `read` checks the time order inside a chunk; this, across chunks.
                    if let (Some(&last), Some(&first)) = (events.t.last(), chunk.t.first()) {
                        if first < last {
                            return Err(LearError::new_err(format!("{}: event {from}: field `t` goes backwards ({last} µs then {first} µs)", path.display())));
                        }
                    }
                    events.extend_from(chunk.as_ref());
                }
                Ok(events)
            }
        }
    })?;
    events_to_py(py, events)
}

/// Runs a filter chain from a fresh state over the whole stream.
fn run_chain<'py>(py: Python<'py>, events: &Bound<'py, PyAny>, chain: FilterChain) -> PyResult<Bound<'py, PyDict>> {
    let arg = events_arg(events)?;
    let view = arg.as_ref();
    let mut chain = chain;
    let kept = py.detach(|| chain.filter(view)).map_err(|p| value_err(format!("events: {p}")))?;
    events_to_py(py, kept)
}


/// The Metavision SDK's Spatio-Temporal Contrast filter (data-formats.md §4.1): an event passes
/// when its pixel saw an event of the same polarity within `threshold_us`; with `cut_trail`
/// only the second event of each polarity run passes. Events must be in time order (the error
/// names the first that is not); events outside `width × height` are dropped. Returns the kept
/// events.
#[pyfunction]
#[pyo3(signature = (events, width, height, threshold_us=10_000, cut_trail=true))]
pub fn stc<'py>(py: Python<'py>, events: &Bound<'py, PyAny>, width: usize, height: usize, threshold_us: i64, cut_trail: bool) -> PyResult<Bound<'py, PyDict>> {
    let (width, height) = image_size(width, height)?;
    let filter = Stc::new(width, height, threshold_us, cut_trail).map_err(|e| value_err(e.to_string()))?;
    run_chain(py, events, FilterChain::new(width, height, Some(filter), None))
}

/// The Metavision SDK's Trail filter (data-formats.md §4.2): drops an event when its pixel saw
/// an event of the same polarity less than `threshold_us` before. Returns the kept events.
#[pyfunction]
#[pyo3(signature = (events, width, height, threshold_us=10_000))]
pub fn trail<'py>(py: Python<'py>, events: &Bound<'py, PyAny>, width: usize, height: usize, threshold_us: i64) -> PyResult<Bound<'py, PyDict>> {
    let (width, height) = image_size(width, height)?;
    let filter = Trail::new(width, height, threshold_us).map_err(|e| value_err(e.to_string()))?;
    run_chain(py, events, FilterChain::new(width, height, None, Some(filter)))
}

/// LEAR's filter chain (lear-reference.md §6.3): STC with cut-trail, then Trail, both at
/// `threshold_us` (the official value is the window / 10 = 10 000 µs), in one pass.
#[pyfunction]
#[pyo3(signature = (events, width, height, threshold_us=10_000))]
pub fn stc_trail<'py>(py: Python<'py>, events: &Bound<'py, PyAny>, width: usize, height: usize, threshold_us: i64) -> PyResult<Bound<'py, PyDict>> {
    let (width, height) = image_size(width, height)?;
    let chain = FilterChain::lear(width, height, threshold_us).map_err(|e| value_err(e.to_string()))?;
    run_chain(py, events, chain)
}

/// Events binned to half resolution (x // 2, y // 2), as LEAR's `_half` frames.
#[pyfunction]
pub fn half_res<'py>(py: Python<'py>, events: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    let arg = events_arg(events)?;
    let view = arg.as_ref();
    let half = py.detach(|| half_resolution(view));
    events_to_py(py, half)
}

/// A time surface, float32 array (2, height, width), channel 0 = ON, 1 = OFF.
/// `deblurred=True` is LEAR's and EVLoc's representation (lear-reference.md §6.4, bit-exact
/// with the official numpy code): µs since the first event, each event decaying the 13×13
/// patch around it. `deblurred=False` is the plain surface of §6.5: the last timestamp per
/// pixel minus `t_start_us` (default: the first event's time). Events outside the image are
/// ignored.
#[pyfunction]
#[pyo3(signature = (events, width, height, deblurred=true, t_start_us=None))]
pub fn time_surface<'py>(
    py: Python<'py>,
    events: &Bound<'py, PyAny>,
    width: usize,
    height: usize,
    deblurred: bool,
    t_start_us: Option<i64>,
) -> PyResult<Bound<'py, PyAny>> {
    image_size(width, height)?;
    let arg = events_arg(events)?;
    let view = arg.as_ref();
    let frame = py.detach(|| {
        if deblurred {
            surfaces::deblurred(view, width, height)
        } else {
            surfaces::plain(view, width, height, t_start_us.or(view.t.first().copied()).unwrap_or(0))
        }
    });
    frame_to_py(py, frame)
}

/// The voxel grid of lear-reference.md §6.5, float32 array (bins, height, width): each event
/// adds ±1 (ON +, OFF −) split bilinearly between the two bins around
/// `(bins − 1)(t − t_start)/(t_end − t_start)`. `t_start_us`, `t_end_us` default to the first
/// and last event's time; with `t_end_us ≤ t_start_us` every event goes to bin 0. `bins`:
/// 1..=1024.
#[pyfunction]
#[pyo3(signature = (events, width, height, bins=5, t_start_us=None, t_end_us=None))]
pub fn voxel_grid<'py>(
    py: Python<'py>,
    events: &Bound<'py, PyAny>,
    width: usize,
    height: usize,
    bins: usize,
    t_start_us: Option<i64>,
    t_end_us: Option<i64>,
) -> PyResult<Bound<'py, PyAny>> {
    image_size(width, height)?;
    if !(1..=1024).contains(&bins) || bins * width * height > 1 << 28 {
        return Err(value_err(format!("{bins} bins of {width}×{height}: expected 1..=1024 bins and at most 2²⁸ cells")));
    }
    for (name, t) in [("t_start_us", t_start_us), ("t_end_us", t_end_us)] {
        if t.is_some_and(|t| t.unsigned_abs() > lear_events::pixel_state::MAX_ABS_T_US as u64) {
            return Err(value_err(format!("{name} is outside ±2⁵⁹ µs")));
        }
    }
    let arg = events_arg(events)?;
    let view = arg.as_ref();
    let t0 = t_start_us.or(view.t.first().copied()).unwrap_or(0);
    let t1 = t_end_us.or(view.t.last().copied()).unwrap_or(0);
    let frame = py.detach(|| voxel::voxel_grid(view, width, height, bins, t0, t1));
    frame_to_py(py, frame)
}

/// Events per pixel and polarity, float32 array (2, height, width), channel 0 = ON.
#[pyfunction]
pub fn count_events<'py>(py: Python<'py>, events: &Bound<'py, PyAny>, width: usize, height: usize) -> PyResult<Bound<'py, PyAny>> {
    image_size(width, height)?;
    let arg = events_arg(events)?;
    let view = arg.as_ref();
    let frame = py.detach(|| count_image(view, width, height));
    frame_to_py(py, frame)
}

/// LEAR's event frame (lear-reference.md §6.2–§6.4) of the events of one window (the caller
/// cuts the window: the official one is the 100 ms before the frame time): STC + Trail at
/// `threshold_us` (default the official window / 10), binned to half resolution when
/// `half_resolution` (M3ED's 1280×720 → 640×360), then the deblurred time surface. float32
/// (2, H, W), not yet normalised (the network's loader divides by the maximum, §6.6).
#[pyfunction]
#[pyo3(signature = (events, width, height, threshold_us=10_000, half_resolution=true))]
pub fn event_frame<'py>(
    py: Python<'py>,
    events: &Bound<'py, PyAny>,
    width: usize,
    height: usize,
    threshold_us: i64,
    half_resolution: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let (width, height) = image_size(width, height)?;
    let arg = events_arg(events)?;
    let view = arg.as_ref();
    let options = EventFrameOptions { filter_us: threshold_us, half_resolution, ..EventFrameOptions::default() };
    if threshold_us <= 0 {
        return Err(value_err(format!("threshold_us {threshold_us}: expected a positive number of µs")));
    }
    let (frame, _) = py.detach(|| lear_data::event_frame_of(view, width, height, &options, None)).map_err(|p| value_err(format!("events: {p}")))?;
    frame_to_py(py, frame)
}
