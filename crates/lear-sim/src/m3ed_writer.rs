//! Writes a simulated sequence in the M3ED layout (data-formats.md §1.2, §1.3, §1.5, §5.6).
//!
//! - `<seq>_data.h5`: `/prophesee/left/{x u2, y u2, t i8, p i1}` (chunks of 40 000, LZF, maxshape
//!   unlimited, appended as the events stream in), `/prophesee/left/ms_map_idx` (u8, contiguous),
//!   `/prophesee/left/calib/*` (pinhole, radtan with zero coefficients, intrinsics, resolution,
//!   `T_to_prophesee_left` = I) and `/ouster/calib/T_to_prophesee_left` (= `cam_from_lidar`);
//!   in a stereo run also `/prophesee/right/...`, the same with `T_to_prophesee_left` =
//!   `left_from_right`; with a standard camera (`crate::standard_camera`) M3ED's OVC RGB camera:
//!   `/ovc/rgb/data` (u1, M×H×W×3, one LZF chunk per frame, appended), `/ovc/ts` (i8, µs, LZF),
//!   `/ovc/ts_map_prophesee_left_t` (u8, the first left event with t ≥ each frame time) and
//!   `/ovc/rgb/calib/*` (the event camera's intrinsics, `T_to_prophesee_left` =
//!   `left_from_standard`).
//! - `<seq>_pose_gt.h5`: `Ln_T_L0`, `Cn_T_C0` (f8, K×4×4), `ts` (i8), `ts_map_prophesee_left`
//!   (u8), contiguous, no filter.
//! - `<seq>_global.pcd`: binary PCD, `x y z intensity normal_x normal_y normal_z curvature`, F4,
//!   in frame L0.
//!
//! Every file is written under a temporary name and renamed when complete. Attributes hold no
//! dates or host names, so the same seed gives byte-identical files when the events are pushed
//! alike; a checkpoint ([`M3edWriter::checkpoint`]) flushes part-filled chunks, which changes the
//! data file's layout (not its contents).

use std::path::{Path, PathBuf};

use lear_depth::pointmap::{PcdAttributes, PcdFields, PointMapError, write_pcd_binary};
use lear_h5::{DatasetOptions, H5Error, H5File};
use nalgebra::{Isometry3, Point3};

use crate::esim::SimEvent;
pub use crate::event_columns::ColumnsState;
use crate::event_columns::EventColumns;
use crate::sequence::{EventSink, Sequence};

/// Errors while writing the M3ED files.
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)]
pub enum WriteError {
    #[error("writing HDF5")]
    H5(#[from] H5Error),
    #[error("writing the global map")]
    Pcd(#[from] PointMapError),
    #[error("cannot {action} {path}")]
    Io { action: &'static str, path: PathBuf, #[source] source: std::io::Error },
    #[error("event at {t_us} µs comes after one at {prev_us} µs: events must be sorted")]
    Unsorted { t_us: i64, prev_us: i64 },
}

/// The paths of a written sequence.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct M3edPaths {
    /// `<seq>_data.h5`.
    pub data: PathBuf,
    /// `<seq>_pose_gt.h5`.
    pub pose_gt: PathBuf,
    /// `<seq>_global.pcd`.
    pub global_map: PathBuf,
}

impl M3edPaths {
    /// The M3ED file names of sequence `seq` in `dir` (data-formats.md §1.1).
    pub fn new(dir: &Path, seq: &str) -> M3edPaths {
        M3edPaths {
            data: dir.join(format!("{seq}_data.h5")),
            pose_gt: dir.join(format!("{seq}_pose_gt.h5")),
            global_map: dir.join(format!("{seq}_global.pcd")),
        }
    }
}

/// The part name a file is written under until it is complete (lear-io).
fn temp_path(path: &Path) -> PathBuf {
    lear_io::part_path(path)
}

fn rename(from: &Path, to: &Path) -> Result<(), WriteError> {
    std::fs::rename(from, to).map_err(|source| WriteError::Io { action: "rename into place", path: to.into(), source })
}

/// Row-major 4×4 of a pose (M3ED stores `T` with `X_a = T · X_b`).
fn matrix(pose: &Isometry3<f64>) -> Vec<f64> {
    let m = pose.to_homogeneous();
    (0..4).flat_map(|r| (0..4).map(move |c| m[(r, c)])).collect()
}

/// What an [`M3edWriter`] has on disk at a checkpoint ([`M3edWriter::checkpoint`]); with it
/// [`M3edWriter::resume`] goes on after a kill.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WriterState {
    /// The left camera's columns.
    pub left: ColumnsState,
    /// The right camera's, in a stereo run.
    pub right: Option<ColumnsState>,
}

/// The streaming writer of `<seq>_data.h5`; it is the simulator's [`EventSink`].
pub struct M3edWriter {
    paths: M3edPaths,
    description: String,
    data: H5File,
    left: EventColumns,
    right: Option<EventColumns>,
    standard: Option<StandardFrames>,
}

/// The standard camera's frames as they are appended (`/ovc/rgb/data` is made at the first).
struct StandardFrames {
    data: Option<lear_h5::Appender<u8>>,
    width: usize,
    height: usize,
    ts_us: Vec<i64>,
}

impl M3edWriter {
    /// Creates `<seq>_data.h5` (under a temporary name) in `dir` with the left camera's event
    /// columns. `description` goes into the root attribute `raw_bag_name`.
    pub fn create(dir: &Path, seq: &str, description: &str) -> Result<M3edWriter, WriteError> {
        std::fs::create_dir_all(dir).map_err(|source| WriteError::Io { action: "create the directory", path: dir.into(), source })?;
        let paths = M3edPaths::new(dir, seq);
        // Only this sequence's parts a killed run left: another sequence's in the same folder
        // may be a run to resume.
        let preview = dir.join(format!("{seq}_preview.png"));
        for part in [temp_path(&paths.data), temp_path(&paths.pose_gt), temp_path(&paths.global_map), temp_path(&preview)] {
            lear_io::remove_if_present(&part).map_err(|source| WriteError::Io { action: "remove", path: part, source })?;
        }
        let data = H5File::create(temp_path(&paths.data))?;
        let left = EventColumns::create(&data, "left")?;
        Ok(M3edWriter { paths, description: description.into(), data, left, right: None, standard: None })
    }

    /// Takes the standard camera's `width × height` frames, which come through
    /// [`EventSink::push_standard_frame`] after the events (a resumed writer too: the frames are
    /// made after the event loop, so no checkpoint holds any).
    pub fn with_standard_camera(mut self, width: usize, height: usize) -> M3edWriter {
        self.standard = Some(StandardFrames { data: None, width, height, ts_us: Vec::new() });
        self
    }

    /// Adds the right camera's columns (`/prophesee/right`) for a stereo run, whose events
    /// come through [`EventSink::push_right`].
    pub fn with_right_camera(mut self) -> Result<M3edWriter, WriteError> {
        self.right = Some(EventColumns::create(&self.data, "right")?);
        Ok(self)
    }

    /// Reopens the `<seq>_data.h5` part file a stopped or killed run left in `dir` and goes on
    /// after the events its checkpoint recorded (later ones are cut off). Errors when the part
    /// file is missing or unreadable, or a camera's columns hold fewer events, or others (their
    /// CRC-32 or last time differs from the checkpoint's): then the run must start over.
    pub fn resume(dir: &Path, seq: &str, description: &str, state: &WriterState) -> Result<M3edWriter, WriteError> {
        let paths = M3edPaths::new(dir, seq);
        let data = H5File::open_rw(temp_path(&paths.data))?;
        // Standard-camera frames are written after the event loop: a part file holding some is
        // one a kill stopped after the checkpoint, not one to append to.
        if data.exists("/ovc") {
            return Err(WriteError::Io {
                action: "resume",
                path: temp_path(&paths.data),
                source: std::io::Error::other("it holds standard-camera frames written after its checkpoint"),
            });
        }
        let left = EventColumns::resume(&data, "left", &state.left)?;
        let right = state.right.as_ref().map(|r| EventColumns::resume(&data, "right", r)).transpose()?;
        Ok(M3edWriter { paths, description: description.into(), data, left, right, standard: None })
    }

    /// Writes every buffered event and flushes the file, so that all events pushed so far are
    /// on disk, and returns what [`M3edWriter::resume`] needs to go on from here.
    pub fn checkpoint(&mut self) -> Result<WriterState, WriteError> {
        self.left.flush()?;
        if let Some(right) = self.right.as_mut() {
            right.flush()?;
        }
        self.data.flush()?;
        Ok(WriterState { left: self.left.state(), right: self.right.as_ref().map(EventColumns::state) })
    }

    /// Left-camera events written so far.
    pub fn event_count(&self) -> u64 {
        self.left.count()
    }

    /// Writes the calibration, `ms_map_idx`, `<seq>_pose_gt.h5` and `<seq>_global.pcd`, then
    /// moves all three files into place.
    pub fn finish(self, seq: &Sequence) -> Result<M3edPaths, WriteError> {
        let none = DatasetOptions::default();
        let M3edWriter { paths, description, data, left, right, standard } = self;
        let d = &data;
        let cam = &seq.rig.camera;
        let calib = |camera: &str, to_left: &Isometry3<f64>| -> Result<(), WriteError> {
            let g = format!("/prophesee/{camera}/calib");
            d.create_group(&g)?;
            d.write_string(&format!("{g}/camera_model"), "pinhole")?;
            d.write_string(&format!("{g}/distortion_model"), "radtan")?;
            d.write_1d(&format!("{g}/distortion_coeffs"), &[0.0f64; 4], &none)?;
            d.write_1d(&format!("{g}/intrinsics"), &[cam.fx, cam.fy, cam.cx, cam.cy], &none)?;
            d.write_1d(&format!("{g}/resolution"), &[cam.width as i64, cam.height as i64], &none)?;
            d.write_nd(&format!("{g}/T_to_prophesee_left"), &[4, 4], &matrix(to_left), &none)?;
            Ok(())
        };
        let (left_ms, left_count) = (left.ms_map_idx().to_vec(), left.count());
        left.finish(d)?;
        calib("left", &Isometry3::identity())?;
        match (standard, seq.rig.left_from_standard) {
            (Some(standard), Some(left_from_standard)) => {
                drop(standard.data);
                if standard.ts_us.is_empty() {
                    d.write_nd::<u8>("/ovc/rgb/data", &[0, standard.height, standard.width, 3], &[], &none)?;
                }
                let lzf = DatasetOptions::chunked(40_000, lear_h5::Compression::Lzf);
                d.write_1d("/ovc/ts", &standard.ts_us, &lzf)?;
                let index = first_events_at(d, &left_ms, left_count, &standard.ts_us)?;
                d.write_1d("/ovc/ts_map_prophesee_left_t", &index, &none)?;
                let g = "/ovc/rgb/calib";
                d.create_group(g)?;
                d.write_string(&format!("{g}/camera_model"), "pinhole")?;
                d.write_string(&format!("{g}/distortion_model"), "radtan")?;
                d.write_1d(&format!("{g}/distortion_coeffs"), &[0.0f64; 4], &none)?;
                d.write_1d(&format!("{g}/intrinsics"), &[cam.fx, cam.fy, cam.cx, cam.cy], &none)?;
                d.write_1d(&format!("{g}/resolution"), &[cam.width as i64, cam.height as i64], &none)?;
                d.write_nd(&format!("{g}/T_to_prophesee_left"), &[4, 4], &matrix(&left_from_standard), &none)?;
            }
            (None, None) => {}
            _ => return Err(WriteError::Io { action: "write", path: temp_path(&paths.data), source: std::io::Error::other("the writer's standard camera and the rig's disagree") }),
        }
        match (right, seq.rig.left_from_right) {
            (Some(right), Some(left_from_right)) => {
                right.finish(d)?;
                calib("right", &left_from_right)?;
            }
            (None, None) => {}
            _ => return Err(WriteError::Io { action: "write", path: temp_path(&paths.data), source: std::io::Error::other("the writer's cameras and the rig's disagree") }),
        }
        d.create_group("/ouster/calib")?;
        d.write_nd("/ouster/calib/T_to_prophesee_left", &[4, 4], &matrix(&seq.rig.cam_from_lidar), &none)?;
        let version = concat!("lear-sim ", env!("CARGO_PKG_VERSION"));
        d.set_attr_str("/", "version", version)?;
        d.set_attr_str("/", "raw_bag_name", &description)?;
        d.set_attr_str("/", "creation_date", "synthetic")?;
        data.close()?;

        // Ground-truth poses.
        let pose = H5File::create(temp_path(&paths.pose_gt))?;
        let k = seq.ts_us.len();
        let stack = |poses: &[Isometry3<f64>]| poses.iter().flat_map(matrix).collect::<Vec<f64>>();
        pose.write_nd("/Ln_T_L0", &[k, 4, 4], &stack(&seq.lidar_from_map), &none)?;
        pose.write_nd("/Cn_T_C0", &[k, 4, 4], &stack(&seq.cam_from_cam0), &none)?;
        pose.write_1d("/ts", &seq.ts_us, &none)?;
        pose.write_1d("/ts_map_prophesee_left", &seq.ts_event_index, &none)?;
        pose.set_attr_str("/", "version", version)?;
        pose.set_attr_str("/", "creation_date", "synthetic")?;
        pose.set_attr_str("/", "cam_name", "/prophesee/left")?;
        pose.close()?;

        // Global map in L0 (write_pcd_binary writes atomically itself).
        let points: Vec<Point3<f32>> = seq.map.iter().map(|p| p.p.cast::<f32>()).collect();
        let attributes = PcdAttributes {
            intensity: seq.map.iter().map(|p| p.intensity).collect(),
            normals: seq.map.iter().map(|p| [p.normal.x as f32, p.normal.y as f32, p.normal.z as f32]).collect(),
            curvature: vec![0.0; seq.map.len()],
        };
        write_pcd_binary(&paths.global_map, &points, PcdFields::M3edGlobalMap(&attributes))?;
        rename(&temp_path(&paths.data), &paths.data)?;
        rename(&temp_path(&paths.pose_gt), &paths.pose_gt)?;
        Ok(paths)
    }
}

/// For each time in `ts_us`, the index of the first of the `count` left events with t ≥ it
/// (`searchsorted` left), found through the millisecond index `ms` and the event times of that
/// millisecond.
fn first_events_at(d: &H5File, ms: &[u64], count: u64, ts_us: &[i64]) -> Result<Vec<u64>, WriteError> {
    ts_us
        .iter()
        .map(|&t| {
            // Events of ms k are [ms[k], ms[k + 1]); before ms k all have t < k ms.
            let k = (t.max(0) / 1000) as usize;
            let lo = ms.get(k).copied().unwrap_or(count);
            let hi = ms.get(k + 1).copied().unwrap_or(count);
            let times: Vec<i64> = d.read_slice_1d("/prophesee/left/t", lo as usize, hi as usize)?;
            Ok(lo + times.partition_point(|&e| e < t) as u64)
        })
        .collect()
}

impl EventSink for M3edWriter {
    fn push(&mut self, events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        Ok(self.left.push(events)?)
    }

    fn push_standard_frame(&mut self, t_us: i64, rgb: &[u8]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        let Some(standard) = self.standard.as_mut() else {
            return Err("standard-camera frames for a writer made without `with_standard_camera`".into());
        };
        let frame_bytes = standard.width * standard.height * 3;
        if rgb.len() != frame_bytes {
            return Err(format!("a standard-camera frame of {} bytes, not {frame_bytes}", rgb.len()).into());
        }
        if standard.ts_us.last().is_some_and(|&last| t_us <= last) {
            return Err(format!("standard-camera frame at {t_us} µs after one at {} µs", standard.ts_us[standard.ts_us.len() - 1]).into());
        }
        let data = match standard.data.as_mut() {
            Some(data) => data,
            None => {
                let opts = DatasetOptions::chunked(1, lear_h5::Compression::Lzf);
                standard.data.insert(self.data.create_appendable::<u8>("/ovc/rgb/data", &[standard.height, standard.width, 3], &opts)?)
            }
        };
        data.append(rgb)?;
        standard.ts_us.push(t_us);
        Ok(())
    }

    fn push_right(&mut self, events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        match self.right.as_mut() {
            Some(right) => Ok(right.push(events)?),
            None => Err("right-camera events for a writer made without `with_right_camera`".into()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::preset;
    use crate::sequence::{SimConfig, simulate};
    use lear_h5::{Compression, DType};
    use sha2::{Digest, Sha256};

    fn tiny() -> SimConfig {
        SimConfig {
            seconds: 0.25,
            width: 160,
            height: 120,
            seed: 5,
            lidar: crate::lidar::LidarConfig { columns: 128, beams: 16, ..Default::default() },
            ..SimConfig::default()
        }
    }

    fn write(dir: &Path, config: &SimConfig) -> (M3edPaths, Sequence) {
        let scene = preset("indoor", config.seed).unwrap();
        let mut writer = M3edWriter::create(dir, "sim_indoor", "test").unwrap();
        let seq = simulate(&scene, config, &mut writer, &mut |_| {}).unwrap();
        (writer.finish(&seq).unwrap(), seq)
    }

    fn sha(path: &Path) -> Vec<u8> {
        Sha256::digest(std::fs::read(path).unwrap()).to_vec()
    }

    #[test]
    fn same_seed_gives_byte_identical_files() {
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let (pa, _) = write(a.path(), &tiny());
        let (pb, _) = write(b.path(), &tiny());
        for (x, y) in [(&pa.data, &pb.data), (&pa.pose_gt, &pb.pose_gt), (&pa.global_map, &pb.global_map)] {
            assert_eq!(sha(x), sha(y), "{} differs between runs", x.display());
        }
        let c = tempfile::tempdir().unwrap();
        let (pc, _) = write(c.path(), &SimConfig { seed: 6, ..tiny() });
        assert_ne!(sha(&pa.data), sha(&pc.data), "another seed gave the same events");
        // No temporary file is left behind.
        let names: Vec<_> = std::fs::read_dir(a.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 3, "{names:?}");
    }

    #[test]
    fn files_read_back_with_m3ed_names_dtypes_and_shapes() {
        let dir = tempfile::tempdir().unwrap();
        let (paths, seq) = write(dir.path(), &tiny());
        let data = H5File::open(&paths.data).unwrap();
        let n = seq.event_count as usize;
        assert!(n > 0);
        for (name, dtype) in [("x", DType::UInt(2)), ("y", DType::UInt(2)), ("t", DType::Int(8)), ("p", DType::Int(1))] {
            let object = format!("/prophesee/left/{name}");
            assert_eq!(data.dtype(&object).unwrap(), dtype, "{object}");
            assert_eq!(data.shape(&object).unwrap(), vec![n], "{object}");
            assert_eq!(data.chunk_shape(&object).unwrap(), Some(vec![40_000]), "{object}");
            assert_eq!(data.compression(&object).unwrap(), vec![Compression::Lzf], "{object}");
        }
        let t: Vec<i64> = data.read_1d("/prophesee/left/t").unwrap();
        let p: Vec<i8> = data.read_1d("/prophesee/left/p").unwrap();
        let x: Vec<u16> = data.read_1d("/prophesee/left/x").unwrap();
        assert!(t.windows(2).all(|w| w[0] <= w[1]));
        assert!(p.iter().all(|&v| v == 0 || v == 1) && p.contains(&0) && p.contains(&1));
        assert!(x.iter().all(|&v| v < 160));
        let ms: Vec<u64> = data.read_1d("/prophesee/left/ms_map_idx").unwrap();
        assert_eq!(data.dtype("/prophesee/left/ms_map_idx").unwrap(), DType::UInt(8));
        assert_eq!(ms.len() as i64, t[n - 1] / 1000);
        for (k, &idx) in ms.iter().enumerate() {
            assert_eq!(idx as usize, t.partition_point(|&v| v < k as i64 * 1000), "ms_map_idx[{k}]");
        }
        assert_eq!(data.chunk_shape("/prophesee/left/ms_map_idx").unwrap(), None);
        // The project's M3ED event reader sees the same stream.
        let reader = lear_events::h5_layout::H5EventReader::open(&paths.data, Some("left")).unwrap().with_size(160, 120);
        assert_eq!(reader.len(), n);
        let events = reader.read(0..n).unwrap();
        assert_eq!(events.t, t);
        assert_eq!(events.x, x);
        assert!(events.p.iter().zip(&p).all(|(a, b)| i16::from(*a) == i16::from(*b)));
        for ts in &seq.ts_us {
            assert_eq!(reader.first_at_or_after(*ts).unwrap(), t.partition_point(|&v| v < *ts));
        }
        assert_eq!(data.read_string("/prophesee/left/calib/camera_model").unwrap(), "pinhole");
        assert_eq!(data.read_string("/prophesee/left/calib/distortion_model").unwrap(), "radtan");
        let intrinsics: Vec<f64> = data.read_1d("/prophesee/left/calib/intrinsics").unwrap();
        assert_eq!(intrinsics, vec![seq.rig.camera.fx, seq.rig.camera.fy, seq.rig.camera.cx, seq.rig.camera.cy]);
        assert_eq!(data.read_1d::<i64>("/prophesee/left/calib/resolution").unwrap(), vec![160, 120]);
        assert_eq!(data.dtype("/prophesee/left/calib/distortion_coeffs").unwrap(), DType::Float(8));
        let identity: Vec<f64> = data.read_nd_shape("/prophesee/left/calib/T_to_prophesee_left", &[4, 4]).unwrap();
        assert_eq!(identity, matrix(&Isometry3::identity()));
        let pl_t_lidar: Vec<f64> = data.read_nd_shape("/ouster/calib/T_to_prophesee_left", &[4, 4]).unwrap();
        assert_eq!(pl_t_lidar, matrix(&seq.rig.cam_from_lidar));

        let pose = H5File::open(&paths.pose_gt).unwrap();
        let k = seq.ts_us.len();
        for name in ["/Ln_T_L0", "/Cn_T_C0"] {
            assert_eq!(pose.dtype(name).unwrap(), DType::Float(8));
            assert_eq!(pose.shape(name).unwrap(), vec![k, 4, 4], "{name}");
        }
        assert_eq!(pose.read_1d::<i64>("/ts").unwrap(), seq.ts_us);
        assert_eq!(pose.dtype("/ts_map_prophesee_left").unwrap(), DType::UInt(8));
        let ts_map: Vec<u64> = pose.read_1d("/ts_map_prophesee_left").unwrap();
        for (ts, idx) in seq.ts_us.iter().zip(&ts_map) {
            assert_eq!(*idx as usize, t.partition_point(|&v| v < *ts));
        }
        assert_eq!(pose.attr_str("/", "cam_name").unwrap(), "/prophesee/left");

        // Map points read back with the project's PCD reader; in camera Cn they are
        // cam_from_lidar · Ln_T_L0 · X_L0 (data-formats.md §1.5), and Cn_T_C0 agrees.
        let map = lear_depth::pointmap::read_pcd(&paths.global_map).unwrap();
        assert_eq!(map.points.len(), seq.map.len());
        let ln: Vec<f64> = pose.read_nd_shape("/Ln_T_L0", &[k, 4, 4]).unwrap();
        let cn: Vec<f64> = pose.read_nd_shape("/Cn_T_C0", &[k, 4, 4]).unwrap();
        let m4 = |v: &[f64]| nalgebra::Matrix4::from_row_slice(v);
        let pl = m4(&pl_t_lidar);
        for n in 0..k {
            let (ln_n, cn_n) = (m4(&ln[16 * n..16 * n + 16]), m4(&cn[16 * n..16 * n + 16]));
            let via_lidar = pl * ln_n;
            let via_cam = cn_n * pl;
            assert!((via_lidar - via_cam).abs().max() < 1e-9, "pose {n}: the two chains disagree");
        }
    }
}
