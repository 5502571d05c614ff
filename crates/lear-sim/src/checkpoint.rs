//! A simulation's checkpoint file, `<name>_sim_checkpoint.h5` beside the part files of a run
//! that has not finished: the event loop's state ([`EventLoopState`]), what the M3ED writer has
//! on disk ([`WriterState`]) and the settings they belong to. [`crate::simulate_to_folder`]
//! writes one every so often (atomically, through lear-io) and, when it finds one made with the
//! same settings, goes on from it; a finished run removes it.
//!
//! Layout (HDF5 through lear-h5): attributes on `/` — `format`, `settings` (the resolved
//! settings, scene and description the run was started with) and the integer counters; a scalar
//! `/dt_us`; 1-D datasets `/ts_event_index`, `/on_counts`, `/off_counts`,
//! `/esim/{reference, last_log, last_event_us}` and `/writer/ms_map_idx`.

use std::path::{Path, PathBuf};

use lear_h5::{DatasetOptions, H5Error, H5File};

use crate::esim::EsimState;
use crate::m3ed_writer::WriterState;
use crate::sequence::EventLoopState;

/// The `format` attribute of the files this version writes.
const FORMAT: &str = "lear-sim checkpoint 1";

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
    /// The finished checkpoint could not be moved into place.
    #[error("cannot write the checkpoint")]
    Io(#[from] std::io::Error),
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
        lear_io::write_with(path, |part| self.write(part))
    }

    fn write(&self, part: &Path) -> Result<(), CheckpointError> {
        let invalid = |what: &str| CheckpointError::Invalid { path: part.to_path_buf(), what: format!("{what} does not fit an i64") };
        let int = |v: u64, what: &str| i64::try_from(v).map_err(|_| invalid(what));
        let f = H5File::create(part)?;
        let (state, esim, none) = (&self.event_loop, &self.event_loop.esim, DatasetOptions::default());
        f.set_attr_str("/", "format", FORMAT)?;
        f.set_attr_str("/", "settings", &self.settings)?;
        for (name, value) in [
            ("t_us", state.t_us),
            ("event_count", int(state.event_count, "event_count")?),
            ("frame_count", int(state.frame_count, "frame_count")?),
            ("esim_frame_index", int(esim.frame_index, "esim_frame_index")?),
            ("esim_last_t_us", esim.last_t_us),
            ("esim_initialised", i64::from(esim.initialised)),
            ("writer_events", int(self.writer.events, "writer_events")?),
            ("writer_last_t_us", self.writer.last_t_us),
        ] {
            f.set_attr_i64("/", name, value)?;
        }
        f.write_scalar("/dt_us", &state.dt_us)?;
        f.write_1d("/ts_event_index", &state.ts_event_index, &none)?;
        f.write_1d("/on_counts", &state.on_counts, &none)?;
        f.write_1d("/off_counts", &state.off_counts, &none)?;
        f.create_group("/esim")?;
        f.write_1d("/esim/reference", &esim.reference, &none)?;
        f.write_1d("/esim/last_log", &esim.last_log, &none)?;
        f.write_1d("/esim/last_event_us", &esim.last_event_us, &none)?;
        f.create_group("/writer")?;
        f.write_1d("/writer/ms_map_idx", &self.writer.ms_map_idx, &none)?;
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
        let esim = EsimState {
            frame_index: count("esim_frame_index")?,
            reference: f.read_1d("/esim/reference")?,
            last_log: f.read_1d("/esim/last_log")?,
            last_event_us: f.read_1d("/esim/last_event_us")?,
            last_t_us: int("esim_last_t_us")?,
            initialised: int("esim_initialised")? != 0,
        };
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
            },
            writer: WriterState { events: count("writer_events")?, last_t_us: int("writer_last_t_us")?, ms_map_idx: f.read_1d("/writer/ms_map_idx")? },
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
            },
            writer: WriterState { events: 77, last_t_us: 119_000, ms_map_idx: (0..120).collect() },
        };
        checkpoint.save(&path).unwrap();
        assert_eq!(SimCheckpoint::load(&path).unwrap(), checkpoint);
        assert!(!lear_io::part_path(&path).exists());

        let other = dir.path().join("other.h5");
        let f = H5File::create(&other).unwrap();
        f.set_attr_str("/", "format", "something else").unwrap();
        f.close().unwrap();
        let e = SimCheckpoint::load(&other).unwrap_err().to_string();
        assert!(e.contains("other.h5") && e.contains("something else"), "{e}");
    }
}
