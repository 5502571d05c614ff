//! Event arrays, windows, the Metavision STC and Trail filters, time surfaces and event readers
//! (lear-reference.md §6; data-formats.md §1.2, §2.2, §4).
//!
//! Module map:
//! - [`array`](mod@array): [`Events`] (struct of arrays: t µs, x, y, p) and [`EventsRef`] views, half resolution.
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
//!
//! LEAR's event frame of a short burst on the EVK4 sensor: the STC + Trail chain, half
//! resolution, the deblurred time surface:
//!
//! ```
//! use lear_events::{Events, FilterChain, half_resolution, half_size, time_surface};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // (t µs, x, y, p) at one pixel of the 1280×720 sensor: three ON events, then two OFF.
//! let events: Events = [(0, 1), (100, 1), (200, 1), (300, 0), (400, 0)]
//!     .into_iter()
//!     .map(|(t_us, p)| (t_us, 640, 360, p))
//!     .collect();
//! // STC (cut-trail) keeps the second event of each polarity run; Trail passes both (§6.3).
//! let mut chain = FilterChain::lear(1280, 720, 10_000)?;
//! let kept = chain.filter(events.as_ref()).map_err(|problem| problem.to_string())?;
//! assert_eq!(kept.t, [100, 400]);
//! assert_eq!(kept.p, [1, 0]);
//! // The 2×360×640 deblurred time surface (§6.4): µs since the first kept event, channel 1 = OFF.
//! let (width, height) = half_size(1280, 720);
//! let frame = time_surface::deblurred(half_resolution(kept.as_ref()).as_ref(), width as usize, height as usize);
//! assert_eq!((frame.channels, frame.height, frame.width), (2, 360, 640));
//! assert_eq!(frame.at(1, 180, 320), 300.0);
//! # Ok(()) }
//! ```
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
