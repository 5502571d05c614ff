//! A whole simulation written to a folder: the resolved settings (`resolved.toml`), the scene
//! (`<name>_scene.toml`), the M3ED files of [`M3edWriter`] and the preview PNG. The one
//! implementation behind `lear simulate` and the Python `lear.simulate`.
//!
//! A run that is stopped or killed goes on where it stopped when it is started again with the
//! same settings: every `checkpoint_every` of wall time (and when stopped) the event loop's
//! state is saved beside the data file's part ([`crate::checkpoint`]); a new run that finds a
//! checkpoint of the same settings reopens the part, cuts off the events written after the
//! checkpoint and continues, and its files hold what an uninterrupted run's hold. The LiDAR
//! sweeps after the event loop (a fifth of the work) are not checkpointed.

use std::cell::Cell;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::checkpoint::{SimCheckpoint, checkpoint_path};
use crate::m3ed_writer::{M3edPaths, M3edWriter, WriteError};
use crate::preview::preview_image;
use crate::scene::Scene;
use crate::sequence::{EventLoopState, EventSink, SimConfig, SimError, simulate_from};
use crate::SimEvent;

/// What [`simulate_to_folder`] wrote and measured.
#[derive(Clone, Debug)]
pub struct FolderOutput {
    /// The M3ED files.
    pub paths: M3edPaths,
    /// The preview PNG, when the sequence has a preview frame.
    pub preview: Option<PathBuf>,
    /// Events written (the left camera's).
    pub events: u64,
    /// Right-camera events written (0 without a right camera).
    pub right_events: u64,
    /// Rendered frames.
    pub frames: u64,
    /// Points of the global map.
    pub map_points: usize,
    /// GT poses.
    pub poses: usize,
    /// Simulated time, µs, of the checkpoint this run went on from (`None`: it started afresh).
    pub resumed_at_us: Option<i64>,
    /// A checkpoint that was found but not gone on from, and why (the run started afresh).
    pub discarded_checkpoint: Option<String>,
}

/// Why [`simulate_to_folder`] wrote no sequence. Files of a stopped or failed run are left
/// under their part names (lear-io), never under the final ones.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// The sequence name is not a plain file-name prefix.
    #[error("sequence name {0:?} must be a plain file-name prefix")]
    Name(String),
    /// A file or folder could not be written.
    #[error("writing {path}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The settings or the scene are invalid, or the simulation failed.
    #[error("simulating")]
    Sim(#[source] SimError),
    /// The M3ED files could not be written.
    #[error("writing the M3ED files")]
    Write(#[source] WriteError),
    /// The progress callback asked to stop.
    #[error("stopped before the end (interrupted)")]
    Stopped,
}

/// Passes events on to the writer and saves a checkpoint every `every`, and once more when
/// `stop` is set, after which it ends the run.
struct CheckpointingSink<'a> {
    writer: &'a mut M3edWriter,
    stop: &'a Cell<bool>,
    /// Set when the sink ended the run for `stop`, its checkpoint saved (any other error is a
    /// failure, a failed checkpoint included).
    stopped: &'a Cell<bool>,
    file: &'a Path,
    settings: &'a str,
    every: Duration,
    last: Instant,
}

impl EventSink for CheckpointingSink<'_> {
    fn push(&mut self, events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        self.writer.push(events)
    }

    fn push_right(&mut self, events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        self.writer.push_right(events)
    }

    fn push_standard_frame(&mut self, t_us: i64, rgb: &[u8]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        self.writer.push_standard_frame(t_us, rgb)
    }

    fn checkpoint_due(&mut self, _t_us: i64) -> bool {
        self.stop.get() || self.last.elapsed() >= self.every
    }

    fn checkpoint(&mut self, state: &EventLoopState) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        let writer = self.writer.checkpoint()?;
        SimCheckpoint { settings: self.settings.to_owned(), event_loop: state.clone(), writer }.save(self.file)?;
        self.last = Instant::now();
        if self.stop.get() {
            self.stopped.set(true);
            return Err("interrupted".into());
        }
        Ok(())
    }
}

/// An error and its causes, `: `-separated.
fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(&format!(": {c}"));
        cause = c.source();
    }
    text
}

/// Whether a checkpoint's state fits a run of `config` (its per-pixel arrays, counters and
/// cameras): what the settings fingerprint cannot promise for a damaged file.
fn fits(c: &SimCheckpoint, config: &SimConfig) -> Result<(), String> {
    let state = &c.event_loop;
    state.check_fits(config)?;
    if state.event_count != c.writer.left.events {
        return Err(format!("its event loop counts {} events, its data file {}", state.event_count, c.writer.left.events));
    }
    match &c.writer.right {
        None if state.right_esim.is_none() => Ok(()),
        Some(right) if state.right_esim.is_some() && right.events == state.right_event_count => Ok(()),
        _ => Err("its right camera's event count does not match its data file's".into()),
    }
}

/// The writer and loop state to go on from, when `file` is a checkpoint of `settings` that fits
/// `config` and whose data part is intact; otherwise `Err` with the reason (`Ok(None)`: there is
/// no checkpoint), and the checkpoint is removed.
fn resume_point(out: &Path, name: &str, description: &str, file: &Path, settings: &str, config: &SimConfig) -> Result<Option<(M3edWriter, EventLoopState)>, String> {
    if !file.exists() {
        return Ok(None);
    }
    let resumed = SimCheckpoint::load(file).map_err(|e| chain(&e)).and_then(|c| {
        if c.settings != settings {
            return Err("it was made with other settings, another scene or another version".into());
        }
        fits(&c, config)?;
        let writer = M3edWriter::resume(out, name, description, &c.writer).map_err(|e| chain(&e))?;
        Ok((writer, c.event_loop))
    });
    if resumed.is_err() {
        // Starting over: a checkpoint left beside the new run's part would not describe it.
        let _ = std::fs::remove_file(file);
    }
    resumed.map(Some)
}

/// Simulates `scene` under `config` into `out` (created if missing) as sequence `name`:
/// `resolved.toml`, `<name>_scene.toml`, `<name>_data.h5`, `<name>_pose_gt.h5`,
/// `<name>_global.pcd`, `<name>_preview.png`, each written atomically. `progress(fraction)`
/// is called as the work goes on; [`ControlFlow::Break`] stops the run after the next frame
/// ([`FolderError::Stopped`]), with a checkpoint saved. A checkpoint is also saved every
/// `checkpoint_every` of wall time; a run that finds one of the same settings goes on from it
/// (module docs).
pub fn simulate_to_folder(
    out: &Path,
    name: &str,
    scene: &Scene,
    config: &SimConfig,
    checkpoint_every: Duration,
    progress: &mut dyn FnMut(f64) -> ControlFlow<()>,
) -> Result<FolderOutput, FolderError> {
    if name.is_empty() || name.contains(['/', '\\']) || name == "." || name == ".." {
        return Err(FolderError::Name(name.to_owned()));
    }
    config.validate().map_err(FolderError::Sim)?;
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| FolderError::Io { path, source }
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    let resolved = out.join("resolved.toml");
    let settings = toml::to_string_pretty(config).map_err(|e| FolderError::Io { path: resolved.clone(), source: std::io::Error::other(e) })?;
    lear_io::write_bytes(&resolved, settings.as_bytes()).map_err(io(&resolved))?;
    let scene_file = out.join(format!("{name}_scene.toml"));
    lear_io::write_bytes(&scene_file, scene.to_toml().as_bytes()).map_err(io(&scene_file))?;

    let description = format!("lear-sim scene {} seed {}", scene.name, config.seed);
    // The program's version too: a resume must not mix two simulators' events.
    let version = env!("CARGO_PKG_VERSION");
    let fingerprint = format!("# lear-sim {version}\n{settings}\n# scene\n{}\n# description\n{description}\n", scene.to_toml());
    let checkpoint_file = checkpoint_path(out, name);
    let resume = resume_point(out, name, &description, &checkpoint_file, &fingerprint, config);
    let discarded_checkpoint = resume.as_ref().err().map(|why| format!("{}: {why}", checkpoint_file.display()));
    let (writer, resume) = match resume.ok().flatten() {
        Some((writer, state)) => (writer, Some(state)),
        None => {
            let writer = M3edWriter::create(out, name, &description).map_err(FolderError::Write)?;
            let writer = if config.right_baseline_m > 0.0 { writer.with_right_camera().map_err(FolderError::Write)? } else { writer };
            (writer, None)
        }
    };
    let mut writer = if config.standard_camera.enabled() { writer.with_standard_camera(config.width, config.height) } else { writer };
    let resumed_at_us = resume.as_ref().map(|state| state.t_us);
    let (stop, stopped) = (Cell::new(false), Cell::new(false));
    let sequence = {
        let mut sink = CheckpointingSink {
            writer: &mut writer,
            stop: &stop,
            stopped: &stopped,
            file: &checkpoint_file,
            settings: &fingerprint,
            every: checkpoint_every,
            last: Instant::now(),
        };
        let mut report = |fraction: f64| {
            if progress(fraction).is_break() {
                stop.set(true);
            }
        };
        simulate_from(scene, config, resume, &mut sink, &mut report)
    };
    let sequence = match sequence {
        Err(_) if stopped.get() => return Err(FolderError::Stopped),
        Err(e) => return Err(FolderError::Sim(e)),
        Ok(_) if stop.get() => return Err(FolderError::Stopped),
        Ok(s) => s,
    };
    // The checkpoint goes before the files are finished: a run killed while finishing them
    // starts over rather than resuming into a part file that already holds more than columns.
    lear_io::remove_if_present(&checkpoint_file).map_err(io(&checkpoint_file))?;
    let paths = writer.finish(&sequence).map_err(FolderError::Write)?;
    let preview = match preview_image(&sequence) {
        Some(image) => {
            let png = out.join(format!("{name}_preview.png"));
            lear_io::write_with(&png, |part| image.save(part).map_err(std::io::Error::other)).map_err(io(&png))?;
            Some(png)
        }
        None => None,
    };
    Ok(FolderOutput {
        paths,
        preview,
        events: sequence.event_count,
        right_events: sequence.right_event_count,
        frames: sequence.frame_count as u64,
        map_points: sequence.map.len(),
        poses: sequence.ts_us.len(),
        resumed_at_us,
        discarded_checkpoint,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lidar::LidarConfig;
    use crate::presets::preset;

    fn tiny() -> SimConfig {
        let lidar = LidarConfig { beams: 8, columns: 64, ..LidarConfig::default() };
        SimConfig { seconds: 0.3, width: 64, height: 48, lidar, ..SimConfig::default() }
    }

    #[test]
    fn a_folder_gets_every_file_and_a_stopped_run_none_under_its_final_name() {
        let dir = tempfile::tempdir().unwrap();
        let scene = preset("indoor", 1).unwrap();
        let out = simulate_to_folder(dir.path(), "seq", &scene, &tiny(), Duration::MAX, &mut |_| ControlFlow::Continue(())).unwrap();
        for path in [&out.paths.data, &out.paths.pose_gt, &out.paths.global_map] {
            assert!(path.is_file(), "{}", path.display());
        }
        assert!(dir.path().join("resolved.toml").is_file() && dir.path().join("seq_scene.toml").is_file());
        assert!(out.events > 0 && out.poses == 4 && out.map_points > 0);

        let stopped = tempfile::tempdir().unwrap();
        let mut calls = 0;
        let err = simulate_to_folder(stopped.path(), "seq", &scene, &tiny(), Duration::MAX, &mut |_| {
            calls += 1;
            if calls > 2 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
        })
        .unwrap_err();
        assert!(matches!(err, FolderError::Stopped), "{err}");
        let names: Vec<String> = std::fs::read_dir(stopped.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        assert!(!names.iter().any(|n| n.ends_with("_data.h5") || n.ends_with("_pose_gt.h5") || n.ends_with("_global.pcd")), "{names:?}");
        assert!(matches!(simulate_to_folder(stopped.path(), "a/b", &scene, &tiny(), Duration::MAX, &mut |_| ControlFlow::Continue(())), Err(FolderError::Name(_))));
    }

    /// Everything a reader sees of a sequence: each camera's event columns and `ms_map_idx`,
    /// and the bytes of the pose file and the map.
    fn contents(paths: &M3edPaths) -> Vec<String> {
        let f = lear_h5::H5File::open(&paths.data).unwrap();
        let mut out = Vec::new();
        for camera in ["left", "right"].into_iter().filter(|c| f.exists(&format!("/prophesee/{c}"))) {
            let column = format!("/prophesee/{camera}");
            out.push(format!("{camera} x {:?}", f.read_1d::<u16>(&format!("{column}/x")).unwrap()));
            out.push(format!("{camera} y {:?}", f.read_1d::<u16>(&format!("{column}/y")).unwrap()));
            out.push(format!("{camera} t {:?}", f.read_1d::<i64>(&format!("{column}/t")).unwrap()));
            out.push(format!("{camera} p {:?}", f.read_1d::<i8>(&format!("{column}/p")).unwrap()));
            out.push(format!("{camera} ms {:?}", f.read_1d::<u64>(&format!("{column}/ms_map_idx")).unwrap()));
        }
        if f.exists("/ovc") {
            let frames = f.shape("/ovc/rgb/data").unwrap()[0];
            out.push(format!("ovc rgb {:?}", f.read_rows::<u8>("/ovc/rgb/data", 0, frames).unwrap()));
            out.push(format!("ovc ts {:?}", f.read_1d::<i64>("/ovc/ts").unwrap()));
            out.push(format!("ovc index {:?}", f.read_1d::<u64>("/ovc/ts_map_prophesee_left_t").unwrap()));
        }
        out.push(format!("{:?}", std::fs::read(&paths.pose_gt).unwrap()));
        out.push(format!("{:?}", std::fs::read(&paths.global_map).unwrap()));
        out
    }

    #[test]
    fn a_stopped_run_goes_on_from_its_checkpoint_to_the_files_of_an_uninterrupted_one() {
        let scene = preset("indoor", 2).unwrap();
        // Stereo, with noise and a standard camera: every piece of state a resume must restore,
        // and the frames made after the event loop.
        let standard_camera = crate::StandardCameraConfig { rate_hz: 25.0, ..Default::default() };
        let config = SimConfig { seed: 2, esim: crate::EsimConfig::default().with_noise(), right_baseline_m: 0.2, standard_camera, ..tiny() };
        let whole = tempfile::tempdir().unwrap();
        let uninterrupted = simulate_to_folder(whole.path(), "seq", &scene, &config, Duration::MAX, &mut |_| ControlFlow::Continue(())).unwrap();
        assert!(uninterrupted.resumed_at_us.is_none() && !checkpoint_path(whole.path(), "seq").exists());
        assert!(contents(&uninterrupted.paths).iter().any(|c| c.starts_with("right t [")), "no right camera written");
        assert!(contents(&uninterrupted.paths).iter().any(|c| c.starts_with("ovc rgb [")), "no standard camera written");

        // Stopped twice, at different points, with a checkpoint after every frame; then finished.
        let dir = tempfile::tempdir().unwrap();
        let mut resumed = Vec::new();
        for stop_after in [3, 9, usize::MAX] {
            let mut calls = 0;
            let run = simulate_to_folder(dir.path(), "seq", &scene, &config, Duration::ZERO, &mut |_| {
                calls += 1;
                if calls > stop_after { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
            });
            match run {
                Err(FolderError::Stopped) => assert!(checkpoint_path(dir.path(), "seq").is_file()),
                Ok(out) => {
                    resumed.push(out.resumed_at_us);
                    assert!(contents(&out.paths) == contents(&uninterrupted.paths), "the resumed run's files differ");
                    assert_eq!((out.events, out.frames), (uninterrupted.events, uninterrupted.frames));
                }
                Err(e) => panic!("{e}"),
            }
        }
        assert!(matches!(resumed.as_slice(), [Some(t)] if *t > 0), "{resumed:?}");
        assert!(!checkpoint_path(dir.path(), "seq").exists());

        // A data part whose events are not the checkpoint's (a torn file) is not gone on from.
        let torn = tempfile::tempdir().unwrap();
        let mut calls = 0;
        let stopped = simulate_to_folder(torn.path(), "seq", &scene, &config, Duration::ZERO, &mut |_| {
            calls += 1;
            if calls > 5 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
        });
        assert!(matches!(stopped, Err(FolderError::Stopped)));
        {
            let part = lear_io::part_path(&M3edPaths::new(torn.path(), "seq").data);
            let f = lear_h5::H5File::open_rw(&part).unwrap();
            let n = f.len_1d("/prophesee/left/x").unwrap();
            let mut x = f.resume_appendable::<u16>("/prophesee/left/x", &[], 0).unwrap();
            x.append(&vec![7u16; n]).unwrap();
        }
        let redone = simulate_to_folder(torn.path(), "seq", &scene, &config, Duration::MAX, &mut |_| ControlFlow::Continue(())).unwrap();
        assert!(redone.resumed_at_us.is_none(), "a torn data file was gone on from");
        assert!(redone.discarded_checkpoint.as_ref().is_some_and(|why| why.contains("CRC-32")), "{:?}", redone.discarded_checkpoint);
        assert!(contents(&redone.paths) == contents(&uninterrupted.paths), "the redone run's files differ");

        // A checkpoint of other settings is not gone on from: the run starts afresh.
        let other = tempfile::tempdir().unwrap();
        let mut calls = 0;
        let stopped = simulate_to_folder(other.path(), "seq", &scene, &SimConfig { seed: 3, ..config.clone() }, Duration::ZERO, &mut |_| {
            calls += 1;
            if calls > 3 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
        });
        assert!(matches!(stopped, Err(FolderError::Stopped)));
        let fresh = simulate_to_folder(other.path(), "seq", &scene, &config, Duration::MAX, &mut |_| ControlFlow::Continue(())).unwrap();
        assert!(fresh.resumed_at_us.is_none());
        assert!(contents(&fresh.paths) == contents(&uninterrupted.paths), "the fresh run's files differ");
    }
}
