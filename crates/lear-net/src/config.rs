//! One configuration for every width and count of the RAFT-style flow network
//! (lear-reference.md §2.1, §2.4, §2.5), defaulting to the paper's, plus input validation
//! (§2.9) shared by EVLoc, LEAR and the ablations.
//!
//! Smaller values give models that train on a CPU; the defaults give exactly the official
//! EVLoc/LEAR layer shapes, so official checkpoints import only with [`NetConfig::default`].
//!
//! The image the flow is estimated against is an event frame by default; with
//! [`ImageInput::Rgb`] it is a standard camera's frame, the I2D-Loc comparison of the paper.

use burn::config::Config;
use burn::tensor::Tensor;

use crate::error::NetError;

/// Widths and counts of the flow network (EVLoc `Backbone_Event`, and the parts LEAR shares).
///
/// | field | official | where |
/// |---|---|---|
/// | `encoder_widths` | 64, 96, 128 | BasicEncoder stem/layer1, layer2, layer3 (§2.1) |
/// | `feature_dim` | 256 | `fnet_*` output, correlation feature size (§2.2) |
/// | `hidden_dim` / `context_dim` | 128 / 128 | `cnet` output split: tanh / ReLU (§2.2) |
/// | `corr_levels` / `corr_radius` | 4 / 4 | pyramid levels, window radius (§2.5) |
/// | `motion_corr_widths` | 256, 192 | `convc1`, `convc2` (§2.4) |
/// | `motion_flow_widths` | 128, 64 | `convf1`, `convf2` (§2.4) |
/// | `motion_dim` | 128 | motion features incl. the 2 flow channels (`conv` gives 126) |
/// | `head_dim` | 256 | hidden width of the flow head and the mask head (§2.4) |
/// | `image_input` | event frame | what `fnet_event` encodes: a 2-channel event frame or an RGB frame |
#[derive(Config, Debug, PartialEq)]
pub struct NetConfig {
    /// BasicEncoder widths: stem and layer1, layer2 (1/4), layer3 (1/8).
    #[config(default = "[64, 96, 128]")]
    pub encoder_widths: [usize; 3],
    /// Feature-encoder output channels (F_D, F_EV).
    #[config(default = 256)]
    pub feature_dim: usize,
    /// Flow-GRU hidden channels (first part of the context encoder output).
    #[config(default = 128)]
    pub hidden_dim: usize,
    /// Context channels (second part of the context encoder output).
    #[config(default = 128)]
    pub context_dim: usize,
    /// Correlation pyramid levels.
    #[config(default = 4)]
    pub corr_levels: usize,
    /// Correlation lookup radius (window (2r+1)²).
    #[config(default = 4)]
    pub corr_radius: usize,
    /// Motion encoder correlation convs `convc1`, `convc2`.
    #[config(default = "[256, 192]")]
    pub motion_corr_widths: [usize; 2],
    /// Motion encoder flow convs `convf1`, `convf2`.
    #[config(default = "[128, 64]")]
    pub motion_flow_widths: [usize; 2],
    /// Motion feature channels including the appended 2-channel flow.
    #[config(default = 128)]
    pub motion_dim: usize,
    /// Hidden width of the flow head and of the mask head.
    #[config(default = 256)]
    pub head_dim: usize,
    /// The image beside the depth: [`ImageInput::Events`] (EVLoc, LEAR) or [`ImageInput::Rgb`]
    /// (I2D-Loc, and LEAR on RGB). Model files written before this field load as `Events`.
    #[config(default = "ImageInput::Events")]
    pub image_input: ImageInput,
}

/// What the network's image encoder (`fnet_event`) takes beside the depth.
#[derive(Config, Debug, Copy, PartialEq, Eq)]
pub enum ImageInput {
    /// LEAR's and EVLoc's event frame: 2 channels (ON, OFF) in [0, 1], mapped to 2x − 1 by the
    /// network (§2.2).
    Events,
    /// A standard camera's frame: 3 channels (R, G, B) already normalised with ImageNet's mean
    /// and standard deviation by the loader, and used as given: I2D-Loc's RAFT maps only the depth
    /// to 2x − 1 (`core/raft.py` of EasonChen99/I2D-Loc), and its loader normalises the image
    /// (lear-reference.md §7.3, `DatasetDSECRGB`).
    Rgb,
}

impl ImageInput {
    /// Channels of the image: 2 (events) or 3 (RGB).
    pub fn channels(self) -> usize {
        match self {
            ImageInput::Events => 2,
            ImageInput::Rgb => 3,
        }
    }

    /// The image as the encoder sees it: an event frame mapped to 2x − 1, an RGB frame as is.
    pub fn to_encoder(self, image: Tensor<4>) -> Tensor<4> {
        match self {
            ImageInput::Events => image * 2.0 - 1.0,
            ImageInput::Rgb => image,
        }
    }
}

impl Default for NetConfig {
    fn default() -> Self {
        Self::new()
    }
}

impl NetConfig {
    /// A small configuration for CPU training and gradient checks: 2 correlation levels of
    /// radius 2, narrow encoders and update block. Inputs must be multiples of 8 and ≥ 32 px.
    pub fn tiny() -> Self {
        Self::new()
            .with_encoder_widths([8, 12, 16])
            .with_feature_dim(16)
            .with_hidden_dim(8)
            .with_context_dim(8)
            .with_corr_levels(2)
            .with_corr_radius(2)
            .with_motion_corr_widths([16, 12])
            .with_motion_flow_widths([8, 4])
            .with_motion_dim(10)
            .with_head_dim(16)
    }

    /// Correlation channels fed to the motion encoder: levels · (2r+1)² (324 by default).
    pub fn corr_channels(&self) -> usize {
        self.corr_levels * (2 * self.corr_radius + 1).pow(2)
    }

    /// Checks that every width and count is usable (all positive, `motion_dim` > 2).
    pub fn validate(&self) -> Result<(), NetError> {
        let positive: [(&'static str, usize); 11] = [
            ("encoder_widths[0]", self.encoder_widths[0]),
            ("encoder_widths[1]", self.encoder_widths[1]),
            ("encoder_widths[2]", self.encoder_widths[2]),
            ("feature_dim", self.feature_dim),
            ("hidden_dim", self.hidden_dim),
            ("context_dim", self.context_dim),
            ("corr_levels", self.corr_levels),
            ("motion_corr_widths[0]", self.motion_corr_widths[0]),
            ("motion_corr_widths[1]", self.motion_corr_widths[1]),
            ("motion_flow_widths[0]", self.motion_flow_widths[0]),
            ("head_dim", self.head_dim),
        ];
        for (field, value) in positive {
            if value == 0 {
                return Err(NetError::Config {
                    field,
                    value: "0".into(),
                    reason: "must be positive",
                });
            }
        }
        if self.motion_flow_widths[1] == 0 {
            return Err(NetError::Config {
                field: "motion_flow_widths[1]",
                value: "0".into(),
                reason: "must be positive",
            });
        }
        if self.motion_dim <= 2 {
            return Err(NetError::Config {
                field: "motion_dim",
                value: self.motion_dim.to_string(),
                reason: "must exceed 2 (the flow is appended to the motion features)",
            });
        }
        if self.corr_levels > 8 {
            return Err(NetError::Config {
                field: "corr_levels",
                value: self.corr_levels.to_string(),
                reason: "at most 8 levels are supported",
            });
        }
        Ok(())
    }

    /// Smallest accepted input height and width in px: the coarsest pyramid level, of size
    /// ⌊H/8⌋ / 2^(levels−1), needs at least 2 rows, so H ≥ 16 · 2^(levels−1) (128 by default).
    pub fn min_input_size(&self) -> usize {
        16 << self.corr_levels.saturating_sub(1)
    }

    /// Rejects input sizes the official network cannot handle (lear-reference.md §2.9; the fixture
    /// README "Resolution": H or W < 128 gives NaN, non-multiples of 8 break the 1/8 grid).
    pub fn check_input_size(
        &self,
        field: &'static str,
        height: usize,
        width: usize,
    ) -> Result<(), NetError> {
        let min_size = self.min_input_size();
        if !height.is_multiple_of(8)
            || !width.is_multiple_of(8)
            || height < min_size
            || width < min_size
        {
            return Err(NetError::InputSize {
                field,
                height,
                width,
                min_size,
                levels: self.corr_levels,
            });
        }
        Ok(())
    }

    /// Checks the network inputs of every architecture (EVLoc, LEAR, the ablations): `depth`
    /// [B, 1, H, W] and `event` [B, C, H, W] (C = 2 for an event frame, 3 for RGB:
    /// [`ImageInput::channels`]) with the depth's B, H and W, the size accepted by
    /// [`Self::check_input_size`].
    pub fn check_depth_event_inputs(
        &self,
        depth: &Tensor<4>,
        event: &Tensor<4>,
    ) -> Result<(), NetError> {
        let [b, c, h, w] = depth.dims();
        if c != 1 {
            return Err(NetError::InputShape {
                field: "depth",
                shape: depth.dims().to_vec(),
                expected: "[B, 1, H, W]".into(),
            });
        }
        let channels = self.image_input.channels();
        if event.dims() != [b, channels, h, w] {
            let what = match self.image_input {
                ImageInput::Events => "event frame",
                ImageInput::Rgb => "RGB frame",
            };
            return Err(NetError::InputShape {
                field: "event",
                shape: event.dims().to_vec(),
                expected: format!("[{b}, {channels}, {h}, {w}] (an {what} at the depth's batch and size)"),
            });
        }
        self.check_input_size("depth", h, w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_inputs_and_configs_written_before_them() {
        assert_eq!((ImageInput::Events.channels(), ImageInput::Rgb.channels()), (2, 3));
        let device = crate::test_device();
        let x = Tensor::<4>::from_floats([[[[0.0, 0.25, 1.0]]]], &device);
        let data = |t: Tensor<4>| t.into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(data(ImageInput::Events.to_encoder(x.clone())), [-1.0, -0.5, 1.0]);
        assert_eq!(data(ImageInput::Rgb.to_encoder(x)), [0.0, 0.25, 1.0]);
        // A configuration saved without the field (every model file before it) reads as
        // events, alone (EVLoc) or nested (LEAR's `net`); one with it keeps it.
        let rgb = NetConfig::tiny().with_image_input(ImageInput::Rgb);
        let mut json: serde_json::Value = serde_json::from_str(&rgb.to_string()).unwrap();
        assert_eq!(json["image_input"], "Rgb");
        assert_eq!(crate::weights::config_from_json::<NetConfig>(&json.to_string()), Ok(rgb));
        json.as_object_mut().unwrap().remove("image_input");
        assert!(serde_json::from_value::<NetConfig>(json.clone()).is_err(), "burn's Config alone refuses it");
        assert_eq!(crate::weights::config_from_json::<NetConfig>(&json.to_string()), Ok(NetConfig::tiny()));
        let lear = crate::LearConfig::tiny();
        let mut json: serde_json::Value = serde_json::from_str(&lear.to_string()).unwrap();
        json["net"].as_object_mut().unwrap().remove("image_input");
        assert_eq!(crate::weights::config_from_json::<crate::LearConfig>(&json.to_string()), Ok(lear));
    }

    #[test]
    fn defaults_are_the_papers() {
        let c = NetConfig::default();
        assert_eq!(c.corr_channels(), 324);
        assert_eq!(c.min_input_size(), 128);
        assert!(c.validate().is_ok());
        assert!(NetConfig::tiny().validate().is_ok());
        assert_eq!(NetConfig::tiny().min_input_size(), 32);
    }

    #[test]
    fn rejects_sizes_the_reference_cannot_handle() {
        let c = NetConfig::default();
        assert!(c.check_input_size("depth", 128, 160).is_ok());
        assert!(c.check_input_size("depth", 288, 512).is_ok());
        for (h, w) in [
            (96, 128),
            (64, 160),
            (120, 128),
            (128, 120),
            (130, 160),
            (128, 164),
        ] {
            let err = c.check_input_size("depth", h, w).unwrap_err().to_string();
            assert!(err.contains("depth") && err.contains("128"), "{err}");
        }
    }

    #[test]
    fn depth_event_inputs_need_one_and_two_channels_of_one_size() {
        let c = NetConfig::default();
        let device = crate::test_device();
        let zeros = |shape: [usize; 4]| Tensor::<4>::zeros(shape, &device);
        assert!(
            c.check_depth_event_inputs(&zeros([2, 1, 128, 160]), &zeros([2, 2, 128, 160]))
                .is_ok()
        );
        let err = c
            .check_depth_event_inputs(&zeros([1, 2, 128, 160]), &zeros([1, 2, 128, 160]))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("`depth`") && err.contains("[B, 1, H, W]"),
            "{err}"
        );
        for event in [
            [1, 1, 128, 160],
            [2, 2, 128, 160],
            [1, 2, 136, 160],
            [1, 2, 128, 168],
        ] {
            let err = c
                .check_depth_event_inputs(&zeros([1, 1, 128, 160]), &zeros(event))
                .unwrap_err()
                .to_string();
            assert!(
                err.contains("`event`") && err.contains("[1, 2, 128, 160]"),
                "{event:?}: {err}"
            );
        }
        let err = c
            .check_depth_event_inputs(&zeros([1, 1, 120, 160]), &zeros([1, 2, 120, 160]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("120×160"), "{err}");
    }

    #[test]
    fn rejects_zero_widths() {
        let err = NetConfig::default()
            .with_hidden_dim(0)
            .validate()
            .unwrap_err()
            .to_string();
        assert!(err.contains("hidden_dim"), "{err}");
        assert!(NetConfig::default().with_motion_dim(2).validate().is_err());
    }
}
