//! The prepared-dataset format: one HDF5 file per sequence and camera, `<seq>_<camera>.h5`,
//! holding every frame's local map and raw event frame (what `lear prepare` computes once, so
//! that training never repeats the map crop or the event filters).
//!
//! | object | type, shape | content |
//! |---|---|---|
//! | attributes of `/` | strings, integers | `format` = `lear-prepared-1`, `sequence`, `camera`, `range`, `source`, `window_us`, `filter_us`, `half_resolution`, `pose_count` |
//! | `/calib/camera` | f64 (6) | fx, fy, cx, cy, width, height of the event frames |
//! | `/frames/index` | u64 (K) | GT pose index n of each frame, ascending |
//! | `/frames/t_us` | i64 (K) | frame time, µs |
//! | `/frames/cam_from_cam0` | f64 (K, 4, 4) | GT pose `Cn_T_C0` of the frame's camera |
//! | `/frames/point_offsets` | u64 (K + 1) | frame k's points are `/points[3·o[k] .. 3·o[k+1]]` |
//! | `/frames/window_events`, `/frames/filtered_events` | u64 (K) | events in the window, and after STC + Trail |
//! | `/points` | f32 (3·N), chunked, LZF | x, y, z of every local map in the camera frame at the GT pose, metres, float32 (the official tool stores float16: 8 mm steps at 10 m) |
//! | `/event_frames` | f32 (K·2·H·W), one chunk per frame, LZF | raw deblurred time surfaces, channel-major (0 ON, 1 OFF), µs since the window start |
//! | `/rgb_frames` | f32 (K·3·H·W), one chunk per frame, LZF | instead of `/event_frames` for the RGB camera (`camera` = `rgb`): R, G, B planes in [0, 1] (`window_us` and `filter_us` are 0) |
//! | `/skipped` | string | one line `n: reason` per frame that could not be built |
//!
//! While a sequence is being prepared its frames go to a folder `<seq>_<camera>.parts/`, one
//! small file per frame written atomically; the sequence file is packed from them once all are
//! there (written to a temporary name, then renamed) and the folder is removed. A killed run
//! therefore leaves either finished frame files or nothing, and a rerun packs the same file.

use std::path::{Path, PathBuf};

use lear_geom::PinholeCamera;
use lear_h5::{Compression, DatasetOptions, H5File};
use nalgebra::{Isometry3, Point3};

use crate::error::{DataError, Result, io_err};
use crate::frame::Frame;
use crate::m3ed::{Camera, pose_from_row_major};
use crate::sample::ImageKind;

/// The `format` attribute of a prepared sequence file.
pub const FORMAT: &str = "lear-prepared-1";

/// What a prepared sequence was made from and how (the file's root attributes).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PreparedMeta {
    /// The sequence name.
    pub sequence: String,
    /// The camera.
    pub camera: Camera,
    /// `indoor` or `outdoor`.
    pub range: String,
    /// Where the frames came from (a path or a description).
    pub source: String,
    /// Event window, µs.
    pub window_us: i64,
    /// STC / Trail threshold, µs.
    pub filter_us: i64,
    /// Whether event frames are at half resolution.
    pub half_resolution: bool,
    /// Number of GT poses of the sequence (the N of the margin rule, lear-reference.md §7.2).
    pub pose_count: usize,
}

/// The dataset holding the frames of `camera`'s images: `/event_frames` or `/rgb_frames`.
fn frames_dataset(camera: Camera) -> &'static str {
    match camera.image_kind() {
        ImageKind::Events => "/event_frames",
        ImageKind::Rgb => "/rgb_frames",
    }
}

/// The file name of a prepared sequence: `<seq>_<camera>.h5`.
pub fn file_name(sequence: &str, camera: Camera) -> String {
    format!("{sequence}_{}.h5", camera.name())
}

fn row_major(pose: &Isometry3<f64>) -> Vec<f64> {
    let m = pose.to_homogeneous();
    (0..4).flat_map(|r| (0..4).map(move |c| m[(r, c)])).collect()
}

/// The name a file is written under until it is complete (lear-io's part name).
fn temp_name(path: &Path) -> PathBuf {
    lear_io::part_path(path)
}

/// Writes `frame` as one part file (atomically: temporary name, then rename).
pub fn write_part(path: &Path, frame: &Frame, window_events: usize, filtered_events: usize) -> Result<()> {
    let tmp = temp_name(path);
    {
        let f = H5File::create(&tmp)?;
        let none = DatasetOptions::default();
        let xyz: Vec<f32> = frame.points.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
        f.write_1d("/points", &xyz, &none)?;
        f.write_1d("/event_frame", &frame.event_frame.data, &none)?;
        f.write_1d("/t_us", &[frame.t_us], &none)?;
        f.write_1d("/events", &[window_events as u64, filtered_events as u64], &none)?;
        f.write_1d("/cam_from_cam0", &row_major(&frame.cam_from_cam0), &none)?;
        let c = frame.camera;
        f.write_1d("/camera", &[c.fx, c.fy, c.cx, c.cy, c.width as f64, c.height as f64], &none)?;
        f.close()?;
    }
    std::fs::rename(&tmp, path).map_err(io_err("rename into place", path))
}

/// A frame part as read back.
struct Part {
    points: Vec<f32>,
    event_frame: Vec<f32>,
    t_us: i64,
    events: [u64; 2],
    cam_from_cam0: Vec<f64>,
    camera: [f64; 6],
}

fn read_part(path: &Path) -> Result<Part> {
    let f = H5File::open(path)?;
    let bad = |what: &str| DataError::Invalid { path: path.to_path_buf(), what: what.into() };
    let points: Vec<f32> = f.read_1d("/points")?;
    let t: Vec<i64> = f.read_1d("/t_us")?;
    let events: Vec<u64> = f.read_1d("/events")?;
    let camera: Vec<f64> = f.read_1d("/camera")?;
    Ok(Part {
        event_frame: f.read_1d("/event_frame")?,
        t_us: *t.first().ok_or_else(|| bad("`/t_us` is empty"))?,
        events: events.as_slice().try_into().map_err(|_| bad("`/events` needs 2 values"))?,
        cam_from_cam0: f.read_1d("/cam_from_cam0")?,
        camera: camera.as_slice().try_into().map_err(|_| bad("`/camera` needs 6 values"))?,
        points,
    })
}

/// Packs the parts `(n, path)` (ascending n) and the skipped frames into the sequence file
/// `out`, atomically.
pub fn pack(out: &Path, meta: &PreparedMeta, parts: &[(usize, PathBuf)], skipped: &[(usize, String)]) -> Result<()> {
    let tmp = temp_name(out);
    let result = (|| -> Result<()> {
        let f = H5File::create(&tmp)?;
        let none = DatasetOptions::default();
        f.set_attr_str("/", "format", FORMAT)?;
        f.set_attr_str("/", "sequence", &meta.sequence)?;
        f.set_attr_str("/", "camera", meta.camera.name())?;
        f.set_attr_str("/", "range", &meta.range)?;
        f.set_attr_str("/", "source", &meta.source)?;
        f.set_attr_i64("/", "window_us", meta.window_us)?;
        f.set_attr_i64("/", "filter_us", meta.filter_us)?;
        f.set_attr_i64("/", "half_resolution", meta.half_resolution as i64)?;
        f.set_attr_i64("/", "pose_count", meta.pose_count as i64)?;
        let mut camera: Option<[f64; 6]> = None;
        let (mut index, mut t_us, mut poses, mut offsets, mut win, mut filt) = (vec![], vec![], vec![], vec![0u64], vec![], vec![]);
        let mut points = f.create_appendable::<f32>("/points", &[], &DatasetOptions::chunked(3 * 65_536, Compression::Lzf))?;
        let mut frames: Option<lear_h5::Appender<f32>> = None;
        let (frames_name, channels) = (frames_dataset(meta.camera), meta.camera.image_kind().channels());
        for (n, path) in parts {
            let part = read_part(path)?;
            let frame_len = part.event_frame.len();
            let cam = *camera.get_or_insert(part.camera);
            if cam != part.camera || frame_len != channels * cam[4] as usize * cam[5] as usize || part.points.len() % 3 != 0 {
                return Err(DataError::Invalid { path: path.clone(), what: "frame part disagrees with the others in camera or sizes".into() });
            }
            let appender = match frames.as_mut() {
                Some(a) => a,
                None => frames.insert(f.create_appendable::<f32>(frames_name, &[], &DatasetOptions::chunked(frame_len, Compression::Lzf))?),
            };
            appender.append(&part.event_frame)?;
            points.append(&part.points)?;
            index.push(*n as u64);
            t_us.push(part.t_us);
            poses.extend_from_slice(&part.cam_from_cam0);
            offsets.push(offsets.last().copied().unwrap_or(0) + part.points.len() as u64 / 3);
            win.push(part.events[0]);
            filt.push(part.events[1]);
        }
        if frames.is_none() {
            f.write_1d::<f32>(frames_name, &[], &none)?;
        }
        drop((points, frames));
        f.write_1d("/calib/camera", &camera.unwrap_or([0.0; 6]), &none)?;
        f.write_1d("/frames/index", &index, &none)?;
        f.write_1d("/frames/t_us", &t_us, &none)?;
        f.write_nd("/frames/cam_from_cam0", &[index.len(), 4, 4], &poses, &none)
            .or_else(|e| if index.is_empty() { f.write_1d::<f64>("/frames/cam_from_cam0", &[], &none) } else { Err(e) })?;
        f.write_1d("/frames/point_offsets", &offsets, &none)?;
        f.write_1d("/frames/window_events", &win, &none)?;
        f.write_1d("/frames/filtered_events", &filt, &none)?;
        let lines: String = skipped.iter().map(|(n, why)| format!("{n}: {why}\n")).collect();
        f.write_string("/skipped", &lines)?;
        f.close()?;
        Ok(())
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, out).map_err(io_err("rename into place", out))
}

/// A prepared sequence file, opened: its metadata and frame table; frames are read on demand.
pub struct PreparedSequence {
    /// The file.
    pub path: PathBuf,
    /// How it was made.
    pub meta: PreparedMeta,
    /// The frames' camera.
    pub camera: PinholeCamera,
    /// GT pose index of each frame, ascending.
    pub index: Vec<usize>,
    /// Frame times, µs.
    pub t_us: Vec<i64>,
    /// GT poses.
    pub cam_from_cam0: Vec<Isometry3<f64>>,
    /// Point offsets (K + 1).
    pub point_offsets: Vec<u64>,
    /// Events per window, and after the filters.
    pub events: Vec<(u64, u64)>,
    /// `n: reason` of the frames `lear prepare` skipped.
    pub skipped: Vec<String>,
    file: H5File,
}

impl PreparedSequence {
    /// Opens and checks a prepared sequence file.
    pub fn open(path: &Path) -> Result<Self> {
        let file = H5File::open(path)?;
        let bad = |what: String| DataError::Invalid { path: path.to_path_buf(), what };
        let format = file.attr_str("/", "format").map_err(|_| bad("no `format` attribute: not a prepared sequence".into()))?;
        if format != FORMAT {
            return Err(bad(format!("format `{format}`, this build reads `{FORMAT}`")));
        }
        let camera_name = file.attr_str("/", "camera")?;
        let meta = PreparedMeta {
            sequence: file.attr_str("/", "sequence")?,
            camera: camera_name.parse().map_err(bad)?,
            range: file.attr_str("/", "range")?,
            source: file.attr_str("/", "source")?,
            window_us: file.attr_i64("/", "window_us")?,
            filter_us: file.attr_i64("/", "filter_us")?,
            half_resolution: file.attr_i64("/", "half_resolution")? != 0,
            pose_count: file.attr_i64("/", "pose_count")?.max(0) as usize,
        };
        let c: Vec<f64> = file.read_1d("/calib/camera")?;
        let [fx, fy, cx, cy, w, h]: [f64; 6] = c.as_slice().try_into().map_err(|_| bad("`/calib/camera` needs 6 values".into()))?;
        let camera = PinholeCamera::new(fx, fy, cx, cy, w as usize, h as usize);
        let index: Vec<usize> = file.read_1d::<u64>("/frames/index")?.into_iter().map(|v| v as usize).collect();
        let k = index.len();
        let t_us: Vec<i64> = file.read_1d("/frames/t_us")?;
        let poses: Vec<f64> = if k == 0 { Vec::new() } else { file.read_nd_shape("/frames/cam_from_cam0", &[k, 4, 4])? };
        let cam_from_cam0 = poses
            .chunks_exact(16)
            .map(|m| pose_from_row_major(m).ok_or_else(|| bad("`/frames/cam_from_cam0` holds a non-rigid pose".into())))
            .collect::<Result<Vec<_>>>()?;
        let point_offsets: Vec<u64> = file.read_1d("/frames/point_offsets")?;
        let win: Vec<u64> = file.read_1d("/frames/window_events")?;
        let filt: Vec<u64> = file.read_1d("/frames/filtered_events")?;
        let n_points = file.len_1d("/points")? as u64;
        let (frames_name, channels) = (frames_dataset(meta.camera), meta.camera.image_kind().channels());
        let n_frames = file.len_1d(frames_name)?;
        if t_us.len() != k || point_offsets.len() != k + 1 || win.len() != k || filt.len() != k {
            return Err(bad(format!("the `/frames` tables disagree in length ({k} frames)")));
        }
        if point_offsets.windows(2).any(|w| w[1] < w[0]) || point_offsets[k].checked_mul(3) != Some(n_points) {
            return Err(bad("`/frames/point_offsets` does not match `/points`".into()));
        }
        let frame_values = [channels, camera.width, camera.height].iter().try_fold(k, |a, &b| a.checked_mul(b));
        if frame_values != Some(n_frames) || index.windows(2).any(|w| w[1] <= w[0]) {
            return Err(bad(format!("`{frames_name}` or `/frames/index` does not match the frame table")));
        }
        let skipped = file.read_string("/skipped")?.lines().map(str::to_owned).collect();
        let events = win.into_iter().zip(filt).collect();
        Ok(PreparedSequence { path: path.to_path_buf(), meta, camera, index, t_us, cam_from_cam0, point_offsets, events, skipped, file })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Whether no frame was prepared.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// Points of frame `k` (position in the table, not the GT index).
    pub fn point_count(&self, k: usize) -> usize {
        (self.point_offsets[k + 1] - self.point_offsets[k]) as usize
    }

    /// Frame `k` (position in the table), read from the file.
    pub fn frame(&self, k: usize) -> Result<Frame> {
        let (a, b) = (self.point_offsets[k] as usize * 3, self.point_offsets[k + 1] as usize * 3);
        let xyz: Vec<f32> = self.file.read_slice_1d("/points", a, b)?;
        let points = xyz.chunks_exact(3).map(|p| Point3::new(p[0], p[1], p[2])).collect();
        let channels = self.meta.camera.image_kind().channels();
        let size = channels * self.camera.width * self.camera.height;
        let data: Vec<f32> = self.file.read_slice_1d(frames_dataset(self.meta.camera), k * size, (k + 1) * size)?;
        Ok(Frame {
            sequence: self.meta.sequence.clone(),
            camera_side: self.meta.camera,
            index: self.index[k],
            t_us: self.t_us[k],
            camera: self.camera,
            points,
            event_frame: lear_events::Frame { channels, height: self.camera.height, width: self.camera.width, data },
            cam_from_cam0: self.cam_from_cam0[k],
        })
    }
}
