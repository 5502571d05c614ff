//! The HED edge network: the VGG16-style trunk (lear-reference.md §2.3.1, §2.8) and the side-output
//! decoder `Decoder_Edge` (§2.3.4).
//!
//! The trunk stages are kept as the official `nn.Sequential` slot lists ([`VggStage`]), so that the
//! parameter paths are the official state-dict keys (`edge_layer2.1.weight`, `netVggOne.2.bias`, …)
//! and a checkpoint imports without index remapping (§2.11).

// The official HED attribute names (`netScoreOne`, `netVggOne`, …) are our field names, so that
// checkpoints import by name; burn's derive turns them into local variables too.
#![allow(non_snake_case)]

use burn::nn::conv::Conv2d;
use burn::prelude::*;
use burn::tensor::activation::sigmoid;
use burn::tensor::module::{interpolate, max_pool2d};
use burn::tensor::ops::{InterpolateMode, InterpolateOptions, MaxPoolOptions};

use crate::conv::{ConvInit, conv2d};

/// One VGG stage as the slots of the official `nn.Sequential`: `Some(conv)` where PyTorch has a
/// `Conv2d` (3×3, stride 1, padding 1, each followed by ReLU) and `None` where it has a
/// parameter-free `ReLU` or, in slot 0 of stages 2–5, the 2×2/2 `MaxPool2d` (§2.3.1).
///
/// The empty slots carry no parameters; they only keep the slot indices equal to PyTorch's.
pub type VggStage = Vec<Option<Conv2d>>;

/// Default widths of the five VGG16 stages (§2.3.1): 64, 128, 256, 512, 512.
pub const VGG_WIDTHS: [usize; 5] = [64, 128, 256, 512, 512];

/// Convs per VGG16 stage (§2.3.1): 2, 2, 3, 3, 3. Fixed: the slot indices of a checkpoint depend
/// on it.
pub const VGG_CONVS: [usize; 5] = [2, 2, 3, 3, 3];

/// Builds stage `index` (0-based, 0..5) of the VGG trunk: `in_channels` → `width`, with
/// [`VGG_CONVS`]`[index]` convs, max-pooled first unless it is stage 0.
///
/// `init`: [`ConvInit::KaimingFanOut`] inside `Encoder_Edge_Fusion` (§2.3.1),
/// [`ConvInit::PytorchDefault`] in HEAD's stand-alone `EdgeDetector` (§2.8).
pub fn vgg_stage(
    index: usize,
    in_channels: usize,
    width: usize,
    init: ConvInit,
    device: &Device,
) -> VggStage {
    let mut slots: VggStage = Vec::new();
    if index > 0 {
        slots.push(None); // MaxPool2d(2, 2)
    }
    let mut c_in = in_channels;
    for _ in 0..VGG_CONVS[index] {
        slots.push(Some(conv2d(c_in, width, [3, 3], 1, [1, 1], init, device)));
        slots.push(None); // ReLU
        c_in = width;
    }
    slots
}

/// Runs one [`VggStage`]: the 2×2/2 max-pool (floor) if slot 0 is empty, then each conv + ReLU.
///
/// `x`: [N, C_in, H, W] → [N, C_out, H, W] (stage 1) or [N, C_out, ⌊H/2⌋, ⌊W/2⌋].
pub fn vgg_stage_forward(stage: &[Option<Conv2d>], x: Tensor<4>) -> Tensor<4> {
    let mut x = x;
    if matches!(stage.first(), Some(None)) {
        x = max_pool2d(x, MaxPoolOptions::new([2, 2]));
    }
    for conv in stage.iter().flatten() {
        x = crate::conv::forward_relu(conv, x);
    }
    x
}

/// The edge feature list of `Encoder_Edge_Fusion` (§2.3.1): `[x_edge, e1, e2, e3, e4, e5]`.
///
/// `x_edge` only gives the decoder its output size, so just its size is kept.
#[derive(Clone, Debug)]
pub struct EdgeFeatures {
    /// (H, W) of the network input, the decoder's output size.
    pub input_size: [usize; 2],
    /// e1: [N, 64, H, W].
    pub e1: Tensor<4>,
    /// e2 (post-fusion): [N, 128, H/2, W/2].
    pub e2: Tensor<4>,
    /// e3 (post-fusion): [N, 256, H/4, W/4].
    pub e3: Tensor<4>,
    /// e4 (post-fusion, refreshed by the IFR edge GRU, §2.3.3): [N, 512, H/8, W/8].
    pub e4: Tensor<4>,
    /// e5 (from the fused e4, never refreshed): [N, 512, ⌊H/16⌋, ⌊W/16⌋].
    pub e5: Tensor<4>,
}

/// The HED side-output decoder `Decoder_Edge` (§2.3.4): five 1×1 score convs (64/128/256/512/512 →
/// 1), bilinear resizing to the input size (align_corners = False), concatenation and
/// `netCombine` = 1×1 conv 5 → 1 followed by a sigmoid.
///
/// Field names are the official ones (state-dict `edge_detector.netScoreOne.weight`, …,
/// `edge_detector.netCombine.0.weight`).
#[derive(Module, Debug)]
#[allow(non_snake_case)] // the official attribute names, so checkpoints import by name
pub struct DecoderEdge {
    /// Side output of e1 (64 → 1).
    pub netScoreOne: Conv2d,
    /// Side output of e2 (128 → 1).
    pub netScoreTwo: Conv2d,
    /// Side output of e3 (256 → 1).
    pub netScoreThr: Conv2d,
    /// Side output of e4 (512 → 1).
    pub netScoreFou: Conv2d,
    /// Side output of e5 (512 → 1).
    pub netScoreFiv: Conv2d,
    /// The fusion `nn.Sequential(Conv2d(5, 1, 1), Sigmoid())`: slot 0 only (the sigmoid has no state).
    pub netCombine: Vec<Conv2d>,
}

/// Configuration of [`DecoderEdge`]: the widths of e1..e5 (official: 64, 128, 256, 512, 512).
#[derive(Config, Debug)]
pub struct DecoderEdgeConfig {
    /// Channels of e1..e5.
    #[config(default = "VGG_WIDTHS")]
    pub channels: [usize; 5],
}

impl DecoderEdgeConfig {
    /// Builds the decoder with PyTorch's default initialisation (the official code does not
    /// re-initialise it, §2.3.4).
    pub fn init(&self, device: &Device) -> DecoderEdge {
        let score = |c| conv2d(c, 1, [1, 1], 1, [0, 0], ConvInit::PytorchDefault, device);
        DecoderEdge {
            netScoreOne: score(self.channels[0]),
            netScoreTwo: score(self.channels[1]),
            netScoreThr: score(self.channels[2]),
            netScoreFou: score(self.channels[3]),
            netScoreFiv: score(self.channels[4]),
            netCombine: vec![conv2d(
                5,
                1,
                [1, 1],
                1,
                [0, 0],
                ConvInit::PytorchDefault,
                device,
            )],
        }
    }
}

impl DecoderEdge {
    fn as_ref(&self) -> DecoderEdgeRef<'_> {
        DecoderEdgeRef {
            scores: [
                &self.netScoreOne,
                &self.netScoreTwo,
                &self.netScoreThr,
                &self.netScoreFou,
                &self.netScoreFiv,
            ],
            combine: &self.netCombine[0],
        }
    }

    /// The `netCombine` conv output before the sigmoid: [N, 1, H, W] (the edge logit).
    pub fn forward_logit(&self, features: &EdgeFeatures) -> Tensor<4> {
        self.as_ref().logit(features)
    }

    /// Edge probability p = σ(logit): [N, 1, H, W] in [0, 1].
    pub fn forward(&self, features: &EdgeFeatures) -> Tensor<4> {
        sigmoid(self.forward_logit(features))
    }

    /// The side outputs of e1, e2, e3 and e5, scored and resized to the input size once: the
    /// IFR iterations refresh only e4 (§2.3.3 step 5), so the official decoder recomputes
    /// these four maps, unchanged, at every iteration.
    pub fn fixed_sides(&self, features: &EdgeFeatures) -> FixedSideOutputs {
        let decoder = self.as_ref();
        let side = |k: usize, map: &Tensor<4>| decoder.side(k, map.clone(), features.input_size);
        FixedSideOutputs {
            before_e4: [
                side(0, &features.e1),
                side(1, &features.e2),
                side(2, &features.e3),
            ],
            e5: side(4, &features.e5),
            input_size: features.input_size,
        }
    }

    /// [`DecoderEdge::forward_logit`] of the edge list whose e1, e2, e3, e5 gave `fixed` and
    /// whose e4 is `e4` [N, 512, H/8, W/8]: the same operations on the same values as the full
    /// decoder (the cached maps are what it would recompute), so the same logit.
    pub fn forward_logit_e4(&self, fixed: &FixedSideOutputs, e4: Tensor<4>) -> Tensor<4> {
        let decoder = self.as_ref();
        let [s1, s2, s3] = fixed.before_e4.clone();
        let s4 = decoder.side(3, e4, fixed.input_size);
        decoder.combine(vec![s1, s2, s3, s4, fixed.e5.clone()])
    }
}

/// The four side maps of [`DecoderEdge`] that do not depend on e4 (each [N, 1, H, W], scored
/// and resized to the input size), from [`DecoderEdge::fixed_sides`].
#[derive(Clone, Debug)]
pub struct FixedSideOutputs {
    /// The side maps of e1, e2, e3.
    before_e4: [Tensor<4>; 3],
    /// The side map of e5.
    e5: Tensor<4>,
    /// (H, W) of the network input.
    input_size: [usize; 2],
}

/// `F.interpolate(x, size, mode="bilinear", align_corners=False)` (§2.3.4); the identity when the
/// size already matches, as in PyTorch. burn's `InterpolateOptions::new` defaults to
/// align_corners = true, so the flag is set explicitly.
pub fn resize_bilinear(x: Tensor<4>, size: [usize; 2]) -> Tensor<4> {
    let [_, _, h, w] = x.dims();
    if [h, w] == size {
        return x;
    }
    let options = InterpolateOptions::new(InterpolateMode::Bilinear)
        .with_align_corners(false)
        .with_output_size(size);
    interpolate(x, options)
}

/// HEAD's stand-alone HED `EdgeDetector` (§2.8): the VGG trunk `netVggOne..Fiv` without fusion,
/// applied to `scale_input(depth)`, plus the same side outputs and fusion as [`DecoderEdge`].
///
/// Used by the edge-concat variant (HEAD `Backbone_Edge`, input depth·255) and the Direct-Mask
/// ablation (commit 621cfa1, input (depth + 1)/2·255), §1.3.
#[derive(Module, Debug)]
#[allow(non_snake_case)] // the official attribute names
pub struct EdgeDetector {
    /// Stage 1 (64 ch, full resolution).
    pub netVggOne: VggStage,
    /// Stage 2 (128 ch, 1/2).
    pub netVggTwo: VggStage,
    /// Stage 3 (256 ch, 1/4).
    pub netVggThr: VggStage,
    /// Stage 4 (512 ch, 1/8).
    pub netVggFou: VggStage,
    /// Stage 5 (512 ch, 1/16).
    pub netVggFiv: VggStage,
    /// Side output of stage 1.
    pub netScoreOne: Conv2d,
    /// Side output of stage 2.
    pub netScoreTwo: Conv2d,
    /// Side output of stage 3.
    pub netScoreThr: Conv2d,
    /// Side output of stage 4.
    pub netScoreFou: Conv2d,
    /// Side output of stage 5.
    pub netScoreFiv: Conv2d,
    /// `nn.Sequential(Conv2d(5, 1, 1), Sigmoid())`, slot 0.
    pub netCombine: Vec<Conv2d>,
}

/// Configuration of [`EdgeDetector`].
#[derive(Config, Debug)]
pub struct EdgeDetectorConfig {
    /// Input channels (1: the depth image).
    #[config(default = 1)]
    pub in_channels: usize,
    /// Widths of the five VGG stages (official [`VGG_WIDTHS`]).
    #[config(default = "VGG_WIDTHS")]
    pub widths: [usize; 5],
}

impl EdgeDetectorConfig {
    /// Builds the detector with PyTorch's default initialisation (HEAD's `EdgeDetector` does not
    /// re-initialise its convs).
    pub fn init(&self, device: &Device) -> EdgeDetector {
        let mut c_in = self.in_channels;
        let mut stages: Vec<VggStage> = (0..5)
            .map(|i| {
                let stage = vgg_stage(i, c_in, self.widths[i], ConvInit::PytorchDefault, device);
                c_in = self.widths[i];
                stage
            })
            .collect();
        let decoder = DecoderEdgeConfig::new()
            .with_channels(self.widths)
            .init(device);
        let mut take = || stages.remove(0);
        EdgeDetector {
            netVggOne: take(),
            netVggTwo: take(),
            netVggThr: take(),
            netVggFou: take(),
            netVggFiv: take(),
            netScoreOne: decoder.netScoreOne,
            netScoreTwo: decoder.netScoreTwo,
            netScoreThr: decoder.netScoreThr,
            netScoreFou: decoder.netScoreFou,
            netScoreFiv: decoder.netScoreFiv,
            netCombine: decoder.netCombine,
        }
    }
}

impl EdgeDetector {
    /// The VGG features [e1..e5] of an already scaled input `x`: [N, C, H, W].
    pub fn features(&self, x: Tensor<4>) -> EdgeFeatures {
        let [_, _, h, w] = x.dims();
        let e1 = vgg_stage_forward(&self.netVggOne, x);
        let e2 = vgg_stage_forward(&self.netVggTwo, e1.clone());
        let e3 = vgg_stage_forward(&self.netVggThr, e2.clone());
        let e4 = vgg_stage_forward(&self.netVggFou, e3.clone());
        let e5 = vgg_stage_forward(&self.netVggFiv, e4.clone());
        EdgeFeatures {
            input_size: [h, w],
            e1,
            e2,
            e3,
            e4,
            e5,
        }
    }

    /// Edge probability of an already scaled input `x` ([N, C, H, W] → [N, 1, H, W]).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let features = self.features(x);
        let decoder = DecoderEdgeRef {
            scores: [
                &self.netScoreOne,
                &self.netScoreTwo,
                &self.netScoreThr,
                &self.netScoreFou,
                &self.netScoreFiv,
            ],
            combine: &self.netCombine[0],
        };
        sigmoid(decoder.logit(&features))
    }
}

/// Borrowed side-output convs, so [`EdgeDetector`] and [`DecoderEdge`] share one fusion routine.
struct DecoderEdgeRef<'a> {
    scores: [&'a Conv2d; 5],
    combine: &'a Conv2d,
}

impl DecoderEdgeRef<'_> {
    /// Side output `k` (0 = e1 … 4 = e5): the 1×1 score conv, resized to `size`.
    fn side(&self, k: usize, map: Tensor<4>, size: [usize; 2]) -> Tensor<4> {
        resize_bilinear(crate::conv::forward(self.scores[k], map), size)
    }

    /// `netCombine` over the five side maps, in order.
    fn combine(&self, sides: Vec<Tensor<4>>) -> Tensor<4> {
        crate::conv::forward(self.combine, Tensor::cat(sides, 1))
    }

    fn logit(&self, features: &EdgeFeatures) -> Tensor<4> {
        let maps = [
            &features.e1,
            &features.e2,
            &features.e3,
            &features.e4,
            &features.e5,
        ];
        let sides = maps
            .into_iter()
            .enumerate()
            .map(|(k, map)| self.side(k, map.clone(), features.input_size))
            .collect();
        self.combine(sides)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(module: &impl Module) -> usize {
        module.num_params()
    }

    #[test]
    fn decoder_has_the_reference_parameter_count() {
        // §2.10: Decoder_Edge 1,483.
        let device = crate::test_device();
        assert_eq!(count(&DecoderEdgeConfig::new().init(&device)), 1_483);
    }

    /// The cached side maps give the full decoder's logit, bit for bit, for a new e4.
    #[test]
    fn cached_side_outputs_give_the_full_decoder_logit() {
        use burn::tensor::Distribution;
        let device = crate::test_device();
        let decoder = DecoderEdgeConfig::new().init(&device);
        let map = |c: usize, h: usize, w: usize| {
            Tensor::<4>::random([1, c, h, w], Distribution::Normal(0.0, 1.0), &device)
        };
        let mut features = EdgeFeatures {
            input_size: [32, 48],
            e1: map(64, 32, 48),
            e2: map(128, 16, 24),
            e3: map(256, 8, 12),
            e4: map(512, 4, 6),
            e5: map(512, 2, 3),
        };
        let fixed = decoder.fixed_sides(&features);
        features.e4 = map(512, 4, 6);
        let full = decoder.forward_logit(&features).into_data();
        let cached = decoder
            .forward_logit_e4(&fixed, features.e4.clone())
            .into_data();
        assert_eq!(full.shape(), cached.shape());
        assert_eq!(
            full.try_to_vec::<f32>().unwrap(),
            cached.try_to_vec::<f32>().unwrap()
        );
    }

    #[test]
    fn vgg_stage_keeps_the_official_slot_indices() {
        let device = crate::test_device();
        let stage = vgg_stage(2, 128, 256, ConvInit::KaimingFanOut, &device);
        let slots: Vec<bool> = stage.iter().map(Option::is_some).collect();
        // nn.Sequential(MaxPool, Conv, ReLU, Conv, ReLU, Conv, ReLU): convs at 1, 3, 5.
        assert_eq!(slots, [false, true, false, true, false, true, false]);
    }

    #[test]
    fn vgg_stages_pool_by_floor_and_have_reference_sizes() {
        // §2.10: layer1 37,568; layer2 221,440; layer3 1,475,328 (stages 4 and 5 are big; their
        // counts are checked through the full model in lear.rs).
        let device = crate::test_device();
        let init = ConvInit::KaimingFanOut;
        let s1 = vgg_stage(0, 1, 64, init, &device);
        let s2 = vgg_stage(1, 64, 128, init, &device);
        let s3 = vgg_stage(2, 128, 256, init, &device);
        assert_eq!(count(&s1), 37_568);
        assert_eq!(count(&s2), 221_440);
        assert_eq!(count(&s3), 1_475_328);
        let x = Tensor::<4>::ones([1, 1, 18, 22], &device);
        let e1 = vgg_stage_forward(&s1, x);
        assert_eq!(e1.dims(), [1, 64, 18, 22]);
        let e2 = vgg_stage_forward(&s2, e1);
        assert_eq!(e2.dims(), [1, 128, 9, 11]);
        let e3 = vgg_stage_forward(&s3, e2);
        assert_eq!(e3.dims(), [1, 256, 4, 5]);
    }

    #[test]
    fn resize_matches_pytorch_half_pixel_bilinear() {
        // torch.nn.functional.interpolate(torch.tensor([[[[0., 1.], [2., 3.]]]]), size=(4, 4),
        // mode="bilinear", align_corners=False)[0, 0, 0] = [0, 0.25, 0.75, 1].
        let device = crate::test_device();
        let x = Tensor::<4>::from_floats([[[[0.0, 1.0], [2.0, 3.0]]]], &device);
        let y = resize_bilinear(x, [4, 4]);
        let row: Vec<f32> = y
            .slice(s![0, 0, 0, ..])
            .into_data()
            .try_into_vec::<f32>()
            .expect("f32 data");
        let expected = [0.0, 0.25, 0.75, 1.0];
        for (a, b) in row.iter().zip(expected) {
            assert!((a - b).abs() < 1e-6, "{row:?} vs {expected:?}");
        }
        let same = resize_bilinear(Tensor::<4>::ones([1, 1, 3, 5], &device), [3, 5]);
        assert_eq!(same.dims(), [1, 1, 3, 5]);
    }

    #[test]
    fn edge_detector_outputs_probabilities_at_input_size() {
        let device = crate::test_device();
        let detector = EdgeDetectorConfig::new().init(&device);
        let x = Tensor::<4>::ones([1, 1, 32, 48], &device) * 100.0;
        let p = detector.forward(x);
        assert_eq!(p.dims(), [1, 1, 32, 48]);
        let values: Vec<f32> = p.into_data().try_into_vec::<f32>().expect("f32 data");
        assert!(values.iter().all(|v| (0.0..=1.0).contains(v)));
    }
}
