//! [`LocalizeError`]: what went wrong localising, naming the file, the field or the frame.

use std::path::PathBuf;

/// An error of `lear localize` and `lear demo`.
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)] // the messages describe the fields
pub enum LocalizeError {
    #[error(transparent)]
    Data(#[from] lear_data::DataError),
    #[error(transparent)]
    Net(#[from] lear_net::NetError),
    #[error(transparent)]
    Train(#[from] lear_train::TrainError),
    #[error("{path}: {what}")]
    Invalid { path: PathBuf, what: String },
    #[error("{what}")]
    Argument { what: String },
    #[error("frame {frame} of {sequence}: {what}")]
    Frame { sequence: String, frame: usize, what: String },
    #[error("stopped after {done} of {total} frames (interrupted); nothing was written")]
    Stopped { done: usize, total: usize },
    #[error("cannot {action} {path}")]
    Io {
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// `Result` with [`LocalizeError`].
pub type Result<T> = std::result::Result<T, LocalizeError>;

pub(crate) fn io_err(action: &'static str, path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> LocalizeError {
    let path = path.into();
    move |source| LocalizeError::Io { action, path, source }
}
