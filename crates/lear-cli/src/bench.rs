//! `lear bench …`: each benchmark lives with its subcommand's module and prints what it measured.

use clap::Subcommand;

/// The benchmarks, one per hot path.
#[derive(Subcommand)]
pub enum BenchCommand {
    // Benchmark variants (one per module).
}

/// Runs one benchmark.
pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        // Benchmark dispatch (one arm per module).
    }
}
