//! The one module that talks to HDF5 (data-formats.md §3.3): typed, chunked reads and writes of
//! M3ED- and DSEC-layout files through `hdf5-metno` (features `lzf`, `blosc`, `blosc-zstd`).
//!
//! Module map:
//! - [`error`]: [`H5Error`], every variant naming the file and the object path.
//! - [`file`]: [`H5File`]: open/create (deterministic: no object timestamps), groups, members,
//!   existence, dtypes and shapes.
//! - [`read`]: whole datasets, `[start, end)` hyperslabs, row slices of n-D datasets, chunked streaming ([`Chunks`]),
//!   n-D arrays ([`NdArray`]), scalars and variable-length strings.
//! - [`write`]: dataset creation with a chunk size and a [`Compression`] (none, LZF as h5py
//!   writes it, Blosc+zstd as DSEC does), written in one go or appended ([`Appender`]).
//! - [`attr`]: string and `i64` attributes on the root, groups and datasets.
//!
//! Paths are absolute HDF5 paths (`/prophesee/left/t`); a leading `/` is optional.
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
