//! `lear bench net`: forward time and peak memory of EVLoc and LEAR (docs/benchmarks.md,
//! "Networks"). Inference as the official test mode runs it: eval mode, no autodiff, batch 1.
//!
//! Threads: Flex uses rayon (`RAYON_NUM_THREADS`), LibTorch its intra-op pool
//! (`OMP_NUM_THREADS`); set both to compare with PyTorch at the same thread count.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use burn::tensor::{Device, Tensor, TensorData};
use clap::{Args, ValueEnum};
use lear_localize::Backend;
use lear_net::{BackboneEdgeFF, BackboneEvent, LearConfig, NetConfig};
use serde::Serialize;

/// Which network to time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BenchArch {
    /// EVLoc, `Backbone_Event` (lear-reference.md §2.2).
    Evloc,
    /// LEAR, `Backbone_Edge_FF` (§2.3), edge map at every iteration as the official test mode.
    Lear,
}

/// `--backend`: a backend of this build by name (lear-localize's [`Backend`]).
pub fn backend_arg(name: &str) -> Result<Backend, String> {
    name.parse()
}

/// `lear bench net --arch evloc|lear --size 512x288 --iters 12 [--backend flex|tch]`.
#[derive(Debug, Args)]
pub struct NetBenchArgs {
    /// Network to time.
    #[arg(long, value_enum)]
    pub arch: BenchArch,
    /// Input size WIDTHxHEIGHT in px (multiples of 8, each ≥ 128).
    #[arg(long, default_value = "512x288")]
    pub size: String,
    /// Update iterations per forward (12 in training, 24 at test time).
    #[arg(long, default_value_t = 12)]
    pub iters: usize,
    /// Backend and device: flex, or tch / tch-cuda in a LibTorch build.
    #[arg(long, value_parser = backend_arg, default_value_t = Backend::default())]
    pub backend: Backend,
    /// Timed forwards; the median is reported.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// Untimed forwards first (allocator and kernel warm-up).
    #[arg(long, default_value_t = 1)]
    pub warmup: usize,
    /// Also time the stages (encoders, correlation pyramid, one iteration) separately.
    #[arg(long)]
    pub stages: bool,
    /// Write the results as TOML to this file (atomically) as well as printing them.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// What one benchmark run measured.
#[derive(Debug, Serialize)]
struct NetBenchReport {
    arch: BenchArch,
    backend: Backend,
    width: usize,
    height: usize,
    iters: usize,
    runs: usize,
    rayon_threads: usize,
    /// Median forward time, ms.
    median_ms: f64,
    /// Fastest forward, ms.
    min_ms: f64,
    /// Resident memory after building the model and the warm-up, MiB.
    rss_before_mib: f64,
    /// Peak resident memory during the timed forwards (VmHWM after a reset), MiB.
    peak_rss_mib: f64,
    /// Per-stage medians (with `--stages`).
    stages: Vec<StageTime>,
}

/// The median time of one stage.
#[derive(Debug, Serialize)]
struct StageTime {
    stage: String,
    median_ms: f64,
}

fn parse_size(size: &str) -> anyhow::Result<(usize, usize)> {
    let (w, h) = size.split_once('x').with_context(|| format!("--size {size:?}: expected WIDTHxHEIGHT, e.g. 512x288"))?;
    let w = w.trim().parse().with_context(|| format!("--size {size:?}: width"))?;
    let h = h.trim().parse().with_context(|| format!("--size {size:?}: height"))?;
    Ok((w, h))
}

/// Deterministic inputs shaped like the real ones: ~5 % of pixels with a depth in (0, 1],
/// ~8 % with an event value (formula `sin(a·i)`, so every backend sees the same numbers).
fn inputs(height: usize, width: usize, device: &Device) -> (Tensor<4>, Tensor<4>) {
    let sparse = |n: usize, a: f64, keep: f64| -> Vec<f32> {
        (0..n)
            .map(|i| {
                let s = (a * i as f64).sin();
                if s > 1.0 - keep { ((s - (1.0 - keep)) / keep) as f32 } else { 0.0 }
            })
            .collect()
    };
    let depth = TensorData::new(sparse(height * width, 0.37, 0.1), [1, 1, height, width]);
    let event = TensorData::new(sparse(2 * height * width, 0.53, 0.16), [1, 2, height, width]);
    (Tensor::from_data(depth, device), Tensor::from_data(event, device))
}

/// A field of /proc/self/status in KiB (Linux).
fn proc_status_kib(field: &str) -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(field))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Resets VmHWM to the current RSS (Linux ≥ 4.0: write 5 to clear_refs), so the next reading is
/// the peak of what follows.
fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

fn median(mut xs: Vec<Duration>) -> f64 {
    xs.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let n = xs.len();
    if n % 2 == 1 { ms(xs[n / 2]) } else { 0.5 * (ms(xs[n / 2 - 1]) + ms(xs[n / 2])) }
}

/// Times `f` (which must wait for its result) `runs` times after `warmup` untimed calls.
fn time_runs(warmup: usize, runs: usize, mut f: impl FnMut() -> anyhow::Result<()>) -> anyhow::Result<Vec<Duration>> {
    for _ in 0..warmup {
        f()?;
    }
    (0..runs)
        .map(|_| {
            let t0 = Instant::now();
            f()?;
            Ok(t0.elapsed())
        })
        .collect()
}

/// Forces the computation of `t` (LibTorch and Flex may run asynchronously) by reading one value.
fn wait<const D: usize>(t: Tensor<D>) -> anyhow::Result<()> {
    t.sum().into_data().try_into_vec_as::<f32>().map_err(|e| anyhow::anyhow!("reading the output: {e:?}"))?;
    Ok(())
}

/// The network under test, with its stage-by-stage API.
enum Net {
    Evloc(Box<BackboneEvent>),
    Lear(Box<BackboneEdgeFF>),
}

impl Net {
    fn forward(&self, depth: &Tensor<4>, event: &Tensor<4>, iters: usize) -> anyhow::Result<()> {
        match self {
            // The official test mode returns the last flows only (EVLoc) and every flow and
            // edge map (LEAR): keep_all reproduces that work.
            Net::Evloc(m) => wait(m.forward(depth.clone(), event.clone(), iters, false)?.flow_up),
            Net::Lear(m) => {
                let out = m.forward(depth.clone(), event.clone(), iters, true)?;
                wait(out.flow_up)?;
                wait(out.edge_prob)
            }
        }
    }

    /// Medians of: the encoders, the correlation pyramid (+ state set-up), one iteration.
    fn stages(&self, depth: &Tensor<4>, event: &Tensor<4>, warmup: usize, runs: usize) -> anyhow::Result<Vec<StageTime>> {
        let mut out = Vec::new();
        match self {
            Net::Evloc(m) => {
                let encode = || m.encode(depth.clone(), event.clone());
                out.push(StageTime { stage: "encoders".into(), median_ms: median(time_runs(warmup, runs, || wait(encode()?.f_d))?) });
                let encoded = encode()?;
                out.push(StageTime { stage: "corr pyramid".into(), median_ms: median(time_runs(warmup, runs, || wait(m.start(&encoded).1.net))?) });
                let (rec, state) = m.start(&encoded);
                let step = || wait(m.step(&rec, state.clone()).flow_up);
                out.push(StageTime { stage: "one iteration".into(), median_ms: median(time_runs(warmup, runs, step)?) });
            }
            Net::Lear(m) => {
                let encode = || m.encode(depth.clone(), event.clone());
                out.push(StageTime { stage: "encoders".into(), median_ms: median(time_runs(warmup, runs, || wait(encode()?.f_d))?) });
                let encoded = encode()?;
                out.push(StageTime { stage: "corr pyramid".into(), median_ms: median(time_runs(warmup, runs, || wait(m.start(&encoded).1.flow.net))?) });
                let (rec, state) = m.start(&encoded);
                let step = |edge: bool| {
                    let o = m.step(&rec, state.clone(), edge);
                    wait(o.flow_up)?;
                    wait(o.state.edge_hidden)?;
                    match o.edge_logit {
                        Some(l) => wait(l),
                        None => Ok(()),
                    }
                };
                out.push(StageTime { stage: "one iteration, no decoder".into(), median_ms: median(time_runs(warmup, runs, || step(false))?) });
                out.push(StageTime { stage: "one iteration, with decoder".into(), median_ms: median(time_runs(warmup, runs, || step(true))?) });
            }
        }
        Ok(out)
    }
}

/// Runs `lear bench net`.
pub fn run(args: NetBenchArgs) -> anyhow::Result<()> {
    let (width, height) = parse_size(&args.size)?;
    if args.runs == 0 || args.iters == 0 {
        bail!("--runs and --iters must be at least 1");
    }
    let device = args.backend.device();
    let (depth, event) = inputs(height, width, &device);
    let net = match args.arch {
        BenchArch::Evloc => Net::Evloc(Box::new(BackboneEvent::new(&NetConfig::default(), &device)?)),
        BenchArch::Lear => Net::Lear(Box::new(BackboneEdgeFF::new(&LearConfig::default(), &device)?)),
    };
    for _ in 0..args.warmup {
        net.forward(&depth, &event, args.iters).context("warm-up forward")?;
    }
    let rss_before = proc_status_kib("VmRSS:").unwrap_or(f64::NAN) / 1024.0;
    let reset = reset_peak_rss();
    let times = time_runs(0, args.runs, || net.forward(&depth, &event, args.iters))?;
    let peak = if reset { proc_status_kib("VmHWM:").unwrap_or(f64::NAN) / 1024.0 } else { f64::NAN };
    let stages = if args.stages { net.stages(&depth, &event, 1, args.runs)? } else { Vec::new() };
    let report = NetBenchReport {
        arch: args.arch,
        backend: args.backend,
        width,
        height,
        iters: args.iters,
        runs: args.runs,
        rayon_threads: rayon::current_num_threads(),
        min_ms: times.iter().min().map_or(f64::NAN, |d| d.as_secs_f64() * 1e3),
        median_ms: median(times),
        rss_before_mib: rss_before,
        peak_rss_mib: peak,
        stages,
    };
    println!(
        "net {:?} {:?} {}x{} iters={} runs={}: median {:.1} ms (min {:.1} ms), RSS {:.0} MiB before, peak {:.0} MiB during the forwards",
        report.arch, report.backend, width, height, report.iters, report.runs, report.median_ms, report.min_ms, report.rss_before_mib,
        report.peak_rss_mib
    );
    for s in &report.stages {
        println!("  {:<28} {:>9.1} ms", s.stage, s.median_ms);
    }
    if let Some(path) = &args.out {
        let text = toml::to_string_pretty(&report).context("serialising the report")?;
        lear_io::write_bytes(path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn size_parses_width_by_height() {
        assert_eq!(parse_size("512x288").unwrap(), (512, 288));
        assert!(parse_size("512").unwrap_err().to_string().contains("WIDTHxHEIGHT"));
        assert!(parse_size("ax288").is_err());
    }

    #[test]
    fn median_of_odd_and_even_counts() {
        let ms = |v: u64| Duration::from_millis(v);
        assert_eq!(median(vec![ms(3), ms(1), ms(2)]), 2.0);
        assert_eq!(median(vec![ms(4), ms(1), ms(2), ms(3)]), 2.5);
    }
}
