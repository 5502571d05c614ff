//! Figures of training and evaluation, as PNG files: plotters and `image` writers that take
//! plain data (slices, numbers, paths), independent of the network and dataset types.
//!
//! Module map (one idea per module):
//! - [`trajectory`]: the paper's Fig. 6, GT path with initial and refined camera positions,
//!   top and side view ([`trajectory_png`]).
//! - [`flow_colour`]: optical flow in the Middlebury colour coding ([`flow_to_rgb`],
//!   [`flow_wheel_legend`]).
//! - [`edge_map`]: LEAR's edge probabilities as grey ([`edge_to_gray`]).
//! - [`iterations`]: the paper's Fig. 5, flow (and edges) per refinement iteration, at most
//!   [`MAX_COLUMNS`] of them ([`iteration_figures`], [`iterations_png`]).
//! - [`curves`]: loss, EPE, learning rate and validation errors against the step
//!   ([`training_curves_png`], [`TrainingCurves`]).
//! - [`metrics_csv`]: the curves read from a run's `metrics.csv` and `val.csv`
//!   ([`read_training_curves`]).
//! - [`error`]: [`FigureError`], naming the file.
//!
//! Text is drawn with DejaVu Sans, compiled in (`assets/DejaVuSans.ttf`) and rasterised with
//! `ab_glyph`, so no system font is needed.

mod canvas;
pub mod curves;
pub mod edge_map;
pub mod error;
pub mod flow_colour;
pub mod iterations;
pub mod metrics_csv;
mod ranges;
mod text;
pub mod trajectory;

pub use curves::{TrainingCurves, training_curves_png};
pub use edge_map::edge_to_gray;
pub use error::FigureError;
pub use flow_colour::{flow_to_rgb, flow_wheel_legend};
pub use iterations::{MAX_COLUMNS, iteration_figures, iterations_png, shown_iterations};
pub use metrics_csv::read_training_curves;
pub use trajectory::trajectory_png;
