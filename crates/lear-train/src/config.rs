//! The run configuration, one TOML file (`lear train --config RUN.toml`); every key has the
//! official default (lear-reference.md §10), and `lear train`'s flags override the key of the
//! same name.
//!
//! ```toml
//! arch = "lear"            # evloc | lear | cff | direct-mask | oracle | i2dloc
//! image = "events"         # events | rgb: the frames trained on (default: the arch's)
//! net = "paper"            # paper | small | tiny: the network widths
//! data = "prepared/"       # a prepared dataset (`lear prepare`)
//! description = "datasets/m3ed.toml"   # optional; default: every prepared sequence, temporal split
//! crop_width = 512         # the crop (multiples of 8); `--size 512x288`
//! crop_height = 288
//! steps = 20000
//! [optimizer]
//! lr = 4e-5
//! ```

use std::path::{Path, PathBuf};

use lear_data::{ImageKind, PerturbationRamp, SampleOptions};
use lear_data::augment::AugmentOptions;
use lear_geom::PerturbationRange;
use lear_net::{LearConfig, NetConfig};
use serde::{Deserialize, Serialize};

use crate::error::{Result, TrainError, io_err};

/// Which network is trained (lear-reference.md §1.3, §2.8).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Arch {
    /// EVLoc (`Backbone_Event`): the baseline; flow loss only.
    Evloc,
    /// LEAR (`Backbone_Edge_FF`): CFF + IFR; flow and edge losses.
    Lear,
    /// "(a) CFF only": LEAR without IFR, one edge map.
    Cff,
    /// Direct Mask: a stand-alone HED masks the depth in front of EVLoc.
    DirectMask,
    /// Oracle: EVLoc fed the depth kept on the GT edge mask (§4.7).
    Oracle,
    /// I2D-Loc, the RGB peer of the paper's Table I: EVLoc's network on a standard camera's
    /// RGB frame (ImageNet-normalised, §7.3); flow loss only. Its frames are always RGB.
    I2dloc,
}

impl Arch {
    /// Every event-camera architecture, in the order of the paper's Table II (the ablation's).
    pub const ALL: [Arch; 5] = [Arch::Evloc, Arch::Oracle, Arch::DirectMask, Arch::Cff, Arch::Lear];

    /// The name used in configs, flags and reports.
    pub fn name(self) -> &'static str {
        match self {
            Arch::Evloc => "evloc",
            Arch::Lear => "lear",
            Arch::Cff => "cff",
            Arch::DirectMask => "direct-mask",
            Arch::Oracle => "oracle",
            Arch::I2dloc => "i2dloc",
        }
    }

    /// The frames the architecture trains on unless a run says otherwise: RGB for I2D-Loc,
    /// event frames for the others.
    pub fn default_image(self) -> ImageKind {
        match self {
            Arch::I2dloc => ImageKind::Rgb,
            _ => ImageKind::Events,
        }
    }

    /// Whether the network predicts edge maps (and so trains with the edge loss).
    pub fn has_edges(self) -> bool {
        matches!(self, Arch::Lear | Arch::Cff | Arch::DirectMask)
    }
}

impl std::fmt::Display for Arch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Arch {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Arch::ALL
            .into_iter()
            .chain([Arch::I2dloc])
            .find(|a| a.name() == s)
            .ok_or_else(|| format!("arch `{s}`: expected evloc, lear, cff, direct-mask, oracle or i2dloc"))
    }
}

/// The network widths.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NetSize {
    /// The paper's (official checkpoints load into these).
    Paper,
    /// About a tenth of the paper's multiply-adds: the CPU training configuration.
    Small,
    /// [`NetSize::Small`]'s widths over a correlation pyramid of 3 levels instead of 4
    /// (lear-reference.md §2.5), so that inputs down to 64 px fit
    /// ([`NetConfig::min_input_size`]): training at a quarter of the pixels of `small`.
    #[serde(rename = "small-3-levels")]
    SmallThreeLevels,
    /// Test-sized ([`NetConfig::tiny`]): for unit tests and smoke runs.
    Tiny,
}

impl NetSize {
    /// The flow network's widths.
    pub fn net(self) -> NetConfig {
        match self {
            NetSize::Paper => NetConfig::new(),
            NetSize::Small => NetConfig::new()
                .with_encoder_widths([32, 48, 64])
                .with_feature_dim(128)
                .with_hidden_dim(64)
                .with_context_dim(64)
                .with_motion_corr_widths([128, 96])
                .with_motion_flow_widths([64, 32])
                .with_motion_dim(64)
                .with_head_dim(128),
            NetSize::SmallThreeLevels => NetSize::Small.net().with_corr_levels(3),
            NetSize::Tiny => NetConfig::tiny(),
        }
    }

    /// LEAR's configuration at this size (`ifr` on).
    pub fn lear(self) -> LearConfig {
        match self {
            NetSize::Paper => LearConfig::new(),
            NetSize::Small | NetSize::SmallThreeLevels => LearConfig::new().with_net(self.net()).with_edge_widths([16, 32, 64, 128, 128]),
            NetSize::Tiny => LearConfig::tiny(),
        }
    }
}

/// AdamW and the OneCycle schedule (§10); the defaults are RAFT's and LEAR's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OptimizerConfig {
    /// Peak learning rate (OneCycle `max_lr`).
    pub lr: f64,
    /// AdamW decoupled weight decay.
    pub weight_decay: f64,
    /// AdamW ε (PyTorch's 1e-8; burn's default would be 1e-5).
    pub epsilon: f64,
    /// AdamW β₁.
    pub beta1: f64,
    /// AdamW β₂.
    pub beta2: f64,
    /// OneCycle warm-up fraction of the total steps.
    pub pct_start: f64,
    /// Steps added to the run's length to give the schedule's total (the official `+ 100`).
    pub extra_schedule_steps: usize,
    /// OneCycle `div_factor`: the first learning rate is `lr / div_factor`.
    pub div_factor: f64,
    /// OneCycle `final_div_factor`: the last is `lr / div_factor / final_div_factor`.
    pub final_div_factor: f64,
    /// Global gradient-norm clipping threshold (`clip_grad_norm_`).
    pub clip_norm: f64,
}

impl Default for OptimizerConfig {
    fn default() -> Self {
        OptimizerConfig {
            lr: 4e-5,
            weight_decay: 5e-5,
            epsilon: 1e-8,
            beta1: 0.9,
            beta2: 0.999,
            pct_start: 0.05,
            extra_schedule_steps: 100,
            div_factor: 25.0,
            final_div_factor: 1e4,
            clip_norm: 1.0,
        }
    }
}

/// Which edge loss (§3.2, §11.1 item 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EdgeLossKind {
    /// The official code: weighted cross-entropy on the "logits" [1 − p, p].
    Official,
    /// The paper's HED class-balanced binary cross-entropy on p.
    BalancedBce,
}

/// The losses (§3).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LossConfig {
    /// Sequence weight base γ (prediction i of N weighs γ^(N−i)).
    pub gamma: f64,
    /// Weight of the edge loss in the total (official 100).
    pub edge_weight: f64,
    /// The edge loss.
    pub edge_loss: EdgeLossKind,
    /// GT flows of this magnitude or more (px) are excluded (RAFT's MAX_FLOW).
    pub max_flow: f32,
}

impl Default for LossConfig {
    fn default() -> Self {
        LossConfig { gamma: 0.8, edge_weight: 100.0, edge_loss: EdgeLossKind::Official, max_flow: 400.0 }
    }
}

/// The initial-pose perturbation range (§5.1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerturbationConfig {
    /// Maximum rotation per Euler angle, degrees.
    pub max_r_deg: f64,
    /// Maximum translation along x and y, metres (z is capped at 0.1 m).
    pub max_t: f64,
    /// A curriculum (not in the official code): over the first `ramp_steps` steps the range
    /// grows linearly from (`start_r_deg`, `start_t`) to (`max_r_deg`, `max_t`). 0: the
    /// official fixed range. Validation always draws from the final range.
    pub ramp_steps: usize,
    /// The ramp's first rotation limit, degrees.
    pub start_r_deg: f64,
    /// The ramp's first translation limit, metres.
    pub start_t: f64,
}

impl Default for PerturbationConfig {
    fn default() -> Self {
        let d = PerturbationRange::default();
        PerturbationConfig { max_r_deg: d.max_r_deg, max_t: d.max_t, ramp_steps: 0, start_r_deg: 0.0, start_t: 0.0 }
    }
}

impl PerturbationConfig {
    /// The final range, as lear-geom's.
    pub fn range(&self) -> PerturbationRange {
        PerturbationRange { max_r_deg: self.max_r_deg, max_t: self.max_t }
    }

    /// The curriculum, if any.
    pub fn ramp(&self) -> Option<PerturbationRamp> {
        (self.ramp_steps > 0).then_some(PerturbationRamp { start: PerturbationRange { max_r_deg: self.start_r_deg, max_t: self.start_t }, steps: self.ramp_steps as u64 })
    }
}

/// A training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// The network.
    pub arch: Arch,
    /// The frames it sees: `events` or `rgb` (the RGB camera's prepared files, `<seq>_rgb.h5`);
    /// absent: the arch's ([`Arch::default_image`]). LEAR and EVLoc run on RGB too.
    pub image: Option<ImageKind>,
    /// Its widths.
    pub net: NetSize,
    /// The prepared dataset folder.
    pub data: Option<PathBuf>,
    /// The dataset description (TOML); without one every prepared sequence of `data` is
    /// split temporally (first 70 % train, rest test; the train part's tail validates).
    pub description: Option<PathBuf>,
    /// The run folder (checkpoints, metrics).
    pub out: Option<PathBuf>,
    /// Crop width, px (a multiple of 8).
    pub crop_width: usize,
    /// Crop height, px (a multiple of 8).
    pub crop_height: usize,
    /// Training steps (one batch each).
    pub steps: usize,
    /// Samples per batch.
    pub batch_size: usize,
    /// Flow iterations in training.
    pub train_iters: usize,
    /// Flow iterations in validation and evaluation.
    pub test_iters: usize,
    /// Base seed: weights, sample order, crops, augmentation, perturbations.
    pub seed: u64,
    /// Loader threads.
    pub workers: usize,
    /// Validate every this many steps (and after the last).
    pub val_every: usize,
    /// At most this many validation frames, evenly spaced over the split (0 = all).
    pub val_frames: usize,
    /// Write a checkpoint every this many steps (and after the last).
    pub checkpoint_every: usize,
    /// Checkpoints kept besides the best.
    pub keep_checkpoints: usize,
    /// Depth normalisation, metres (`--max_depth`).
    pub max_depth_m: f32,
    /// AdamW and the schedule.
    pub optimizer: OptimizerConfig,
    /// The losses.
    pub loss: LossConfig,
    /// The training perturbation range (validation draws from it too, with a fixed seed).
    pub perturbation: PerturbationConfig,
    /// Start from these weights instead of a seeded initialisation (the official
    /// `--load_checkpoints`): a checkpoint or run folder of `lear train` with the same
    /// `arch` and `net`, a model folder of `lear export`, or a model file of `lear import`.
    /// The optimiser and the schedule start afresh. A resumed run ignores it (its checkpoint
    /// holds the weights).
    pub init_weights: Option<PathBuf>,
    /// The augmentation.
    pub augment: AugmentOptions,
    /// Steps whose loss or gradient norm is not finite that a run skips (no weight update,
    /// logged with the step) before it stops with an error; 0 stops at the first. No such step
    /// ever reaches the weights, so no checkpoint is poisoned. May change on resume.
    pub max_nonfinite_steps: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            arch: Arch::Lear,
            image: None,
            net: NetSize::Paper,
            data: None,
            description: None,
            out: None,
            crop_width: 512,
            crop_height: 288,
            steps: 10_000,
            batch_size: 2,
            train_iters: 12,
            test_iters: 24,
            seed: 1234,
            workers: 2,
            val_every: 1000,
            val_frames: 0,
            checkpoint_every: 100,
            keep_checkpoints: 2,
            max_depth_m: 10.0,
            optimizer: OptimizerConfig::default(),
            loss: LossConfig::default(),
            perturbation: PerturbationConfig::default(),
            init_weights: None,
            augment: AugmentOptions::default(),
            max_nonfinite_steps: 0,
        }
    }
}

impl TrainConfig {
    /// Reads and checks a run configuration.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(io_err("read", path))?;
        let config: TrainConfig = toml::from_str(&text).map_err(|source| TrainError::Toml { path: path.to_path_buf(), source })?;
        config.validate(path)?;
        Ok(config)
    }

    /// The TOML text of this configuration (what a run folder keeps).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a TrainConfig always serialises")
    }

    /// Checks every field; errors name `path` (the file the values came from) and the field.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let bad = |field: &str, what: String| Err(TrainError::Field { path: path.to_path_buf(), field: field.into(), what });
        let (w, h) = (self.crop_width, self.crop_height);
        let min = self.net.net().min_input_size();
        if h % 8 != 0 || w % 8 != 0 || h < min || w < min {
            return bad("crop_width/crop_height", format!("{w}x{h}: both must be multiples of 8 and at least {min} for net `{:?}`", self.net));
        }
        for (field, v) in [
            ("steps", self.steps),
            ("batch_size", self.batch_size),
            ("train_iters", self.train_iters),
            ("test_iters", self.test_iters),
            ("workers", self.workers),
            ("val_every", self.val_every),
            ("checkpoint_every", self.checkpoint_every),
        ] {
            if v == 0 {
                return bad(field, "must be positive".into());
            }
        }
        if !(self.max_depth_m.is_finite() && self.max_depth_m > 0.0) {
            return bad("max_depth_m", format!("{} must be a positive number of metres", self.max_depth_m));
        }
        let o = &self.optimizer;
        for (field, v) in [("optimizer.lr", o.lr), ("optimizer.epsilon", o.epsilon), ("optimizer.clip_norm", o.clip_norm), ("optimizer.div_factor", o.div_factor), ("optimizer.final_div_factor", o.final_div_factor)] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, format!("{v} must be positive"));
            }
        }
        if o.lr > 1.0 {
            return bad("optimizer.lr", format!("{} exceeds 1", o.lr));
        }
        if !(o.weight_decay.is_finite() && o.weight_decay >= 0.0) {
            return bad("optimizer.weight_decay", format!("{} must be ≥ 0", o.weight_decay));
        }
        for (field, v) in [("optimizer.beta1", o.beta1), ("optimizer.beta2", o.beta2)] {
            if !(0.0..1.0).contains(&v) {
                return bad(field, format!("{v} must be in [0, 1)"));
            }
        }
        let total = self.schedule_steps();
        if !(o.pct_start > 0.0 && o.pct_start < 1.0 && o.pct_start * total as f64 > 1.0) {
            return bad("optimizer.pct_start", format!("{}: must be in (0, 1) with pct_start × (steps + extra_schedule_steps) = {:.2} > 1", o.pct_start, o.pct_start * total as f64));
        }
        let l = &self.loss;
        if !(l.gamma.is_finite() && l.gamma > 0.0) {
            return bad("loss.gamma", format!("{} must be positive", l.gamma));
        }
        if !(l.edge_weight.is_finite() && l.edge_weight >= 0.0) {
            return bad("loss.edge_weight", format!("{} must be ≥ 0", l.edge_weight));
        }
        if !(l.max_flow.is_finite() && l.max_flow > 0.0) {
            return bad("loss.max_flow", format!("{} must be positive", l.max_flow));
        }
        let p = &self.perturbation;
        if !(p.max_r_deg.is_finite() && p.max_r_deg >= 0.0 && p.max_t.is_finite() && p.max_t >= 0.0) {
            return bad("perturbation", format!("max_r_deg {} and max_t {} must be ≥ 0", p.max_r_deg, p.max_t));
        }
        if p.ramp_steps > 0 {
            for (field, v) in [("perturbation.start_r_deg", p.start_r_deg), ("perturbation.start_t", p.start_t)] {
                if !(v.is_finite() && v >= 0.0) {
                    return bad(field, format!("{v} must be ≥ 0"));
                }
            }
            if p.ramp_steps > self.steps {
                return bad("perturbation.ramp_steps", format!("{} exceeds steps = {}: the range would never reach max_r_deg / max_t", p.ramp_steps, self.steps));
            }
        }
        if self.arch == Arch::I2dloc && self.image() != ImageKind::Rgb {
            return bad("image", "i2dloc is EVLoc on RGB frames: its image must be `rgb` (use arch `evloc` for event frames)".into());
        }
        if self.image() == ImageKind::Rgb && matches!(self.arch, Arch::Oracle | Arch::DirectMask) {
            return bad("image", format!("{} is an ablation of the event networks: it does not run on RGB frames", self.arch));
        }
        let a = &self.augment;
        let j = &a.color_jitter;
        if ![j.brightness, j.contrast, j.saturation].iter().all(|v| v.is_finite() && (0.0..1.0).contains(v)) {
            return bad("augment.color_jitter", format!("brightness {}, contrast {}, saturation {} must be in [0, 1)", j.brightness, j.contrast, j.saturation));
        }
        if !(0.0..=1.0).contains(&a.mirror_probability) || !(a.max_roll_deg.is_finite() && a.max_roll_deg >= 0.0) {
            return bad("augment", format!("mirror_probability {} must be in [0, 1], max_roll_deg {} ≥ 0", a.mirror_probability, a.max_roll_deg));
        }
        Ok(())
    }

    /// The schedule's total steps T = steps + extra (the official `epochs·len + 100`).
    pub fn schedule_steps(&self) -> usize {
        self.steps + self.optimizer.extra_schedule_steps
    }

    /// The frames the run trains on: `image`, or the arch's.
    pub fn image(&self) -> ImageKind {
        self.image.unwrap_or(self.arch.default_image())
    }

    /// The sample settings of this run.
    pub fn sample_options(&self) -> SampleOptions {
        SampleOptions {
            crop_width: self.crop_width,
            crop_height: self.crop_height,
            max_depth_m: self.max_depth_m,
            image: self.image(),
            ..SampleOptions::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_official_recipe_and_round_trip_through_toml() {
        let c = TrainConfig::default();
        assert_eq!((c.optimizer.lr, c.optimizer.weight_decay, c.optimizer.epsilon), (4e-5, 5e-5, 1e-8));
        assert_eq!((c.optimizer.pct_start, c.optimizer.extra_schedule_steps, c.optimizer.clip_norm), (0.05, 100, 1.0));
        assert_eq!((c.batch_size, c.train_iters, c.test_iters, c.crop_width, c.crop_height), (2, 12, 24, 512, 288));
        assert_eq!((c.loss.gamma, c.loss.edge_weight), (0.8, 100.0));
        let back: TrainConfig = toml::from_str(&c.to_toml()).unwrap();
        assert_eq!(back, c);
        c.validate(Path::new("x.toml")).unwrap();
    }

    #[test]
    fn partial_files_take_defaults_and_bad_values_name_the_field() {
        let c: TrainConfig = toml::from_str("arch = \"evloc\"\nnet = \"tiny\"\ncrop_width = 48\ncrop_height = 32\n[optimizer]\nlr = 1e-3\n").unwrap();
        assert_eq!((c.arch, c.net, c.optimizer.lr, c.optimizer.epsilon), (Arch::Evloc, NetSize::Tiny, 1e-3, 1e-8));
        c.validate(Path::new("r.toml")).unwrap();
        let e = TrainConfig { crop_height: 36, ..c.clone() }.validate(Path::new("r.toml")).unwrap_err().to_string();
        assert!(e.contains("r.toml") && e.contains("crop_height"), "{e}");
        let e = TrainConfig { steps: 1, optimizer: OptimizerConfig { extra_schedule_steps: 0, ..c.optimizer }, ..c.clone() }
            .validate(Path::new("r.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("pct_start"), "{e}");
        assert!(toml::from_str::<TrainConfig>("stepz = 3").is_err(), "unknown keys are refused");
        let ramped: TrainConfig = toml::from_str("[perturbation]\nramp_steps = 10\nstart_r_deg = 1.0\nstart_t = 0.1\n").unwrap();
        assert_eq!(ramped.perturbation.ramp().map(|r| (r.steps, r.start.max_r_deg, r.start.max_t)), Some((10, 1.0, 0.1)));
        assert_eq!(TrainConfig::default().perturbation.ramp(), None, "the official fixed range by default");
        let e = TrainConfig { perturbation: PerturbationConfig { start_t: -0.1, ..ramped.perturbation }, ..c.clone() }.validate(Path::new("r.toml")).unwrap_err().to_string();
        assert!(e.contains("perturbation.start_t"), "{e}");
        let e = TrainConfig { steps: 5, perturbation: ramped.perturbation, ..c.clone() }.validate(Path::new("r.toml")).unwrap_err().to_string();
        assert!(e.contains("perturbation.ramp_steps"), "{e}");
        assert_eq!("direct-mask".parse::<Arch>().unwrap(), Arch::DirectMask);
        assert_eq!("i2dloc".parse::<Arch>().unwrap(), Arch::I2dloc);
        assert!("raft".parse::<Arch>().unwrap_err().contains("expected"));
    }

    #[test]
    fn three_correlation_levels_take_quarter_resolution_crops_that_four_refuse() {
        let p = Path::new("run.toml");
        let c: TrainConfig = toml::from_str("net = \"small-3-levels\"\ncrop_width = 128\ncrop_height = 80\n").unwrap();
        assert_eq!(c.net, NetSize::SmallThreeLevels);
        assert_eq!((c.net.net().corr_levels, NetSize::Small.net().corr_levels), (3, 4));
        assert_eq!(c.net.net().min_input_size(), 64);
        c.validate(p).unwrap();
        assert_eq!(c.net.lear().net, c.net.net(), "LEAR's flow network is the same");
        let small = TrainConfig { net: NetSize::Small, ..c.clone() };
        let err = small.validate(p).unwrap_err().to_string();
        assert!(err.contains("crop_width/crop_height") && err.contains("at least 128"), "{err}");
        assert_eq!(toml::from_str::<TrainConfig>(&c.to_toml()).unwrap(), c);
    }

    #[test]
    fn i2dloc_trains_on_rgb_and_the_image_is_checked() {
        let p = Path::new("run.toml");
        let i2dloc = TrainConfig { arch: Arch::I2dloc, ..TrainConfig::default() };
        i2dloc.validate(p).unwrap();
        assert_eq!((i2dloc.image(), i2dloc.sample_options().image), (ImageKind::Rgb, ImageKind::Rgb));
        assert_eq!(TrainConfig::default().image(), ImageKind::Events);
        let lear_rgb: TrainConfig = toml::from_str("arch = \"lear\"\nimage = \"rgb\"").unwrap();
        lear_rgb.validate(p).unwrap();
        assert_eq!(lear_rgb.image(), ImageKind::Rgb);
        let field = |c: TrainConfig| match c.validate(p) {
            Err(TrainError::Field { field, what, .. }) => format!("{field}: {what}"),
            other => panic!("{other:?}"),
        };
        assert!(field(TrainConfig { image: Some(ImageKind::Events), ..i2dloc.clone() }).starts_with("image: i2dloc"));
        assert!(field(TrainConfig { arch: Arch::Oracle, image: Some(ImageKind::Rgb), ..TrainConfig::default() }).starts_with("image: oracle"));
        let mut jitter = i2dloc.clone();
        jitter.augment.color_jitter.contrast = 1.5;
        assert!(field(jitter).starts_with("augment.color_jitter"));
    }
}
