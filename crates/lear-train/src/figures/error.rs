//! [`FigureError`]: what went wrong making a figure, naming the output (or input) file.

use std::path::{Path, PathBuf};

/// An error of the figure writers and readers. Every variant that concerns a file names it;
/// the pure image builders ([`flow_to_rgb`](super::flow_to_rgb), [`edge_to_gray`](super::edge_to_gray))
/// return [`FigureError::Input`] without a path, and the writers that call them fill it in.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// The data cannot make this figure: wrong lengths, a zero-sized image, nothing finite to plot.
    #[error("{}: {reason}", target(.path))]
    Input {
        /// The figure being written, where there is one.
        path: Option<PathBuf>,
        /// What is wrong with the data.
        reason: String,
    },
    /// Drawing failed inside plotters (a backend or text-layout error).
    #[error("{}: drawing failed: {message}", .path.display())]
    Draw {
        /// The figure being written.
        path: PathBuf,
        /// plotters' message.
        message: String,
    },
    /// Encoding or writing the PNG failed.
    #[error("{}: writing the PNG failed: {source}", .path.display())]
    Save {
        /// The figure being written.
        path: PathBuf,
        /// The image crate's error.
        source: image::ImageError,
    },
    /// Creating the folder of the output failed.
    #[error("{}: creating its folder failed: {source}", .path.display())]
    Io {
        /// The figure being written.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Reading a CSV file failed (missing file, unreadable or ragged row).
    #[error("{}: reading the CSV failed: {source}", .path.display())]
    Csv {
        /// The CSV file.
        path: PathBuf,
        /// The csv crate's error (it gives the line where there is one).
        source: csv::Error,
    },
    /// A CSV file lacks a column the reader needs.
    #[error("{}: no column `{column}` in the header", .path.display())]
    MissingColumn {
        /// The CSV file.
        path: PathBuf,
        /// The column looked for.
        column: String,
    },
    /// A CSV cell is not a number (or, in a `step` column, not a non-negative integer).
    #[error("{}: line {line}, column `{column}`: `{value}` is not {expected}", .path.display())]
    Parse {
        /// The CSV file.
        path: PathBuf,
        /// The line in the file (1 = the header).
        line: u64,
        /// The column's name.
        column: String,
        /// The cell as read.
        value: String,
        /// What was expected ("a number", "a step number").
        expected: &'static str,
    },
    /// The embedded font could not be registered with plotters (text could not be drawn).
    #[error("{}: the embedded font could not be registered with plotters", .path.display())]
    Font {
        /// The figure being written.
        path: PathBuf,
    },
}

impl FigureError {
    /// An [`Input`](FigureError::Input) error without a path.
    pub(crate) fn input(reason: impl Into<String>) -> Self {
        FigureError::Input { path: None, reason: reason.into() }
    }

    /// An [`Input`](FigureError::Input) error about the figure at `path`.
    pub(crate) fn input_at(path: &Path, reason: impl Into<String>) -> Self {
        FigureError::Input { path: Some(path.to_path_buf()), reason: reason.into() }
    }

    /// The same error, naming `path` where it named no file yet.
    pub(crate) fn at(self, path: &Path) -> Self {
        match self {
            FigureError::Input { path: None, reason } => FigureError::Input { path: Some(path.to_path_buf()), reason },
            other => other,
        }
    }

    /// A [`Draw`](FigureError::Draw) error from any plotters error.
    pub(crate) fn draw(path: &Path, error: impl std::fmt::Display) -> Self {
        FigureError::Draw { path: path.to_path_buf(), message: error.to_string() }
    }
}

/// `map_err` adapter turning any plotters error into [`FigureError::Draw`] about `path`.
pub(crate) fn draw_err<E: std::fmt::Display>(path: &Path) -> impl FnOnce(E) -> FigureError + '_ {
    move |e| FigureError::draw(path, e)
}

fn target(path: &Option<PathBuf>) -> String {
    match path {
        Some(p) => p.display().to_string(),
        None => "figure input".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_file() {
        let e = FigureError::input("flow has 3 values, expected 2 × 2 × 2 = 8");
        assert_eq!(e.to_string(), "figure input: flow has 3 values, expected 2 × 2 × 2 = 8");
        let e = e.at(Path::new("/tmp/x.png"));
        assert_eq!(e.to_string(), "/tmp/x.png: flow has 3 values, expected 2 × 2 × 2 = 8");
        let e = FigureError::MissingColumn { path: "/tmp/m.csv".into(), column: "lr".into() };
        assert!(e.to_string().contains("/tmp/m.csv") && e.to_string().contains("`lr`"));
    }
}
