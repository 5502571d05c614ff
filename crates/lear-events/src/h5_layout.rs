//! Streaming readers and writers of the two HDF5 event layouts, through [`lear_h5`]:
//! - M3ED `<seq>_data.h5`: `/prophesee/{left,right}/{x,y,t,p}` (u2, u2, i8 µs, i1), chunks of
//!   40 000 with LZF, maxshape unlimited, plus `ms_map_idx` (u8) and `calib/resolution`
//!   (data-formats.md §1.2);
//! - DSEC `events.h5`: `/events/{x,y,t,p}` (u2, u2, u4 µs relative to `/t_offset`, u1),
//!   Blosc + zstd, plus `/ms_to_idx` (u8) and the scalar `/t_offset` (i8, 0 if missing)
//!   (data-formats.md §2.2).
//!
//! Timestamps handed out are absolute µs (DSEC: `t + t_offset`). Reads are hyperslabs of
//! `[start, end)`, so a file of billions of events is never loaded whole.

use std::ops::Range;
use std::path::{Path, PathBuf};

use lear_h5::{Appender, DType, DatasetOptions, H5File};

use crate::array::{Events, EventsProblem, EventsRef};
use crate::error::EventsError;
use crate::window;

/// Which layout a file has.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Layout {
    /// M3ED, one camera: `"left"` or `"right"`.
    M3ed {
        /// The camera group under `/prophesee`.
        camera: String,
    },
    /// DSEC `events.h5`.
    Dsec,
}

impl Layout {
    fn prefix(&self) -> String {
        match self {
            Layout::M3ed { camera } => format!("/prophesee/{camera}"),
            Layout::Dsec => "/events".to_owned(),
        }
    }

    fn ms_index(&self) -> String {
        match self {
            Layout::M3ed { camera } => format!("/prophesee/{camera}/ms_map_idx"),
            Layout::Dsec => "/ms_to_idx".to_owned(),
        }
    }
}

/// The default sensor size of a layout: EVK4 1280×720 (M3ED), Gen3.1 640×480 (DSEC).
pub fn default_size(layout: &Layout) -> (u32, u32) {
    match layout {
        Layout::M3ed { .. } => (1280, 720),
        Layout::Dsec => (640, 480),
    }
}

/// A reader of one event stream in an M3ED or DSEC file.
pub struct H5EventReader {
    file: H5File,
    layout: Layout,
    prefix: String,
    len: usize,
    width: u32,
    height: u32,
    t_offset_us: i64,
    ms_index: Option<Vec<u64>>,
}

fn is_int(d: &DType) -> bool {
    matches!(d, DType::Int(_) | DType::UInt(_))
}

impl H5EventReader {
    /// Opens a file, detecting its layout: DSEC if `/events/t` exists, else M3ED's `camera`
    /// (`"left"` if `None`). Checks that the four columns exist, are integers of one length,
    /// and reads the millisecond index if present.
    pub fn open(path: &Path, camera: Option<&str>) -> Result<Self, EventsError> {
        let file = H5File::open(path)?;
        let layout = if file.exists("/events/t") && camera.is_none() {
            Layout::Dsec
        } else {
            let camera = camera.unwrap_or("left").to_owned();
            if !file.exists(&format!("/prophesee/{camera}/t")) {
                return Err(EventsError::Format {
                    path: path.to_path_buf(),
                    detail: format!(
                        "no event datasets: expected `/prophesee/{camera}/{{x,y,t,p}}` (M3ED) or `/events/{{x,y,t,p}}` (DSEC)"
                    ),
                });
            }
            Layout::M3ed { camera }
        };
        Self::with_layout(file, layout)
    }

    fn with_layout(file: H5File, layout: Layout) -> Result<Self, EventsError> {
        let prefix = layout.prefix();
        let path = file.path().to_path_buf();
        let t_name = format!("{prefix}/t");
        let len = file.len_1d(&t_name)?;
        for col in ["x", "y", "t", "p"] {
            let name = format!("{prefix}/{col}");
            let dtype = file.dtype(&name)?;
            if !is_int(&dtype) {
                return Err(EventsError::DType {
                    path,
                    dataset: name,
                    found: dtype.to_string(),
                    expected: "an integer",
                });
            }
            let n = file.len_1d(&name)?;
            if n != len {
                return Err(EventsError::Lengths {
                    path,
                    dataset: name,
                    len: n,
                    reference: t_name,
                    ref_len: len,
                });
            }
        }
        let (mut width, mut height) = default_size(&layout);
        if let Layout::M3ed { camera } = &layout {
            let res = format!("/prophesee/{camera}/calib/resolution");
            if file.exists(&res) {
                let wh = file.read_1d::<i64>(&res)?;
                match wh.as_slice() {
                    [w, h] if *w > 0 && *h > 0 && *w <= 65_536 && *h <= 65_536 => {
                        (width, height) = (*w as u32, *h as u32)
                    }
                    _ => {
                        return Err(EventsError::Format {
                            path,
                            detail: format!("`{res}` is {wh:?}, expected [width, height]"),
                        });
                    }
                }
            }
        }
        let t_offset_us = if layout == Layout::Dsec && file.exists("/t_offset") {
            file.read_scalar::<i64>("/t_offset")?
        } else {
            0
        };
        // Every time handed out is within ±2^59 µs (the filters' range), so a larger offset is
        // wrong whatever the events hold; refusing it here keeps the arithmetic below exact.
        if t_offset_us.unsigned_abs() > crate::pixel_state::MAX_ABS_T_US as u64 {
            return Err(EventsError::Format {
                path: path.to_path_buf(),
                detail: format!("dataset `/t_offset` is {t_offset_us} µs, beyond ±2^59 µs"),
            });
        }
        let ms_name = layout.ms_index();
        let ms_index = if file.exists(&ms_name) {
            Some(file.read_1d::<u64>(&ms_name)?)
        } else {
            None
        };
        Ok(Self {
            file,
            layout,
            prefix,
            len,
            width,
            height,
            t_offset_us,
            ms_index,
        })
    }

    /// Overrides the declared sensor size used for the bounds check.
    pub fn with_size(mut self, width: u32, height: u32) -> Self {
        (self.width, self.height) = (width, height);
        self
    }

    /// Number of events.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the stream is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The file's layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Declared sensor size (width, height), px.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// DSEC's `t_offset` (0 for M3ED or when missing), µs.
    pub fn t_offset_us(&self) -> i64 {
        self.t_offset_us
    }

    /// The file path.
    pub fn path(&self) -> &Path {
        self.file.path()
    }

    fn col_u16(&self, col: &str, range: Range<usize>, limit: u32) -> Result<Vec<u16>, EventsError> {
        let name = format!("{}/{col}", self.prefix);
        let bad = |index: usize, value: u16| EventsError::OutOfBounds {
            path: self.path().to_path_buf(),
            dataset: name.clone(),
            index,
            field: if col == "x" { "x" } else { "y" },
            value,
            limit,
        };
        let values: Vec<u16> = if self.file.dtype(&name)? == DType::UInt(2) {
            self.file
                .read_slice_1d::<u16>(&name, range.start, range.end)?
        } else {
            let wide = self
                .file
                .read_slice_1d::<i64>(&name, range.start, range.end)?;
            let mut out = Vec::with_capacity(wide.len());
            for (i, v) in wide.into_iter().enumerate() {
                out.push(u16::try_from(v).map_err(|_| bad(range.start + i, u16::MAX))?);
            }
            out
        };
        if let Some(i) = values.iter().position(|&v| u32::from(v) >= limit) {
            return Err(bad(range.start + i, values[i]));
        }
        Ok(values)
    }

    /// Reads events `[range.start, range.end)`, checking pixels against the declared size,
    /// polarities (0/1) and time order inside the range.
    pub fn read(&self, range: Range<usize>) -> Result<Events, EventsError> {
        let t = self.read_t(range.clone())?;
        self.read_with_t(range, t)
    }

    /// The timestamps (absolute µs) of events `range`, checked for time order.
    fn read_t(&self, range: Range<usize>) -> Result<Vec<i64>, EventsError> {
        let path = self.path().to_path_buf();
        let mut t = self.file.read_slice_1d::<i64>(
            &format!("{}/t", self.prefix),
            range.start,
            range.end,
        )?;
        if self.t_offset_us != 0 {
            for (i, v) in t.iter_mut().enumerate() {
                // A corrupt `t_offset` could overflow; beyond the filters' range it is wrong anyway.
                *v = v.checked_add(self.t_offset_us).ok_or_else(|| EventsError::Invalid {
                    path: path.clone(),
                    problem: EventsProblem::TimeRange { index: range.start + i, t_us: *v },
                })?;
            }
        }
        if let Some(i) = t.windows(2).position(|w| w[1] < w[0]) {
            let problem = EventsProblem::Unsorted {
                index: range.start + i + 1,
                prev_us: t[i],
                t_us: t[i + 1],
            };
            return Err(EventsError::Invalid { path, problem });
        }
        Ok(t)
    }

    /// Events `range` from their timestamps `t` (of [`H5EventReader::read_t`]) and the other
    /// three columns.
    fn read_with_t(&self, range: Range<usize>, t: Vec<i64>) -> Result<Events, EventsError> {
        let x = self.col_u16("x", range.clone(), self.width)?;
        let y = self.col_u16("y", range.clone(), self.height)?;
        let p = self.col_polarity(range)?;
        Ok(Events { t, x, y, p })
    }

    /// The polarity column of `range` as 0/1, read in its stored integer type (M3ED `i1`,
    /// DSEC `u1`) and widened only when it is another one.
    fn col_polarity(&self, range: Range<usize>) -> Result<Vec<u8>, EventsError> {
        let name = format!("{}/p", self.prefix);
        let bad = |index: usize, p: i64| EventsError::Invalid {
            path: self.path().to_path_buf(),
            problem: EventsProblem::Polarity { index, p },
        };
        let dtype = self.file.dtype(&name)?;
        let p: Vec<u8> = match dtype {
            DType::UInt(1) => self.file.read_slice_1d::<u8>(&name, range.start, range.end)?,
            DType::Int(1) => {
                let narrow = self.file.read_slice_1d::<i8>(&name, range.start, range.end)?;
                narrow.into_iter().map(|v| v as u8).collect()
            }
            _ => {
                let wide = self.file.read_slice_1d::<i64>(&name, range.start, range.end)?;
                let mut p = Vec::with_capacity(wide.len());
                for (i, v) in wide.into_iter().enumerate() {
                    p.push(u8::try_from(v).map_err(|_| bad(range.start + i, v))?);
                }
                p
            }
        };
        // An i1 of −1 became 255 above, and is reported as −1.
        if let Some(i) = p.iter().position(|&v| v > 1) {
            let stored = if dtype == DType::Int(1) { i64::from(p[i] as i8) } else { i64::from(p[i]) };
            return Err(bad(range.start + i, stored));
        }
        Ok(p)
    }

    /// Streams `range` in chunks of `chunk_len` events (use a multiple of the file's chunk size,
    /// 40 000 for M3ED), checking the time order across chunk boundaries too.
    pub fn chunks(
        &self,
        range: Range<usize>,
        chunk_len: usize,
    ) -> impl Iterator<Item = Result<Events, EventsError>> + '_ {
        let chunk_len = chunk_len.max(1);
        let mut next = range.start;
        let end = range.end.min(self.len);
        let mut last_t = i64::MIN;
        let mut failed = false;
        std::iter::from_fn(move || {
            if next >= end || failed {
                return None;
            }
            let stop = (next + chunk_len).min(end);
            let item = self.read(next..stop).and_then(|ev| match ev.t.first() {
                Some(&t0) if t0 < last_t => Err(EventsError::Invalid {
                    path: self.path().to_path_buf(),
                    problem: EventsProblem::Unsorted {
                        index: next,
                        prev_us: last_t,
                        t_us: t0,
                    },
                }),
                _ => {
                    last_t = ev.t.last().copied().unwrap_or(last_t);
                    Ok(ev)
                }
            });
            failed = item.is_err();
            next = stop;
            Some(item)
        })
    }

    /// The timestamp (absolute µs) of event `i`.
    fn t_at(&self, i: usize) -> Result<i64, EventsError> {
        let v = self
            .file
            .read_slice_1d::<i64>(&format!("{}/t", self.prefix), i, i + 1)?;
        Ok(v.first().copied().unwrap_or(i64::MAX).saturating_add(self.t_offset_us))
    }

    /// `bisect_left` on the file's timestamps: the first index with `t ≥ t_us` (absolute µs),
    /// narrowed by the millisecond index when there is one, then by single-element reads.
    pub fn first_at_or_after(&self, t_us: i64) -> Result<usize, EventsError> {
        let file_t = t_us.saturating_sub(self.t_offset_us);
        let (mut lo, mut hi) = match &self.ms_index {
            Some(ms) => {
                let r = window::by_ms_index(ms, self.len, file_t, file_t.saturating_add(1));
                (r.start, r.end)
            }
            None => (0, self.len),
        };
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self.t_at(mid)? < t_us {
                lo = mid + 1
            } else {
                hi = mid
            }
        }
        Ok(lo)
    }

    /// The events with `t0_us ≤ t < t1_us` (absolute µs), as an index range.
    pub fn window(&self, t0_us: i64, t1_us: i64) -> Result<Range<usize>, EventsError> {
        if t1_us <= t0_us {
            let s = self.first_at_or_after(t0_us)?;
            return Ok(s..s);
        }
        Ok(self.first_at_or_after(t0_us)?..self.first_at_or_after(t1_us)?)
    }

    /// The official LEAR frame window before `t_cur_us` (lear-reference.md §6.2; see
    /// [`window::official`]), as an index range into the file.
    pub fn window_official(
        &self,
        t_cur_us: i64,
        window_us: i64,
        idx_cur_quirk: bool,
    ) -> Result<Range<usize>, EventsError> {
        let (lo, _, r) = self.official_window_times(t_cur_us, window_us, idx_cur_quirk)?;
        Ok(lo + r.start..lo + r.end)
    }

    /// The official window found on the timestamps around it: the first index `lo` read, the
    /// timestamps from `lo` on, and the window as a range into them.
    fn official_window_times(
        &self,
        t_cur_us: i64,
        window_us: i64,
        idx_cur_quirk: bool,
    ) -> Result<(usize, Vec<i64>, Range<usize>), EventsError> {
        let lo = self
            .first_at_or_after(t_cur_us.saturating_sub(window_us))?
            .saturating_sub(1);
        let hi = (self.first_at_or_after(t_cur_us)? + 1).min(self.len);
        let t = self.read_t(lo..hi)?;
        let r = window::official(&t, t_cur_us, window_us, idx_cur_quirk);
        Ok((lo, t, r))
    }

    /// The events of [`H5EventReader::window_official`]'s window, with its index range, each
    /// column read once (the window is found on the timestamps read for the events).
    pub fn read_window_official(
        &self,
        t_cur_us: i64,
        window_us: i64,
        idx_cur_quirk: bool,
    ) -> Result<(Range<usize>, Events), EventsError> {
        let (lo, mut t, r) = self.official_window_times(t_cur_us, window_us, idx_cur_quirk)?;
        t.truncate(r.end);
        t.drain(..r.start);
        let range = lo + r.start..lo + r.end;
        Ok((range.clone(), self.read_with_t(range, t)?))
    }
}

enum TimeColumn {
    I64(Appender<i64>),
    U32(Appender<u32>),
}

enum PolarityColumn {
    I8(Appender<i8>),
    U8(Appender<u8>),
}

/// A streaming writer of one event stream in the M3ED or DSEC layout, with its millisecond
/// index. Call [`H5EventWriter::finish`] to write the index (and DSEC's `t_offset`). The file
/// is written under lear-io's part name and renamed into place by `finish`; a writer dropped
/// before it (an error, a panic) removes its part, and a killed one leaves only the part, so the
/// final name never holds half a stream.
pub struct H5EventWriter {
    /// The final path, and the part's removal unless `finish` renamed it.
    part: PartGuard,
    file: H5File,
    layout: Layout,
    t: TimeColumn,
    x: Appender<u16>,
    y: Appender<u16>,
    p: PolarityColumn,
    ms_index: Vec<u64>,
    next_ms: i64,
    written: u64,
    last_t_us: i64,
    t_offset_us: i64,
}

impl H5EventWriter {
    /// Creates an M3ED-layout file with `/prophesee/{camera}/{x,y,t,p}` (chunks of 40 000, LZF,
    /// maxshape unlimited) and `calib/resolution = [width, height]`.
    pub fn create_m3ed(
        path: &Path,
        camera: &str,
        width: u32,
        height: u32,
    ) -> Result<Self, EventsError> {
        let file = H5File::create(lear_io::part_path(path))?;
        let pre = format!("/prophesee/{camera}");
        let o = DatasetOptions::m3ed_events();
        let x = file.create_appendable::<u16>(&format!("{pre}/x"), &[], &o)?;
        let y = file.create_appendable::<u16>(&format!("{pre}/y"), &[], &o)?;
        let t = TimeColumn::I64(file.create_appendable::<i64>(&format!("{pre}/t"), &[], &o)?);
        let p = PolarityColumn::I8(file.create_appendable::<i8>(&format!("{pre}/p"), &[], &o)?);
        file.write_1d(
            &format!("{pre}/calib/resolution"),
            &[i64::from(width), i64::from(height)],
            &DatasetOptions::default(),
        )?;
        Ok(Self::new(
            path,
            file,
            Layout::M3ed {
                camera: camera.to_owned(),
            },
            t,
            x,
            y,
            p,
            0,
        ))
    }

    /// Creates a DSEC-layout `events.h5` with `/events/{x,y,t,p}` (u2, u2, u4, u1; Blosc+zstd
    /// clevel 1 bit shuffle). Timestamps are stored as `t − t_offset_us` and must fit u32.
    /// (DSEC's own files are fixed-size; ours are growable on axis 0 so they can be streamed.)
    pub fn create_dsec(path: &Path, t_offset_us: i64) -> Result<Self, EventsError> {
        let file = H5File::create(lear_io::part_path(path))?;
        let o = DatasetOptions {
            resizable: true,
            ..DatasetOptions::dsec_events()
        };
        let x = file.create_appendable::<u16>("/events/x", &[], &o)?;
        let y = file.create_appendable::<u16>("/events/y", &[], &o)?;
        let t = TimeColumn::U32(file.create_appendable::<u32>("/events/t", &[], &o)?);
        let p = PolarityColumn::U8(file.create_appendable::<u8>("/events/p", &[], &o)?);
        Ok(Self::new(path, file, Layout::Dsec, t, x, y, p, t_offset_us))
    }

    #[allow(clippy::too_many_arguments)]
    fn new(
        out: &Path,
        file: H5File,
        layout: Layout,
        t: TimeColumn,
        x: Appender<u16>,
        y: Appender<u16>,
        p: PolarityColumn,
        t_offset_us: i64,
    ) -> Self {
        Self {
            part: PartGuard { out: out.to_path_buf(), finished: false },
            file,
            layout,
            t,
            x,
            y,
            p,
            ms_index: Vec::new(),
            next_ms: 0,
            written: 0,
            last_t_us: i64::MIN,
            t_offset_us,
        }
    }

    fn path(&self) -> PathBuf {
        self.part.out.clone()
    }

    /// Appends events (absolute µs, in time order, also across calls).
    pub fn append(&mut self, events: EventsRef<'_>) -> Result<(), EventsError> {
        let mut file_t = Vec::with_capacity(events.len());
        for (i, &t) in events.t.iter().enumerate() {
            let index = self.written as usize + i;
            if t < self.last_t_us {
                return Err(EventsError::Invalid {
                    path: self.path(),
                    problem: EventsProblem::Unsorted {
                        index,
                        prev_us: self.last_t_us,
                        t_us: t,
                    },
                });
            }
            self.last_t_us = t;
            let ft = t - self.t_offset_us;
            while self.next_ms.saturating_mul(1000) <= ft {
                self.ms_index.push(index as u64);
                self.next_ms += 1;
            }
            file_t.push(ft);
        }
        match &mut self.t {
            TimeColumn::I64(a) => a.append(&file_t)?,
            TimeColumn::U32(a) => {
                let mut narrow = Vec::with_capacity(file_t.len());
                for (i, &v) in file_t.iter().enumerate() {
                    narrow.push(u32::try_from(v).map_err(|_| EventsError::Format {
                        path: self.file.path().to_path_buf(),
                        detail: format!(
                            "event {}: t − t_offset = {v} µs does not fit DSEC's u32 `/events/t`",
                            self.written as usize + i
                        ),
                    })?);
                }
                a.append(&narrow)?
            }
        }
        self.x.append(events.x)?;
        self.y.append(events.y)?;
        match &mut self.p {
            PolarityColumn::I8(a) => {
                a.append(&events.p.iter().map(|&v| v as i8).collect::<Vec<_>>())?
            }
            PolarityColumn::U8(a) => a.append(events.p)?,
        }
        self.written += events.len() as u64;
        Ok(())
    }

    /// Writes the millisecond index (M3ED: `floor(t_last/1000)` entries, the final partial ms
    /// has none; DSEC: one more), DSEC's `t_offset`, and closes the file.
    pub fn finish(mut self) -> Result<(), EventsError> {
        if let Layout::M3ed { .. } = self.layout {
            let full_ms = if self.last_t_us >= 0 {
                (self.last_t_us / 1000) as usize
            } else {
                0
            };
            self.ms_index.truncate(full_ms);
        }
        self.file.write_1d(
            &self.layout.ms_index(),
            &self.ms_index,
            &DatasetOptions::default(),
        )?;
        if self.layout == Layout::Dsec {
            self.file.write_scalar("/t_offset", &self.t_offset_us)?;
        }
        self.file.close()?;
        let out = self.part.out.clone();
        std::fs::rename(lear_io::part_path(&out), &out).map_err(|source| EventsError::Write { path: out.clone(), source })?;
        self.part.finished = true;
        Ok(())
    }
}

/// Removes an unfinished writer's part file: its stream is incomplete, and the part must not
/// outlive the writer.
struct PartGuard {
    out: PathBuf,
    finished: bool,
}

impl Drop for PartGuard {
    fn drop(&mut self) {
        if !self.finished {
            let _ = std::fs::remove_file(lear_io::part_path(&self.out));
        }
    }
}
