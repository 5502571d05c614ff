//! `lear ablation`: the paper's Table II on one's own data — the baseline, the oracle, Direct
//! Mask, CFF and CFF + IFR trained with the same budget from one base configuration, each
//! evaluated the same way, and the table of EPE, mean and median errors.
//!
//! ```toml
//! archs = ["evloc", "oracle", "direct-mask", "cff", "lear"]
//! out = "runs/ablation"
//! split = "test"
//! [base]                # a TrainConfig: everything but `arch` and `out` is shared
//! data = "runs/prepared"
//! net = "small"
//! steps = 2000
//! ```
//!
//! Each architecture trains into `out/<arch>/` and is evaluated into `out/<arch>/eval/`. A run
//! folder that already has checkpoints is resumed, so an interrupted ablation continues where
//! it stopped.

use std::fmt::Write as _;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use burn::tensor::Device;
use lear_data::Split;
use serde::{Deserialize, Serialize};

use crate::checkpoint::{RunDir, write_file};
use crate::config::{Arch, TrainConfig};
use crate::error::{Result, TrainError, io_err};
use crate::eval::Summary;
use crate::eval_run::{EvalRequest, run_eval};
use crate::train::{Event, train};

/// An ablation study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AblationConfig {
    /// The architectures, in table order.
    #[serde(default = "default_archs")]
    pub archs: Vec<Arch>,
    /// Where the runs and the table go.
    pub out: PathBuf,
    /// The split evaluated.
    #[serde(default = "default_split")]
    pub split: Split,
    /// Initial-pose CSVs for the test split (a folder), else seeded draws.
    #[serde(default)]
    pub init_poses: Option<PathBuf>,
    /// At most this many evaluation frames (0 = all).
    #[serde(default)]
    pub max_frames: usize,
    /// The shared training configuration.
    pub base: TrainConfig,
}

fn default_archs() -> Vec<Arch> {
    Arch::ALL.to_vec()
}

fn default_split() -> Split {
    Split::Test
}

impl AblationConfig {
    /// Reads and checks an ablation file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(io_err("read", path))?;
        let config: AblationConfig = toml::from_str(&text).map_err(|source| TrainError::Toml { path: path.to_path_buf(), source })?;
        if config.archs.is_empty() {
            return Err(TrainError::Field { path: path.to_path_buf(), field: "archs".into(), what: "no architecture listed".into() });
        }
        config.base.validate(path)?;
        Ok(config)
    }
}

/// One row of the table.
#[derive(Clone, Debug)]
pub struct AblationRow {
    /// The architecture.
    pub arch: Arch,
    /// Its evaluation.
    pub summary: Summary,
}

/// Trains and evaluates every architecture of `config` on `device`; writes
/// `out/ablation.md` and returns the rows. `on_event` sees each run's training events.
pub fn run_ablation(config: &AblationConfig, device: &Device, on_event: &mut dyn FnMut(Arch, Event) -> ControlFlow<()>) -> Result<Vec<AblationRow>> {
    if let Some(w) = &config.base.init_weights {
        return Err(TrainError::Invalid { path: w.clone(), what: "init_weights: an ablation trains every architecture from scratch at the same budget; remove the key".into() });
    }
    std::fs::create_dir_all(&config.out).map_err(io_err("create", &config.out))?;
    let mut rows = Vec::new();
    for &arch in &config.archs {
        let run_root = config.out.join(arch.name());
        let run = RunDir::new(&run_root);
        let train_config = TrainConfig { arch, out: Some(run_root.clone()), ..config.base.clone() };
        let resume = run.latest()?.is_some();
        let outcome = train(&train_config, &run, resume, device, &mut |e| on_event(arch, e))?;
        if outcome.steps < train_config.steps {
            return Err(TrainError::Invalid { path: run_root, what: format!("stopped at step {} of {}", outcome.steps, train_config.steps) });
        }
        let request = EvalRequest {
            checkpoint: run_root.clone(),
            data: None,
            description: None,
            split: config.split,
            init_poses: config.init_poses.clone(),
            seed: config.base.seed,
            iters: None,
            max_frames: config.max_frames,
            figure_frames: 1,
            out: run_root.join("eval"),
            workers: config.base.workers,
            flow_match: Default::default(),
            flow_source: Default::default(),
        };
        let output = run_eval(&request, device, &mut |_, _, _| {})?;
        rows.push(AblationRow { arch, summary: output.summary });
    }
    write_file(&config.out.join("ablation.md"), table(&rows).as_bytes())?;
    Ok(rows)
}

/// The Table II analogue: EPE, mean and median translation and rotation errors, failures.
pub fn table(rows: &[AblationRow]) -> String {
    let f = |v: f64| if v.is_finite() { format!("{v:.2}") } else { "–".into() };
    let mut out = String::from("| model | EPE (px) | mean t (cm) / R (°) | median t (cm) / R (°) | frames | failed |\n|---|---|---|---|---|---|\n");
    for r in rows {
        let s = &r.summary;
        let _ = writeln!(
            out,
            "| {} | {} | {} / {} | {} / {} | {} | {} |",
            r.arch,
            f(s.epe_median),
            f(s.mean_trans_cm),
            f(s.mean_rot_deg),
            f(s.median_trans_cm),
            f(s.median_rot_deg),
            s.frames,
            s.failures
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_an_ablation_file_with_defaults() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("abl.toml");
        std::fs::write(&path, "out = \"runs/abl\"\n[base]\nnet = \"tiny\"\ncrop_width = 64\ncrop_height = 48\nsteps = 10\n").unwrap();
        let c = AblationConfig::read(&path).unwrap();
        assert_eq!(c.archs, Arch::ALL.to_vec());
        assert_eq!((c.split, c.base.steps), (Split::Test, 10));
        std::fs::write(&path, "out = \"x\"\narchs = []\n[base]\n").unwrap();
        let e = AblationConfig::read(&path).unwrap_err().to_string();
        assert!(e.contains("archs"), "{e}");
    }
}
