//! `lear import`: the authors' PyTorch checkpoints into our model files (lear-net;
//! lear-reference.md §2.11 key mapping, weights.rs format).

use std::path::{Path, PathBuf};

use anyhow::Context;
use burn::tensor::Device;
use clap::{Args, ValueEnum};
use lear_net::{ImportReport, NetError};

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

/// The CPU device the import runs on (the weights are only copied, never computed with): the
/// build's default backend, which is a CPU one.
fn cpu_device() -> Device {
    lear_localize::Backend::default().device()
}

/// Runs `lear import`.
pub fn run_import(args: ImportArgs) -> anyhow::Result<()> {
    match args.arch {
        NetArch::Evloc => import_and_save(&args, lear_net::import::import_evloc, lear_net::save_evloc),
        NetArch::Lear => import_and_save(&args, lear_net::import_lear, lear_net::save_lear),
    }
}

/// Imports `args.checkpoint` with `import` (an architecture's official-checkpoint importer) on
/// the CPU and writes the model to `args.out` with `save` (the same architecture's writer).
fn import_and_save<M>(
    args: &ImportArgs,
    import: impl FnOnce(&Path, &Device) -> Result<(M, ImportReport), NetError>,
    save: impl FnOnce(&M, &Path) -> Result<(), NetError>,
) -> anyhow::Result<()> {
    let (model, report) =
        import(&args.checkpoint, &cpu_device()).with_context(|| format!("importing {}", args.checkpoint.display()))?;
    save(&model, &args.out).with_context(|| format!("writing {}", args.out.display()))?;
    tracing::info!(
        applied = report.applied,
        ignored = report.ignored.len(),
        "imported {} into {}",
        args.checkpoint.display(),
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `evloc_formula.pth` of the parity fixture (`LEAR_PARITY_FIXTURE` overrides the folder).
    fn formula_checkpoint() -> PathBuf {
        let dir = std::env::var_os("LEAR_PARITY_FIXTURE")
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/parity")));
        let path = dir.join("evloc_formula.pth");
        assert!(path.is_file(), "missing parity fixture {} (set LEAR_PARITY_FIXTURE)", path.display());
        path
    }

    #[test]
    fn each_arch_imports_with_its_own_importer_and_writer() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("evloc.bpk");
        run_import(ImportArgs { checkpoint: formula_checkpoint(), arch: NetArch::Evloc, out: out.clone() }).unwrap();
        let model = lear_net::load_evloc(&out, &cpu_device()).unwrap();
        assert_eq!(model.config, lear_net::NetConfig::default());
        // The EVLoc checkpoint lacks LEAR's edge branch: the LEAR arm refuses it, naming the file.
        let lear_out = dir.path().join("lear.bpk");
        let err = run_import(ImportArgs { checkpoint: formula_checkpoint(), arch: NetArch::Lear, out: lear_out.clone() })
            .unwrap_err();
        let message = format!("{err:#}");
        assert!(message.contains("evloc_formula.pth") && message.contains("not in the file"), "{message}");
        assert!(!lear_out.exists());
    }
}
