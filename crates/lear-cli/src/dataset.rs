//! `lear dataset info DIR` and `lear init-poses generate`: what a prepared dataset holds, and
//! new test init-pose CSVs for it (lear-data's `dataset`, `init_poses`).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use lear_data::{Camera, Dataset, DatasetDescription, Draw, ImageKind, Loader, LoaderConfig, SampleOptions, SequenceSplit, Split, Targets};
use lear_geom::PerturbationRange;

/// `lear dataset …`.
#[derive(clap::Subcommand, Debug)]
pub enum DatasetCommand {
    /// Frames per split, value ranges, event and point counts, and a preview PNG.
    Info(InfoArgs),
}

/// Flags of `lear dataset info`.
#[derive(clap::Args, Debug)]
pub struct InfoArgs {
    /// The prepared dataset folder (`lear prepare --out`).
    dir: PathBuf,
    /// The dataset description (TOML); default: every prepared sequence, all frames train.
    #[arg(long)]
    description: Option<PathBuf>,
    /// Where to write the preview PNG [default: DIR/preview.png].
    #[arg(long)]
    preview: Option<PathBuf>,
    /// Sample settings (crop size etc.) as a TOML file of lear-data's `SampleOptions`.
    #[arg(long)]
    sample_config: Option<PathBuf>,
    /// Crop width and height of the preview samples, px [default: the sample settings' crop
    /// (M3ED: 512x288), made smaller in steps of 8 px where the frames are smaller].
    #[arg(long)]
    crop: Option<String>,
    /// The frames: events (the event cameras' files, `<seq>_left.h5`) or rgb (the RGB
    /// camera's, `<seq>_rgb.h5`).
    #[arg(long, default_value = "events")]
    image: ImageKind,
}

/// `WxH` as two numbers.
fn parse_size(text: &str, flag: &str) -> anyhow::Result<(usize, usize)> {
    text.split_once('x').and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?))).with_context(|| format!("{flag} {text:?}: expected WxH, e.g. 512x288"))
}

/// `lear init-poses …`.
#[derive(clap::Subcommand, Debug)]
pub enum InitPosesCommand {
    /// New test CSVs the official way (lear-reference.md §5): one per test sequence.
    Generate(GenerateArgs),
}

/// Flags of `lear init-poses generate`.
#[derive(clap::Args, Debug)]
pub struct GenerateArgs {
    /// The prepared dataset folder.
    #[arg(long)]
    dataset: PathBuf,
    /// The dataset description (TOML); default: every prepared sequence tests.
    #[arg(long)]
    description: Option<PathBuf>,
    /// The split (only `test` has init-pose CSVs).
    #[arg(long, default_value = "test")]
    split: Split,
    /// Seed (sequence k of the test list uses seed + k).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Rotation range, ± degrees about each axis.
    #[arg(long, default_value_t = 5.0)]
    max_r: f64,
    /// Translation range, ± metres in x and y (z: ± min(max_t, 0.1)).
    #[arg(long, default_value_t = 0.5)]
    max_t: f64,
    /// A folder for the official file names, or one `.csv` file when there is one test sequence.
    #[arg(long)]
    out: PathBuf,
    /// The frames whose test split is drawn for: events (`<seq>_left.h5`) or rgb (`<seq>_rgb.h5`).
    #[arg(long, default_value = "events")]
    image: ImageKind,
}

fn open(dir: &Path, description: Option<&Path>, default_split: SequenceSplit, image: ImageKind) -> anyhow::Result<Dataset> {
    let d = match description {
        Some(p) => DatasetDescription::read(p)?,
        None => DatasetDescription::all_in_camera(dir, default_split, Camera::for_image(image))?,
    };
    Ok(Dataset::open_images(dir, d, image)?)
}

/// Runs `lear dataset`.
pub fn run(cmd: DatasetCommand) -> anyhow::Result<()> {
    let DatasetCommand::Info(a) = cmd;
    let dataset = open(&a.dir, a.description.as_deref(), SequenceSplit::Train, a.image)?;
    let sample: SampleOptions = match &a.sample_config {
        Some(p) => toml::from_str(&std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?)
            .with_context(|| format!("parsing {}", p.display()))?,
        None => SampleOptions::default(),
    };
    let mut sample = SampleOptions { image: a.image, ..sample };
    if let Some(c) = &a.crop {
        (sample.crop_width, sample.crop_height) = parse_size(c, "--crop")?;
    } else if let Some(seq) = dataset.sequences.first() {
        // The random training crop needs the frame larger than the crop in both directions.
        let fit = |crop: usize, full: usize| if crop < full { crop } else { full.saturating_sub(1) / 8 * 8 };
        (sample.crop_width, sample.crop_height) = (fit(sample.crop_width, seq.camera.width), fit(sample.crop_height, seq.camera.height));
    }
    println!("dataset {} in {}", dataset.description.name, a.dir.display());
    for seq in &dataset.sequences {
        let points: Vec<usize> = (0..seq.len()).map(|k| seq.point_count(k)).collect();
        let (pmin, pmax) = (points.iter().min().copied().unwrap_or(0), points.iter().max().copied().unwrap_or(0));
        let events: Vec<u64> = seq.events.iter().map(|e| e.1).collect();
        let mean = |v: &[u64]| if v.is_empty() { 0.0 } else { v.iter().sum::<u64>() as f64 / v.len() as f64 };
        let c = seq.camera;
        // An RGB sequence has no event window: its images are the camera's frames.
        let image = match seq.meta.camera.image_kind() {
            ImageKind::Events => format!("filtered events per frame {:.0} (window {} µs)", mean(&events), seq.meta.window_us),
            ImageKind::Rgb => "RGB frames".to_string(),
        };
        println!(
            "  {} ({}): {} frames of {} GT poses, {}×{} px, fx {:.1} fy {:.1} cx {:.1} cy {:.1}; points per frame {pmin}–{pmax}; {image}; {} skipped",
            seq.meta.sequence,
            seq.meta.camera.name(),
            seq.len(),
            seq.meta.pose_count,
            c.width,
            c.height,
            c.fx,
            c.fy,
            c.cx,
            c.cy,
            seq.skipped.len()
        );
    }
    // A few samples through the real loader: value ranges and the preview.
    let frames: Vec<_> = [Split::Test, Split::Val, Split::Train].into_iter().flat_map(|s| dataset.frames(s).iter().copied()).collect();
    let picks: Vec<_> = (0..3.min(frames.len())).map(|i| frames[i * frames.len() / 3]).collect();
    if !picks.is_empty() {
        let config = LoaderConfig {
            batch_size: picks.len(),
            seed: 0,
            epoch: 0,
            workers: 1,
            prefetch: 1,
            sample,
            targets: Targets::Training,
            draw: Draw::Eval { init_poses: Default::default(), fallback: PerturbationRange::default() },
        };
        let samples = Loader::new(&dataset, &picks, config)?.next().context("no batch")??;
        for s in &samples {
            let gt = s.gt.as_ref().context("GT")?;
            let filled = s.depth_input.data.iter().filter(|&&d| d > 0.0).count();
            let depth_max = s.depth_input.data.iter().copied().fold(0.0f32, f32::max);
            let flows = gt.flow.data.iter().filter(|f| f[0] != 0.0 || f[1] != 0.0).count();
            let flow_max = gt.flow.data.iter().map(|f| f[0].hypot(f[1])).fold(0.0f32, f32::max);
            let edges = gt.edge_mask.data.iter().filter(|&&e| e).count();
            let px = (s.crop.width * s.crop.height) as f64;
            let image = match a.image {
                ImageKind::Events => {
                    let ev = s.event_input.data.iter().filter(|&&v| v > 0.0).count();
                    format!("events {:.1} % of pixel-channels", 100.0 * ev as f64 / (2.0 * px))
                }
                ImageKind::Rgb => {
                    let (lo, hi) = s.event_input.data.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
                    format!("RGB input (ImageNet-normalised) {lo:.2} … {hi:.2}")
                }
            };
            println!(
                "  sample {} frame {}: depth input {:.1} % of pixels, max {depth_max:.3}; {image}; GT flow at {:.1} % of pixels, max {flow_max:.1} px; GT edges {:.1} %",
                s.sequence,
                s.index,
                100.0 * filled as f64 / px,
                100.0 * flows as f64 / px,
                100.0 * edges as f64 / px
            );
        }
        let preview = a.preview.clone().unwrap_or_else(|| a.dir.join("preview.png"));
        crate::preview::write_sample_preview(&preview, &samples)?;
        println!("  preview: {} (per row: {}, depth input, GT flow, GT edges)", preview.display(), a.image.name());
    }
    println!("frames: train {}, val {}, test {}", dataset.train.len(), dataset.val.len(), dataset.test.len());
    Ok(())
}

/// Runs `lear init-poses`.
pub fn run_init_poses(cmd: InitPosesCommand) -> anyhow::Result<()> {
    let InitPosesCommand::Generate(a) = cmd;
    if a.split != Split::Test {
        bail!("--split {:?}: init-pose CSVs exist for the test split only (training draws fresh perturbations)", a.split);
    }
    if !(a.max_r.is_finite() && a.max_r >= 0.0 && a.max_t.is_finite() && a.max_t >= 0.0) {
        bail!("--max-r {} and --max-t {} must be finite and ≥ 0", a.max_r, a.max_t);
    }
    let dataset = open(&a.dataset, a.description.as_deref(), SequenceSplit::Test, a.image)?;
    let range = PerturbationRange { max_r_deg: a.max_r, max_t: a.max_t };
    let is_file = a.out.extension().is_some_and(|e| e == "csv");
    let dir = if is_file { tempfile::tempdir_in(a.out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")))?.keep() } else { a.out.clone() };
    let written = lear_data::init_poses::write_test_csvs(&dataset, &range, a.seed, &dir)?;
    if is_file {
        if written.len() != 1 {
            let _ = std::fs::remove_dir_all(&dir);
            bail!("{}: the dataset has {} test sequences; give a folder for --out", a.out.display(), written.len());
        }
        std::fs::rename(&written[0].0, &a.out).with_context(|| format!("moving into {}", a.out.display()))?;
        let _ = std::fs::remove_dir_all(&dir);
        println!("{}: {} rows", a.out.display(), written[0].1);
    } else {
        for (path, rows) in written {
            println!("{}: {rows} rows", path.display());
        }
    }
    Ok(())
}

/// Flags of `lear bench loader`.
#[derive(clap::Args, Debug)]
pub struct BenchLoaderArgs {
    /// The prepared dataset folder.
    dataset: PathBuf,
    /// The dataset description (TOML); default: every prepared sequence trains.
    #[arg(long)]
    description: Option<PathBuf>,
    /// Samples per batch.
    #[arg(long, default_value_t = 2)]
    batch: usize,
    /// Batches to time.
    #[arg(long, default_value_t = 10)]
    batches: usize,
    /// Loader threads.
    #[arg(long, default_value_t = 1)]
    workers: usize,
    /// Crop width and height, px (M3ED: 512x288).
    #[arg(long, default_value = "512x288")]
    crop: String,
    /// The network's image: `events` (the event camera's prepared frames) or `rgb` (the RGB
    /// camera's, colour-jittered as in training).
    #[arg(long, default_value = "events")]
    image: ImageKind,
}

/// Runs `lear bench loader`: the time to build training batches (read, augment, perturb, GT
/// flow, GT edges, crop; RGB frames also colour-jittered) with the given number of loader
/// threads.
pub fn run_bench_loader(a: BenchLoaderArgs) -> anyhow::Result<()> {
    let (w, h) = parse_size(&a.crop, "--crop")?;
    let dataset = open(&a.dataset, a.description.as_deref(), SequenceSplit::Train, a.image)?;
    let frames = dataset.frames(Split::Train);
    if frames.is_empty() {
        bail!("{}: no training frames", a.dataset.display());
    }
    let picks: Vec<_> = (0..a.batch * a.batches).map(|i| frames[i % frames.len()]).collect();
    let config = LoaderConfig {
        batch_size: a.batch,
        seed: 1,
        epoch: 0,
        workers: a.workers,
        prefetch: 2,
        sample: SampleOptions { crop_width: w, crop_height: h, image: a.image, ..SampleOptions::default() },
        targets: Targets::Training,
        draw: Draw::Train { perturbation: PerturbationRange::default(), ramp: None, augment: Default::default() },
    };
    let start = std::time::Instant::now();
    let mut times = Vec::new();
    let mut last = start;
    for batch in Loader::new(&dataset, &picks, config)? {
        batch?;
        let now = std::time::Instant::now();
        times.push((now - last).as_secs_f64() * 1e3);
        last = now;
    }
    let total = start.elapsed().as_secs_f64();
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    println!(
        "loader: {} batches of {} ({}×{} {} crops) with {} thread(s) in {:.2} s: {:.1} ms per batch (median gap {:.1} ms, first {:.1} ms)",
        times.len(),
        a.batch,
        w,
        h,
        a.image.name(),
        a.workers,
        total,
        total * 1e3 / times.len() as f64,
        sorted[sorted.len() / 2],
        times[0]
    );
    Ok(())
}
