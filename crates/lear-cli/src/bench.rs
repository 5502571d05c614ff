//! `lear bench …`: each benchmark lives with its subcommand's module and prints what it measured.

use clap::Subcommand;

/// The benchmarks, one per hot path.
#[derive(Subcommand)]
pub enum BenchCommand {
    // Benchmark variants (one per module).
    /// Forward time and peak memory of EVLoc / LEAR (docs/benchmarks.md, Networks).
    Net(crate::bench_net::NetBenchArgs),
}

/// Runs one benchmark.
pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        // Benchmark dispatch (one arm per module).
        BenchCommand::Net(args) => crate::bench_net::run(args),
    }
}
