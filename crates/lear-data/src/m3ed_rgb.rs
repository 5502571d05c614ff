//! M3ED's OVC RGB camera in `<seq>_data.h5` (data-formats.md §1.2): `/ovc/rgb/data` (M × H ×
//! W × 3 bytes), `/ovc/ts` (µs) and `/ovc/rgb/calib/*`, the standard camera of the RGB peer.
//! `lear simulate --standard-camera-hz` writes the same layout, so simulated and recorded
//! frames come through this one reader.

use std::path::{Path, PathBuf};

use lear_h5::H5File;

use crate::error::{DataError, Result};
use crate::m3ed::{CameraCalib, read_calib_group};
use crate::rgb::RgbImage;

/// The OVC RGB camera of one sequence: its calibration and frame times; frames are read on
/// demand.
pub struct OvcRgb {
    /// `<seq>_data.h5`.
    pub path: PathBuf,
    /// `/ovc/rgb/calib/*`: intrinsics and resolution of the frames, and `T_to_prophesee_left`
    /// (the RGB camera into the left event camera).
    pub calib: CameraCalib,
    /// `/ovc/ts`: each frame's time, µs, ascending.
    pub ts_us: Vec<i64>,
    file: H5File,
}

const DATA: &str = "/ovc/rgb/data";

impl OvcRgb {
    /// Opens the camera of `data` (a `<seq>_data.h5`); `None` when the file has no
    /// `/ovc/rgb/data` (M3ED's test sequences drop it). Errors name the file and the dataset: a
    /// shape that is not M × H × W × 3 at the calibrated resolution, timestamps that are not one
    /// per frame or not ascending.
    pub fn open(data: &Path) -> Result<Option<Self>> {
        let file = H5File::open(data)?;
        if !file.exists(DATA) {
            return Ok(None);
        }
        let bad = |what: String| DataError::Invalid { path: data.to_path_buf(), what };
        let calib = read_calib_group(&file, "/ovc/rgb/calib")?;
        let shape = file.shape(DATA)?;
        let (w, h) = calib.resolution;
        if shape.len() != 4 || shape[1..] != [h, w, 3] {
            return Err(bad(format!("`{DATA}` has shape {shape:?}, expected (M, {h}, {w}, 3) for the calibrated {w}×{h}")));
        }
        let ts_us: Vec<i64> = file.read_1d("/ovc/ts")?;
        if ts_us.len() != shape[0] {
            return Err(bad(format!("`/ovc/ts` has {} times for {} frames", ts_us.len(), shape[0])));
        }
        if let Some(k) = ts_us.windows(2).position(|p| p[1] <= p[0]) {
            return Err(bad(format!("`/ovc/ts` is not ascending at frame {}: {} µs then {} µs", k + 1, ts_us[k], ts_us[k + 1])));
        }
        Ok(Some(OvcRgb { path: data.to_path_buf(), calib, ts_us, file }))
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.ts_us.len()
    }

    /// Whether the camera has no frame.
    pub fn is_empty(&self) -> bool {
        self.ts_us.is_empty()
    }

    /// The frame nearest to `t_us` if it is within `tolerance_us` of it.
    pub fn frame_at(&self, t_us: i64, tolerance_us: i64) -> Option<usize> {
        crate::frame::nearest_in_time(&self.ts_us, |&t| t, t_us).filter(|&k| self.ts_us[k].abs_diff(t_us) <= tolerance_us.unsigned_abs())
    }

    /// Frame `k` as RGB in [0, 1] (v / 255, as torchvision's `ToTensor`). Errors name the file
    /// and the frame.
    pub fn frame(&self, k: usize) -> Result<RgbImage> {
        if k >= self.len() {
            return Err(DataError::Frame { path: self.path.clone(), frame: k, what: format!("the OVC RGB camera has {} frames", self.len()) });
        }
        let (width, height) = self.calib.resolution;
        let bytes: Vec<u8> = self.file.read_rows(DATA, k, k + 1)?;
        Ok(RgbImage::from_interleaved(width, height, &bytes, 255.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lear_h5::DatasetOptions;

    fn write(path: &Path, shape: &[usize], ts: &[i64]) {
        let f = H5File::create(path).unwrap();
        let n: usize = shape.iter().product();
        let bytes: Vec<u8> = (0..n).map(|i| (i % 251) as u8).collect();
        f.write_nd("/ovc/rgb/data", shape, &bytes, &DatasetOptions::default()).unwrap();
        f.write_1d("/ovc/ts", ts, &DatasetOptions::default()).unwrap();
        let none = DatasetOptions::default();
        f.write_1d("/ovc/rgb/calib/intrinsics", &[100.0f64, 100.0, 2.0, 1.5], &none).unwrap();
        f.write_1d("/ovc/rgb/calib/resolution", &[4i64, 3], &none).unwrap();
        let mut pose = vec![0.0f64; 16];
        [0, 5, 10, 15].iter().for_each(|&i| pose[i] = 1.0);
        pose[3] = 0.06;
        f.write_nd("/ovc/rgb/calib/T_to_prophesee_left", &[4, 4], &pose, &none).unwrap();
    }

    #[test]
    fn frames_times_and_calibration() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s_data.h5");
        write(&path, &[2, 3, 4, 3], &[0, 50_000]);
        let cam = OvcRgb::open(&path).unwrap().unwrap();
        assert_eq!((cam.len(), cam.calib.resolution, cam.calib.left_from_cam.translation.x), (2, (4, 3), 0.06));
        let f = cam.frame(1).unwrap();
        // Frame 1 starts at byte 36: pixel 0 is (36, 37, 38), pixel 1 (39, 40, 41).
        assert_eq!((f.data[0], f.data[1], f.data[12], f.data[24]), (36.0 / 255.0, 39.0 / 255.0, 37.0 / 255.0, 38.0 / 255.0));
        assert_eq!((cam.frame_at(49_000, 1_000), cam.frame_at(20_000, 1_000), cam.frame_at(24_000, 30_000)), (Some(1), None, Some(0)));
        assert_eq!(cam.frame_at(-5, 10), Some(0));
        let e = cam.frame(2).unwrap_err().to_string();
        assert!(e.contains("s_data.h5") && e.contains("2 frames"), "{e}");
    }

    #[test]
    fn bad_layouts_name_the_file_and_the_dataset() {
        let dir = tempfile::tempdir().unwrap();
        let none = dir.path().join("none.h5");
        H5File::create(&none).unwrap().write_1d("/x", &[1u8], &DatasetOptions::default()).unwrap();
        assert!(OvcRgb::open(&none).unwrap().is_none());
        for (name, shape, ts, want) in [
            ("shape.h5", vec![2, 3, 5, 3], vec![0, 1], "expected (M, 3, 4, 3)"),
            ("count.h5", vec![2, 3, 4, 3], vec![0], "1 times for 2 frames"),
            ("order.h5", vec![2, 3, 4, 3], vec![5, 5], "not ascending at frame 1"),
        ] {
            let path = dir.path().join(name);
            write(&path, &shape, &ts);
            let e = OvcRgb::open(&path).err().unwrap().to_string();
            assert!(e.contains(name) && e.contains(want), "{e}");
        }
    }
}
