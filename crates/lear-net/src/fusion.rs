//! LEAR's depth encoder with Cross-task Feature Fusion, `Encoder_Edge_Fusion`
//! (lear-reference.md §2.3.1): RAFT's BasicEncoder stages (`flow_layer1..5`) and the VGG16 HED
//! trunk (`edge_layer1..5`) run side by side on the same depth image and exchange features after
//! stages 2, 3 and 4 through 1×1 convs (no activation, no norm).
//!
//! Field names are the official state-dict names (`fnet_lidar.flow_layer3.0.conv1`,
//! `fnet_lidar.edge_layer2.1`, `fnet_lidar.fusion1_flow`, …); the flow stages are the layers of
//! an [`crate::extractor::BasicEncoder`], renamed.

use burn::module::Module;
use burn::nn::conv::Conv2d;
use burn::nn::norm::Normalization;
use burn::tensor::{Device, Tensor};

use crate::config::NetConfig;
use crate::conv::{ConvInit, conv2d};
use crate::edge::{EdgeFeatures, VggStage, vgg_stage, vgg_stage_forward};
use crate::extractor::{BasicEncoder, BasicEncoderConfig, NormFn, ResidualBlock};

/// `Encoder_Edge_Fusion(input_dim=1, output_dim=feature_dim, norm_fn='instance')` (§2.3.1).
///
/// | stage | flow branch | edge branch | fusion (concat → flow / edge) |
/// |---|---|---|---|
/// | 1 | `flow_layer1` conv7×7/2 + IN + ReLU (1/2) | `edge_layer1` 2 convs (1) = e1 | – |
/// | 2 | `flow_layer2` 2 ResBlocks (1/2) | `edge_layer2` pool + 2 convs (1/2) | `fusion1_*` |
/// | 3 | `flow_layer3` 2 ResBlocks, s2 (1/4) | `edge_layer3` pool + 3 convs (1/4) | `fusion2_*` |
/// | 4 | `flow_layer4` 2 ResBlocks, s2 (1/8) | `edge_layer4` pool + 3 convs (1/8) | `fusion3_*` |
/// | 5 | `flow_layer5` conv1×1 = F_D | `edge_layer5` pool + 3 convs (1/16) = e5 | – |
#[derive(Module, Debug)]
pub struct EncoderEdgeFusion {
    /// Stem conv 7×7 stride 2, 1 → w0.
    pub flow_layer1: Conv2d,
    /// Stem InstanceNorm (no parameters; the official `norm1`).
    pub norm1: Normalization,
    /// Two stride-1 residual blocks at w0 (1/2).
    pub flow_layer2: Vec<ResidualBlock>,
    /// w0 → w1, stride 2 (1/4).
    pub flow_layer3: Vec<ResidualBlock>,
    /// w1 → w2, stride 2 (1/8).
    pub flow_layer4: Vec<ResidualBlock>,
    /// 1×1 conv w2 → feature_dim: F_D.
    pub flow_layer5: Conv2d,
    /// VGG stage 1 (full resolution) on x_edge.
    pub edge_layer1: VggStage,
    /// VGG stage 2 (1/2).
    pub edge_layer2: VggStage,
    /// VGG stage 3 (1/4).
    pub edge_layer3: VggStage,
    /// VGG stage 4 (1/8).
    pub edge_layer4: VggStage,
    /// VGG stage 5 (1/16).
    pub edge_layer5: VggStage,
    /// 1×1 (w0 + v1) → w0 after stage 2.
    pub fusion1_flow: Conv2d,
    /// 1×1 (w0 + v1) → v1 after stage 2.
    pub fusion1_edge: Conv2d,
    /// 1×1 (w1 + v2) → w1 after stage 3.
    pub fusion2_flow: Conv2d,
    /// 1×1 (w1 + v2) → v2 after stage 3.
    pub fusion2_edge: Conv2d,
    /// 1×1 (w2 + v3) → w2 after stage 4.
    pub fusion3_flow: Conv2d,
    /// 1×1 (w2 + v3) → v3 after stage 4.
    pub fusion3_edge: Conv2d,
}

impl EncoderEdgeFusion {
    /// Builds the encoder: flow widths `config.encoder_widths` (w0..w2), output
    /// `config.feature_dim`, VGG widths `edge_widths` (v0..v4, official 64, 128, 256, 512, 512).
    /// Every conv gets RAFT's Kaiming-normal fan_out init, as the official constructor does.
    pub fn new(config: &NetConfig, edge_widths: [usize; 5], device: &Device) -> Self {
        let flow = BasicEncoderConfig::new(1, config.feature_dim, NormFn::Instance)
            .with_widths(config.encoder_widths)
            .init(device);
        let BasicEncoder {
            conv1,
            norm1,
            layer1,
            layer2,
            layer3,
            conv2,
        } = flow;
        let [w0, w1, w2] = config.encoder_widths;
        let v = edge_widths;
        let init = ConvInit::KaimingFanOut;
        let fuse = |cin, cout| conv2d(cin, cout, [1, 1], 1, [0, 0], init, device);
        Self {
            flow_layer1: conv1,
            norm1,
            flow_layer2: layer1,
            flow_layer3: layer2,
            flow_layer4: layer3,
            flow_layer5: conv2,
            edge_layer1: vgg_stage(0, 1, v[0], init, device),
            edge_layer2: vgg_stage(1, v[0], v[1], init, device),
            edge_layer3: vgg_stage(2, v[1], v[2], init, device),
            edge_layer4: vgg_stage(3, v[2], v[3], init, device),
            edge_layer5: vgg_stage(4, v[3], v[4], init, device),
            fusion1_flow: fuse(w0 + v[1], w0),
            fusion1_edge: fuse(w0 + v[1], v[1]),
            fusion2_flow: fuse(w1 + v[2], w1),
            fusion2_edge: fuse(w1 + v[2], v[2]),
            fusion3_flow: fuse(w2 + v[3], w2),
            fusion3_edge: fuse(w2 + v[3], v[3]),
        }
    }

    /// `x`: the depth already mapped to 2·depth − 1, [N, 1, H, W] (H, W multiples of 8) →
    /// (F_D [N, feature_dim, H/8, W/8], the edge list with post-fusion e2..e4).
    ///
    /// The edge branch sees x_edge = (x + 1)/2 · 255, computed in exactly this order as the
    /// official code does (it differs from depth·255 in the last bit, fixture README).
    pub fn forward(&self, x: Tensor<4>) -> (Tensor<4>, EdgeFeatures) {
        let [_, _, h, w] = x.dims();
        let x_edge = (x.clone() + 1.0) / 2.0 * 255.0;
        let flow1 =
            crate::norm_act::norm_relu(&self.norm1, crate::conv::forward(&self.flow_layer1, x));
        let e1 = vgg_stage_forward(&self.edge_layer1, x_edge);

        let flow2 = blocks(&self.flow_layer2, flow1);
        let edge2 = vgg_stage_forward(&self.edge_layer2, e1.clone());
        let (flow2, e2) = fuse(&self.fusion1_flow, &self.fusion1_edge, flow2, edge2);

        let flow3 = blocks(&self.flow_layer3, flow2);
        let edge3 = vgg_stage_forward(&self.edge_layer3, e2.clone());
        let (flow3, e3) = fuse(&self.fusion2_flow, &self.fusion2_edge, flow3, edge3);

        let flow4 = blocks(&self.flow_layer4, flow3);
        let edge4 = vgg_stage_forward(&self.edge_layer4, e3.clone());
        let (flow4, e4) = fuse(&self.fusion3_flow, &self.fusion3_edge, flow4, edge4);

        let f_d = crate::conv::forward(&self.flow_layer5, flow4);
        let e5 = vgg_stage_forward(&self.edge_layer5, e4.clone());
        (
            f_d,
            EdgeFeatures {
                input_size: [h, w],
                e1,
                e2,
                e3,
                e4,
                e5,
            },
        )
    }
}

fn blocks(layer: &[ResidualBlock], x: Tensor<4>) -> Tensor<4> {
    layer.iter().fold(x, |x, block| block.forward(x))
}

/// One CFF fusion: both branches read concat(flow, edge) through their own 1×1 conv.
fn fuse(
    to_flow: &Conv2d,
    to_edge: &Conv2d,
    flow: Tensor<4>,
    edge: Tensor<4>,
) -> (Tensor<4>, Tensor<4>) {
    let both = Tensor::cat(vec![flow, edge], 1);
    (
        crate::conv::forward(to_flow, both.clone()),
        crate::conv::forward(to_edge, both),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::edge::VGG_WIDTHS;

    #[test]
    fn parameter_counts_match_the_reference() {
        // lear-reference.md §2.10: flow branch 1,060,576; VGG branch 14,713,536; CFF 571,552.
        let device = crate::test_device();
        let enc = EncoderEdgeFusion::new(&NetConfig::default(), VGG_WIDTHS, &device);
        let flow = enc.flow_layer1.num_params()
            + enc.flow_layer2.num_params()
            + enc.flow_layer3.num_params()
            + enc.flow_layer4.num_params()
            + enc.flow_layer5.num_params();
        assert_eq!(flow, 1_060_576);
        let edge = [
            &enc.edge_layer1,
            &enc.edge_layer2,
            &enc.edge_layer3,
            &enc.edge_layer4,
            &enc.edge_layer5,
        ]
        .iter()
        .map(|s| s.num_params())
        .sum::<usize>();
        assert_eq!(edge, 14_713_536);
        let cff = [
            &enc.fusion1_flow,
            &enc.fusion1_edge,
            &enc.fusion2_flow,
            &enc.fusion2_edge,
            &enc.fusion3_flow,
            &enc.fusion3_edge,
        ]
        .iter()
        .map(|c| c.num_params())
        .collect::<Vec<_>>();
        assert_eq!(cff, [12_352, 24_704, 33_888, 90_368, 82_048, 328_192]);
    }

    #[test]
    fn resolutions_follow_the_reference_table() {
        // §2.9: flow 1/2, 1/2, 1/4, 1/8, 1/8; edge 1, 1/2, 1/4, 1/8, 1/16 (floor).
        let device = crate::test_device();
        let config = NetConfig::tiny();
        let enc = EncoderEdgeFusion::new(&config, [4, 6, 8, 10, 12], &device);
        let x = Tensor::<4>::zeros([2, 1, 40, 56], &device);
        let (f_d, e) = enc.forward(x);
        assert_eq!(f_d.dims(), [2, config.feature_dim, 5, 7]);
        assert_eq!(e.input_size, [40, 56]);
        assert_eq!(e.e1.dims(), [2, 4, 40, 56]);
        assert_eq!(e.e2.dims(), [2, 6, 20, 28]);
        assert_eq!(e.e3.dims(), [2, 8, 10, 14]);
        assert_eq!(e.e4.dims(), [2, 10, 5, 7]);
        assert_eq!(e.e5.dims(), [2, 12, 2, 3]);
    }

    #[test]
    fn fusion_mixes_both_branches() {
        // e1 comes before the first fusion and ignores the flow branch; the post-fusion e2 reads
        // it, so scaling the flow stem's weights must move e2 and leave e1 alone.
        let device = crate::test_device();
        let config = NetConfig::tiny();
        let enc = EncoderEdgeFusion::new(&config, [4, 6, 8, 10, 12], &device);
        let x = Tensor::<4>::random(
            [1, 1, 32, 32],
            burn::tensor::Distribution::Uniform(-1.0, 1.0),
            &device,
        );
        let (_, before) = enc.forward(x.clone());
        let mut changed = enc;
        changed.flow_layer1.weight = changed.flow_layer1.weight.clone().map(|w| w * 2.0);
        let (_, after) = changed.forward(x);
        let e1_diff = (before.e1 - after.e1).abs().max().into_scalar::<f32>();
        let e2_diff = (before.e2 - after.e2).abs().max().into_scalar::<f32>();
        assert_eq!(e1_diff, 0.0, "e1 is before the first fusion");
        assert!(
            e2_diff > 0.0,
            "e2 is post-fusion and must see the flow branch"
        );
    }
}
