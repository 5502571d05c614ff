//! A simulation's checkpoint file, `<name>_sim_checkpoint.h5` beside the part files of a run
//! that has not finished: the event loop's state ([`EventLoopState`]), what the M3ED writer has
//! on disk ([`WriterState`]) and the settings they belong to. [`crate::simulate_to_folder`]
//! writes one every so often (atomically, through lear-io) and, when it finds one made with the
//! same settings, goes on from it; a finished run removes it.
//!
//! Layout (HDF5 through lear-h5): attributes on `/` — `format`, `settings` (the resolved
//! settings, scene and description the run was started with) and the integer counters; a scalar
//! `/dt_us`; 1-D datasets `/ts_event_index`, `/on_counts`, `/off_counts`,
//! `/esim/{reference, last_log, last_event_us}`, `/writer/ms_map_idx` and `/writer/crc32` (of
//! the x, y, t, p columns); in a stereo run also the right camera's `/right/esim/...` and
//! `/right/writer/...`, its counters the attributes of `/right`.

use std::path::{Path, PathBuf};

use lear_h5::{DatasetOptions, H5Error, H5File};

use crate::esim::EsimState;
use crate::m3ed_writer::{ColumnsState, WriterState};
use crate::sequence::EventLoopState;

/// The `format` attribute of the files this version writes.
const FORMAT: &str = "lear-sim checkpoint 2";

/// `group/name`, for `/` too.
fn member(group: &str, name: &str) -> String {
    format!("{}/{name}", group.trim_end_matches('/'))
}

/// Writes one camera's ESIM state and columns state under `group` (`/` or `/right`), its
/// counters as attributes of the group.
fn write_camera(f: &H5File, group: &str, esim: &EsimState, columns: &ColumnsState, path: &Path) -> Result<(), CheckpointError> {
    let int = |v: u64, what: &str| i64::try_from(v).map_err(|_| CheckpointError::Invalid { path: path.to_path_buf(), what: format!("{what} does not fit an i64") });
    let at = |name: &str| member(group, name);
    let none = DatasetOptions::default();
    f.create_group(group)?;
    for (name, value) in [
        ("esim_frame_index", int(esim.frame_index, "esim_frame_index")?),
        ("esim_last_t_us", esim.last_t_us),
        ("esim_initialised", i64::from(esim.initialised)),
        ("writer_events", int(columns.events, "writer_events")?),
        ("writer_last_t_us", columns.last_t_us),
    ] {
        f.set_attr_i64(group, name, value)?;
    }
    f.create_group(&at("esim"))?;
    f.write_1d(&at("esim/reference"), &esim.reference, &none)?;
    f.write_1d(&at("esim/last_log"), &esim.last_log, &none)?;
    f.write_1d(&at("esim/last_event_us"), &esim.last_event_us, &none)?;
    f.create_group(&at("writer"))?;
    f.write_1d(&at("writer/ms_map_idx"), &columns.ms_map_idx, &none)?;
    f.write_1d(&at("writer/crc32"), &columns.crc32, &none)?;
    Ok(())
}

/// Reads what [`write_camera`] wrote under `group`.
fn read_camera(f: &H5File, group: &str, path: &Path) -> Result<(EsimState, ColumnsState), CheckpointError> {
    let at = |name: &str| member(group, name);
    let int = |name: &str| f.attr_i64(group, name);
    let count = |name: &str| -> Result<u64, CheckpointError> {
        let v = int(name)?;
        u64::try_from(v).map_err(|_| CheckpointError::Invalid { path: path.to_path_buf(), what: format!("`{group}` attribute `{name}` is {v}, not a count") })
    };
    let esim = EsimState {
        frame_index: count("esim_frame_index")?,
        reference: f.read_1d(&at("esim/reference"))?,
        last_log: f.read_1d(&at("esim/last_log"))?,
        last_event_us: f.read_1d(&at("esim/last_event_us"))?,
        last_t_us: int("esim_last_t_us")?,
        initialised: int("esim_initialised")? != 0,
    };
    let crc32: Vec<u32> = f.read_1d(&at("writer/crc32"))?;
    let crc32 = crc32.try_into().map_err(|v: Vec<u32>| CheckpointError::Invalid { path: path.to_path_buf(), what: format!("`{}` holds {} values, not 4", at("writer/crc32"), v.len()) })?;
    let columns = ColumnsState { events: count("writer_events")?, last_t_us: int("writer_last_t_us")?, ms_map_idx: f.read_1d(&at("writer/ms_map_idx"))?, crc32 };
    Ok((esim, columns))
}

/// A simulation's state at a checkpoint.
#[derive(Clone, Debug, PartialEq)]
pub struct SimCheckpoint {
    /// The settings, scene and description of the run, as text: a run resumes only from a
    /// checkpoint of the same ones.
    pub settings: String,
    /// The event loop's state.
    pub event_loop: EventLoopState,
    /// The data file's state.
    pub writer: WriterState,
}

/// Why a checkpoint could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// An HDF5 error (names the file and the object).
    #[error(transparent)]
    H5(#[from] H5Error),
    /// The checkpoint could not be written or moved into place.
    #[error("cannot write the checkpoint {path}")]
    Io {
        /// The checkpoint file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A counter that does not fit its type, or another format.
    #[error("{path}: {what}")]
    Invalid {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
}

/// The checkpoint file of sequence `name` in `dir`.
pub fn checkpoint_path(dir: &Path, name: &str) -> PathBuf {
    dir.join(format!("{name}_sim_checkpoint.h5"))
}

impl SimCheckpoint {
    /// Writes the checkpoint to `path` atomically (the old one stays until the new is complete).
    pub fn save(&self, path: &Path) -> Result<(), CheckpointError> {
        let io = |source| CheckpointError::Io { path: path.to_path_buf(), source };
        lear_io::write_with_mapped(path, |part| self.write(part, path), io)
    }

    /// Writes the file `part`, which becomes `path` (the name errors give).
    fn write(&self, part: &Path, path: &Path) -> Result<(), CheckpointError> {
        let int = |v: u64, what: &str| i64::try_from(v).map_err(|_| CheckpointError::Invalid { path: path.to_path_buf(), what: format!("{what} does not fit an i64") });
        let f = H5File::create(part)?;
        let (state, none) = (&self.event_loop, DatasetOptions::default());
        f.set_attr_str("/", "format", FORMAT)?;
        f.set_attr_str("/", "settings", &self.settings)?;
        for (name, value) in [
            ("t_us", state.t_us),
            ("event_count", int(state.event_count, "event_count")?),
            ("frame_count", int(state.frame_count, "frame_count")?),
            ("right_event_count", int(state.right_event_count, "right_event_count")?),
        ] {
            f.set_attr_i64("/", name, value)?;
        }
        f.write_scalar("/dt_us", &state.dt_us)?;
        f.write_1d("/ts_event_index", &state.ts_event_index, &none)?;
        f.write_1d("/on_counts", &state.on_counts, &none)?;
        f.write_1d("/off_counts", &state.off_counts, &none)?;
        write_camera(&f, "/", &state.esim, &self.writer.left, path)?;
        match (&state.right_esim, &self.writer.right) {
            (Some(esim), Some(columns)) => write_camera(&f, "/right", esim, columns, path)?,
            (None, None) => {}
            _ => return Err(CheckpointError::Invalid { path: path.to_path_buf(), what: "the event loop and the writer disagree on the right camera".into() }),
        }
        f.close()?;
        Ok(())
    }

    /// Reads a checkpoint written by [`SimCheckpoint::save`]; errors name the file and what is
    /// wrong with it. Per-pixel sizes are checked by the resumed run against its settings.
    pub fn load(path: &Path) -> Result<SimCheckpoint, CheckpointError> {
        let f = H5File::open(path)?;
        let format = f.attr_str("/", "format")?;
        if format != FORMAT {
            return Err(CheckpointError::Invalid { path: path.to_path_buf(), what: format!("format {format:?}, expected {FORMAT:?}") });
        }
        let int = |name: &str| f.attr_i64("/", name);
        let count = |name: &str| -> Result<u64, CheckpointError> {
            let v = int(name)?;
            u64::try_from(v).map_err(|_| CheckpointError::Invalid { path: path.to_path_buf(), what: format!("`{name}` is {v}, not a count") })
        };
        let dt_us: f64 = f.read_scalar("/dt_us")?;
        if !(dt_us.is_finite() && dt_us > 0.0) {
            return Err(CheckpointError::Invalid { path: path.to_path_buf(), what: format!("`/dt_us` is {dt_us}, not a positive step") });
        }
        let (esim, left) = read_camera(&f, "/", path)?;
        let right = if f.exists("/right") { Some(read_camera(&f, "/right", path)?) } else { None };
        let (right_esim, right_columns) = right.map_or((None, None), |(e, c)| (Some(e), Some(c)));
        Ok(SimCheckpoint {
            settings: f.attr_str("/", "settings")?,
            event_loop: EventLoopState {
                t_us: int("t_us")?,
                dt_us,
                event_count: count("event_count")?,
                frame_count: count("frame_count")?,
                ts_event_index: f.read_1d("/ts_event_index")?,
                on_counts: f.read_1d("/on_counts")?,
                off_counts: f.read_1d("/off_counts")?,
                esim,
                right_esim,
                right_event_count: count("right_event_count")?,
            },
            writer: WriterState { left, right: right_columns },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_checkpoint_reads_back_as_written_and_a_foreign_file_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = checkpoint_path(dir.path(), "seq");
        let checkpoint = SimCheckpoint {
            settings: "seed = 3\n".into(),
            event_loop: EventLoopState {
                t_us: 120_000,
                dt_us: 833.5,
                event_count: 77,
                frame_count: 9,
                ts_event_index: vec![],
                on_counts: vec![1, 0, 2, 0],
                off_counts: vec![0, 0, 0, 5],
                esim: EsimState {
                    frame_index: 8,
                    reference: vec![0.5, -1.0, 0.25, 2.0],
                    last_log: vec![0.4, -1.1, 0.3, 2.1],
                    last_event_us: vec![i64::MIN, 100, 119_000, i64::MIN],
                    last_t_us: 120_000,
                    initialised: true,
                },
                right_esim: None,
                right_event_count: 0,
            },
            writer: WriterState { left: ColumnsState { events: 77, last_t_us: 119_000, ms_map_idx: (0..120).collect(), crc32: [1, 2, 3, 0xFFFF_FFFF] }, right: None },
        };
        checkpoint.save(&path).unwrap();
        assert_eq!(SimCheckpoint::load(&path).unwrap(), checkpoint);
        assert!(!lear_io::part_path(&path).exists());

        // A stereo run's: the right camera's state too.
        let mut stereo = checkpoint.clone();
        let mut right_esim = stereo.event_loop.esim.clone();
        right_esim.reference[2] = -0.75;
        stereo.event_loop.right_esim = Some(right_esim);
        stereo.event_loop.right_event_count = 81;
        stereo.writer.right = Some(ColumnsState { events: 81, last_t_us: 119_500, ms_map_idx: (3..123).collect(), crc32: [5, 6, 7, 8] });
        stereo.save(&path).unwrap();
        assert_eq!(SimCheckpoint::load(&path).unwrap(), stereo);

        let other = dir.path().join("other.h5");
        let f = H5File::create(&other).unwrap();
        f.set_attr_str("/", "format", "something else").unwrap();
        f.close().unwrap();
        let e = SimCheckpoint::load(&other).unwrap_err().to_string();
        assert!(e.contains("other.h5") && e.contains("something else"), "{e}");
    }
}
