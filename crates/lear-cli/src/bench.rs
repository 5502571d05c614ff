//! `lear bench …`: each benchmark lives with its subcommand's module and prints what it measured.

use clap::Subcommand;

/// The benchmarks, one per hot path.
#[derive(Subcommand)]
pub enum BenchCommand {
    // Benchmark variants (one per module).
    /// STC, Trail, time surfaces and the voxel grid on 10 M synthetic events (events/s).
    Events(crate::events::BenchEventsArgs),
    /// Z-buffer + occlusion filter, 640×360, 1 M synthetic points (docs/benchmarks.md, Depth).
    Depth(crate::depth::BenchDepthArgs),
    /// Forward time and peak memory of EVLoc / LEAR (docs/benchmarks.md, Networks).
    Net(crate::bench_net::NetBenchArgs),
    /// Time to build training batches from a prepared dataset (docs/benchmarks.md, Data).
    Loader(crate::dataset::BenchLoaderArgs),
    /// One training step (forward, losses, backward, clipping, AdamW) on a synthetic batch.
    Train(crate::train::BenchTrainArgs),
}

/// Runs one benchmark.
pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        // Benchmark dispatch (one arm per module).
        BenchCommand::Events(args) => crate::events::run_bench(args),
        BenchCommand::Depth(args) => crate::depth::run_bench(args),
        BenchCommand::Net(args) => crate::bench_net::run(args),
        BenchCommand::Loader(args) => crate::dataset::run_bench_loader(args),
        BenchCommand::Train(args) => crate::train::run_bench_train(args),
    }
}
