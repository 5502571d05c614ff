//! `lear demo`: the whole system in one command on the embedded synthetic world. Simulates a
//! small indoor sequence with a seed no shipped model was trained on, localises every frame
//! from initial poses drawn in the paper's test range (±5°, ±0.5 m; lear-reference.md §5) with
//! the default model, prints initial against refined errors, the EPE and the time per stage,
//! and writes the trajectory and one frame's flow and edge maps per iteration.

use std::path::PathBuf;

use anyhow::Context;
use lear_geom::{Perturbation, PerturbationRange};
use lear_localize::{InitPoses, LocalizeRequest, Model, ModelSource, RefineOptions};
use lear_sim::{M3edWriter, SimConfig, preset, simulate};
use rand::SeedableRng;

use crate::bench_net::backend_arg;
use lear_localize::Backend;

/// The demo's seed: the default model's training and validation sequences use seeds below
/// 1000 (scripts/train-default.sh), so this sequence is held out.
pub const DEMO_SEED: u64 = 4242;

/// Flags of `lear demo`.
#[derive(clap::Args, Debug)]
pub struct DemoArgs {
    /// Where the simulated sequence (`sim/`) and the results go.
    #[arg(long, default_value = "runs/demo")]
    out: PathBuf,
    /// The model (as for `lear localize --model`).
    #[arg(long, default_value = "default")]
    model: ModelSource,
    /// Seed of the scene, trajectory and initial poses.
    #[arg(long, default_value_t = DEMO_SEED)]
    seed: u64,
    /// Sequence length, s.
    #[arg(long, default_value_t = 4.0)]
    seconds: f64,
    /// Event-camera width and height, px (the default model's training data: 640×360).
    #[arg(long, default_value = "640x360")]
    sensor: String,
    /// Flow2Pose's matching: official (the flow truncated to whole pixels) or subpixel.
    #[arg(long, default_value_t = lear_pnp::FlowMatchMode::default(), value_parser = crate::train::parse_flow2pose)]
    flow2pose: lear_pnp::FlowMatchMode,
    /// Refinement passes per frame (as for `lear localize --passes`).
    #[arg(long, default_value_t = 1)]
    passes: usize,
    /// Backend and device: flex, or tch / tch-cuda in a LibTorch build.
    #[arg(long, value_parser = backend_arg, default_value_t = Backend::default())]
    backend: Backend,
}

/// Runs `lear demo`.
pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let device = args.backend.device();
    let model = Model::load(&args.model, &device).context("loading the model")?;
    if model.image() != lear_data::ImageKind::Events {
        anyhow::bail!("{}: the demo localises an event camera, this model reads RGB frames (use `lear localize --input rgb` on a sequence with a standard camera)", model.weights.display());
    }
    let (width, height) = crate::train::parse_size(&args.sensor).context("--sensor")?;

    let sim_dir = args.out.join("sim");
    let name = format!("demo_indoor_{}", args.seed);
    let config = SimConfig { seed: args.seed, seconds: args.seconds, width, height, ..SimConfig::default() };
    config.validate().context("checking the simulator settings")?;
    let sim_started = std::time::Instant::now();
    let scene = preset("indoor", args.seed)?;
    std::fs::create_dir_all(&sim_dir).with_context(|| format!("creating {}", sim_dir.display()))?;
    let mut writer = M3edWriter::create(&sim_dir, &name, &format!("lear demo, indoor seed {}", args.seed)).context("creating the data file")?;
    let seq = simulate(&scene, &config, &mut writer, &mut |_| {}).context("simulating")?;
    let poses = seq.ts_us.len();
    writer.finish(&seq).context("writing the M3ED files")?;
    println!(
        "simulated {name}: {:.1} s at {width}×{height}, {} events, {poses} GT poses, {} map points ({:.1} s)",
        args.seconds,
        seq.event_count,
        seq.map.len(),
        sim_started.elapsed().as_secs_f64()
    );

    // Frames 1..=N−2 (the official frames), each from its own seeded draw.
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(args.seed);
    let range = PerturbationRange::default();
    let rows: Vec<(usize, Perturbation)> = (1..poses.saturating_sub(1)).map(|id| (id, Perturbation::sample(&range, &mut rng))).collect();
    let figure = rows.get(rows.len() / 2).map(|(id, _)| *id).into_iter().collect();
    let request = LocalizeRequest {
        sequence: sim_dir,
        name: Some(name),
        camera: lear_data::Camera::Left,
        init: InitPoses::Rows(rows),
        refine: RefineOptions { gt_flow: true, flow_match: args.flow2pose, passes: args.passes, ..RefineOptions::default() },
        keep_iterations_of: figure,
    };
    let out = args.out.join("localize");
    let (output, summary) = crate::localize::run_request(&model, &request, "lear demo".as_ref(), &out, false, &device)?;
    crate::localize::print_summary(&output, &summary);
    println!("demo done in {:.0} s; results in {}", started.elapsed().as_secs_f64(), out.display());
    Ok(())
}
