//! The run folder and its checkpoints (style.md §3). A checkpoint is a directory written as
//! `step-N.tmp/` and renamed to `step-N/` once complete, so a run killed at any moment leaves
//! only whole checkpoints:
//!
//! ```text
//! RUNDIR/config.toml                 the run's configuration
//! RUNDIR/metrics.csv                 one row per training step
//! RUNDIR/val.csv                     one row per validation
//! RUNDIR/checkpoints/step-00000100/  model.bpk, optim.bpk, state.toml
//! RUNDIR/best/                       the checkpoint with the best validation pose score
//! ```
//!
//! `model.bpk` and `optim.bpk` are burnpack files: they keep burn's parameter ids, which key
//! AdamW's moments, so a resumed optimiser continues exactly (safetensors would reset them).
//! The learning rate is a function of the step ([`crate::schedule`]) and every random draw of
//! the data a function of (seed, epoch, sample) ([`lear_data::loader`]), so the step is the
//! whole of the remaining state: a resumed run repeats the uninterrupted one bit for bit.

use std::path::{Path, PathBuf};

use burn::optim::ModuleOptimizer;
use burn::tensor::Device;
use serde::{Deserialize, Serialize};

use crate::config::TrainConfig;
use crate::error::{Result, TrainError, io_err};
use crate::model::{FlowNet, load_weights, save_weights};

/// The format tag of `state.toml`.
pub const STATE_FORMAT: &str = "lear-checkpoint-1";

/// What a checkpoint records besides the tensors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointState {
    /// [`STATE_FORMAT`].
    pub format: String,
    /// Training steps completed.
    pub step: usize,
    /// The best validation pose score so far, and its step.
    pub best: Option<(f64, usize)>,
    /// Batches whose edge term was skipped so far (no edge pixel, or only edge pixels).
    pub edge_skipped: u64,
    /// Steps skipped so far because their loss or gradient norm was not finite
    /// ([`crate::TrainConfig::max_nonfinite_steps`]); absent in checkpoints that had none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub nonfinite_skipped: u64,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// The paths of a run folder.
#[derive(Clone, Debug)]
pub struct RunDir {
    /// The folder.
    pub root: PathBuf,
}

impl RunDir {
    /// The run folder at `root` (not created).
    pub fn new(root: &Path) -> Self {
        RunDir { root: root.to_path_buf() }
    }

    /// `config.toml`.
    pub fn config(&self) -> PathBuf {
        self.root.join("config.toml")
    }

    /// `metrics.csv`.
    pub fn metrics(&self) -> PathBuf {
        self.root.join("metrics.csv")
    }

    /// `val.csv`.
    pub fn val(&self) -> PathBuf {
        self.root.join("val.csv")
    }

    /// `checkpoints/`.
    pub fn checkpoints(&self) -> PathBuf {
        self.root.join("checkpoints")
    }

    /// `best/`.
    pub fn best(&self) -> PathBuf {
        self.root.join("best")
    }

    /// The checkpoint folder of `step`.
    pub fn checkpoint(&self, step: usize) -> PathBuf {
        self.checkpoints().join(format!("step-{step:08}"))
    }

    /// The complete checkpoints, by step.
    pub fn list(&self) -> Result<Vec<(usize, PathBuf)>> {
        let dir = self.checkpoints();
        if !dir.is_dir() {
            return Ok(Vec::new());
        }
        let mut out = Vec::new();
        for entry in std::fs::read_dir(&dir).map_err(io_err("list", &dir))? {
            let entry = entry.map_err(io_err("list", &dir))?;
            let name = entry.file_name();
            if let Some(step) = name.to_str().and_then(|n| n.strip_prefix("step-")).and_then(|n| n.parse::<usize>().ok()) {
                out.push((step, entry.path()));
            }
        }
        out.sort();
        Ok(out)
    }

    /// The latest complete checkpoint.
    pub fn latest(&self) -> Result<Option<(usize, PathBuf)>> {
        Ok(self.list()?.pop())
    }

    /// Puts back a `best/` left aside by a swap that a crash interrupted.
    pub fn recover_best(&self) -> Result<()> {
        let (best, old) = (self.best(), self.root.join("best.old"));
        if !best.exists() && old.exists() {
            std::fs::rename(&old, &best).map_err(io_err("restore", &best))?;
        }
        Ok(())
    }
}

/// Writes a checkpoint of `model` and `optim` after `state.step` steps into `dir` (created as
/// `dir.tmp` and renamed), with a copy of the run's `config`.
pub fn write_checkpoint<M: FlowNet>(dir: &Path, model: &M, optim: &ModuleOptimizer, state: &CheckpointState, config: &TrainConfig) -> Result<()> {
    let tmp = dir.with_extension("tmp");
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(io_err("remove", &tmp))?;
    }
    std::fs::create_dir_all(&tmp).map_err(io_err("create", &tmp))?;
    save_weights(model, &tmp.join("model.bpk"))?;
    let optim_path = tmp.join("optim.bpk");
    optim.save(&optim_path).map_err(|e| TrainError::Record { path: optim_path.clone(), what: format!("optimiser state: {e}") })?;
    let state_text = toml::to_string_pretty(state).expect("a checkpoint state serialises");
    write_file(&tmp.join("state.toml"), state_text.as_bytes())?;
    write_file(&tmp.join("config.toml"), config.to_toml().as_bytes())?;
    // Replacing a folder: the old one is moved aside first, so a crash leaves one of the two
    // whole ([`RunDir::recover_best`] puts a moved-aside `best/` back).
    let old = dir.with_extension("old");
    if dir.exists() {
        std::fs::rename(dir, &old).map_err(io_err("move aside", dir))?;
    }
    std::fs::rename(&tmp, dir).map_err(io_err("finish", dir))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(io_err("remove", &old))?;
    }
    Ok(())
}

/// Reads a checkpoint's state.
pub fn read_state(dir: &Path) -> Result<CheckpointState> {
    let path = dir.join("state.toml");
    let text = std::fs::read_to_string(&path).map_err(io_err("read", &path))?;
    let state: CheckpointState = toml::from_str(&text).map_err(|source| TrainError::Toml { path: path.clone(), source })?;
    if state.format != STATE_FORMAT {
        return Err(TrainError::Field { path, field: "format".into(), what: format!("`{}`, expected `{STATE_FORMAT}`", state.format) });
    }
    Ok(state)
}

/// Reads the configuration a checkpoint (or run folder) was trained with.
pub fn read_checkpoint_config(dir: &Path) -> Result<TrainConfig> {
    TrainConfig::read(&dir.join("config.toml"))
}

/// Loads a checkpoint's model (built from its own `config.toml`) onto `device`.
pub fn load_checkpoint_model<M: FlowNet>(dir: &Path, device: &Device) -> Result<(M, TrainConfig)> {
    let config = read_checkpoint_config(dir)?;
    let model = load_weights::<M>(config.arch, config.net, config.image(), &dir.join("model.bpk"), device)?;
    Ok((model, config))
}

/// Loads a checkpoint's optimiser state into `optim`.
pub fn load_optimizer(dir: &Path, optim: ModuleOptimizer) -> Result<ModuleOptimizer> {
    let path = dir.join("optim.bpk");
    optim.load(&path).map_err(|e| TrainError::Record { path, what: format!("optimiser state: {e}") })
}

/// Writes `bytes` to `path` atomically (lear-io: a part file beside it, then a rename).
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    lear_io::write_bytes(path, bytes).map_err(io_err("write", path))
}

/// The network an architecture trains: runs of one family share their weights' layout
/// (EVLoc and the oracle; LEAR and CFF-only).
fn network_family(arch: crate::config::Arch) -> &'static str {
    use crate::config::Arch;
    match arch {
        Arch::Evloc | Arch::Oracle | Arch::I2dloc => "evloc",
        Arch::Lear | Arch::Cff => lear_net::LEAR_ARCH,
        Arch::DirectMask => "direct-mask",
    }
}

/// Loads the weights `path` names (a `lear import` / `lear export` model file or model folder,
/// or a checkpoint or run folder of the same network and widths) into `model`, a network built
/// for `config`: the starting point of [`TrainConfig::init_weights`]. Errors name `path` and
/// the key.
pub fn load_initial_weights<M: FlowNet>(model: M, config: &TrainConfig, path: &Path) -> Result<M> {
    let bad = |what: String| TrainError::Invalid { path: path.to_path_buf(), what: format!("init_weights: {what}") };
    let family = network_family(config.arch);
    let file = if path.is_file() {
        Some(path.to_path_buf())
    } else if path.join("model.toml").is_file() {
        Some(path.join("model.bpk"))
    } else {
        None
    };
    if let Some(file) = file {
        let (arch, _) = lear_net::weights::read_header(&file).map_err(|e| bad(e.to_string()))?;
        if arch != family {
            return Err(bad(format!("{} holds a `{arch}` model; this run trains `{}`", file.display(), config.arch)));
        }
        return lear_net::weights::load_into(model, &file).map_err(|e| bad(format!("{} does not fit a `{}` network of widths `{:?}`: {e}", file.display(), config.arch, config.net)));
    }
    let dir = crate::train::resolve_checkpoint(path).map_err(|e| bad(e.to_string()))?;
    let saved = read_checkpoint_config(&dir).map_err(|e| bad(e.to_string()))?;
    if saved.image() != config.image() {
        return Err(bad(format!(
            "{} was trained on {} frames; this run trains on {} frames",
            dir.display(),
            saved.image().name(),
            config.image().name()
        )));
    }
    if (network_family(saved.arch), saved.net) != (family, config.net) {
        return Err(bad(format!(
            "{} is a `{}` network of widths `{:?}`; this run trains `{}` of widths `{:?}`",
            dir.display(),
            saved.arch,
            saved.net,
            config.arch,
            config.net
        )));
    }
    let file = dir.join("model.bpk");
    model.try_load_file(&file).map_err(|e| bad(format!("{}: model weights: {e}", file.display())))
}
