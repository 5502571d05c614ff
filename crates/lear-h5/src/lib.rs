//! The one module that talks to HDF5 (data-formats.md §3.3): typed, chunked reads and writes of
//! M3ED- and DSEC-layout files through `hdf5-metno` (features `lzf`, `blosc`, `blosc-zstd`).
//!
//! Module map:
//! - [`error`]: [`H5Error`], every variant naming the file and the object path.
//! - [`file`](mod@file): [`H5File`]: open/create (deterministic: no object timestamps), groups, members,
//!   existence, dtypes and shapes.
//! - [`read`]: whole datasets, `[start, end)` hyperslabs, row slices of n-D datasets, chunked streaming ([`Chunks`]),
//!   n-D arrays ([`NdArray`]), scalars and variable-length strings.
//! - [`write`](mod@write): dataset creation with a chunk size and a [`Compression`] (none, LZF as h5py
//!   writes it, Blosc+zstd as DSEC does), written in one go or appended ([`Appender`]).
//! - [`attr`]: string and `i64` attributes on the root, groups and datasets.
//!
//! Paths are absolute HDF5 paths (`/prophesee/left/t`); a leading `/` is optional.
//!
//! An M3ED-layout file written in a temporary folder and read back:
//!
//! ```
//! use lear_h5::{DatasetOptions, H5File};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("indoor_data.h5");
//! let file = H5File::create(&path)?;
//! // Event timestamps (µs) appended in batches: 40 000-row LZF chunks, as M3ED stores them.
//! let mut t = file.create_appendable::<i64>("/prophesee/left/t", &[], &DatasetOptions::m3ed_events())?;
//! t.append(&[0, 10, 20])?;
//! t.append(&[30, 40])?;
//! // The calibration: (fx, fy, cx, cy), px, and the camera model.
//! file.write_1d("/prophesee/left/calib/intrinsics", &[1030.0f64, 1030.0, 640.0, 360.0], &DatasetOptions::default())?;
//! file.write_string("/prophesee/left/calib/camera_model", "pinhole")?;
//! file.close()?;
//!
//! let file = H5File::open(&path)?;
//! assert_eq!(file.len_1d("/prophesee/left/t")?, 5);
//! assert_eq!(file.read_slice_1d::<i64>("/prophesee/left/t", 1, 4)?, [10, 20, 30]);
//! assert_eq!(file.read_1d::<f64>("/prophesee/left/calib/intrinsics")?[2], 640.0);
//! assert_eq!(file.read_string("/prophesee/left/calib/camera_model")?, "pinhole");
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod attr;
pub mod error;
pub mod file;
pub mod read;
pub mod write;

pub use error::H5Error;
pub use file::{DType, H5File};
/// Element types readable and writable through this crate (`u8`…`i64`, `f32`, `f64`, …).
pub use hdf5::H5Type;
pub use read::{Chunks, NdArray};
pub use write::{Appender, Compression, DatasetOptions};
