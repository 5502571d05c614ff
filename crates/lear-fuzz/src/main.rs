//! `lear-fuzz`: the mutation campaign over every reader of the project (issue #21 §1), on
//! stable Rust. `lear-fuzz run --inputs 100000 --out DIR` writes each reader's seed, reads that
//! many mutated inputs spread over the readers by weight, saves every panic, crash and hang
//! under `DIR/findings/<target>/`, and writes `DIR/report.md`. Its exit status is 1 when
//! anything was found. docs/reliability.md has the latest campaign.

mod campaign;
mod mutate;
mod structure;
mod targets;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "lear-fuzz", about = "Mutation campaign over LEAR's file readers")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a campaign.
    Run {
        /// Inputs in all, spread over the targets by their weights.
        #[arg(long, default_value_t = 10_000)]
        inputs: u64,
        /// The campaign's seed: the same seed reads the same inputs.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Only these targets (comma-separated; `lear-fuzz list` names them).
        #[arg(long, value_delimiter = ',')]
        targets: Vec<String>,
        /// Seeds, the workers' folders, findings and report.md.
        #[arg(long)]
        out: PathBuf,
        /// An input that takes longer is a hang, ms.
        #[arg(long, default_value_t = 20_000)]
        timeout_ms: u64,
    },
    /// List the targets.
    List,
    /// Read one saved input (a finding, a regression file) with its target's reader; exits 0
    /// unless the reader panics.
    Replay {
        #[arg(long)]
        target: String,
        /// The input file.
        #[arg(long)]
        input: PathBuf,
        /// A folder for the target's seed.
        #[arg(long)]
        out: PathBuf,
    },
    /// (internal) Read inputs FROM..TO of one target; run by `run` in a child process.
    #[command(hide = true)]
    Worker {
        #[arg(long)]
        target: String,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        seed: u64,
        #[arg(long)]
        from: u64,
        #[arg(long)]
        to: u64,
        #[arg(long)]
        timeout_ms: u64,
    },
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let all = targets::all();
    match cli.command {
        Cmd::List => {
            for t in &all {
                println!("{:<24} weight {:>2}  {}", t.name, t.weight, t.reader);
            }
            Ok(())
        }
        Cmd::Replay { target, input, out } => {
            let t = all.iter().find(|t| t.name == target).with_context(|| format!("no target {target}"))?;
            match campaign::replay(t, &input, &out)? {
                Ok(()) => println!("{}: accepted", input.display()),
                Err(e) => println!("{}: rejected: {e}", input.display()),
            }
            Ok(())
        }
        Cmd::Worker { target, out, seed, from, to, timeout_ms } => {
            let t = all.iter().find(|t| t.name == target).with_context(|| format!("no target {target}"))?;
            campaign::work(t, &out, seed, from, to, Duration::from_millis(timeout_ms))
        }
        Cmd::Run { inputs, seed, targets, out, timeout_ms } => {
            for name in &targets {
                if !all.iter().any(|t| &t.name == name) {
                    bail!("no target {name} (lear-fuzz list)");
                }
            }
            let chosen: Vec<&targets::Target> = all.iter().filter(|t| targets.is_empty() || targets.iter().any(|n| n == t.name)).collect();
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let exe = std::env::current_exe()?;
            let weights: u64 = chosen.iter().map(|t| u64::from(t.weight)).sum();
            let started = Instant::now();
            let mut rows = Vec::new();
            let mut given = 0u64;
            for (k, t) in chosen.iter().enumerate() {
                let share = if k + 1 == chosen.len() { inputs - given } else { inputs * u64::from(t.weight) / weights };
                given += share;
                let t0 = Instant::now();
                let tally = match campaign::run_target(&exe, t, &out, seed, share, Duration::from_millis(timeout_ms), &mut |_| {}) {
                    Ok(tally) => tally,
                    // An optional target without its seed (the .pth fixture) is reported, not fatal.
                    Err(e) if t.optional && campaign::seed(t, &out).is_err() => {
                        eprintln!("{}: left out: {e:#}", t.name);
                        continue;
                    }
                    Err(e) => return Err(e),
                };
                eprintln!(
                    "{:<24} {:>7} inputs  {:>7} rejected  {} panics  {} crashes  {} hangs  ({:.0} s)",
                    t.name,
                    tally.inputs,
                    tally.rejected,
                    tally.panics,
                    tally.crashes,
                    tally.hangs,
                    t0.elapsed().as_secs_f64()
                );
                rows.push((*t, tally));
            }
            let report = campaign::table(&rows, seed, started.elapsed().as_secs_f64());
            lear_io::write_bytes(&out.join("report.md"), report.as_bytes())?;
            println!("{report}");
            let found: u64 = rows.iter().map(|(_, r)| r.panics + r.crashes + r.hangs).sum();
            if found > 0 {
                eprintln!("{found} findings under {}", out.join("findings").display());
                std::process::exit(1);
            }
            Ok(())
        }
    }
}
