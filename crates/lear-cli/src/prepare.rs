//! `lear prepare m3ed|dsec|mvsec|official SRC --out DIR`: every GT pose of every sequence under `SRC` turned into a
//! prepared frame (local map + LEAR event frame), in parallel and resumable (lear-data's
//! `prepare` and `prepared` modules). A sequence or frame that cannot be read is reported and
//! the others go on; the command fails at the end if any sequence failed.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use lear_data::dsec::{DsecFiles, DsecFrames};
use lear_data::{Camera, DataError, EventFrameOptions, M3edFiles, MapRange, PrepareOptions, PrepareReport, prepare, prepare_m3ed};

/// The source layouts `lear prepare` reads.
#[derive(clap::Subcommand, Debug)]
pub enum PrepareCommand {
    /// M3ED-layout sequences (`<seq>_data.h5`, `<seq>_pose_gt.h5`, `<seq>_global.pcd`), as M3ED
    /// ships them and `lear simulate` writes them.
    M3ed(PrepareArgs),
    /// DSEC sequence folders (`events/left/events.h5`, `rectify_map.h5`, `disparity/event/*.png`,
    /// `calibration/cam_to_cam.yaml`): the event-disparity point cloud is the map (§7.3).
    Dsec(DsecArgs),
    /// Data already prepared by the official tools (`generated_PoseTracking/{platform}`:
    /// `local_maps/point_cloud_%05d.h5`, `event_frames_<repr>/<camera>/event_frame_%05d.npy`,
    /// the copied `<seq>_pose_gt.h5`), converted without recomputing anything.
    Official(OfficialArgs),
    /// MVSEC sequences (`<seq>_data.hdf5` events and Velodyne scans, `<seq>_gt.hdf5` odometry):
    /// fisheye-undistorted event frames, local maps from the accumulated scans (§7.4).
    Mvsec(MvsecArgs),
}

/// The MVSEC calibrations this build knows (MVSEC's hdf5 files do not carry one).
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum MvsecCalibration {
    /// MVSEC's published indoor_flying left-DAVIS calibration (Kalibr equidistant, T_cam0_lidar).
    IndoorFlying,
}

/// The output flags every source shares.
#[derive(clap::Args, Debug)]
pub struct OutputArgs {
    /// Output folder: one `<seq>_<camera>.h5` per sequence.
    #[arg(long)]
    out: PathBuf,
    /// Worker threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

/// Flags of `lear prepare mvsec`.
#[derive(clap::Args, Debug)]
pub struct MvsecArgs {
    /// A folder holding `<seq>_data.hdf5` and `<seq>_gt.hdf5`.
    src: PathBuf,
    /// The scene's calibration (required: it is not in the files).
    #[arg(long, value_enum)]
    calibration: MvsecCalibration,
    /// Event window before each odometry pose, µs.
    #[arg(long, default_value_t = 100_000)]
    window_us: i64,
    #[command(flatten)]
    output: OutputArgs,
}

/// Flags of `lear prepare official`.
#[derive(clap::Args, Debug)]
pub struct OfficialArgs {
    /// The folder holding the sequence folders (`generated_PoseTracking/{platform}`).
    root: PathBuf,
    /// The sequence (a folder of ROOT).
    #[arg(long)]
    sequence: String,
    /// The event-frame representation (the folder `event_frames_<repr>`).
    #[arg(long, default_value = "ours_denoise_stc_trail_pre_100000_half")]
    repr: String,
    /// Camera: left or right.
    #[arg(long, default_value = "left")]
    camera: Camera,
    /// The sequence's M3ED `<seq>_data.h5`, for the intrinsics (and the right camera's
    /// extrinsic); halved for a `_half` representation.
    #[arg(long, conflicts_with = "intrinsics")]
    data_h5: Option<PathBuf>,
    /// Full-resolution intrinsics fx,fy,cx,cy instead of --data-h5 (left camera only).
    #[arg(long)]
    intrinsics: Option<String>,
    #[command(flatten)]
    output: OutputArgs,
}

/// Flags of `lear prepare dsec`.
#[derive(clap::Args, Debug)]
pub struct DsecArgs {
    /// A DSEC sequence folder, or a folder of them.
    src: PathBuf,
    /// Event window before each disparity timestamp, µs.
    #[arg(long, default_value_t = 100_000)]
    window_us: i64,
    /// Camera: left (the event camera) or rgb (the left RGB camera's images at the disparity
    /// timestamps, half size, with the image-disparity maps as the map: `DatasetDSECRGB`).
    #[arg(long, default_value = "left")]
    camera: Camera,
    #[command(flatten)]
    output: OutputArgs,
}

/// Flags of `lear prepare m3ed`.
#[derive(clap::Args, Debug)]
pub struct PrepareArgs {
    /// A sequence folder, or a folder whose subfolders (up to two levels deep) hold sequences.
    src: PathBuf,
    #[command(flatten)]
    output: OutputArgs,
    /// Camera: left or right (event frames), or rgb (the OVC RGB camera's frames at the GT
    /// poses, `<seq>_rgb.h5`, for the RGB peer; half size like the event frames).
    #[arg(long, default_value = "left")]
    camera: Camera,
    /// Local-map crop (lear-reference.md §7.1): indoor (x < 10 m, |y| < 5 m) or outdoor (100, 25).
    #[arg(long, default_value = "indoor")]
    range: MapRange,
    /// Event window before each GT pose, µs.
    #[arg(long, default_value_t = 100_000)]
    window_us: i64,
}

/// Every sequence (folder, name) at or below `src` (two levels) with a `<seq>_data.h5`, sorted.
fn find_sequences(src: &Path) -> anyhow::Result<Vec<(PathBuf, String)>> {
    let names_in = |dir: &Path| -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| e.file_name().to_str()?.strip_suffix("_data.h5").map(str::to_owned))
            .collect();
        names.sort();
        names
    };
    let mut dirs = vec![src.to_path_buf()];
    let mut found = Vec::new();
    for _depth in 0..3 {
        let mut next = Vec::new();
        for d in dirs {
            let names = names_in(&d);
            if names.is_empty() {
                if let Ok(entries) = std::fs::read_dir(&d) {
                    next.extend(entries.flatten().map(|e| e.path()).filter(|p| p.is_dir()));
                }
            } else {
                found.extend(names.into_iter().map(|n| (d.clone(), n)));
            }
        }
        dirs = next;
    }
    found.sort();
    if found.is_empty() {
        bail!("{}: no `<seq>_data.h5` in it or in its subfolders (M3ED layout)", src.display());
    }
    Ok(found)
}

/// The event-frame options of a `--window-us`, checked.
fn event_options(window_us: i64, half_resolution: bool) -> anyhow::Result<EventFrameOptions> {
    if window_us <= 0 {
        bail!("--window-us must be positive, got {window_us} µs");
    }
    Ok(EventFrameOptions { window_us, half_resolution, ..EventFrameOptions::default() })
}

fn bar(name: &str) -> anyhow::Result<ProgressBar> {
    let bar = if std::io::stderr().is_terminal() {
        ProgressBar::new(0).with_style(ProgressStyle::with_template("{msg} {bar:30} {pos}/{len} frames, {per_sec}, eta {eta}")?)
    } else {
        ProgressBar::hidden()
    };
    bar.set_message(name.to_owned());
    Ok(bar)
}

/// Tallies the sequences of one run: what was built, what failed.
#[derive(Default)]
struct Tally {
    frames: usize,
    seconds: f64,
    failed: Vec<String>,
}

impl Tally {
    /// Prints one sequence's outcome.
    fn add(&mut self, name: &str, result: Result<PrepareReport, DataError>) {
        let r = match result {
            Ok(r) => r,
            Err(e) => {
                eprintln!("skipped sequence {name}: {e}");
                self.failed.push(name.to_owned());
                return;
            }
        };
        for (n, why) in &r.skipped {
            eprintln!("{name}: skipped frame {n}: {why}");
        }
        if r.already_done {
            println!("{name}: already prepared ({} frames) in {}", r.frames, r.out.display());
            return;
        }
        let rate = r.built as f64 / r.seconds.max(1e-9);
        println!(
            "{name}: {} frames ({} built now, {} skipped) in {:.1} s ({rate:.1} frames/s) -> {}",
            r.frames,
            r.built,
            r.skipped.len(),
            r.seconds,
            r.out.display()
        );
        self.frames += r.built;
        self.seconds += r.seconds;
    }

    fn finish(self, total: usize) -> anyhow::Result<()> {
        if self.frames > 0 {
            println!("built {} frames in {:.1} s: {:.1} frames/s", self.frames, self.seconds, self.frames as f64 / self.seconds.max(1e-9));
        }
        if !self.failed.is_empty() {
            bail!("{} of {total} sequences could not be prepared: {}", self.failed.len(), self.failed.join(", "));
        }
        Ok(())
    }
}

/// Runs `prepare` on one source with a progress bar.
fn with_bar(name: &str, work: impl FnOnce(&(dyn Fn(usize, usize) + Sync)) -> Result<PrepareReport, DataError>) -> anyhow::Result<Result<PrepareReport, DataError>> {
    let bar = bar(name)?;
    let result = work(&|done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    Ok(result)
}

fn run_m3ed(a: PrepareArgs) -> anyhow::Result<()> {
    let opts = PrepareOptions { camera: a.camera, range: a.range, events: event_options(a.window_us, true)?, threads: a.output.threads };
    let sequences = find_sequences(&a.src)?;
    let mut tally = Tally::default();
    for (dir, name) in &sequences {
        // The three files must exist before any work starts (a clear message per file).
        let result = match M3edFiles::named(dir, name) {
            Ok(files) => with_bar(name, |progress| prepare_m3ed(&files, &a.output.out, &opts, progress))?,
            Err(e) => Err(e),
        };
        tally.add(name, result);
    }
    tally.finish(sequences.len())
}

fn run_dsec(a: DsecArgs) -> anyhow::Result<()> {
    // Event frames at full size; the RGB camera's at half size (§7.3).
    let events = event_options(a.window_us, a.camera == Camera::Rgb)?;
    let is_seq = |d: &Path| d.join("events/left").is_dir() || d.join("calibration/cam_to_cam.yaml").is_file();
    let mut dirs: Vec<PathBuf> = if is_seq(&a.src) {
        vec![a.src.clone()]
    } else {
        std::fs::read_dir(&a.src)
            .with_context(|| format!("listing {}", a.src.display()))?
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.is_dir() && is_seq(p))
            .collect()
    };
    dirs.sort();
    if dirs.is_empty() {
        bail!("{}: no DSEC sequence folder (events/left/events.h5) in it or below it", a.src.display());
    }
    let mut tally = Tally::default();
    for dir in &dirs {
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let result = match DsecFiles::in_dir(dir).and_then(|f| DsecFrames::open_camera(f, events, a.camera)) {
            Ok(source) => with_bar(&name, |progress| prepare(&source, &a.output.out, a.output.threads, progress))?,
            Err(e) => Err(e),
        };
        tally.add(&name, result);
    }
    tally.finish(dirs.len())
}

fn run_official(a: OfficialArgs) -> anyhow::Result<()> {
    if a.camera == Camera::Rgb {
        bail!("--camera rgb: the official layout holds event frames only");
    }
    let scale = if a.repr.ends_with("_half") { 0.5 } else { 1.0 };
    let (k, cam_from_left) = match (&a.data_h5, &a.intrinsics) {
        (Some(path), _) => {
            let f = lear_h5::H5File::open(path)?;
            let calib = lear_data::m3ed::read_camera_calib(&f, a.camera)?;
            (calib.intrinsics, calib.left_from_cam.inverse())
        }
        (None, Some(text)) => {
            if a.camera != Camera::Left {
                bail!("--camera right needs --data-h5 (the right camera's extrinsic is read from it)");
            }
            let v: Vec<f64> = text.split(',').map(|s| s.trim().parse()).collect::<Result<_, _>>().with_context(|| format!("--intrinsics {text:?}"))?;
            let k: [f64; 4] = v.as_slice().try_into().map_err(|_| anyhow::anyhow!("--intrinsics needs fx,fy,cx,cy"))?;
            (k, nalgebra::Isometry3::identity())
        }
        (None, None) => bail!("give the intrinsics: --data-h5 <seq>_data.h5 or --intrinsics fx,fy,cx,cy"),
    };
    // The frames' size is the first event frame's.
    let first = a.root.join(&a.sequence).join(format!("event_frames_{}", a.repr)).join(a.camera.name()).join("event_frame_00000.npy");
    let f0 = lear_data::official::read_event_frame_npy(&first)?;
    let camera = lear_geom::PinholeCamera::new(k[0] * scale, k[1] * scale, k[2] * scale, k[3] * scale, f0.width, f0.height);
    let source = lear_data::official::OfficialFrames::open(&a.root, &a.sequence, &a.repr, a.camera, camera, cam_from_left)?;
    let mut tally = Tally::default();
    let result = with_bar(&a.sequence, |progress| prepare(&source, &a.output.out, a.output.threads, progress))?;
    tally.add(&a.sequence, result);
    tally.finish(1)
}

fn run_mvsec(a: MvsecArgs) -> anyhow::Result<()> {
    let events = event_options(a.window_us, false)?;
    let calib = match a.calibration {
        MvsecCalibration::IndoorFlying => lear_data::mvsec::MvsecCalib::indoor_flying(),
    };
    let files = lear_data::mvsec::MvsecFiles::in_dir(&a.src)?;
    let name = files.sequence.clone();
    let mut tally = Tally::default();
    let result = match lear_data::mvsec::MvsecFrames::open(files, calib, events) {
        Ok(source) => {
            if !source.skipped_scans.is_empty() {
                tracing::warn!(
                    "{name}: {} Velodyne scans are more than {} s from every odometry pose and are left out of the map: {:?}",
                    source.skipped_scans.len(),
                    lear_data::mvsec::MAX_SCAN_GAP_S,
                    source.skipped_scans
                );
            }
            with_bar(&name, |progress| prepare(&source, &a.output.out, a.output.threads, progress))?
        }
        Err(e) => Err(e),
    };
    tally.add(&name, result);
    tally.finish(1)
}

/// Runs `lear prepare`.
pub fn run(cmd: PrepareCommand) -> anyhow::Result<()> {
    match cmd {
        PrepareCommand::M3ed(a) => run_m3ed(a),
        PrepareCommand::Dsec(a) => run_dsec(a),
        PrepareCommand::Official(a) => run_official(a),
        PrepareCommand::Mvsec(a) => run_mvsec(a),
    }
}
