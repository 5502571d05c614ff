//! One camera's event columns in an M3ED `<seq>_data.h5` being written:
//! `/prophesee/<camera>/{x u2, y u2, t i8, p i1}` (chunks of 40 000, LZF, maxshape unlimited,
//! appended as the events stream in) and the `ms_map_idx` built alongside (data-formats.md
//! §1.2). [`crate::M3edWriter`] holds one set per camera.

use lear_h5::{Appender, DatasetOptions, H5File};

use crate::esim::SimEvent;
use crate::m3ed_writer::WriteError;

/// Events buffered before one append to the HDF5 columns (10 chunks).
const APPEND_EVENTS: usize = 400_000;

/// What one camera's columns hold on disk at a checkpoint ([`crate::M3edWriter::checkpoint`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ColumnsState {
    /// Events in the columns.
    pub events: u64,
    /// Time of the last of them, µs (`i64::MIN` before the first).
    pub last_t_us: i64,
    /// `ms_map_idx` so far.
    pub ms_map_idx: Vec<u64>,
    /// CRC-32 of each column's little-endian bytes (x, y, t, p): a resumed run checks that the
    /// file still holds exactly these events (HDF5 is not crash-consistent).
    pub crc32: [u32; 4],
}

/// The columns of `/prophesee/<camera>`, written by appending.
pub(crate) struct EventColumns {
    group: String,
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
    /// CRC-32 of the columns' bytes written so far (x, y, t, p).
    crc: [crc32fast::Hasher; 4],
}

/// Little-endian bytes of `values`, for the CRC.
fn le_bytes<T: Copy, const N: usize>(values: &[T], to_le: impl Fn(T) -> [u8; N]) -> Vec<u8> {
    values.iter().flat_map(|&v| to_le(v)).collect()
}

/// CRC-32 of the first `rows` values of a column, read a million rows at a time.
fn column_crc<T: lear_h5::H5Type + Copy, const N: usize>(data: &H5File, object: &str, rows: usize, to_le: impl Fn(T) -> [u8; N] + Copy) -> Result<u32, WriteError> {
    let mut crc = crc32fast::Hasher::new();
    for start in (0..rows).step_by(1 << 20) {
        let values = data.read_slice_1d::<T>(object, start, (start + (1 << 20)).min(rows))?;
        crc.update(&le_bytes(&values, to_le));
    }
    Ok(crc.finalize())
}

impl EventColumns {
    fn with(group: String, [x, y]: [Appender<u16>; 2], t: Appender<i64>, p: Appender<i8>, state: ColumnsState) -> EventColumns {
        let crc = state.crc32.map(crc32fast::Hasher::new_with_initial);
        EventColumns {
            group,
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
            ms_map_idx: state.ms_map_idx,
            crc,
        }
    }

    /// Creates the empty columns of `camera` ("left", "right") in `data`.
    pub(crate) fn create(data: &H5File, camera: &str) -> Result<EventColumns, WriteError> {
        let group = format!("/prophesee/{camera}");
        data.create_group(&group)?;
        let opts = DatasetOptions::m3ed_events();
        let x = data.create_appendable::<u16>(&format!("{group}/x"), &[], &opts)?;
        let y = data.create_appendable::<u16>(&format!("{group}/y"), &[], &opts)?;
        let t = data.create_appendable::<i64>(&format!("{group}/t"), &[], &opts)?;
        let p = data.create_appendable::<i8>(&format!("{group}/p"), &[], &opts)?;
        let empty = crc32fast::Hasher::new().finalize();
        Ok(Self::with(group, [x, y], t, p, ColumnsState { events: 0, last_t_us: i64::MIN, ms_map_idx: Vec::new(), crc32: [empty; 4] }))
    }

    /// Reopens the columns of `camera` after the `state.events` events a checkpoint recorded
    /// (later ones are cut off). Errors when they hold fewer, or other ones (their CRC-32 or the
    /// last one's time differs from the checkpoint's: a kill tore the file).
    pub(crate) fn resume(data: &H5File, camera: &str, state: &ColumnsState) -> Result<EventColumns, WriteError> {
        let group = format!("/prophesee/{camera}");
        let rows = usize::try_from(state.events).unwrap_or(usize::MAX);
        let x = data.resume_appendable::<u16>(&format!("{group}/x"), &[], rows)?;
        let y = data.resume_appendable::<u16>(&format!("{group}/y"), &[], rows)?;
        let t = data.resume_appendable::<i64>(&format!("{group}/t"), &[], rows)?;
        let p = data.resume_appendable::<i8>(&format!("{group}/p"), &[], rows)?;
        let found = [
            column_crc(data, &format!("{group}/x"), rows, u16::to_le_bytes)?,
            column_crc(data, &format!("{group}/y"), rows, u16::to_le_bytes)?,
            column_crc(data, &format!("{group}/t"), rows, i64::to_le_bytes)?,
            column_crc(data, &format!("{group}/p"), rows, i8::to_le_bytes)?,
        ];
        let last = if rows == 0 { None } else { data.read_slice_1d::<i64>(&format!("{group}/t"), rows - 1, rows)?.first().copied() };
        if last.unwrap_or(i64::MIN) != state.last_t_us {
            return Err(WriteError::Io {
                action: "resume",
                path: data.path().to_path_buf(),
                source: std::io::Error::other(format!("{group}: event {} is at {last:?} µs, the checkpoint says {} µs", rows.saturating_sub(1), state.last_t_us)),
            });
        }
        if found != state.crc32 {
            return Err(WriteError::Io {
                action: "resume",
                path: data.path().to_path_buf(),
                source: std::io::Error::other(format!("{group}: the first {rows} events are not those of the checkpoint (CRC-32 {found:08x?}, expected {:08x?})", state.crc32)),
            });
        }
        Ok(Self::with(group, [x, y], t, p, state.clone()))
    }

    /// Events taken so far.
    pub(crate) fn count(&self) -> u64 {
        self.count
    }

    /// `ms_map_idx` so far: entry k is the index of the first event with t ≥ k ms.
    pub(crate) fn ms_map_idx(&self) -> &[u64] {
        &self.ms_map_idx
    }

    /// Writes the buffered events to the columns.
    pub(crate) fn flush(&mut self) -> Result<(), WriteError> {
        self.crc[0].update(&le_bytes(&self.buf_x, u16::to_le_bytes));
        self.crc[1].update(&le_bytes(&self.buf_y, u16::to_le_bytes));
        self.crc[2].update(&le_bytes(&self.buf_t, i64::to_le_bytes));
        self.crc[3].update(&le_bytes(&self.buf_p, i8::to_le_bytes));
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

    /// Takes one batch (time order is checked), appending when the buffer is full.
    pub(crate) fn push(&mut self, events: &[SimEvent]) -> Result<(), WriteError> {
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
            self.flush()?;
        }
        Ok(())
    }

    /// What [`EventColumns::resume`] needs (call [`EventColumns::flush`] first).
    pub(crate) fn state(&self) -> ColumnsState {
        let crc32 = [0, 1, 2, 3].map(|k| self.crc[k].clone().finalize());
        ColumnsState { events: self.count, last_t_us: self.last_t_us, ms_map_idx: self.ms_map_idx.clone(), crc32 }
    }

    /// Flushes and writes `ms_map_idx`: one entry per full millisecond, length
    /// ⌊t_last / 1 ms⌋ (the final, partial millisecond has none, §1.2).
    pub(crate) fn finish(mut self, data: &H5File) -> Result<(), WriteError> {
        self.flush()?;
        let full_ms = if self.count == 0 { 0 } else { (self.last_t_us / 1000).max(0) as usize };
        self.ms_map_idx.truncate(full_ms);
        data.write_1d(&format!("{}/ms_map_idx", self.group), &self.ms_map_idx, &DatasetOptions::default())?;
        Ok(())
    }
}
