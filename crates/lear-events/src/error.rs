//! [`EventsError`]: what went wrong reading or writing events, naming the file and the field.

use std::path::PathBuf;

use crate::array::EventsProblem;

/// An error of the event readers and writers.
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)] // fields are described by the messages
pub enum EventsError {
    #[error("cannot read events from {path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write events to {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}:{line}: field `{field}`: cannot parse {value:?}")]
    Parse {
        path: PathBuf,
        line: usize,
        field: &'static str,
        value: String,
    },
    #[error("{path}: {detail}")]
    Format { path: PathBuf, detail: String },
    #[error("{path}: {problem}")]
    Invalid {
        path: PathBuf,
        problem: EventsProblem,
    },
    #[error("{path}: dataset `{dataset}` is {found}, expected {expected}")]
    DType {
        path: PathBuf,
        dataset: String,
        found: String,
        expected: &'static str,
    },
    #[error("{path}: dataset `{dataset}` has {len} values but `{reference}` has {ref_len}")]
    Lengths {
        path: PathBuf,
        dataset: String,
        len: usize,
        reference: String,
        ref_len: usize,
    },
    #[error(
        "{path}: dataset `{dataset}`: event {index} has {field} = {value}, outside the sensor's {limit} px"
    )]
    OutOfBounds {
        path: PathBuf,
        dataset: String,
        index: usize,
        field: &'static str,
        value: u16,
        limit: u32,
    },
    /// An HDF5 error; its message names the file and the object.
    #[error(transparent)]
    H5(#[from] lear_h5::H5Error),
}
