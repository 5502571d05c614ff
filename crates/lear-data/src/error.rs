//! [`DataError`]: what went wrong reading or assembling a sequence, naming the file, the field
//! and, where there is one, the frame.

use std::path::PathBuf;

/// An error of the dataset layer. Messages name the file and field; per-frame problems also
/// name the frame (its GT pose index), so that `lear prepare` can list what it skipped.
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)] // the messages describe the fields
pub enum DataError {
    #[error(transparent)]
    H5(#[from] lear_h5::H5Error),
    #[error(transparent)]
    Events(#[from] lear_events::EventsError),
    #[error(transparent)]
    PointMap(#[from] lear_depth::PointMapError),
    #[error("{path}: {what}")]
    Invalid { path: PathBuf, what: String },
    #[error("{path}: frame {frame}: {what}")]
    Frame { path: PathBuf, frame: usize, what: String },
    #[error("{path}: missing (expected {what})")]
    Missing { path: PathBuf, what: String },
    #[error("cannot {action} {path}")]
    Io {
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Toml {
        path: PathBuf,
        #[source]
        source: toml::de::Error,
    },
    #[error("sample of frame {frame} of {sequence}: {what}")]
    Sample { sequence: String, frame: usize, what: String },
}

/// `Result` with [`DataError`].
pub type Result<T> = std::result::Result<T, DataError>;

pub(crate) fn io_err(action: &'static str, path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> DataError {
    let path = path.into();
    move |source| DataError::Io { action, path, source }
}
