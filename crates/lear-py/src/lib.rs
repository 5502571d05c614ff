//! `import lear`: the Python bindings of the lear crates (PyO3, the stable ABI of CPython ≥ 3.9).
//!
//! One step of an event-vision pipeline, or the whole localiser, from numpy:
//!
//! - [`events`]: the M3ED / DSEC / MVSEC HDF5, CSV and npy readers; the STC and Trail
//!   filters; LEAR's event frame, the time surfaces, the voxel grid, the count image
//!   (lear-reference.md §6).
//! - [`depth`]: the z-buffered, occlusion-filtered depth image and the GT flow (§4).
//! - [`pnp`]: PoseLib 2.0.5's `estimate_absolute_pose`, its argument names and result fields.
//! - [`sim`]: the synthetic world, written in the M3ED layout (data-formats.md §5).
//! - [`localize`]: `Localizer(model).refine(...)` on one frame, `localize(...)` over a
//!   sequence (`lear localize`).
//! - [`convert`]: numpy arrays in and out; [`error`]: Rust errors as `lear.LearError`.
//!
//! Calls release the GIL while they work; the long ones (`simulate`, `localize`, `read_events`
//! of a large file) stop at Ctrl-C. The type stubs are
//! `lear.pyi` beside this crate's `Cargo.toml`; the tests are `tests/*.py` (pytest).

pub mod convert;
pub mod depth;
pub mod error;
pub mod events;
pub mod localize;
pub mod pnp;
pub mod sim;

use pyo3::prelude::*;

/// The module `lear`.
#[pymodule]
fn lear(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("LearError", m.py().get_type::<error::LearError>())?;
    m.add_function(wrap_pyfunction!(events::read_events, m)?)?;
    m.add_function(wrap_pyfunction!(events::stc, m)?)?;
    m.add_function(wrap_pyfunction!(events::trail, m)?)?;
    m.add_function(wrap_pyfunction!(events::stc_trail, m)?)?;
    m.add_function(wrap_pyfunction!(events::half_res, m)?)?;
    m.add_function(wrap_pyfunction!(events::time_surface, m)?)?;
    m.add_function(wrap_pyfunction!(events::voxel_grid, m)?)?;
    m.add_function(wrap_pyfunction!(events::count_events, m)?)?;
    m.add_function(wrap_pyfunction!(events::event_frame, m)?)?;
    m.add_function(wrap_pyfunction!(depth::depth_image, m)?)?;
    m.add_function(wrap_pyfunction!(depth::gt_flow, m)?)?;
    m.add_function(wrap_pyfunction!(pnp::estimate_absolute_pose, m)?)?;
    m.add_class::<pnp::CameraPose>()?;
    m.add_function(wrap_pyfunction!(sim::simulate, m)?)?;
    m.add_class::<localize::Localizer>()?;
    m.add_function(wrap_pyfunction!(localize::localize, m)?)?;
    Ok(())
}
