//! A *frame*: one GT pose of a sequence with everything the networks' inputs are made from
//! (lear-reference.md §4, §6, §7): the time, the local map in the camera frame at the GT pose,
//! the raw event frame, the GT pose and the intrinsics at the event frame's resolution.
//!
//! [`M3edFrames`] builds frames from a raw M3ED-layout sequence (what `lear localize` and
//! `lear prepare` read); [`crate::prepared::PreparedSequence`] reads them back from a prepared
//! dataset. Frames are numbered by their GT pose n in `<seq>_pose_gt.h5`: the official tools'
//! `event_frame_{n−1}` / `point_cloud_{n}` pair is frame n here (§6.2, §7.2).

use lear_geom::PinholeCamera;
use nalgebra::{Isometry3, Point3};

use crate::error::{DataError, Result};
use crate::event_frame::{EventFrameOptions, EventFrameStats, event_frame};
use crate::local_map::{BucketedMap, MapRange};
use crate::m3ed::{Camera, M3edSequence};

/// How far from a GT pose's time (µs) the RGB frame paired with it may be: half the frame
/// period of M3ED's 25 Hz OVC camera, so that every pose gets its nearest frame. At a speed
/// v the pose of a frame Δt away is off by v·Δt (2 cm at 1 m/s and 20 ms); `lear simulate`'s
/// standard camera at 10 or 20 Hz puts a frame exactly on every pose.
pub const RGB_PAIRING_TOLERANCE_US: i64 = 20_000;

/// The index of the item of `items` (ascending in `time`, µs) nearest to `t_us`; the earlier one
/// on a tie; `None` when there is none. How an RGB frame is paired with a pose's time.
pub(crate) fn nearest_in_time<T>(items: &[T], time: impl Fn(&T) -> i64, t_us: i64) -> Option<usize> {
    let after = items.partition_point(|item| time(item) < t_us);
    [after.checked_sub(1), Some(after).filter(|&k| k < items.len())].into_iter().flatten().min_by_key(|&k| time(&items[k]).abs_diff(t_us))
}

/// One GT pose of a sequence, ready to be turned into samples.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// The sequence name.
    pub sequence: String,
    /// The camera the frame was built for.
    pub camera_side: Camera,
    /// The GT pose index n.
    pub index: usize,
    /// The frame time (the window's end), µs.
    pub t_us: i64,
    /// Pinhole intrinsics and size of the frame's image (half resolution for M3ED: the file's
    /// intrinsics / 2, 640×360).
    pub camera: PinholeCamera,
    /// The local map in the camera frame at the GT pose, metres (§7.1).
    pub points: Vec<Point3<f32>>,
    /// The camera's frame before the loader's normalisation: the raw 2×H×W event frame
    /// (channel 0 ON, 1 OFF), or for [`Camera::Rgb`] the 3×H×W RGB frame in [0, 1]
    /// ([`crate::sample::ImageKind`]).
    pub event_frame: lear_events::Frame,
    /// `Cn_T_C0`: the first left camera into this frame's camera.
    pub cam_from_cam0: Isometry3<f64>,
}

/// A sequence that frames can be built from: what `lear prepare` needs of a reader. M3ED
/// ([`M3edFrames`]) implements it; every other dataset reader does the same, so preparation,
/// resumption and the prepared format are shared.
pub trait FrameSource: Sync {
    /// The sequence name.
    fn sequence_name(&self) -> &str;
    /// The camera the frames are built for.
    fn camera_side(&self) -> Camera;
    /// Number of GT poses (the N of the margin rule, lear-reference.md §7.2).
    fn pose_count(&self) -> usize;
    /// The GT indices whose frames the official tools build, ascending.
    fn frame_indices(&self) -> Vec<usize>;
    /// Frame `n`, or an error naming the file and the frame.
    fn frame(&self, n: usize) -> Result<(Frame, EventFrameStats)>;
    /// Where the frames come from, for the prepared file's `source` attribute.
    fn source(&self) -> String;
    /// The local-map crop, as a word (`indoor`, `outdoor`, or how the reader makes its maps).
    fn range_name(&self) -> String;
    /// How event frames are made.
    fn event_options(&self) -> EventFrameOptions;
}

/// Builds [`Frame`]s from an opened M3ED sequence.
pub struct M3edFrames {
    /// The sequence (its `map` moved into the buckets: see [`M3edFrames::map`]).
    pub sequence: M3edSequence,
    map: BucketedMap,
    /// The local-map crop.
    pub range: MapRange,
    /// How event frames are made.
    pub events: EventFrameOptions,
}

impl M3edFrames {
    /// Prepares `sequence` for frame building: its map moves into buckets once (so
    /// `sequence.map` is empty afterwards; the points are [`M3edFrames::map`]), not copied.
    pub fn new(mut sequence: M3edSequence, range: MapRange, events: EventFrameOptions) -> Self {
        let map = BucketedMap::new(std::mem::take(&mut sequence.map));
        M3edFrames { sequence, map, range, events }
    }

    /// The global map in L0, in file order.
    pub fn map(&self) -> &[Point3<f32>] {
        self.map.points()
    }

    /// Number of GT poses (frame indices are `0..len()`; frame 0 has no events before it).
    pub fn len(&self) -> usize {
        self.sequence.poses.len()
    }

    /// Whether the sequence has no GT pose.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The camera of the frames (the event frames', or the RGB frames' for [`Camera::Rgb`]:
    /// halved at half resolution like the event frames, §7.3).
    pub fn camera(&self) -> PinholeCamera {
        let [fx, fy, cx, cy] = self.sequence.calib.intrinsics;
        let (w, h) = self.sequence.calib.resolution;
        let sensor = PinholeCamera::new(fx, fy, cx, cy, w, h);
        match self.sequence.camera {
            Camera::Rgb if self.events.half_resolution => crate::rgb::half_size_camera(&sensor),
            Camera::Rgb => sensor,
            _ => self.events.frame_camera(&sensor),
        }
    }

    /// The local map of GT pose `n` in the camera frame (§7.1).
    pub fn local_map(&self, n: usize) -> Vec<Point3<f32>> {
        self.map.local_map(&self.sequence.poses.lidar_from_map[n], &self.sequence.cam_from_lidar(), self.range)
    }

    /// The local map of GT pose `n` cropped around an *initial* pose instead of the GT one:
    /// the crop box of §7.1 placed in the LiDAR frame of the camera `init_from_gt` (so the
    /// points kept do not depend on the ground truth, as a localiser without it would crop),
    /// the points returned in the camera frame at the GT pose like [`M3edFrames::local_map`]'s.
    pub fn local_map_around(&self, n: usize, init_from_gt: &Isometry3<f64>) -> Vec<Point3<f32>> {
        let cam_from_lidar = self.sequence.cam_from_lidar();
        let lidar_init_from_map = cam_from_lidar.inverse() * init_from_gt * cam_from_lidar * self.sequence.poses.lidar_from_map[n];
        // The points come out in the initial camera; the frame's contract is the GT camera.
        let gt_from_init = init_from_gt.inverse();
        self.map
            .local_map(&lidar_init_from_map, &cam_from_lidar, self.range)
            .into_iter()
            .map(|p| (gt_from_init * p.cast::<f64>()).cast::<f32>())
            .collect()
    }

    /// The time (µs) and image of GT pose `n`: the raw event frame (time: the left event at
    /// the pose, §6.2), or for [`Camera::Rgb`] the RGB frame nearest to the pose's `/ts` (within
    /// [`RGB_PAIRING_TOLERANCE_US`], else an error naming the frame; its statistics are zero).
    /// The part of a frame that depends only on the time, so a localiser can build it ahead of
    /// the pose it is seen from.
    pub fn event_frame(&self, n: usize) -> Result<(i64, lear_events::Frame, EventFrameStats)> {
        let Some(rgb) = &self.sequence.rgb else {
            let t_us = self.sequence.frame_time_us(n)?;
            let (frame, stats) = event_frame(&self.sequence.events, t_us, n, &self.events)?;
            return Ok((t_us, frame, stats));
        };
        // The RGB frame is paired with the pose's own time (`/ts`), not with the first event
        // after it, which trails it where events are sparse (low light, a still scene).
        let t_us = *self.sequence.poses.ts_us.get(n).ok_or_else(|| DataError::Frame {
            path: self.sequence.files.pose_gt.clone(),
            frame: n,
            what: format!("only {} GT poses", self.sequence.poses.len()),
        })?;
        let k = rgb.frame_at(t_us, RGB_PAIRING_TOLERANCE_US).ok_or_else(|| DataError::Frame {
            path: rgb.path.clone(),
            frame: n,
            what: format!("no `/ovc/rgb` frame within {} ms of the pose's time {t_us} µs", RGB_PAIRING_TOLERANCE_US / 1000),
        })?;
        let image = rgb.frame(k)?;
        let image = if self.events.half_resolution { image.half_size() } else { image };
        Ok((t_us, image.into_frame(), EventFrameStats { window_events: 0, filtered_events: 0 }))
    }

    /// The GT pose of frame `n`'s camera, `Cn_T_C0` (for the right camera, its pose from the
    /// first left camera).
    pub fn cam_from_cam0(&self, n: usize) -> Isometry3<f64> {
        self.sequence.calib.left_from_cam.inverse() * self.sequence.poses.cam_from_cam0[n]
    }

    /// Frame `n` from its parts: `points` in the camera frame at the GT pose (from
    /// [`M3edFrames::local_map`] or [`M3edFrames::local_map_around`]), the time and event
    /// frame of [`M3edFrames::event_frame`].
    pub fn assemble(&self, n: usize, t_us: i64, event_frame: lear_events::Frame, points: Vec<Point3<f32>>) -> Frame {
        Frame {
            sequence: self.sequence.files.sequence.clone(),
            camera_side: self.sequence.camera,
            index: n,
            t_us,
            camera: self.camera(),
            points,
            event_frame,
            cam_from_cam0: self.cam_from_cam0(n),
        }
    }

    /// Frame `n`. Errors name the file and the frame (no events in the window, a pose past the
    /// event stream).
    pub fn frame(&self, n: usize) -> Result<(Frame, EventFrameStats)> {
        FrameSource::frame(self, n)
    }
}

impl FrameSource for M3edFrames {
    fn sequence_name(&self) -> &str {
        &self.sequence.files.sequence
    }

    fn camera_side(&self) -> Camera {
        self.sequence.camera
    }

    fn pose_count(&self) -> usize {
        self.len()
    }

    /// GT poses 1..=N−2: the official `event2frame.py` builds frames i = 0..N−3 at poses i + 1.
    fn frame_indices(&self) -> Vec<usize> {
        (1..self.len().saturating_sub(1)).collect()
    }

    fn source(&self) -> String {
        self.sequence.files.data.parent().map(|p| p.display().to_string()).unwrap_or_default()
    }

    fn range_name(&self) -> String {
        format!("{:?}", self.range).to_lowercase()
    }

    fn event_options(&self) -> EventFrameOptions {
        self.events
    }

    fn frame(&self, n: usize) -> Result<(Frame, EventFrameStats)> {
        let (t_us, event_frame, stats) = self.event_frame(n)?;
        Ok((self.assemble(n, t_us, event_frame, self.local_map(n)), stats))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_in_time_matches_a_linear_scan() {
        let by_time: Vec<(i64, usize)> = [10, 20, 35, 50, 51, 90].iter().enumerate().map(|(k, &t)| (t, k)).collect();
        for t in -5..100 {
            let linear = (0..by_time.len()).min_by_key(|&k| by_time[k].0.abs_diff(t));
            assert_eq!(nearest_in_time(&by_time, |(s, _)| *s, t), linear, "t = {t}");
        }
        assert_eq!(nearest_in_time(&[] as &[i64], |&s| s, 3), None);
    }
}
