//! `lear events filter|frame` and `lear bench events` (lear-reference.md §6; data-formats.md
//! §4). Flags are parsed here; everything else is in `lear-events`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Args, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use lear_events::h5_layout::{H5EventReader, H5EventWriter, Layout};
use lear_events::{
    Events, FilterChain, Frame, NormaliseOptions, Stc, Trail, count, half_resolution, half_size,
    normalise, synthetic, text_io, throughput, time_surface, voxel, window,
};

/// Event-stream tools.
#[derive(Subcommand)]
pub enum EventsCommand {
    /// Apply the STC and Trail filters (data-formats.md §4.1–4.2) to a whole stream.
    Filter(FilterArgs),
    /// Build one event frame (LEAR's deblurred time surface or another representation).
    Frame(FrameArgs),
}

/// `lear events filter IN OUT`.
#[derive(Args)]
pub struct FilterArgs {
    /// Input events: .h5 (M3ED `<seq>_data.h5` or DSEC `events.h5`), .csv or .npy (`t,x,y,p`).
    input: PathBuf,
    /// Output file: .h5, .csv or .npy. An .h5 output of an .h5 input keeps its layout (M3ED
    /// camera and resolution, or DSEC with its `t_offset`); CSV/npy inputs give M3ED-layout .h5.
    /// CSV and npy outputs hold the columns t,x,y,p (absolute µs).
    output: PathBuf,
    /// STC threshold, µs (LEAR: 10 000).
    #[arg(long, default_value_t = 10_000)]
    stc_us: i64,
    /// Trail threshold, µs (LEAR: 10 000).
    #[arg(long, default_value_t = 10_000)]
    trail_us: i64,
    /// STC keeps the whole trail of a burst instead of only its second event.
    #[arg(long)]
    keep_trail: bool,
    /// Skip the STC filter.
    #[arg(long)]
    no_stc: bool,
    /// Skip the Trail filter.
    #[arg(long)]
    no_trail: bool,
    /// Start every pixel of STC with no polarity instead of the SDK's `last_p = 0` (data-formats.md §4.1).
    #[arg(long)]
    no_sdk_initial_state: bool,
    /// M3ED camera group to read (`left` or `right`).
    #[arg(long, default_value = "left")]
    camera: String,
    /// Sensor width, px, for CSV/npy inputs (.h5 files declare their own).
    #[arg(long, default_value_t = 1280)]
    width: u32,
    /// Sensor height, px, for CSV/npy inputs.
    #[arg(long, default_value_t = 720)]
    height: u32,
    /// Events per streamed chunk of an .h5 input.
    #[arg(long, default_value_t = 1_000_000)]
    chunk: usize,
}

/// Event representations of `lear events frame`.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Repr {
    /// LEAR/EVLoc: STC + Trail (fresh state), then the deblurred time surface (§6.3–6.4).
    Lear,
    /// Last timestamp per pixel and polarity minus the window start (§6.5).
    Timesurface,
    /// Events per pixel and polarity.
    Count,
    /// A voxel grid with bilinear weights in time (§6.5), `--bins` channels.
    Voxel,
}

/// `lear events frame IN --at T_US --out FILE`.
#[derive(Args)]
pub struct FrameArgs {
    /// Input events: .h5 (M3ED or DSEC), .csv or .npy.
    input: PathBuf,
    /// Frame time, µs (absolute; DSEC: including `t_offset`). The window ends here.
    #[arg(long)]
    at: i64,
    /// Window before `--at`, µs (LEAR: 100 000).
    #[arg(long, default_value_t = 100_000)]
    window_us: i64,
    /// The representation.
    #[arg(long, value_enum, default_value = "lear")]
    repr: Repr,
    /// Bin coordinates to half resolution (LEAR's `_half`: 1280×720 → 640×360), after filtering.
    #[arg(long)]
    half_res: bool,
    /// Sensor width, px (CSV/npy inputs; .h5 files declare their own).
    #[arg(long, default_value_t = 1280)]
    width: u32,
    /// Sensor height, px (CSV/npy inputs).
    #[arg(long, default_value_t = 720)]
    height: u32,
    /// Use exactly the events with `at − window ≤ t < at`, instead of the official rule
    /// (nearest event to the start, last event dropped: lear-reference.md §6.2).
    #[arg(long)]
    exact_window: bool,
    /// STC and Trail threshold for `--repr lear`, µs (the official `window // 10`).
    #[arg(long, default_value_t = 10_000)]
    filter_us: i64,
    /// Voxel-grid bins.
    #[arg(long, default_value_t = 10)]
    bins: usize,
    /// Apply the loader normalisation (§6.6: max-normalise, 8-bit quantisation) to the .npy
    /// output too (a .png is always normalised).
    #[arg(long)]
    normalise: bool,
    /// With normalisation: every value > 0 becomes 1 first (the loader's `--bin`).
    #[arg(long)]
    bin: bool,
    /// M3ED camera group to read (`left` or `right`).
    #[arg(long, default_value = "left")]
    camera: String,
    /// Output: .npy (float32 H×W×C, as the official `event_frame_*.npy`) or .png.
    #[arg(long)]
    out: PathBuf,
}

/// `lear bench events`.
#[derive(Args)]
pub struct BenchEventsArgs {
    /// Number of synthetic events.
    #[arg(long, default_value_t = 10_000_000)]
    events: usize,
    /// Repetitions per stage (the best is reported).
    #[arg(long, default_value_t = 3)]
    repeat: usize,
    /// Also write the synthetic events as an N×4 i64 .npy (for the evlib comparison script).
    #[arg(long)]
    write_npy: Option<PathBuf>,
    /// RNG seed of the synthetic stream.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// Runs `lear events …`.
pub fn run(cmd: EventsCommand) -> anyhow::Result<()> {
    match cmd {
        EventsCommand::Filter(a) => run_filter(a),
        EventsCommand::Frame(a) => run_frame(a),
    }
}

fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

fn is_h5(path: &Path) -> bool {
    matches!(extension(path).as_str(), "h5" | "hdf5")
}

fn read_small(path: &Path) -> anyhow::Result<Events> {
    match extension(path).as_str() {
        "csv" => Ok(text_io::read_csv(path)?),
        "npy" => Ok(text_io::read_npy(path)?),
        other => bail!(
            "{}: unknown event file type `.{other}` (expected .h5, .csv or .npy)",
            path.display()
        ),
    }
}

fn write_small(path: &Path, events: &Events) -> anyhow::Result<()> {
    match extension(path).as_str() {
        "csv" => Ok(text_io::write_csv(path, events)?),
        "npy" => Ok(text_io::write_npy(path, events)?),
        other => bail!(
            "{}: unknown event file type `.{other}` (expected .h5, .csv or .npy)",
            path.display()
        ),
    }
}

fn bar(len: u64, what: &str) -> anyhow::Result<ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return Ok(ProgressBar::hidden());
    }
    let style =
        ProgressStyle::with_template(&format!("{{bar:30}} {{pos}}/{{len}} {what}, eta {{eta}}"))?;
    Ok(ProgressBar::new(len).with_style(style))
}

fn run_filter(a: FilterArgs) -> anyhow::Result<()> {
    let (mut width, mut height) = (a.width, a.height);
    let reader = if is_h5(&a.input) {
        let camera = if a.camera == "left" {
            None
        } else {
            Some(a.camera.as_str())
        };
        let r = H5EventReader::open(&a.input, camera).context("opening the input events")?;
        (width, height) = r.size();
        Some(r)
    } else {
        None
    };
    let stc = (!a.no_stc)
        .then(|| {
            Stc::new(width, height, a.stc_us, !a.keep_trail)
                .map(|s| s.with_sdk_initial_state(!a.no_sdk_initial_state))
        })
        .transpose()
        .context("--stc-us")?;
    let trail = (!a.no_trail)
        .then(|| Trail::new(width, height, a.trail_us))
        .transpose()
        .context("--trail-us")?;
    let mut chain = FilterChain::new(width, height, stc, trail);
    // Every writer below is atomic (lear-io): the output appears complete or not at all.
    let result = (|| -> anyhow::Result<()> {
        match &reader {
            Some(r) => {
                // An .h5 output streams chunk by chunk; a CSV/npy output (small files) collects.
                let mut writer = if is_h5(&a.output) {
                    Some(match r.layout() {
                        Layout::Dsec => H5EventWriter::create_dsec(&a.output, r.t_offset_us())?,
                        Layout::M3ed { camera } => {
                            H5EventWriter::create_m3ed(&a.output, camera, width, height)?
                        }
                    })
                } else {
                    None
                };
                let pb = bar(r.len() as u64, "events")?;
                let mut out = Events::default();
                for chunk in r.chunks(0..r.len(), a.chunk) {
                    let chunk = chunk.context("reading the input events")?;
                    if writer.is_some() {
                        out.clear();
                    }
                    chain
                        .filter_into(chunk.as_ref(), &mut out)
                        .map_err(|p| anyhow::anyhow!("{}: {p}", a.input.display()))?;
                    if let Some(w) = &mut writer {
                        w.append(out.as_ref())
                            .context("writing the filtered events")?;
                    }
                    pb.inc(chunk.len() as u64);
                }
                pb.finish_and_clear();
                match writer {
                    Some(w) => w.finish().context("writing the filtered events")?,
                    None => {
                        write_small(&a.output, &out).context("writing the filtered events")?
                    }
                }
            }
            None => {
                let events = read_small(&a.input).context("loading the input events")?;
                let mut out = Events::default();
                chain
                    .filter_into(events.as_ref(), &mut out)
                    .map_err(|p| anyhow::anyhow!("{}: {p}", a.input.display()))?;
                if is_h5(&a.output) {
                    let mut w = H5EventWriter::create_m3ed(&a.output, "left", width, height)?;
                    w.append(out.as_ref())?;
                    w.finish()?;
                } else {
                    write_small(&a.output, &out).context("writing the filtered events")?;
                }
            }
        }
        Ok(())
    })();
    result?;
    let s = chain.stats();
    tracing::info!(
        input = s.input,
        output = s.output,
        out_of_range_dropped = s.out_of_range,
        "filtered {}",
        a.input.display()
    );
    if s.out_of_range > 0 {
        tracing::warn!(
            "{} events outside the {width}×{height} px sensor were dropped",
            s.out_of_range
        );
    }
    Ok(())
}

fn run_frame(a: FrameArgs) -> anyhow::Result<()> {
    if a.window_us <= 0 {
        bail!("--window-us must be positive, got {} µs", a.window_us);
    }
    let (events, width, height) = if is_h5(&a.input) {
        let camera = if a.camera == "left" {
            None
        } else {
            Some(a.camera.as_str())
        };
        let r = H5EventReader::open(&a.input, camera).context("opening the input events")?;
        let range = if a.exact_window {
            r.window(a.at.saturating_sub(a.window_us), a.at)?
        } else {
            r.window_official(a.at, a.window_us, true)?
        };
        let (w, h) = r.size();
        (r.read(range).context("reading the window's events")?, w, h)
    } else {
        let all = read_small(&a.input).context("loading the input events")?;
        all.validate(a.width, a.height)
            .map_err(|p| anyhow::anyhow!("{}: {p}", a.input.display()))?;
        let range = if a.exact_window {
            window::by_time(&all.t, a.at.saturating_sub(a.window_us), a.at)
        } else {
            window::official(&all.t, a.at, a.window_us, true)
        };
        (all.slice(range).to_owned(), a.width, a.height)
    };
    let events = match a.repr {
        // Filters run at full resolution with fresh state per frame (§6.3).
        Repr::Lear => FilterChain::lear(width, height, a.filter_us)
            .context("--filter-us")?
            .filter(events.as_ref())
            .map_err(|p| anyhow::anyhow!("{}: {p}", a.input.display()))?,
        _ => events,
    };
    let (events, (w, h)) = if a.half_res {
        (half_resolution(events.as_ref()), half_size(width, height))
    } else {
        (events, (width, height))
    };
    let (w, h) = (w as usize, h as usize);
    let start = a.at.saturating_sub(a.window_us);
    let frame = match a.repr {
        Repr::Lear => time_surface::deblurred(events.as_ref(), w, h),
        Repr::Timesurface => time_surface::plain(events.as_ref(), w, h, start),
        Repr::Count => count::count_image(events.as_ref(), w, h),
        Repr::Voxel => voxel::voxel_grid(events.as_ref(), w, h, a.bins, start, a.at),
    };
    let norm = NormaliseOptions {
        binarise: a.bin,
        no_quantise: false,
    };
    // Both writers are atomic (lear-io).
    let written = match extension(&a.out).as_str() {
        "npy" => {
            let normalised = (a.normalise || a.bin).then(|| normalise(&frame, norm));
            text_io::write_frame_npy(&a.out, normalised.as_ref().unwrap_or(&frame))
                .map_err(anyhow::Error::from)
        }
        "png" => write_png(&a.out, &frame, norm, matches!(a.repr, Repr::Voxel)),
        other => Err(anyhow::anyhow!(
            "{}: unknown frame type `.{other}` (expected .npy or .png)",
            a.out.display()
        )),
    };
    written.map_err(|e| e.context(format!("writing {}", a.out.display())))?;
    tracing::info!(
        events = events.len(),
        "wrote {} ({}×{}×{})",
        a.out.display(),
        frame.channels,
        h,
        w
    );
    Ok(())
}

/// A PNG view: 2-channel frames as red = ON, blue = OFF after the §6.6 normalisation; a voxel
/// grid as grey = the largest |value| over the bins, normalised.
fn write_png(
    path: &Path,
    frame: &Frame,
    norm: NormaliseOptions,
    is_voxel: bool,
) -> anyhow::Result<()> {
    let (w, h) = (frame.width, frame.height);
    let mut img = image::RgbImage::new(w as u32, h as u32);
    let to_u8 = |v: f32| (v * 255.0).round().clamp(0.0, 255.0) as u8;
    if is_voxel {
        let mut mag = Frame::zeros(1, h, w);
        for c in 0..frame.channels {
            for (m, v) in mag.data.iter_mut().zip(frame.channel(c)) {
                *m = m.max(v.abs());
            }
        }
        let n = normalise(&mag, norm);
        for (i, px) in img.pixels_mut().enumerate() {
            let g = to_u8(n.data[i]);
            *px = image::Rgb([g, g, g]);
        }
    } else {
        let n = normalise(frame, norm);
        for (i, px) in img.pixels_mut().enumerate() {
            let on = to_u8(n.data[i]);
            let off = if n.channels > 1 {
                to_u8(n.data[w * h + i])
            } else {
                0
            };
            *px = image::Rgb([on, 0, off]);
        }
    }
    lear_io::write_with(path, |part| img.save_with_format(part, image::ImageFormat::Png).map_err(std::io::Error::other))
        .with_context(|| format!("encoding {}", path.display()))
}

/// Runs `lear bench events`: events/s of STC, Trail, STC+Trail, the deblurred and plain time
/// surfaces, the count image and the voxel grid, single-threaded, on a synthetic 1280×720 stream.
pub fn run_bench(a: BenchEventsArgs) -> anyhow::Result<()> {
    // Asked for 5 M events/s; the generator's stream spans longer (lear_events::synthetic).
    let events = synthetic::edge_stream(a.events, 1280, 720, (a.events as i64 / 5).max(1), a.seed);
    if let Some(path) = &a.write_npy {
        text_io::write_npy(path, &events).with_context(|| format!("writing {}", path.display()))?;
    }
    let span_s = (events.t.last().unwrap_or(&0) - events.t.first().unwrap_or(&0)) as f64 * 1e-6;
    println!(
        "lear bench events: {} synthetic events (edge bursts + 10 % noise) over {span_s:.1} s, 1280×720, 1 thread, best of {}",
        events.len(),
        a.repeat
    );
    for r in throughput::measure(&events, a.repeat) {
        println!(
            "{:<26} {:>9.1} ms {:>9.1} M events/s  (output {})",
            r.name,
            r.best_s * 1e3,
            r.events_per_s / 1e6,
            r.output
        );
    }
    Ok(())
}
