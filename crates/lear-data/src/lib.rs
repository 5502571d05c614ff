//! Sequences to network inputs (lear-reference.md §4–§7; data-formats.md §1, §5): the layer
//! between the component crates and the commands. Training, evaluation and localisation all
//! get their inputs here, through one sample builder.
//!
//! Module map (one idea per module):
//! - [`m3ed`]: the M3ED reader: calibration, GT poses, the global map, the events (§1).
//! - [`m3ed_rgb`]: M3ED's OVC RGB camera (`/ovc/rgb`), the standard camera of the RGB peer.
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
//! - [`rgb`]: a standard camera's frame for the RGB peer: read, half size, colour jitter, ImageNet
//!   normalisation (§7.3, `DatasetDSECRGB`).
//! - [`prepared`]: the prepared-dataset format, one HDF5 file per sequence and camera.
//! - [`prepare`](mod@prepare): `lear prepare`'s parallel, resumable work on a sequence.
//! - [`description`]: the TOML dataset description (sequences, margins, splits).
//! - [`dataset`]: a prepared dataset opened under its description: the train, val, test frames.
//! - [`loader`]: batches built by background threads, reproducibly seeded.
//! - [`init_poses`]: new test init-pose CSVs the official way (§5).
//! - [`error`]: [`DataError`], naming the file, the field and the frame.
//!
//! A simulated sequence in the M3ED layout, its frame at GT pose 2 and a training sample seen
//! from a perturbed initial pose:
//!
//! ```
//! use lear_data::{Camera, EventFrameOptions, M3edFiles, M3edFrames, M3edSequence, MapRange};
//! use lear_data::{SampleOptions, Targets, build_sample};
//! use lear_depth::CropWindow;
//! use lear_geom::Perturbation;
//! use lear_sim::{LidarConfig, M3edWriter, SimConfig, preset, simulate};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let dir = tempfile::tempdir()?;
//! let lidar = LidarConfig { beams: 16, columns: 128, ..LidarConfig::default() };
//! let config = SimConfig { seconds: 0.3, width: 128, height: 96, lidar, ..SimConfig::default() };
//! let mut writer = M3edWriter::create(dir.path(), "sim_indoor_1", "lear-data example")?;
//! let sequence = simulate(&preset("indoor", 1)?, &config, &mut writer, &mut |_| {})?;
//! writer.finish(&sequence)?;
//! // Frame 2: the local map at the GT pose and the 100 ms event frame, at half resolution (64×48).
//! let sequence = M3edSequence::open(M3edFiles::in_dir(dir.path())?, Camera::Left)?;
//! let frames = M3edFrames::new(sequence, MapRange::Indoor, EventFrameOptions::default());
//! let (frame, _stats) = frames.frame(2)?;
//! // Its sample for H_s = 10 cm along x, centre-cropped to 48×32, with the GT flow.
//! let h_s = Perturbation { tx: 0.1, ..Perturbation::IDENTITY };
//! let crop = CropWindow::centre_test(frame.camera.width, frame.camera.height, 48, 32)?;
//! let options = SampleOptions { crop_width: 48, crop_height: 32, ..SampleOptions::default() };
//! let sample = build_sample(&frame, &h_s, crop, &options, Targets::Training)?;
//! assert_eq!((sample.depth_input.width, sample.event_input.height), (48, 32));
//! assert!(sample.gt.is_some_and(|gt| gt.flow_owners > 0));
//! # Ok(()) }
//! ```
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
pub mod m3ed_rgb;
pub mod mvsec;
pub mod official;
pub mod prepare;
pub mod prepared;
pub mod rgb;
pub mod sample;

pub use dataset::{Dataset, FrameRef, Split};
pub use description::{DatasetDescription, SequenceEntry, SequenceSplit};
pub use error::DataError;
pub use event_frame::{EventFrameOptions, EventFrameProblem, event_frame_of};
pub use frame::{Frame, FrameSource, M3edFrames};
pub use loader::{Draw, Loader, LoaderConfig, PerturbationRamp};
pub use local_map::MapRange;
pub use m3ed::{Camera, M3edFiles, M3edSequence};
pub use prepare::{PrepareOptions, PrepareReport, prepare, prepare_m3ed};
pub use prepared::PreparedSequence;
pub use sample::{ImageKind, Sample, SampleGt, SampleOptions, Targets, build_sample};
