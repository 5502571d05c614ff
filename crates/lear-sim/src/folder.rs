//! A whole simulation written to a folder: the resolved settings (`resolved.toml`), the scene
//! (`<name>_scene.toml`), the M3ED files of [`M3edWriter`] and the preview PNG. The one
//! implementation behind `lear simulate` and the Python `lear.simulate`.

use std::cell::Cell;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use crate::m3ed_writer::{M3edPaths, M3edWriter, WriteError};
use crate::preview::preview_image;
use crate::scene::Scene;
use crate::sequence::{EventSink, SimConfig, SimError, simulate};
use crate::SimEvent;

/// What [`simulate_to_folder`] wrote and measured.
#[derive(Clone, Debug)]
pub struct FolderOutput {
    /// The M3ED files.
    pub paths: M3edPaths,
    /// The preview PNG, when the sequence has a preview frame.
    pub preview: Option<PathBuf>,
    /// Events written.
    pub events: u64,
    /// Rendered frames.
    pub frames: u64,
    /// Points of the global map.
    pub map_points: usize,
    /// GT poses.
    pub poses: usize,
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

/// Passes events on to the writer until `stop` is set.
struct StoppableSink<'a> {
    writer: &'a mut M3edWriter,
    stop: &'a Cell<bool>,
}

impl EventSink for StoppableSink<'_> {
    fn push(&mut self, events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        if self.stop.get() {
            return Err("interrupted".into());
        }
        self.writer.push(events)
    }
}

/// Simulates `scene` under `config` into `out` (created if missing) as sequence `name`:
/// `resolved.toml`, `<name>_scene.toml`, `<name>_data.h5`, `<name>_pose_gt.h5`,
/// `<name>_global.pcd`, `<name>_preview.png`, each written atomically. `progress(fraction)`
/// is called as the work goes on; [`ControlFlow::Break`] stops the run at the next batch of
/// events ([`FolderError::Stopped`]).
pub fn simulate_to_folder(
    out: &Path,
    name: &str,
    scene: &Scene,
    config: &SimConfig,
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
    let mut writer = M3edWriter::create(out, name, &description).map_err(FolderError::Write)?;
    let stop = Cell::new(false);
    let sequence = {
        let mut sink = StoppableSink { writer: &mut writer, stop: &stop };
        let mut report = |fraction: f64| {
            if progress(fraction).is_break() {
                stop.set(true);
            }
        };
        simulate(scene, config, &mut sink, &mut report)
    };
    let sequence = match sequence {
        Err(_) if stop.get() => return Err(FolderError::Stopped),
        Err(e) => return Err(FolderError::Sim(e)),
        Ok(_) if stop.get() => return Err(FolderError::Stopped),
        Ok(s) => s,
    };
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
        frames: sequence.frame_count as u64,
        map_points: sequence.map.len(),
        poses: sequence.ts_us.len(),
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
        let out = simulate_to_folder(dir.path(), "seq", &scene, &tiny(), &mut |_| ControlFlow::Continue(())).unwrap();
        for path in [&out.paths.data, &out.paths.pose_gt, &out.paths.global_map] {
            assert!(path.is_file(), "{}", path.display());
        }
        assert!(dir.path().join("resolved.toml").is_file() && dir.path().join("seq_scene.toml").is_file());
        assert!(out.events > 0 && out.poses == 4 && out.map_points > 0);

        let stopped = tempfile::tempdir().unwrap();
        let mut calls = 0;
        let err = simulate_to_folder(stopped.path(), "seq", &scene, &tiny(), &mut |_| {
            calls += 1;
            if calls > 2 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
        })
        .unwrap_err();
        assert!(matches!(err, FolderError::Stopped), "{err}");
        let names: Vec<String> = std::fs::read_dir(stopped.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        assert!(!names.iter().any(|n| n.ends_with("_data.h5") || n.ends_with("_pose_gt.h5") || n.ends_with("_global.pcd")), "{names:?}");
        assert!(matches!(simulate_to_folder(stopped.path(), "a/b", &scene, &tiny(), &mut |_| ControlFlow::Continue(())), Err(FolderError::Name(_))));
    }
}
