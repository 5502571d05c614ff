//! LEAR's event frame of one GT pose (`tools/m3ed/event2frame.py` with
//! `ours_denoise_stc_trail_pre_100000_half`, lear-reference.md §6.1–§6.4): the events of the
//! window before the frame time, STC then Trail with fresh state at full resolution, binned to
//! half resolution, and the deblurred time surface.

use lear_events::h5_layout::H5EventReader;
use lear_events::{FilterChain, Frame, half_resolution, half_size, time_surface};
use serde::{Deserialize, Serialize};

use crate::error::{DataError, Result};

/// How an event frame is made. The defaults are the official ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EventFrameOptions {
    /// The window before the frame time, µs (`pre_100000`).
    pub window_us: i64,
    /// STC and Trail threshold, µs; 0 means the official `window // 10`.
    pub filter_us: i64,
    /// Bin coordinates to half resolution after filtering (`_half`; M3ED's 1280×720 → 640×360).
    pub half_resolution: bool,
    /// The official window's end-index quirk (§6.2 step 2: the last event before the frame
    /// time is left out); `false` takes every event of `[t − window, t)`.
    pub idx_cur_quirk: bool,
}

impl Default for EventFrameOptions {
    fn default() -> Self {
        EventFrameOptions { window_us: 100_000, filter_us: 0, half_resolution: true, idx_cur_quirk: true }
    }
}

impl EventFrameOptions {
    /// The filter threshold in force, µs.
    pub fn threshold_us(&self) -> i64 {
        if self.filter_us > 0 { self.filter_us } else { self.window_us / 10 }
    }

    /// The frame size for a sensor of `width × height`.
    pub fn frame_size(&self, width: usize, height: usize) -> (usize, usize) {
        if self.half_resolution {
            let (w, h) = half_size(width as u32, height as u32);
            (w as usize, h as usize)
        } else {
            (width, height)
        }
    }

    /// The camera of the event frames made from `sensor`'s events: its intrinsics halved at
    /// half resolution (the loaders' `calib / 2`, §7.2), at [`EventFrameOptions::frame_size`].
    pub fn frame_camera(&self, sensor: &lear_geom::PinholeCamera) -> lear_geom::PinholeCamera {
        let (w, h) = self.frame_size(sensor.width, sensor.height);
        let s = if self.half_resolution { 0.5 } else { 1.0 };
        lear_geom::PinholeCamera::new(sensor.fx * s, sensor.fy * s, sensor.cx * s, sensor.cy * s, w, h)
    }
}

/// What went into one event frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EventFrameStats {
    /// Events in the window.
    pub window_events: usize,
    /// Events that passed STC and Trail.
    pub filtered_events: usize,
}

/// The raw (not yet normalised, §6.6) 2×H×W event frame ending at `t_us` from `reader`'s
/// stream. Errors name the file and `frame` when the window holds no event or none survives
/// the filters (the official loader would divide by zero there).
pub fn event_frame(reader: &H5EventReader, t_us: i64, frame: usize, opts: &EventFrameOptions) -> Result<(Frame, EventFrameStats)> {
    event_frame_with(reader, t_us, frame, opts, None)
}

/// A pixel map applied to the filtered events (DSEC's rectification): raw (x, y) to the output
/// pixel, or `None` to drop the event; with the output image's width and height.
pub type PixelMap<'a> = (&'a dyn Fn(u16, u16) -> Option<(u16, u16)>, usize, usize);

/// [`event_frame`] with the filtered events moved by `remap` (then no half-resolution binning).
pub fn event_frame_with(
    reader: &H5EventReader,
    t_us: i64,
    frame: usize,
    opts: &EventFrameOptions,
    remap: Option<PixelMap<'_>>,
) -> Result<(Frame, EventFrameStats)> {
    let frame_err = |what: String| DataError::Frame { path: reader.path().to_path_buf(), frame, what };
    if opts.window_us <= 0 {
        return Err(frame_err(format!("event window of {} µs", opts.window_us)));
    }
    let (range, events) = reader.read_window_official(t_us, opts.window_us, opts.idx_cur_quirk)?;
    if events.is_empty() {
        return Err(frame_err(format!("no events in the {} µs before t = {t_us} µs", opts.window_us)));
    }
    let (width, height) = reader.size();
    event_frame_of(events.as_ref(), width, height, opts, remap).map_err(|what| match what {
        EventFrameProblem::Empty => frame_err(format!("none of the {} events before t = {t_us} µs passes STC and Trail", events.len())),
        EventFrameProblem::Events(p) => frame_err(format!("events at indices {range:?}: {p}")),
        EventFrameProblem::Threshold(e) => frame_err(e),
    })
}

/// Why [`event_frame_of`] made no frame (the caller names the file and the frame).
#[derive(Clone, Debug, PartialEq)]
pub enum EventFrameProblem {
    /// The filter threshold is out of range.
    Threshold(String),
    /// The events are not a stream (time order, lengths).
    Events(lear_events::EventsProblem),
    /// No event passed STC and Trail.
    Empty,
}

impl std::fmt::Display for EventFrameProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EventFrameProblem::Threshold(what) => write!(f, "{what}"),
            EventFrameProblem::Events(p) => write!(f, "{p}"),
            EventFrameProblem::Empty => write!(f, "no event passes STC and Trail"),
        }
    }
}

impl std::error::Error for EventFrameProblem {}

/// LEAR's raw event frame (§6.3–§6.4) of events already cut to their window, from a
/// `width × height` sensor: STC + Trail at `opts.threshold_us()` from a fresh state, the
/// kept events moved by `remap` or binned to half resolution (`opts.half_resolution`), then
/// the deblurred time surface. `opts.window_us` and `idx_cur_quirk` are the window's, which
/// the caller has applied. The one builder of event frames: readers and the Python bindings
/// call it.
pub fn event_frame_of(
    events: lear_events::EventsRef<'_>,
    width: u32,
    height: u32,
    opts: &EventFrameOptions,
    remap: Option<PixelMap<'_>>,
) -> std::result::Result<(Frame, EventFrameStats), EventFrameProblem> {
    let mut chain = FilterChain::lear(width, height, opts.threshold_us()).map_err(|e| EventFrameProblem::Threshold(e.to_string()))?;
    let filtered = chain.filter(events).map_err(EventFrameProblem::Events)?;
    if filtered.is_empty() {
        return Err(EventFrameProblem::Empty);
    }
    let (filtered, (w, h)) = if let Some((map, w, h)) = remap {
        let mut moved = lear_events::Events::with_capacity(filtered.len());
        for i in 0..filtered.len() {
            if let Some((x, y)) = map(filtered.x[i], filtered.y[i]) {
                moved.push(filtered.t[i], x, y, filtered.p[i]);
            }
        }
        (moved, (w as u32, h as u32))
    } else if opts.half_resolution {
        (half_resolution(filtered.as_ref()), half_size(width, height))
    } else {
        (filtered, (width, height))
    };
    let surface = time_surface::deblurred(filtered.as_ref(), w as usize, h as usize);
    Ok((surface, EventFrameStats { window_events: events.len(), filtered_events: filtered.len() }))
}
