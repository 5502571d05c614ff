//! Rust errors as Python exceptions: [`LearError`] carries the Rust message with its causes
//! (the file, the field, the frame), so a Python user reads what `lear` on the command line
//! would print.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::PyErr;

create_exception!(
    lear,
    LearError,
    PyException,
    "An error of the lear library: a file that cannot be read or written, a bad model, a frame that cannot be built. The message names the file, the field and the frame."
);

/// The error and its chain of causes, `: `-separated (anyhow's `{:#}`).
pub(crate) fn message(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        let cause_text = cause.to_string();
        if !text.contains(&cause_text) {
            text.push_str(": ");
            text.push_str(&cause_text);
        }
        source = cause.source();
    }
    text
}

/// A library error as [`LearError`].
pub(crate) fn lear_err(error: impl std::error::Error) -> PyErr {
    LearError::new_err(message(&error))
}

/// A bad argument (shape, dtype, range) as `ValueError`.
pub(crate) fn value_err(what: impl Into<String>) -> PyErr {
    PyValueError::new_err(what.into())
}

/// Ctrl-C during work that runs without the GIL: [`Interrupt::poll`] takes the GIL briefly to
/// run Python's signal handlers (they run nowhere else) and keeps the `KeyboardInterrupt` they
/// raise, for the caller to return once the work has stopped.
#[derive(Default)]
pub(crate) struct Interrupt(std::sync::Mutex<Option<PyErr>>);

impl Interrupt {
    /// Whether the work may go on; `Break` once a signal handler raised.
    pub(crate) fn poll(&self) -> std::ops::ControlFlow<()> {
        match pyo3::Python::attach(|py| py.check_signals()) {
            Ok(()) => std::ops::ControlFlow::Continue(()),
            Err(e) => {
                *self.0.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                std::ops::ControlFlow::Break(())
            }
        }
    }

    /// The exception a signal handler raised, if any.
    pub(crate) fn take(self) -> Option<PyErr> {
        self.0.into_inner().unwrap_or_else(|p| p.into_inner())
    }
}
