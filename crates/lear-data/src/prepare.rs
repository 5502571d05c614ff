//! `lear prepare`'s work on one sequence: every frame of a [`FrameSource`] built in parallel and
//! stored in the prepared format ([`crate::prepared`]), resumable after a kill.
//!
//! The frames built are the source's [`FrameSource::frame_indices`] (M3ED: GT poses 1..=N−2,
//! as the official `event2frame.py`). A frame that cannot
//! be built (no events in its window, a pose past the event stream) is recorded with its reason
//! and the others go on. Finished frames are files of their own until the sequence is packed,
//! so a rerun after `kill -9` builds only what is missing and packs the same file an
//! uninterrupted run packs.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;

use crate::error::{DataError, Result, io_err};
use crate::event_frame::EventFrameOptions;
use crate::frame::{FrameSource, M3edFrames};
use crate::local_map::MapRange;
use crate::m3ed::{Camera, M3edFiles, M3edSequence};
use crate::prepared::{self, PreparedMeta, PreparedSequence};

/// Settings of a preparation run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrepareOptions {
    /// The camera whose frames are built.
    pub camera: Camera,
    /// The local-map crop.
    pub range: MapRange,
    /// How event frames are made.
    pub events: EventFrameOptions,
    /// Worker threads (0 = all cores).
    pub threads: usize,
}

/// What a preparation run did to one sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct PrepareReport {
    /// The prepared file.
    pub out: PathBuf,
    /// Frames in the file.
    pub frames: usize,
    /// Frames built and written by this run (the rest came from an earlier, interrupted run,
    /// or the file was already complete); skipped frames are not counted.
    pub built: usize,
    /// Frames that could not be built: (GT index, reason).
    pub skipped: Vec<(usize, String)>,
    /// Whether the sequence file existed already and was left alone.
    pub already_done: bool,
    /// Wall time, seconds.
    pub seconds: f64,
}

fn part_path(dir: &Path, n: usize) -> PathBuf {
    dir.join(format!("frame_{n:05}.h5"))
}

fn skip_path(dir: &Path, n: usize) -> PathBuf {
    dir.join(format!("skip_{n:05}.txt"))
}

/// The report of a sequence whose prepared file in `out_dir` is already complete, if it is.
pub fn already_prepared(out_dir: &Path, sequence: &str, camera: Camera) -> Option<PrepareReport> {
    let out = out_dir.join(prepared::file_name(sequence, camera));
    let done = PreparedSequence::open(&out).ok()?;
    let skipped = done.skipped.iter().filter_map(|l| parse_skip_line(l)).collect();
    Some(PrepareReport { frames: done.len(), out, built: 0, skipped, already_done: true, seconds: 0.0 })
}

/// Prepares one M3ED-layout sequence into `out_dir` (see [`prepare`]).
pub fn prepare_m3ed(files: &M3edFiles, out_dir: &Path, opts: &PrepareOptions, progress: &(dyn Fn(usize, usize) + Sync)) -> Result<PrepareReport> {
    if let Some(done) = already_prepared(out_dir, &files.sequence, opts.camera) {
        return Ok(done);
    }
    let sequence = M3edSequence::open(files.clone(), opts.camera)?;
    prepare(&M3edFrames::new(sequence, opts.range, opts.events), out_dir, opts.threads, progress)
}

/// Prepares the frames of `source` into `out_dir` with `threads` workers (0 = all cores).
/// `progress(frames_done, frames_total)` is called as frames finish (from worker threads).
pub fn prepare(frames: &dyn FrameSource, out_dir: &Path, threads: usize, progress: &(dyn Fn(usize, usize) + Sync)) -> Result<PrepareReport> {
    let start = Instant::now();
    let (name, camera) = (frames.sequence_name().to_owned(), frames.camera_side());
    if let Some(done) = already_prepared(out_dir, &name, camera) {
        return Ok(done);
    }
    std::fs::create_dir_all(out_dir).map_err(io_err("create the folder", out_dir))?;
    let out = out_dir.join(prepared::file_name(&name, camera));
    let parts_dir = out_dir.join(format!("{name}_{}.parts", camera.name()));
    std::fs::create_dir_all(&parts_dir).map_err(io_err("create the folder", &parts_dir))?;
    // Frames a killed run was writing: rebuilt below, their parts removed first.
    lear_io::remove_stale_parts(&parts_dir).map_err(io_err("clean", &parts_dir))?;

    let todo = frames.frame_indices();
    let total = todo.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let build = |n: usize| -> Result<bool> {
        let (part, skip) = (part_path(&parts_dir, n), skip_path(&parts_dir, n));
        // Only frames written now count as built; a frame that cannot be built is recorded.
        let built = if part.is_file() || skip.is_file() {
            false
        } else {
            match frames.frame(n) {
                Ok((frame, stats)) => {
                    prepared::write_part(&part, &frame, stats.window_events, stats.filtered_events)?;
                    true
                }
                Err(e @ (DataError::Frame { .. } | DataError::Events(_))) => {
                    lear_io::write_bytes(&skip, e.to_string().as_bytes()).map_err(io_err("write", &skip))?;
                    false
                }
                Err(e) => return Err(e),
            }
        };
        progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1, total);
        Ok(built)
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| DataError::Invalid { path: out.clone(), what: format!("cannot start {threads} threads: {e}") })?;
    // One frame per job: frames differ several-fold in events (and so in time), and rayon's
    // default splitting hands each thread a few long runs of frames, so one thread could be left
    // with the heavy end of the sequence while the other idles.
    let built: Vec<bool> =
        pool.install(|| todo.par_iter().with_max_len(1).map(|&n| build(n)).collect::<Result<Vec<bool>>>())?;

    let mut parts = Vec::new();
    let mut skipped = Vec::new();
    for &n in &todo {
        let part = part_path(&parts_dir, n);
        if part.is_file() {
            parts.push((n, part));
        } else {
            let why = std::fs::read_to_string(skip_path(&parts_dir, n)).map_err(io_err("read", skip_path(&parts_dir, n)))?;
            skipped.push((n, why.trim().to_owned()));
        }
    }
    let events = frames.event_options();
    let meta = PreparedMeta {
        sequence: name,
        camera,
        range: frames.range_name(),
        source: frames.source(),
        // An RGB camera's frames use no event window.
        window_us: if camera == Camera::Rgb { 0 } else { events.window_us },
        filter_us: if camera == Camera::Rgb { 0 } else { events.threshold_us() },
        half_resolution: events.half_resolution,
        pose_count: frames.pose_count(),
    };
    prepared::pack(&out, &meta, &parts, &skipped)?;
    std::fs::remove_dir_all(&parts_dir).map_err(io_err("remove", &parts_dir))?;
    Ok(PrepareReport {
        out,
        frames: parts.len(),
        built: built.iter().filter(|&&b| b).count(),
        skipped,
        already_done: false,
        seconds: start.elapsed().as_secs_f64(),
    })
}

fn parse_skip_line(line: &str) -> Option<(usize, String)> {
    let (n, why) = line.split_once(": ")?;
    Some((n.parse().ok()?, why.to_owned()))
}
