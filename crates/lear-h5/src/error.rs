//! Errors of the HDF5 layer: each names the file and the object (dataset, group, attribute) path.

use std::path::PathBuf;

/// An HDF5 operation that failed, with the file and the object it concerned.
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)] // fields are described by the messages
pub enum H5Error {
    #[error("cannot open HDF5 file {path}")]
    Open {
        path: PathBuf,
        #[source]
        source: hdf5::Error,
    },
    #[error("cannot create HDF5 file {path}")]
    Create {
        path: PathBuf,
        #[source]
        source: hdf5::Error,
    },
    #[error("{path}: `{object}` does not exist")]
    Missing { path: PathBuf, object: String },
    #[error("{path}: `{object}`: cannot {action}")]
    Op {
        path: PathBuf,
        object: String,
        action: &'static str,
        #[source]
        source: hdf5::Error,
    },
    #[error("{path}: `{object}` has shape {found:?}, expected {expected}")]
    Shape {
        path: PathBuf,
        object: String,
        found: Vec<usize>,
        expected: String,
    },
    #[error("{path}: `{object}`: slice [{start}, {end}) is outside its {len} elements")]
    Range {
        path: PathBuf,
        object: String,
        start: usize,
        end: usize,
        len: usize,
    },
    #[error("{path}: `{object}` holds {found}, expected {expected}")]
    DType {
        path: PathBuf,
        object: String,
        found: String,
        expected: String,
    },
    #[error("{path}: `{object}`: {len} values are not a whole number of rows of {row} values")]
    RowSize {
        path: PathBuf,
        object: String,
        len: usize,
        row: usize,
    },
    #[error("{path}: `{object}`: invalid {what}: {detail}")]
    Invalid {
        path: PathBuf,
        object: String,
        what: &'static str,
        detail: String,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, H5Error>;
