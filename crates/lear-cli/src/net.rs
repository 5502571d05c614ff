//! `lear import`: the authors' PyTorch checkpoints into our model files (lear-net;
//! lear-reference.md §2.11 key mapping, weights.rs format).

use std::path::PathBuf;

use anyhow::Context;
use burn::tensor::Device;
use clap::{Args, ValueEnum};

/// Which network a checkpoint holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum NetArch {
    /// EVLoc, the baseline `Backbone_Event` (lear-reference.md §2.2).
    Evloc,
    /// LEAR, `Backbone_Edge_FF` (lear-reference.md §2.3).
    Lear,
}

/// `lear import OFFICIAL.pth --arch evloc|lear --out MODEL`.
#[derive(Debug, Args)]
pub struct ImportArgs {
    /// The official checkpoint (`.pth`, a DataParallel state dict as LEAR's main.py saves it).
    pub checkpoint: PathBuf,
    /// Architecture of the checkpoint.
    #[arg(long, value_enum)]
    pub arch: NetArch,
    /// Output model file (burnpack with the architecture and configuration; written atomically).
    #[arg(long)]
    pub out: PathBuf,
}

/// The CPU device the import runs on (the weights are only copied, never computed with).
fn cpu_device() -> Device {
    #[cfg(feature = "flex")]
    return Device::flex();
    #[cfg(all(not(feature = "flex"), feature = "tch"))]
    #[allow(deprecated)] // burn-tch is deprecated in 0.22 but is our GPU path
    return Device::libtorch();
}

/// Runs `lear import`.
pub fn run_import(args: ImportArgs) -> anyhow::Result<()> {
    let device = cpu_device();
    match args.arch {
        NetArch::Evloc => {
            let (model, report) = lear_net::import::import_evloc(&args.checkpoint, &device)
                .with_context(|| format!("importing {}", args.checkpoint.display()))?;
            lear_net::save_evloc(&model, &args.out).with_context(|| format!("writing {}", args.out.display()))?;
            tracing::info!(
                applied = report.applied,
                ignored = report.ignored.len(),
                "imported {} into {}",
                args.checkpoint.display(),
                args.out.display()
            );
        }
        NetArch::Lear => {
            let (model, report) = lear_net::import_lear(&args.checkpoint, &device)
                .with_context(|| format!("importing {}", args.checkpoint.display()))?;
            lear_net::save_lear(&model, &args.out).with_context(|| format!("writing {}", args.out.display()))?;
            tracing::info!(
                applied = report.applied,
                ignored = report.ignored.len(),
                "imported {} into {}",
                args.checkpoint.display(),
                args.out.display()
            );
        }
    }
    Ok(())
}
