//! [`TrainError`]: what went wrong training or evaluating, naming the file and the field.

use std::path::PathBuf;

/// An error of the training and evaluation layer.
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)] // the messages describe the fields
pub enum TrainError {
    #[error(transparent)]
    Data(#[from] lear_data::DataError),
    #[error(transparent)]
    Net(#[from] lear_net::NetError),
    #[error("{path}: {what}")]
    Invalid { path: PathBuf, what: String },
    #[error("{path}: field `{field}`: {what}")]
    Field { path: PathBuf, field: String, what: String },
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
    #[error("{path}: {what}")]
    Record { path: PathBuf, what: String },
    #[error("{path}: {source}")]
    Csv {
        path: PathBuf,
        #[source]
        source: csv::Error,
    },
    #[error(transparent)]
    Figure(#[from] crate::figures::FigureError),
    #[error("frame {frame} of {sequence}: {what}")]
    Frame { sequence: String, frame: usize, what: String },
}

/// `Result` with [`TrainError`].
pub type Result<T> = std::result::Result<T, TrainError>;

pub(crate) fn io_err(action: &'static str, path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> TrainError {
    let path = path.into();
    move |source| TrainError::Io { action, path, source }
}
