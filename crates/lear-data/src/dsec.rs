//! The DSEC reader (data-formats.md §2; lear-reference.md §7.3): one sequence folder in the
//! layout DSEC ships, its frames built the way the LEAR loader expects them.
//!
//! ```text
//! <seq>/events/left/events.h5          /events/{x,y,t,p} (Blosc + zstd), /ms_to_idx, /t_offset
//!       events/left/rectify_map.h5     rectify_map (H, W, 2) f32: raw pixel → camRect0 pixel
//!       disparity/event/000000.png …   16-bit disparity ×256 in camRect0, 0 = invalid
//!       disparity/timestamps.txt       one µs timestamp per disparity map (10 Hz)
//!       calibration/cam_to_cam.yaml    intrinsics (cam0, camRect0, camRect1 …), disparity_to_depth
//!       images/left/rectified/*.png    the left RGB camera, and images/timestamps.txt
//!       disparity/image/000000.png …   16-bit disparity ×256 in camRect1 (the RGB camera)
//! ```
//!
//! DSEC has no LiDAR map or GT trajectory; LEAR's DSEC frames use the event-disparity point
//! cloud in the camera frame as the map and the identity as the GT pose (§7.3). Frame n is
//! disparity map n at timestamp n; map 0 is dropped as the official loader does (no events come
//! before it), so frames are 1..K and official frame i = n − 1, as for M3ED. The event frame
//! is the LEAR representation at full resolution (640×480): the window before the timestamp,
//! STC + Trail on the raw sensor pixels, each event then moved to its rectified pixel (nearest,
//! events mapped outside the image dropped), and the deblurred time surface. The authors'
//! DSEC preprocessing is not published; these choices are documented here instead.
//!
//! The RGB camera ([`Camera::Rgb`], the RGB peer's `DatasetDSECRGB`, §7.3): frame n is the left
//! rectified RGB image nearest to disparity timestamp n (DSEC's 20 Hz images put every second
//! one there, the official `rgb/{2·idx}`), at half size with camRect1's intrinsics halved, and
//! its map is the *image* disparity map n (`disparity/image`, camRect1) back-projected with
//! the frame pair's Q (`disparity_to_depth.cams_12`): the official `local_maps_image` are
//! made in the RGB camera too, by scripts that are not published.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use lear_events::h5_layout::H5EventReader;
use lear_geom::PinholeCamera;
use lear_h5::H5File;
use nalgebra::{Isometry3, Point3};
use serde::Deserialize;

use crate::error::{DataError, Result, io_err};
use crate::event_frame::{EventFrameOptions, EventFrameStats, event_frame_with};
use crate::frame::{Frame, FrameSource};
use crate::m3ed::Camera;

/// The files of one DSEC sequence folder.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DsecFiles {
    /// The sequence name (the folder's name).
    pub sequence: String,
    /// `events/left/events.h5`.
    pub events: PathBuf,
    /// `events/left/rectify_map.h5`.
    pub rectify_map: PathBuf,
    /// The disparity maps, `disparity/event/*.png`, sorted.
    pub disparity: Vec<PathBuf>,
    /// `disparity/timestamps.txt` (or `<seq>_disparity_timestamps.txt` beside the folder).
    pub disparity_timestamps: PathBuf,
    /// `calibration/cam_to_cam.yaml`.
    pub cam_to_cam: PathBuf,
    /// The left RGB frames `images/left/rectified/*.png`, sorted (empty if absent).
    pub images: Vec<PathBuf>,
    /// `images/timestamps.txt`, if present.
    pub image_timestamps: Option<PathBuf>,
    /// The image-disparity maps in camRect1, `disparity/image/*.png`, sorted (empty if absent).
    pub image_disparity: Vec<PathBuf>,
}

fn sorted_pngs(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    v.sort();
    v
}

impl DsecFiles {
    /// The files of the sequence folder `dir`; errors name the missing file.
    pub fn in_dir(dir: &Path) -> Result<Self> {
        let sequence = dir.file_name().and_then(|n| n.to_str()).unwrap_or("dsec").to_owned();
        let need = |rel: &str, what: &str| -> Result<PathBuf> {
            let p = dir.join(rel);
            if p.is_file() { Ok(p) } else { Err(DataError::Missing { path: p, what: what.into() }) }
        };
        let events = need("events/left/events.h5", "the left event camera's `events.h5` (DSEC layout)")?;
        let rectify_map = need("events/left/rectify_map.h5", "the left event camera's `rectify_map.h5`")?;
        let cam_to_cam = need("calibration/cam_to_cam.yaml", "the calibration `cam_to_cam.yaml`")?;
        let beside = dir.with_file_name(format!("{sequence}_disparity_timestamps.txt"));
        let disparity_timestamps = match need("disparity/timestamps.txt", "") {
            Ok(p) => p,
            Err(_) if beside.is_file() => beside,
            Err(_) => return Err(DataError::Missing { path: dir.join("disparity/timestamps.txt"), what: "the disparity timestamps".into() }),
        };
        let disparity = sorted_pngs(&dir.join("disparity/event"));
        if disparity.is_empty() {
            return Err(DataError::Missing { path: dir.join("disparity/event"), what: "event-disparity PNGs".into() });
        }
        let image_timestamps = Some(dir.join("images/timestamps.txt")).filter(|p| p.is_file());
        Ok(DsecFiles {
            sequence,
            events,
            rectify_map,
            disparity,
            disparity_timestamps,
            cam_to_cam,
            images: sorted_pngs(&dir.join("images/left/rectified")),
            image_timestamps,
            image_disparity: sorted_pngs(&dir.join("disparity/image")),
        })
    }
}

#[derive(Deserialize)]
struct CamIntrinsics {
    camera_matrix: Vec<f64>,
    resolution: Vec<usize>,
}

#[derive(Deserialize)]
struct CamToCam {
    intrinsics: HashMap<String, CamIntrinsics>,
    disparity_to_depth: HashMap<String, Vec<Vec<f64>>>,
}

/// What the DSEC frames need of `cam_to_cam.yaml`.
#[derive(Clone, Debug, PartialEq)]
pub struct DsecCalib {
    /// The raw left event camera's size (`cam0` resolution), for the filters.
    pub sensor_size: (usize, usize),
    /// The rectified left event camera `camRect0` (the frames' camera).
    pub event_camera: PinholeCamera,
    /// The rectified left RGB camera `camRect1`, if listed.
    pub rgb_camera: Option<PinholeCamera>,
    /// Q of the event stereo pair (`disparity_to_depth.cams_03`), row-major 4×4.
    pub q: [[f64; 4]; 4],
    /// Q of the frame stereo pair (`disparity_to_depth.cams_12`), if listed.
    pub rgb_q: Option<[[f64; 4]; 4]>,
}

/// Reads `cam_to_cam.yaml`; errors name the file and the key.
pub fn read_cam_to_cam(path: &Path) -> Result<DsecCalib> {
    let text = std::fs::read_to_string(path).map_err(io_err("read", path))?;
    let bad = |what: String| DataError::Invalid { path: path.to_path_buf(), what };
    let c: CamToCam = serde_saphyr::from_str(&text).map_err(|e| bad(format!("not DSEC's cam_to_cam layout: {e}")))?;
    let camera = |name: &str| -> Result<PinholeCamera> {
        let i = c.intrinsics.get(name).ok_or_else(|| bad(format!("no `intrinsics.{name}`")))?;
        match (i.camera_matrix.as_slice(), i.resolution.as_slice()) {
            (&[fx, fy, cx, cy], &[w, h]) if fx > 0.0 && fy > 0.0 && [cx, cy].iter().all(|v| v.is_finite()) && w > 0 && h > 0 => {
                Ok(PinholeCamera::new(fx, fy, cx, cy, w, h))
            }
            _ => Err(bad(format!("`intrinsics.{name}` needs camera_matrix [fx, fy, cx, cy] and resolution [w, h]"))),
        }
    };
    let event_camera = camera("camRect0")?;
    let raw = camera("cam0")?;
    let q_of = |pair: &str| -> Result<[[f64; 4]; 4]> {
        let rows = c.disparity_to_depth.get(pair).ok_or_else(|| bad(format!("no `disparity_to_depth.{pair}`")))?;
        if rows.len() != 4 || rows.iter().any(|r| r.len() != 4 || r.iter().any(|v| !v.is_finite())) {
            return Err(bad(format!("`disparity_to_depth.{pair}` is not a finite 4×4 matrix")));
        }
        let mut q = [[0.0; 4]; 4];
        for (r, row) in rows.iter().enumerate() {
            q[r].copy_from_slice(row);
        }
        Ok(q)
    };
    // Only the RGB camera needs the frame pair's Q: a malformed one leaves it out (and
    // `DsecFrames::open_camera(.., Camera::Rgb)` says so), as camRect1 is.
    let rgb_q = q_of("cams_12").ok();
    Ok(DsecCalib { sensor_size: (raw.width, raw.height), event_camera, rgb_camera: camera("camRect1").ok(), q: q_of("cams_03")?, rgb_q })
}

/// Reads a timestamp file: one integer (µs) per line, strictly ascending (an error names the
/// line that is not); a first line starting with `#` is a header.
pub fn read_timestamps(path: &Path) -> Result<Vec<i64>> {
    let text = std::fs::read_to_string(path).map_err(io_err("read", path))?;
    let mut out: Vec<i64> = Vec::new();
    for (k, l) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#')) {
        let first = l.split(',').next().unwrap_or("").trim();
        let t: i64 = first.parse().map_err(|_| DataError::Invalid { path: path.to_path_buf(), what: format!("line {}: {first:?} is not a µs timestamp", k + 1) })?;
        // Frames are paired by time (a binary search), which needs the order DSEC writes.
        if let Some(&prev) = out.last().filter(|&&prev| t <= prev) {
            return Err(DataError::Invalid { path: path.to_path_buf(), what: format!("line {}: {t} µs does not follow {prev} µs (timestamps must ascend)", k + 1) });
        }
        out.push(t);
    }
    Ok(out)
}

/// The raw-to-rectified pixel map of `rectify_map.h5`.
#[derive(Clone, Debug, PartialEq)]
pub struct RectifyMap {
    /// Width of the raw sensor, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// (x_rect, y_rect) per raw pixel, row-major.
    pub map: Vec<[f32; 2]>,
}

impl RectifyMap {
    /// Reads `rectify_map` (H, W, 2) float32.
    pub fn read(path: &Path) -> Result<Self> {
        let f = H5File::open(path)?;
        let a = f.read_nd::<f32>("/rectify_map")?;
        match a.shape.as_slice() {
            &[h, w, 2] => Ok(RectifyMap { width: w, height: h, map: a.data.chunks_exact(2).map(|c| [c[0], c[1]]).collect() }),
            other => Err(DataError::Invalid { path: path.to_path_buf(), what: format!("`rectify_map` has shape {other:?}, expected (H, W, 2)") }),
        }
    }

    /// The rectified integer pixel (col, row) of raw pixel (x, y), nearest, if inside `w × h`.
    pub fn rectify(&self, x: u16, y: u16, w: usize, h: usize) -> Option<(u16, u16)> {
        let [xr, yr] = *self.map.get(y as usize * self.width + x as usize).filter(|_| (x as usize) < self.width)?;
        let (c, r) = (xr.round(), yr.round());
        (c >= 0.0 && r >= 0.0 && (c as usize) < w && (r as usize) < h).then_some((c as u16, r as u16))
    }
}

/// Back-projects a DSEC disparity PNG (16-bit, value / 256 = disparity px, 0 = invalid) into
/// points in the rectified camera frame: Z = Q₂₃ / (d·Q₃₂ + Q₃₃), X = (c − cx)·Z/fx,
/// Y = (r − cy)·Z/fy at the integer pixel (the official back-projection, §4.6).
pub fn disparity_points(path: &Path, camera: &PinholeCamera, q: &[[f64; 4]; 4]) -> Result<Vec<Point3<f32>>> {
    let bad = |what: String| DataError::Invalid { path: path.to_path_buf(), what };
    let img = image::open(path).map_err(|e| bad(format!("cannot decode the disparity PNG: {e}")))?;
    let image::DynamicImage::ImageLuma16(gray) = img else {
        return Err(bad(format!("disparity PNG is {:?}, expected 16-bit grayscale", img.color())));
    };
    if (gray.width() as usize, gray.height() as usize) != (camera.width, camera.height) {
        return Err(bad(format!("disparity is {}×{}, its camera is {}×{}", gray.width(), gray.height(), camera.width, camera.height)));
    }
    let mut points = Vec::new();
    for (c, r, v) in gray.enumerate_pixels() {
        if v.0[0] == 0 {
            continue;
        }
        let d = v.0[0] as f64 / 256.0;
        let z = q[2][3] / (d * q[3][2] + q[3][3]);
        if z.is_finite() && z > 0.0 {
            let x = (c as f64 - camera.cx) * z / camera.fx;
            let y = (r as f64 - camera.cy) * z / camera.fy;
            points.push(Point3::new(x as f32, y as f32, z as f32));
        }
    }
    Ok(points)
}

/// Builds [`Frame`]s of a DSEC sequence.
pub struct DsecFrames {
    /// The files.
    pub files: DsecFiles,
    /// The calibration.
    pub calib: DsecCalib,
    /// Disparity timestamps, µs (the GT clock: events are `t + t_offset`).
    pub timestamps: Vec<i64>,
    rectify: RectifyMap,
    events: H5EventReader,
    options: EventFrameOptions,
    camera: Camera,
    /// The RGB camera's images and their timestamps ([`Camera::Rgb`] only).
    rgb: Vec<(i64, PathBuf)>,
}

impl DsecFrames {
    /// Opens and checks a sequence for its left event camera; `options.half_resolution` is
    /// ignored (DSEC event frames are full size).
    pub fn open(files: DsecFiles, options: EventFrameOptions) -> Result<Self> {
        Self::open_camera(files, options, Camera::Left)
    }

    /// [`DsecFrames::open`] for `camera`: [`Camera::Left`], or [`Camera::Rgb`] (the left RGB
    /// camera, module docs), which needs camRect1, `cams_12`, the images with their timestamps
    /// and one image-disparity map per disparity timestamp (errors name what is missing).
    /// `options.half_resolution` applies to the RGB frames (§7.3: half size).
    pub fn open_camera(files: DsecFiles, options: EventFrameOptions, camera: Camera) -> Result<Self> {
        let calib = read_cam_to_cam(&files.cam_to_cam)?;
        let timestamps = read_timestamps(&files.disparity_timestamps)?;
        if timestamps.len() != files.disparity.len() {
            return Err(DataError::Invalid {
                path: files.disparity_timestamps.clone(),
                what: format!("{} timestamps for {} disparity maps", timestamps.len(), files.disparity.len()),
            });
        }
        let rectify = RectifyMap::read(&files.rectify_map)?;
        if (rectify.width, rectify.height) != calib.sensor_size {
            return Err(DataError::Invalid { path: files.rectify_map.clone(), what: format!("map is {}×{}, cam0 is {:?}", rectify.width, rectify.height, calib.sensor_size) });
        }
        let (w, h) = calib.sensor_size;
        let events = H5EventReader::open(&files.events, None)?.with_size(w as u32, h as u32);
        let mut frames = DsecFrames { files, calib, timestamps, rectify, events, options: EventFrameOptions { half_resolution: false, ..options }, camera, rgb: Vec::new() };
        match camera {
            Camera::Left => {}
            Camera::Rgb => {
                let missing = |path: PathBuf, what: &str| DataError::Missing { path, what: what.into() };
                let root = frames.files.cam_to_cam.parent().and_then(Path::parent).unwrap_or(Path::new(".")).to_path_buf();
                if frames.calib.rgb_camera.is_none() || frames.calib.rgb_q.is_none() {
                    return Err(missing(frames.files.cam_to_cam.clone(), "`intrinsics.camRect1` and `disparity_to_depth.cams_12` (the RGB camera)"));
                }
                if frames.files.image_disparity.len() != frames.timestamps.len() {
                    return Err(DataError::Invalid {
                        path: root.join("disparity/image"),
                        what: format!("{} image-disparity maps for {} disparity timestamps", frames.files.image_disparity.len(), frames.timestamps.len()),
                    });
                }
                frames.rgb = frames.rgb_frames()?;
                if frames.rgb.is_empty() {
                    return Err(missing(root.join("images/timestamps.txt"), "the left RGB images and their timestamps (`images/left/rectified`)"));
                }
                frames.options.half_resolution = options.half_resolution;
            }
            Camera::Right => return Err(DataError::Invalid { path: frames.files.events.clone(), what: "the DSEC reader builds the left event camera's and the RGB camera's frames".into() }),
        }
        Ok(frames)
    }

    /// Frame `n` of the RGB camera (module docs).
    fn rgb_frame(&self, n: usize, t_us: i64) -> Result<Frame> {
        let (rgb_camera, q) = (self.calib.rgb_camera.expect("checked on open"), self.calib.rgb_q.expect("checked on open"));
        let nearest = &self.rgb[crate::frame::nearest_in_time(&self.rgb, |(t, _)| *t, t_us).expect("checked on open")];
        if nearest.0.abs_diff(t_us) > crate::frame::RGB_PAIRING_TOLERANCE_US.unsigned_abs() {
            return Err(DataError::Frame {
                path: nearest.1.clone(),
                frame: n,
                what: format!("the nearest RGB image is {} ms from the disparity timestamp {t_us} µs", nearest.0.abs_diff(t_us) / 1000),
            });
        }
        let image = crate::rgb::RgbImage::read_png(&nearest.1)?;
        if (image.width, image.height) != (rgb_camera.width, rgb_camera.height) {
            return Err(DataError::Invalid { path: nearest.1.clone(), what: format!("image is {}×{}, camRect1 is {}×{}", image.width, image.height, rgb_camera.width, rgb_camera.height) });
        }
        let points = disparity_points(&self.files.image_disparity[n], &rgb_camera, &q)?;
        let (image, camera) = if self.options.half_resolution { (image.half_size(), crate::rgb::half_size_camera(&rgb_camera)) } else { (image, rgb_camera) };
        Ok(Frame {
            sequence: self.files.sequence.clone(),
            camera_side: Camera::Rgb,
            index: n,
            t_us,
            camera,
            points,
            event_frame: image.into_frame(),
            cam_from_cam0: Isometry3::identity(),
        })
    }

    /// The left RGB frames with their timestamps (for the RGB peer); empty without images.
    pub fn rgb_frames(&self) -> Result<Vec<(i64, PathBuf)>> {
        let Some(ts) = &self.files.image_timestamps else { return Ok(Vec::new()) };
        let t = read_timestamps(ts)?;
        if t.len() != self.files.images.len() {
            return Err(DataError::Invalid { path: ts.clone(), what: format!("{} timestamps for {} images", t.len(), self.files.images.len()) });
        }
        Ok(t.into_iter().zip(self.files.images.iter().cloned()).collect())
    }
}

impl FrameSource for DsecFrames {
    fn sequence_name(&self) -> &str {
        &self.files.sequence
    }

    fn camera_side(&self) -> Camera {
        self.camera
    }

    fn pose_count(&self) -> usize {
        self.timestamps.len()
    }

    fn frame_indices(&self) -> Vec<usize> {
        (1..self.timestamps.len()).collect()
    }

    fn source(&self) -> String {
        self.files.events.display().to_string()
    }

    fn range_name(&self) -> String {
        "disparity".into()
    }

    fn event_options(&self) -> EventFrameOptions {
        self.options
    }

    fn frame(&self, n: usize) -> Result<(Frame, EventFrameStats)> {
        let t_us = *self.timestamps.get(n).ok_or_else(|| DataError::Frame {
            path: self.files.disparity_timestamps.clone(),
            frame: n,
            what: format!("only {} disparity maps", self.timestamps.len()),
        })?;
        if self.camera == Camera::Rgb {
            return Ok((self.rgb_frame(n, t_us)?, EventFrameStats { window_events: 0, filtered_events: 0 }));
        }
        let camera = self.calib.event_camera;
        let (w, h) = (camera.width, camera.height);
        let rectify = |x: u16, y: u16| self.rectify.rectify(x, y, w, h);
        let (event_frame, stats) = event_frame_with(&self.events, t_us, n, &self.options, Some((&rectify, w, h)))?;
        let points = disparity_points(&self.files.disparity[n], &camera, &self.calib.q)?;
        let frame = Frame {
            sequence: self.files.sequence.clone(),
            camera_side: Camera::Left,
            index: n,
            t_us,
            camera,
            points,
            event_frame,
            cam_from_cam0: Isometry3::identity(),
        };
        Ok((frame, stats))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_that_do_not_ascend_are_refused_naming_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("timestamps.txt");
        std::fs::write(&path, "# t\n100\n200\n200\n").unwrap();
        let e = read_timestamps(&path).unwrap_err().to_string();
        assert!(e.contains("timestamps.txt") && e.contains("line 4") && e.contains("ascend"), "{e}");
        std::fs::write(&path, "100\n200, 1\n300\n").unwrap();
        assert_eq!(read_timestamps(&path).unwrap(), vec![100, 200, 300]);
    }
}
