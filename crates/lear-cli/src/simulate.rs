//! `lear simulate`: a synthetic sequence in the M3ED layout (lear-sim; data-formats.md §1, §5).
//!
//! Writes `<seq>_data.h5`, `<seq>_pose_gt.h5`, `<seq>_global.pcd`, `<seq>_scene.toml` (the scene
//! that was simulated), `<seq>_preview.png` and `resolved.toml` (the settings) into `--out`.
//! Precedence: defaults < `--config` file < flags. A run killed or stopped part-way goes on from
//! its last checkpoint when started again with the same settings (lear-sim's `folder` docs).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use lear_sim::{Scene, SimConfig, preset, simulate_to_folder};

/// Flags of `lear simulate`.
#[derive(clap::Args, Debug)]
pub struct SimulateArgs {
    /// Scene preset: indoor, corridor, outdoor or forest (varied by --seed).
    #[arg(long, default_value = "indoor")]
    preset: String,
    /// A TOML scene file to simulate instead of the preset (see lear-sim's `scene` docs).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Sequence length, s [default: 20].
    #[arg(long)]
    seconds: Option<f64>,
    /// Seed of the scene variant, trajectory, thresholds, noise and LiDAR [default: 0].
    #[arg(long)]
    seed: Option<u64>,
    /// Event-camera width, px [default: 1280].
    #[arg(long)]
    width: Option<usize>,
    /// Event-camera height, px [default: 720].
    #[arg(long)]
    height: Option<usize>,
    /// A second, right event camera this many metres to the right of the left one (M3ED's
    /// stereo layout, `/prophesee/right`) [default: 0, the left camera only].
    #[arg(long)]
    right_baseline_m: Option<f64>,
    /// Add shot (1 Hz) and leak (0.1 Hz) noise per pixel.
    #[arg(long)]
    noise: bool,
    /// A standard (frame) camera beside the event camera at this frame rate, Hz (M3ED's OVC RGB
    /// camera, `/ovc/rgb`; its other settings: `[standard_camera]` of `--config`) [default: none].
    #[arg(long)]
    standard_camera_hz: Option<f64>,
    /// The rig in low light, a twentieth of the light: the event camera's log floor raised
    /// (dark surfaces fire fewer events) with 5 Hz background noise; the standard camera at gain
    /// 20 with a 20 ms exposure.
    #[arg(long)]
    low_light: bool,
    /// TOML file of simulator settings (the keys of `resolved.toml`); flags override it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Sequence name, the prefix of the files [default: sim_<preset>_<seed>].
    #[arg(long)]
    name: Option<String>,
    /// Wall time between checkpoints, s: a killed run started again loses at most this much.
    #[arg(long, default_value_t = 30.0, value_parser = seconds_arg)]
    checkpoint_every_s: f64,
}

fn seconds_arg(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("{text:?} is not a duration in seconds (a number ≥ 0)")),
    }
}

fn read_config(path: Option<&Path>) -> anyhow::Result<SimConfig> {
    let Some(path) = path else { return Ok(SimConfig::default()) };
    let text = std::fs::read_to_string(path).with_context(|| format!("reading simulator settings {}", path.display()))?;
    toml::from_str(&text).with_context(|| format!("parsing simulator settings {}", path.display()))
}

/// Runs `lear simulate`.
pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    let mut config = read_config(args.config.as_deref())?;
    if let Some(v) = args.seconds {
        config.seconds = v;
    }
    if let Some(v) = args.seed {
        config.seed = v;
    }
    if let Some(v) = args.width {
        config.width = v;
    }
    if let Some(v) = args.height {
        config.height = v;
    }
    if let Some(v) = args.right_baseline_m {
        config.right_baseline_m = v;
    }
    if args.noise {
        config.esim = config.esim.with_noise();
    }
    if let Some(v) = args.standard_camera_hz {
        config.standard_camera.rate_hz = v;
    }
    if args.low_light {
        config = config.low_light();
    }
    config.validate().context("checking the simulator settings")?;
    let scene = match &args.scene {
        Some(path) => Scene::from_file(path).with_context(|| format!("loading scene {}", path.display()))?,
        None => preset(&args.preset, config.seed).context("choosing the scene")?,
    };
    let name = args.name.clone().unwrap_or_else(|| format!("sim_{}_{}", scene.name, config.seed));
    let bar = ProgressBar::new(1000).with_style(ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} eta {eta}")?);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_message(format!("{name}: {} s at {}×{}", config.seconds, config.width, config.height));
    let started = std::time::Instant::now();
    let every = std::time::Duration::try_from_secs_f64(args.checkpoint_every_s).unwrap_or(std::time::Duration::MAX);
    let written = simulate_to_folder(&args.out, &name, &scene, &config, every, &mut |f| {
        bar.set_position((f * 1000.0) as u64);
        std::ops::ControlFlow::Continue(())
    })?;
    bar.finish_and_clear();
    if let Some(why) = &written.discarded_checkpoint {
        tracing::warn!("started afresh: the checkpoint {why}");
    }
    if let Some(t_us) = written.resumed_at_us {
        tracing::info!("went on from the checkpoint at {:.3} s of simulated time", t_us as f64 * 1e-6);
    }
    let paths = &written.paths;
    tracing::info!(
        events = written.events,
        right_events = written.right_events,
        frames = written.frames,
        map_points = written.map_points,
        poses = written.poses,
        seconds = started.elapsed().as_secs_f64(),
        "wrote {}, {}, {}",
        paths.data.display(),
        paths.pose_gt.display(),
        paths.global_map.display()
    );
    Ok(())
}
