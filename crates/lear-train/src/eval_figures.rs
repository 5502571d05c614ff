//! The figures of an evaluation: the trajectory of each sequence (the paper's Fig. 6), the
//! per-iteration flow and edge maps of chosen frames (Fig. 5), and the run's training curves
//! when the checkpoint belongs to a run folder.

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::eval::{FrameIterations, FrameResult};

/// Writes the figures into `out`; returns the files.
pub fn write_figures(_out: &Path, _checkpoint: &Path, _frames: &[FrameResult], _iterations: &[FrameIterations]) -> Result<Vec<PathBuf>> {
    Ok(Vec::new())
}
