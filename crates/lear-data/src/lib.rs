//! Sequences to network inputs (lear-reference.md §4–§7; data-formats.md §1, §5): the layer
//! between the component crates and the commands. Training, evaluation and localisation all
//! get their inputs here, through one sample builder.
//!
//! Module map (one idea per module):
//! - [`m3ed`]: the M3ED reader: calibration, GT poses, the global map, the events (§1).
//! - [`dsec`]: the DSEC reader: events, rectification, disparity point clouds, calibration (§7.3).
//! - [`mvsec`]: the MVSEC reader: fisheye-undistorted event frames, a map from the Velodyne
//!   scans, odometry poses; the calibration passed in (§7.4).
//! - [`local_map`]: the local map of a GT pose, `map2pc.py`'s crop (§7.1), bucketed.
//! - [`event_frame`]: LEAR's event frame of a GT pose: window, STC + Trail, half resolution,
//!   deblurred time surface (§6).
//! - [`official`]: the official tools' `generated_PoseTracking` layout, read as frames.
//! - [`frame`]: [`Frame`], one GT pose with its local map and event frame; [`M3edFrames`].
//! - [`sample`]: [`Sample`], a frame plus an initial pose: the cropped inputs and GT (§4).
//! - [`augment`]: the mirror and roll augmentation (§7.2).
//! - [`prepared`]: the prepared-dataset format, one HDF5 file per sequence and camera.
//! - [`prepare`]: `lear prepare`'s parallel, resumable work on a sequence.
//! - [`description`]: the TOML dataset description (sequences, margins, splits).
//! - [`dataset`]: a prepared dataset opened under its description: the train, val, test frames.
//! - [`loader`]: batches built by background threads, reproducibly seeded.
//! - [`init_poses`]: new test init-pose CSVs the official way (§5).
//! - [`error`]: [`DataError`], naming the file, the field and the frame.
#![warn(missing_docs)]

pub mod augment;
pub mod dataset;
pub mod description;
pub mod dsec;
pub mod error;
pub mod event_frame;
pub mod frame;
pub mod init_poses;
pub mod loader;
pub mod local_map;
pub mod m3ed;
pub mod mvsec;
pub mod official;
pub mod prepare;
pub mod prepared;
pub mod sample;

pub use dataset::{Dataset, FrameRef, Split};
pub use description::{DatasetDescription, SequenceEntry, SequenceSplit};
pub use error::DataError;
pub use event_frame::EventFrameOptions;
pub use frame::{Frame, FrameSource, M3edFrames};
pub use loader::{Draw, Loader, LoaderConfig, PerturbationRamp};
pub use local_map::MapRange;
pub use m3ed::{Camera, M3edFiles, M3edSequence};
pub use prepare::{PrepareOptions, PrepareReport, prepare, prepare_m3ed};
pub use prepared::PreparedSequence;
pub use sample::{Sample, SampleGt, SampleOptions, Targets, build_sample};
