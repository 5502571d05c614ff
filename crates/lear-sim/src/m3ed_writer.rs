//! Writes a simulated sequence in the M3ED layout (data-formats.md §1.2, §1.3, §1.5, §5.6).
//!
//! - `<seq>_data.h5`: `/prophesee/left/{x u2, y u2, t i8, p i1}` (chunks of 40 000, LZF, maxshape
//!   unlimited, appended as the events stream in), `/prophesee/left/ms_map_idx` (u8, contiguous),
//!   `/prophesee/left/calib/*` (pinhole, radtan with zero coefficients, intrinsics, resolution,
//!   `T_to_prophesee_left` = I) and `/ouster/calib/T_to_prophesee_left` (= `cam_from_lidar`).
//! - `<seq>_pose_gt.h5`: `Ln_T_L0`, `Cn_T_C0` (f8, K×4×4), `ts` (i8), `ts_map_prophesee_left`
//!   (u8), contiguous, no filter.
//! - `<seq>_global.pcd`: binary PCD, `x y z intensity normal_x normal_y normal_z curvature`, F4,
//!   in frame L0.
//!
//! Every file is written under a temporary name and renamed when complete. Attributes hold no
//! dates or host names, so the same seed gives byte-identical files.

use std::path::{Path, PathBuf};

use lear_depth::pointmap::{PcdAttributes, PcdFields, PointMapError, write_pcd_binary};
use lear_h5::{Appender, DatasetOptions, H5Error, H5File};
use nalgebra::{Isometry3, Point3};

use crate::esim::SimEvent;
use crate::sequence::{EventSink, Sequence};

/// Events buffered before one append to the HDF5 columns (10 chunks).
const APPEND_EVENTS: usize = 400_000;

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
    /// Events in the file's columns.
    pub events: u64,
    /// Time of the last of them, µs (`i64::MIN` before the first).
    pub last_t_us: i64,
    /// `ms_map_idx` so far.
    pub ms_map_idx: Vec<u64>,
}

/// The streaming writer of `<seq>_data.h5`; it is the simulator's [`EventSink`].
pub struct M3edWriter {
    paths: M3edPaths,
    description: String,
    data: H5File,
    x: Appender<u16>,
    y: Appender<u16>,
    t: Appender<i64>,
    p: Appender<i8>,
    buf_x: Vec<u16>,
    buf_y: Vec<u16>,
    buf_t: Vec<i64>,
    buf_p: Vec<i8>,
    count: u64,
    last_t_us: i64,
    /// `ms_map_idx[k]` = index of the first event with t ≥ k ms, built as events arrive.
    ms_map_idx: Vec<u64>,
}

impl M3edWriter {
    /// Creates `<seq>_data.h5` (under a temporary name) in `dir` with the event columns.
    /// `description` goes into the root attribute `raw_bag_name`.
    pub fn create(dir: &Path, seq: &str, description: &str) -> Result<M3edWriter, WriteError> {
        std::fs::create_dir_all(dir).map_err(|source| WriteError::Io { action: "create the directory", path: dir.into(), source })?;
        lear_io::remove_stale_parts(dir).map_err(|source| WriteError::Io { action: "clean", path: dir.into(), source })?;
        let paths = M3edPaths::new(dir, seq);
        let data = H5File::create(temp_path(&paths.data))?;
        data.create_group("/prophesee/left")?;
        let opts = DatasetOptions::m3ed_events();
        let x = data.create_appendable::<u16>("/prophesee/left/x", &[], &opts)?;
        let y = data.create_appendable::<u16>("/prophesee/left/y", &[], &opts)?;
        let t = data.create_appendable::<i64>("/prophesee/left/t", &[], &opts)?;
        let p = data.create_appendable::<i8>("/prophesee/left/p", &[], &opts)?;
        Ok(M3edWriter {
            paths,
            description: description.into(),
            data,
            x,
            y,
            t,
            p,
            buf_x: Vec::new(),
            buf_y: Vec::new(),
            buf_t: Vec::new(),
            buf_p: Vec::new(),
            count: 0,
            last_t_us: i64::MIN,
            ms_map_idx: Vec::new(),
        })
    }

    /// Reopens the `<seq>_data.h5` part file a stopped or killed run left in `dir` and goes on
    /// after the `state.events` events its checkpoint recorded (later ones are cut off). Errors
    /// when the part file is missing, unreadable or holds fewer events, or its last kept event
    /// is not at `state.last_t_us`: then the run must start over.
    pub fn resume(dir: &Path, seq: &str, description: &str, state: &WriterState) -> Result<M3edWriter, WriteError> {
        let paths = M3edPaths::new(dir, seq);
        let data = H5File::open_rw(temp_path(&paths.data))?;
        let rows = usize::try_from(state.events).unwrap_or(usize::MAX);
        let x = data.resume_appendable::<u16>("/prophesee/left/x", &[], rows)?;
        let y = data.resume_appendable::<u16>("/prophesee/left/y", &[], rows)?;
        let t = data.resume_appendable::<i64>("/prophesee/left/t", &[], rows)?;
        let p = data.resume_appendable::<i8>("/prophesee/left/p", &[], rows)?;
        if rows > 0 {
            let last = data.read_slice_1d::<i64>("/prophesee/left/t", rows - 1, rows)?;
            if last.first() != Some(&state.last_t_us) {
                return Err(WriteError::Io {
                    action: "resume",
                    path: temp_path(&paths.data),
                    source: std::io::Error::other(format!("event {} is at {:?} µs, the checkpoint says {} µs", rows - 1, last.first(), state.last_t_us)),
                });
            }
        }
        Ok(M3edWriter {
            paths,
            description: description.into(),
            data,
            x,
            y,
            t,
            p,
            buf_x: Vec::new(),
            buf_y: Vec::new(),
            buf_t: Vec::new(),
            buf_p: Vec::new(),
            count: state.events,
            last_t_us: state.last_t_us,
            ms_map_idx: state.ms_map_idx.clone(),
        })
    }

    /// Writes every buffered event and flushes the file, so that all events pushed so far are
    /// on disk, and returns what [`M3edWriter::resume`] needs to go on from here.
    pub fn checkpoint(&mut self) -> Result<WriterState, WriteError> {
        self.flush_events()?;
        self.data.flush()?;
        Ok(WriterState { events: self.count, last_t_us: self.last_t_us, ms_map_idx: self.ms_map_idx.clone() })
    }

    /// Events written so far.
    pub fn event_count(&self) -> u64 {
        self.count
    }

    fn flush_events(&mut self) -> Result<(), WriteError> {
        self.x.append(&self.buf_x)?;
        self.y.append(&self.buf_y)?;
        self.t.append(&self.buf_t)?;
        self.p.append(&self.buf_p)?;
        self.buf_x.clear();
        self.buf_y.clear();
        self.buf_t.clear();
        self.buf_p.clear();
        Ok(())
    }

    fn push_events(&mut self, events: &[SimEvent]) -> Result<(), WriteError> {
        for e in events {
            if e.t_us < self.last_t_us {
                return Err(WriteError::Unsorted { t_us: e.t_us, prev_us: self.last_t_us });
            }
            while (self.ms_map_idx.len() as i64) * 1000 <= e.t_us {
                self.ms_map_idx.push(self.count);
            }
            self.buf_x.push(e.x);
            self.buf_y.push(e.y);
            self.buf_t.push(e.t_us);
            self.buf_p.push(i8::from(e.on));
            self.count += 1;
            self.last_t_us = e.t_us;
        }
        if self.buf_t.len() >= APPEND_EVENTS {
            self.flush_events()?;
        }
        Ok(())
    }

    /// Writes the calibration, `ms_map_idx`, `<seq>_pose_gt.h5` and `<seq>_global.pcd`, then
    /// moves all three files into place.
    pub fn finish(mut self, seq: &Sequence) -> Result<M3edPaths, WriteError> {
        self.flush_events()?;
        // The final, partial millisecond has no entry: length ⌊t_last / 1 ms⌋ (§1.2).
        let full_ms = if self.count == 0 { 0 } else { (self.last_t_us / 1000).max(0) as usize };
        self.ms_map_idx.truncate(full_ms);
        let none = DatasetOptions::default();
        let d = &self.data;
        d.write_1d("/prophesee/left/ms_map_idx", &self.ms_map_idx, &none)?;
        let cam = &seq.rig.camera;
        d.create_group("/prophesee/left/calib")?;
        d.write_string("/prophesee/left/calib/camera_model", "pinhole")?;
        d.write_string("/prophesee/left/calib/distortion_model", "radtan")?;
        d.write_1d("/prophesee/left/calib/distortion_coeffs", &[0.0f64; 4], &none)?;
        d.write_1d("/prophesee/left/calib/intrinsics", &[cam.fx, cam.fy, cam.cx, cam.cy], &none)?;
        d.write_1d("/prophesee/left/calib/resolution", &[cam.width as i64, cam.height as i64], &none)?;
        d.write_nd("/prophesee/left/calib/T_to_prophesee_left", &[4, 4], &matrix(&Isometry3::identity()), &none)?;
        d.create_group("/ouster/calib")?;
        d.write_nd("/ouster/calib/T_to_prophesee_left", &[4, 4], &matrix(&seq.rig.cam_from_lidar), &none)?;
        let version = concat!("lear-sim ", env!("CARGO_PKG_VERSION"));
        d.set_attr_str("/", "version", version)?;
        d.set_attr_str("/", "raw_bag_name", &self.description)?;
        d.set_attr_str("/", "creation_date", "synthetic")?;
        let M3edWriter { paths, data, x, y, t, p, .. } = self;
        drop((x, y, t, p));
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

impl EventSink for M3edWriter {
    fn push(&mut self, events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        self.push_events(events).map_err(|e| Box::new(e) as Box<dyn std::error::Error + Send + Sync>)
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
