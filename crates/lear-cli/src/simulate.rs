//! `lear simulate`: a synthetic sequence in the M3ED layout (lear-sim; data-formats.md §1, §5).
//!
//! Writes `<seq>_data.h5`, `<seq>_pose_gt.h5`, `<seq>_global.pcd`, `<seq>_scene.toml` (the scene
//! that was simulated), `<seq>_preview.png` and `resolved.toml` (the settings) into `--out`.
//! Precedence: defaults < `--config` file < flags.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use lear_sim::{M3edWriter, Scene, SimConfig, preset, preview_image, simulate};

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
    /// Add shot (1 Hz) and leak (0.1 Hz) noise per pixel.
    #[arg(long)]
    noise: bool,
    /// TOML file of simulator settings (the keys of `resolved.toml`); flags override it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Sequence name, the prefix of the files [default: sim_<preset>_<seed>].
    #[arg(long)]
    name: Option<String>,
}

fn read_config(path: Option<&Path>) -> anyhow::Result<SimConfig> {
    let Some(path) = path else { return Ok(SimConfig::default()) };
    let text = std::fs::read_to_string(path).with_context(|| format!("reading simulator settings {}", path.display()))?;
    toml::from_str(&text).with_context(|| format!("parsing simulator settings {}", path.display()))
}

/// Writes `bytes` to `path` atomically (lear-io).
fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    lear_io::write_bytes(path, bytes).with_context(|| format!("writing {}", path.display()))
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
    if args.noise {
        config.esim = config.esim.with_noise();
    }
    config.validate().context("checking the simulator settings")?;
    let scene = match &args.scene {
        Some(path) => Scene::from_file(path).with_context(|| format!("loading scene {}", path.display()))?,
        None => preset(&args.preset, config.seed).context("choosing the scene")?,
    };
    let name = args.name.clone().unwrap_or_else(|| format!("sim_{}_{}", scene.name, config.seed));
    if name.is_empty() || name.contains(['/', '\\']) {
        bail!("--name {name:?} must be a plain file-name prefix");
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    write_atomic(&args.out.join("resolved.toml"), toml::to_string_pretty(&config)?.as_bytes())?;
    write_atomic(&args.out.join(format!("{name}_scene.toml")), scene.to_toml().as_bytes())?;

    let bar = ProgressBar::new(1000).with_style(ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} eta {eta}")?);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_message(format!("{name}: {} s at {}×{}", config.seconds, config.width, config.height));
    let description = format!("lear-sim scene {} seed {}", scene.name, config.seed);
    let mut writer = M3edWriter::create(&args.out, &name, &description).context("creating the data file")?;
    let started = std::time::Instant::now();
    let seq = simulate(&scene, &config, &mut writer, &mut |f| bar.set_position((f * 1000.0) as u64)).context("simulating")?;
    let paths = writer.finish(&seq).context("writing the M3ED files")?;
    bar.finish_and_clear();
    if let Some(img) = preview_image(&seq) {
        let png = args.out.join(format!("{name}_preview.png"));
        lear_io::write_with(&png, |part| img.save(part).map_err(std::io::Error::other)).with_context(|| format!("writing {}", png.display()))?;
    }
    tracing::info!(
        events = seq.event_count,
        frames = seq.frame_count,
        map_points = seq.map.len(),
        poses = seq.ts_us.len(),
        seconds = started.elapsed().as_secs_f64(),
        "wrote {}, {}, {}",
        paths.data.display(),
        paths.pose_gt.display(),
        paths.global_map.display()
    );
    Ok(())
}
