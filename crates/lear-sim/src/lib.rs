//! Synthetic worlds for LEAR: complete, labelled sequences (events, LiDAR map, ground-truth
//! poses, calibration) written in the M3ED layout (data-formats.md §1, §5), so that the M3ED
//! reader is the code under test.
//!
//! Module map (one idea per module):
//! - [`texture`]: procedural textures with analytic box filtering (§5.4).
//! - [`scene`]: the TOML scene description and its validation (§5.4).
//! - [`intersect`]: ray–primitive intersection over a compiled scene (§5.4).
//! - [`trajectory`]: cubic B-spline trajectories, drone / handheld / car profiles (§5.4).
//! - [`rig`]: the EVK4-like camera and the camera–LiDAR extrinsic (§1.2).
//! - [`render`]: rayon-parallel ray casting of intensity and depth (§5.4).
//! - [`esim`]: the ESIM-style event simulator on log intensity (§5.1–§5.3).
//! - [`standard_camera`]: a frame camera beside the event camera (exposure blur, gain, noise),
//!   M3ED's OVC RGB camera.
//! - [`lidar`]: the spinning LiDAR and the global map in L0: per-sweep voxel grids, concatenated (§1.5, §5.5).
//! - [`sequence`]: one whole sequence: adaptive frame sampling, events, LiDAR map, GT poses (§5.6).
//! - [`m3ed_writer`]: the `<seq>_data.h5`, `<seq>_pose_gt.h5`, `<seq>_global.pcd` files (§1).
//! - [`folder`]: a whole simulation written to a folder (settings, scene, M3ED files, preview).
//! - [`preview`]: the preview PNG: frame, event image, bird's-eye map with the trajectory.
//! - [`presets`]: the `indoor`, `corridor`, `outdoor` and `forest` scenes, varied by seed.
//!
//! A fifth of a second of the `indoor` preset at 64×48 with a sparse LiDAR, its events counted
//! (an [`M3edWriter`] would write them to the M3ED files instead):
//!
//! ```
//! use lear_sim::{EventSink, LidarConfig, SimConfig, SimEvent, preset, simulate};
//!
//! struct Count(u64);
//! impl EventSink for Count {
//!     fn push(&mut self, events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
//!         self.0 += events.len() as u64;
//!         Ok(())
//!     }
//! }
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let scene = preset("indoor", 1)?;
//! let lidar = LidarConfig { beams: 8, columns: 64, ..LidarConfig::default() };
//! let config = SimConfig { seconds: 0.2, width: 64, height: 48, lidar, ..SimConfig::default() };
//! let mut events = Count(0);
//! let sequence = simulate(&scene, &config, &mut events, &mut |_fraction| {})?;
//! assert_eq!(sequence.ts_us, [0, 100_000, 200_000]); // GT poses at 10 Hz
//! assert_eq!(sequence.cam_from_cam0.len(), 3);
//! assert!(events.0 > 0 && events.0 == sequence.event_count);
//! assert!(!sequence.map.is_empty()); // the global map, frame L0
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod checkpoint;
pub mod esim;
pub mod event_columns;
pub mod folder;
pub mod intersect;
pub mod lidar;
pub mod m3ed_writer;
pub mod presets;
pub mod preview;
pub mod render;
pub mod rig;
pub mod scene;
pub mod sequence;
pub mod standard_camera;
pub mod texture;
pub mod trajectory;

pub use folder::{FolderError, FolderOutput, simulate_to_folder};
pub use checkpoint::{CheckpointError, SimCheckpoint, checkpoint_path};
pub use esim::{Esim, EsimConfig, EsimState, SimEvent, log_frame};
pub use intersect::{Hit, World};
pub use m3ed_writer::{ColumnsState, M3edPaths, M3edWriter, WriteError, WriterState};
pub use lidar::{GlobalMap, LidarConfig, LidarPoint, VoxelMap, voxel_downsample};
pub use presets::{PRESETS, preset};
pub use preview::preview_image;
pub use render::{Frame, RenderOptions, Renderer};
pub use rig::Rig;
pub use standard_camera::StandardCameraConfig;
pub use sequence::{EventLoopState, EventSink, Preview, SamplingConfig, Sequence, SimConfig, SimError, simulate, simulate_from};
pub use scene::{Light, Primitive, Region, Scene, SceneError};
pub use texture::Texture;
pub use trajectory::{Profile, Trajectory, gt_times_us};
