//! Errors of the network crate: bad input sizes, bad configurations, weight files.

use std::path::PathBuf;

/// Everything that can go wrong when building, running, importing or saving a network.
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)] // fields are described by the messages
pub enum NetError {
    /// The input image size cannot be handled by the official network (lear-reference.md §2.9,
    /// fixture README "Resolution"): the reference returns NaN or crashes there.
    #[error(
        "input `{field}` is {height}×{width} px; the network needs H and W to be multiples of 8 \
         and at least {min_size} px (with {levels} correlation levels the coarsest level must keep \
         2 rows and 2 columns, otherwise the official code divides by zero and returns NaN)"
    )]
    InputSize {
        field: &'static str,
        height: usize,
        width: usize,
        min_size: usize,
        levels: usize,
    },
    /// An input tensor has the wrong number of channels or a different size than its partner.
    #[error("input `{field}` has shape {shape:?}, expected {expected}")]
    InputShape {
        field: &'static str,
        shape: Vec<usize>,
        expected: String,
    },
    /// A configuration value is out of range.
    #[error("network config: `{field}` = {value} is invalid: {reason}")]
    Config {
        field: &'static str,
        value: String,
        reason: &'static str,
    },
    /// A weight file could not be read or did not fit the model.
    #[error("cannot load weights from {path}: {message}")]
    Load { path: PathBuf, message: String },
    /// A weight file could not be written.
    #[error("cannot save weights to {path}: {message}")]
    Save { path: PathBuf, message: String },
    /// Formula weights (parity fixture README) cannot be computed for a key.
    #[error("formula weights: cannot fill `{key}`: {reason}")]
    Formula { key: String, reason: String },
}
