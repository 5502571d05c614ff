//! The `lear` command. It only parses flags, resolves configuration and calls the
//! library crates (style.md §1, §5); every algorithm lives in a `lear-*` crate.
//!
//! One module per subcommand. Each module owns its `Args` structs and a `run` function.

// The `Args` fields' doc comments are clap's `--help` text, written for a terminal
// (`[default: sim_<preset>_<seed>]`), not rustdoc Markdown.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

use std::io::IsTerminal;

use anyhow::Context;
use clap::{Parser, Subcommand};

mod bench;
// Subcommand modules (one line each, alphabetical).
mod bench_net;
mod dataset;
mod demo;
mod depth;
mod events;
mod localize;
mod net;
mod pnp;
mod prepare;
mod preview;
mod simulate;
mod train;

#[derive(Parser)]
#[command(name = "lear", version, about = "Event-camera localisation in LiDAR maps (LEAR, EVLoc)")]
struct Cli {
    /// Log filter, e.g. `info` or `lear_net=debug` (tracing EnvFilter syntax).
    #[arg(long, global = true, env = "LEAR_LOG", default_value = "info")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Benchmarks of the hot paths (depth, events, net); each prints what it measured.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    // Subcommand variants (one per module).
    /// What a prepared dataset holds: frames per split, value ranges, a preview PNG.
    #[command(subcommand)]
    Dataset(dataset::DatasetCommand),
    /// The whole system on a held-out simulated sequence: localise its frames, print the errors.
    Demo(demo::DemoArgs),
    /// Render a point map into a z-buffered depth image (PNG, optional float32 npy).
    Depth(depth::DepthArgs),
    /// Event-stream tools: STC/Trail filtering, event frames.
    #[command(subcommand)]
    Events(events::EventsCommand),
    /// Test-set initial poses: new init-pose CSVs the official way.
    #[command(subcommand, name = "init-poses")]
    InitPoses(dataset::InitPosesCommand),
    /// Write a training checkpoint as a model folder (model.bpk, model.toml) for `lear localize`.
    Export(localize::ExportArgs),
    /// Import an official PyTorch checkpoint (EVLoc or LEAR) into a lear model file.
    Import(net::ImportArgs),
    /// Refined 6-DoF poses for every frame of a sequence against its LiDAR map (the main job).
    Localize(localize::LocalizeArgs),
    /// Solve the PnP anchor problems and write the harness's results CSV (pnp.md §5).
    Pnp(pnp::PnpArgs),
    /// Turn recorded or simulated sequences into a prepared dataset (local maps, event frames).
    #[command(subcommand)]
    Prepare(prepare::PrepareCommand),
    /// Simulate a synthetic sequence (events, LiDAR map, GT poses) in the M3ED layout.
    Simulate(simulate::SimulateArgs),
    /// Train EVLoc, LEAR or an ablation on a prepared dataset (stops and resumes at any step).
    Train(train::TrainArgs),
    /// Evaluate a checkpoint on a split: the paper's errors, EPE, runtime, figures.
    Eval(train::EvalArgs),
    /// Train and evaluate the ablations with one budget: the paper's Table II on your data.
    Ablation(train::AblationArgs),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_new(&cli.log).context("--log")?)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    match cli.command {
        Command::Bench(cmd) => bench::run(cmd),
        // Subcommand dispatch (one arm per module).
        Command::Dataset(cmd) => dataset::run(cmd),
        Command::Demo(args) => demo::run(args),
        Command::Depth(args) => depth::run(args),
        Command::Events(cmd) => events::run(cmd),
        Command::InitPoses(cmd) => dataset::run_init_poses(cmd),
        Command::Export(args) => localize::run_export(args),
        Command::Import(args) => net::run_import(args),
        Command::Localize(args) => localize::run(args),
        Command::Pnp(args) => pnp::run(args),
        Command::Prepare(cmd) => prepare::run(cmd),
        Command::Simulate(args) => simulate::run(args),
        Command::Train(args) => train::run_train(args),
        Command::Eval(args) => train::run_eval_command(args),
        Command::Ablation(args) => train::run_ablation_command(args),
    }
}
