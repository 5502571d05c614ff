//! The network a localiser runs, wherever it comes from: the shipped default model, a model
//! folder written by [`export_model`], a model file of `lear import` (the authors'
//! checkpoints, lear-reference.md §2.11), or a training checkpoint or run folder of `lear train`.
//!
//! A *model folder* holds `model.bpk` (our burnpack format: weights plus the architecture and
//! its configuration, lear-net's `weights` module) and `model.toml`, the [`ModelCard`]: the
//! input the network was trained on (crop, depth normalisation, map crop, event frame) and how
//! many iterations to run. A bare model file gets the official M3ED card.

use std::path::{Path, PathBuf};

use burn::tensor::{Device, Tensor};
use lear_data::{EventFrameOptions, ImageKind, MapRange, SampleOptions};
use lear_net::{BackboneEdge, BackboneEdgeFF, BackboneEvent, ImageInput, NetError};
use lear_train::model::{FlowNet, Inference};
use lear_train::{Arch, TrainConfig};
use serde::{Deserialize, Serialize};

use crate::error::{LocalizeError, Result, io_err};

/// The file name of a model folder's weights.
pub const MODEL_FILE: &str = "model.bpk";
/// The file name of a model folder's card.
pub const CARD_FILE: &str = "model.toml";

/// What a model expects of its input, and how it is run. The defaults are the official M3ED
/// test settings (lear-reference.md §4, §6, §9): a 512×288 centre crop of the half-resolution
/// event frame, depth / 10 m, the indoor map crop, 24 iterations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelCard {
    /// Network input width, px (a centre crop of the event frame; a multiple of 8).
    pub crop_width: usize,
    /// Network input height, px (a multiple of 8).
    pub crop_height: usize,
    /// Depth normalisation, metres.
    pub max_depth_m: f32,
    /// The local-map crop box (§7.1).
    pub range: MapRange,
    /// Flow iterations at test time.
    pub iters: usize,
    /// How event frames are made (§6).
    pub events: EventFrameOptions,
    /// Where the weights come from (free text: the training data and command).
    pub trained_on: String,
}

impl Default for ModelCard {
    fn default() -> Self {
        ModelCard {
            crop_width: 512,
            crop_height: 288,
            max_depth_m: 10.0,
            range: MapRange::Indoor,
            iters: 24,
            events: EventFrameOptions::default(),
            trained_on: String::new(),
        }
    }
}

impl ModelCard {
    /// The card of a model trained with `config` (crop, depth normalisation, test iterations;
    /// the map crop follows the depth normalisation as in the official scripts).
    pub fn from_training(config: &TrainConfig, trained_on: String) -> Self {
        let range = if config.max_depth_m > 10.0 { MapRange::Outdoor } else { MapRange::Indoor };
        ModelCard {
            crop_width: config.crop_width,
            crop_height: config.crop_height,
            max_depth_m: config.max_depth_m,
            range,
            iters: config.test_iters,
            events: EventFrameOptions::default(),
            trained_on,
        }
    }

    /// The sample options of this card.
    pub fn sample_options(&self) -> SampleOptions {
        SampleOptions { crop_width: self.crop_width, crop_height: self.crop_height, max_depth_m: self.max_depth_m, ..SampleOptions::default() }
    }

    /// Reads a card, naming the file and the field on error.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(io_err("read", path))?;
        let card: ModelCard = toml::from_str(&text).map_err(|e| LocalizeError::Invalid { path: path.to_path_buf(), what: e.to_string() })?;
        card.validate().map_err(|what| LocalizeError::Invalid { path: path.to_path_buf(), what })?;
        Ok(card)
    }

    /// Checks the sizes and counts.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if self.crop_width == 0 || self.crop_height == 0 || self.crop_width % 8 != 0 || self.crop_height % 8 != 0 {
            return Err(format!("crop {}×{}: both sides must be positive multiples of 8", self.crop_width, self.crop_height));
        }
        if !(self.max_depth_m.is_finite() && self.max_depth_m > 0.0) {
            return Err(format!("max_depth_m = {}: must be a positive number of metres", self.max_depth_m));
        }
        if self.iters == 0 {
            return Err("iters = 0: at least one flow iteration is needed".into());
        }
        if self.events.window_us <= 0 {
            return Err(format!("events.window_us = {}: must be positive", self.events.window_us));
        }
        Ok(())
    }
}

/// Where a model comes from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ModelSource {
    /// The model shipped with this project ([`default_model_dir`]).
    Default,
    /// A model folder, a model file, a checkpoint or a run folder.
    Path(PathBuf),
}

impl std::str::FromStr for ModelSource {
    type Err = std::convert::Infallible;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        Ok(if s == "default" { ModelSource::Default } else { ModelSource::Path(PathBuf::from(s)) })
    }
}

/// The shipped model's folder: `$LEAR_DEFAULT_MODEL` if set, else `models/default` of the
/// repository the binary was built in (found beside the executable's `target/` folder, or at
/// the path the crate was compiled from).
pub fn default_model_dir() -> Result<PathBuf> {
    if let Some(dir) = std::env::var_os("LEAR_DEFAULT_MODEL") {
        return Ok(PathBuf::from(dir));
    }
    let mut candidates = Vec::new();
    if let Ok(exe) = std::env::current_exe() {
        // target/{release,debug}/lear or target/{release,debug}/deps/<test>.
        candidates.extend(exe.ancestors().skip(1).take(4).map(|dir| dir.join("models/default")));
    }
    candidates.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/default"));
    candidates.iter().find(|dir| dir.join(MODEL_FILE).is_file()).cloned().ok_or_else(|| LocalizeError::Invalid {
        path: candidates.last().cloned().unwrap_or_default(),
        what: format!(
            "no default model ({MODEL_FILE}) found; looked in {}. Set LEAR_DEFAULT_MODEL to a model folder or pass --model",
            candidates.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", ")
        ),
    })
}

/// The loaded network, one variant per architecture family.
enum Net {
    Evloc(BackboneEvent),
    Lear(BackboneEdgeFF),
    DirectMask(BackboneEdge),
}

/// A network ready for inference, with its card.
pub struct Model {
    net: Net,
    /// The architecture.
    pub arch: Arch,
    /// The input it expects and how it is run.
    pub card: ModelCard,
    /// The file the weights came from.
    pub weights: PathBuf,
}

impl Model {
    /// The frames the network reads: event frames, or RGB frames (a model trained with
    /// `image = "rgb"`, I2D-Loc among them), as its weights' configuration records.
    pub fn image(&self) -> ImageKind {
        lear_train::model::image_kind(match &self.net {
            Net::Evloc(m) => m.config.image_input,
            Net::Lear(m) => m.config.net.image_input,
            Net::DirectMask(m) => m.config.image_input,
        })
    }

    /// How the samples of this model are built: the card's settings for its image.
    pub fn sample_options(&self) -> SampleOptions {
        SampleOptions { image: self.image(), ..self.card.sample_options() }
    }
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Model").field("arch", &self.arch).field("card", &self.card).field("weights", &self.weights).finish()
    }
}

impl Model {
    /// Loads `source` onto `device` (a plain device: inference only).
    pub fn load(source: &ModelSource, device: &Device) -> Result<Self> {
        let path = match source {
            ModelSource::Default => default_model_dir()?,
            ModelSource::Path(p) => p.clone(),
        };
        if path.is_file() {
            return Self::load_file(&path, ModelCard::default(), device);
        }
        if !path.is_dir() {
            return Err(LocalizeError::Invalid { path, what: "no such model file or folder".into() });
        }
        if path.join(CARD_FILE).is_file() || (path.join(MODEL_FILE).is_file() && !path.join("state.toml").is_file()) {
            let card = if path.join(CARD_FILE).is_file() { ModelCard::read(&path.join(CARD_FILE))? } else { ModelCard::default() };
            return Self::load_file(&path.join(MODEL_FILE), card, device);
        }
        Self::load_checkpoint(&path, device)
    }

    /// A model file with our header (`lear import`, [`export_model`]).
    fn load_file(file: &Path, card: ModelCard, device: &Device) -> Result<Self> {
        let (arch_name, _) = lear_net::weights::read_header(file)?;
        let (net, arch) = match arch_name.as_str() {
            "evloc" => {
                let net = lear_net::load_evloc(file, device)?;
                let arch = if net.config.image_input == ImageInput::Rgb { Arch::I2dloc } else { Arch::Evloc };
                (Net::Evloc(net), arch)
            }
            lear_net::LEAR_ARCH => {
                let net = lear_net::load_lear(file, device)?;
                let arch = if net.config.ifr { Arch::Lear } else { Arch::Cff };
                (Net::Lear(net), arch)
            }
            other => {
                return Err(LocalizeError::Invalid { path: file.to_path_buf(), what: format!("holds a `{other}` model; expected `evloc` or `lear`") });
            }
        };
        Ok(Model { net, arch, card, weights: file.to_path_buf() })
    }

    /// A checkpoint or run folder of `lear train` (its `config.toml` names the network).
    fn load_checkpoint(path: &Path, device: &Device) -> Result<Self> {
        let dir = lear_train::train::resolve_checkpoint(path)?;
        let config = lear_train::checkpoint::read_checkpoint_config(&dir)?;
        let card = ModelCard::from_training(&config, format!("checkpoint {}", dir.display()));
        use lear_train::checkpoint::load_checkpoint_model;
        let net = match config.arch {
            Arch::Evloc | Arch::I2dloc => Net::Evloc(load_checkpoint_model::<BackboneEvent>(&dir, device)?.0),
            Arch::Lear | Arch::Cff => Net::Lear(load_checkpoint_model::<BackboneEdgeFF>(&dir, device)?.0),
            Arch::DirectMask => Net::DirectMask(load_checkpoint_model::<BackboneEdge>(&dir, device)?.0),
            Arch::Oracle => {
                return Err(LocalizeError::Invalid {
                    path: dir,
                    what: "an `oracle` model reads ground-truth edges: an upper bound for `lear eval`, not a localiser".into(),
                });
            }
        };
        Ok(Model { net, arch: config.arch, card, weights: dir.join(MODEL_FILE) })
    }

    /// Runs the network on one input ([B, 1, H, W] depth, [B, 2, H, W] events or [B, 3, H, W]
    /// RGB) for `iters` iterations; `keep_all` keeps every iteration's flow and edge map
    /// (figures).
    pub fn infer(&self, depth: Tensor<4>, event: Tensor<4>, iters: usize, keep_all: bool) -> std::result::Result<Inference, NetError> {
        match &self.net {
            Net::Evloc(m) => m.infer(depth, event, iters, keep_all),
            Net::Lear(m) => m.infer(depth, event, iters, keep_all),
            Net::DirectMask(m) => m.infer(depth, event, iters, keep_all),
        }
    }
}

/// Writes the model of a checkpoint (or a run folder's best) as a model folder `out`:
/// `model.bpk` with the architecture header and `model.toml` (its card, `trained_on` filled
/// in). EVLoc, LEAR and CFF only (the formats `lear import` writes too).
pub fn export_model(checkpoint: &Path, out: &Path, trained_on: &str, device: &Device) -> Result<PathBuf> {
    let dir = lear_train::train::resolve_checkpoint(checkpoint)?;
    let config = lear_train::checkpoint::read_checkpoint_config(&dir)?;
    std::fs::create_dir_all(out).map_err(io_err("create", out))?;
    let file = out.join(MODEL_FILE);
    match config.arch {
        Arch::Evloc | Arch::I2dloc => {
            let (m, _) = lear_train::checkpoint::load_checkpoint_model::<BackboneEvent>(&dir, device)?;
            lear_net::save_evloc(&m, &file)?;
        }
        Arch::Lear | Arch::Cff => {
            let (m, _) = lear_train::checkpoint::load_checkpoint_model::<BackboneEdgeFF>(&dir, device)?;
            lear_net::save_lear(&m, &file)?;
        }
        other => {
            return Err(LocalizeError::Invalid { path: dir, what: format!("`{other}` models are not exported (use the checkpoint folder itself)") });
        }
    }
    let card = ModelCard::from_training(&config, trained_on.to_string());
    let text = toml::to_string_pretty(&card).map_err(|e| LocalizeError::Invalid { path: out.join(CARD_FILE), what: e.to_string() })?;
    lear_train::checkpoint::write_file(&out.join(CARD_FILE), text.as_bytes())?;
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_card_is_the_official_m3ed_test_and_round_trips() {
        let card = ModelCard::default();
        assert_eq!((card.crop_width, card.crop_height, card.iters, card.max_depth_m), (512, 288, 24, 10.0));
        let text = toml::to_string_pretty(&card).unwrap();
        assert_eq!(toml::from_str::<ModelCard>(&text).unwrap(), card);
    }

    #[test]
    fn a_bad_card_names_the_file_and_the_field() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(CARD_FILE);
        std::fs::write(&path, "crop_width = 250\n").unwrap();
        let err = ModelCard::read(&path).unwrap_err().to_string();
        assert!(err.contains("model.toml") && err.contains("multiples of 8"), "{err}");
        std::fs::write(&path, "crop_widht = 256\n").unwrap();
        let err = ModelCard::read(&path).unwrap_err().to_string();
        assert!(err.contains("model.toml") && err.contains("crop_widht"), "{err}");
    }

    /// The shipped model (models/default) is found without a path and loads with its card.
    #[test]
    fn the_default_model_loads_without_a_path() {
        let dir = default_model_dir().expect("models/default is part of the repository");
        let card = ModelCard::read(&dir.join(CARD_FILE)).unwrap();
        let model = Model::load(&ModelSource::Default, &Device::flex()).unwrap();
        assert_eq!(model.card, card);
        assert_eq!(model.arch, Arch::Lear);
        assert!(!card.trained_on.is_empty(), "the card says how the model was made");
    }

    #[test]
    fn missing_and_truncated_models_are_clear_errors() {
        let device = Device::flex();
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope.bpk");
        let err = Model::load(&ModelSource::Path(missing), &device).unwrap_err().to_string();
        assert!(err.contains("nope.bpk") && err.contains("no such"), "{err}");
        // A real model file cut in half.
        let whole = dir.path().join("whole.bpk");
        let net = BackboneEvent::new(&lear_net::NetConfig::tiny(), &device).unwrap();
        lear_net::save_evloc(&net, &whole).unwrap();
        let bytes = std::fs::read(&whole).unwrap();
        let cut = dir.path().join("cut.bpk");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let err = Model::load(&ModelSource::Path(cut), &device).unwrap_err().to_string();
        assert!(err.contains("cut.bpk"), "{err}");
        let model = Model::load(&ModelSource::Path(whole), &device).unwrap();
        assert_eq!(model.arch, Arch::Evloc);
    }
}
