//! Event arrays, windows, the Metavision STC and Trail filters, time surfaces and event readers
//! (lear-reference.md §6; data-formats.md §1.2, §2.2, §4).
//!
//! Module map:
//! - [`array`]: [`Events`] (struct of arrays: t µs, x, y, p) and [`EventsRef`] views, half resolution.
//! - [`window`]: time windows by binary search, via `ms_map_idx`/`ms_to_idx`, and the official
//!   window rule of §6.2 (with its `idx_cur` quirk as an option).
//! - [`stc`], [`trail`]: the Spatio-Temporal Contrast and Trail filters of data-formats.md
//!   §4.1–4.2, streaming with per-pixel state kept in [`pixel_state`] (32-bit words of relative
//!   time); [`pipeline`] chains them as LEAR does (§6.3), in one pass (`filter_pass`).
//! - [`frame`]: [`Frame`], a C×H×W `f32` image, and the loader normalisation of §6.6.
//! - [`time_surface`]: the deblurred time surface of §6.4 and the plain one of §6.5.
//! - [`count`], [`voxel`]: the event-count image and the voxel grid of §6.5.
//! - [`h5_layout`]: streaming readers and writers of M3ED `<seq>_data.h5` and DSEC `events.h5`.
//! - [`text_io`]: CSV and npy (`t,x,y,p`) for small files.
//! - [`synthetic`]: a seeded stream of edge bursts and noise for benchmarks.
//! - [`throughput`]: the timings behind `lear bench events`.
//! - [`error`]: [`EventsError`], naming the file and field.
#![warn(missing_docs)]

pub mod array;
pub mod count;
pub mod error;
mod filter_pass;
pub mod frame;
pub mod h5_layout;
pub mod pipeline;
pub mod pixel_state;
mod prefetch;
pub mod stc;
pub mod synthetic;
pub mod text_io;
pub mod throughput;
pub mod time_surface;
pub mod trail;
pub mod voxel;
pub mod window;

pub use array::{Events, EventsProblem, EventsRef, Polarity, half_resolution, half_size};
pub use error::EventsError;
pub use frame::{Frame, NormaliseOptions, normalise};
pub use pipeline::{FilterChain, FilterStats};
pub use pixel_state::{MAX_THRESHOLD_US, ThresholdError};
pub use stc::Stc;
pub use trail::Trail;
