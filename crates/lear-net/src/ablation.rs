//! The edge-guided baselines of lear-reference.md §1.3 / §2.8 that put a stand-alone HED
//! ([`EdgeDetector`]) in front of the RAFT baseline instead of fusing features:
//!
//! - **Direct Mask** (history, commit 621cfa1; the paper's "Direct Mask" row): p = HED((depth +
//!   1)/2 · 255), depth′ = depth · p min–max normalised over the whole batch tensor
//!   ((d − min)/(max − min + 1e-5)), then EVLoc on depth′.
//! - **Edge concat** (HEAD `Backbone_Edge`, not in the paper): p = HED(depth · 255), then EVLoc
//!   whose depth encoders read the 2-channel [depth, p].
//!
//! The other ablations are not separate networks: "(a) CFF only" is
//! [`crate::lear::BackboneEdgeFF`] with `ifr = false`, and the oracle is EVLoc fed depth masked
//! by the ground-truth edge map (a data option, §4.7).
//!
//! Field names are those of the official `Backbone_Edge` classes (`edge_detector.netVggOne.0`,
//! `fnet_lidar`, `fnet_event`, `cnet`, `update_block`), so a checkpoint of either would import
//! with EVLoc's key mapping.

use burn::module::Module;
use burn::tensor::{Device, Tensor};

use crate::config::NetConfig;
use crate::corr::CorrPyramid;
use crate::edge::{EdgeDetector, EdgeDetectorConfig};
use crate::error::NetError;
use crate::evloc::FlowOutput;
use crate::extractor::{BasicEncoder, BasicEncoderConfig, NormFn};
use crate::sampling::coords_grid;
use crate::update::BasicUpdateBlock;
use crate::upsample::convex_upsample;

/// How the HED edge map guides the baseline (§2.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeGuidance {
    /// Direct Mask (commit 621cfa1): depth · p, min–max normalised, then EVLoc.
    DirectMask,
    /// HEAD `Backbone_Edge`: [depth, p] as a 2-channel depth input.
    Concat,
}

/// An edge-guided RAFT baseline: stand-alone HED + EVLoc (`Backbone_Edge`, §2.8).
#[derive(Module, Debug)]
pub struct BackboneEdge {
    /// HED on the depth (VGG trunk, side outputs, fusion).
    pub edge_detector: EdgeDetector,
    /// F_EV: BasicEncoder(2 → feature_dim, instance).
    pub fnet_event: BasicEncoder,
    /// F_D: BasicEncoder(1 or 2 → feature_dim, instance).
    pub fnet_lidar: BasicEncoder,
    /// Context: BasicEncoder(1 or 2 → hidden + context, batch).
    pub cnet: BasicEncoder,
    /// RAFT update block (§2.4).
    pub update_block: BasicUpdateBlock,
    /// The RAFT widths and counts.
    #[module(skip)]
    pub config: NetConfig,
    /// Which variant this is.
    #[module(skip)]
    pub guidance: EdgeGuidance,
}

/// Flow and edge map of an edge-guided baseline.
#[derive(Debug, Clone)]
pub struct EdgeGuidedOutput {
    /// The flows, as EVLoc returns them.
    pub flow: FlowOutput,
    /// HED edge probability of the depth [B, 1, H, W].
    pub edge_prob: Tensor<4>,
}

impl BackboneEdge {
    /// Builds the variant `guidance` with `config`'s RAFT widths and official VGG widths.
    /// Initialisation as the official classes: PyTorch default for HED, RAFT's for the encoders.
    pub fn new(
        config: &NetConfig,
        guidance: EdgeGuidance,
        device: &Device,
    ) -> Result<Self, NetError> {
        config.validate()?;
        let depth_channels = match guidance {
            EdgeGuidance::DirectMask => 1,
            EdgeGuidance::Concat => 2,
        };
        let encoder = |cin, cout, norm| {
            BasicEncoderConfig::new(cin, cout, norm)
                .with_widths(config.encoder_widths)
                .init(device)
        };
        Ok(Self {
            edge_detector: EdgeDetectorConfig::new().init(device),
            fnet_event: encoder(config.image_input.channels(), config.feature_dim, NormFn::Instance),
            fnet_lidar: encoder(depth_channels, config.feature_dim, NormFn::Instance),
            cnet: encoder(
                depth_channels,
                config.hidden_dim + config.context_dim,
                NormFn::Batch,
            ),
            update_block: BasicUpdateBlock::new(config, device),
            config: config.clone(),
            guidance,
        })
    }

    /// The depth-side network input before the 2x − 1 mapping, and the edge map.
    ///
    /// `depth` [B, 1, H, W] → ([B, 1 or 2, H, W], p [B, 1, H, W]).
    pub fn guide(&self, depth: Tensor<4>) -> (Tensor<4>, Tensor<4>) {
        match self.guidance {
            EdgeGuidance::DirectMask => {
                // Commit 621cfa1's EdgeDetector maps its (raw depth) input by (x + 1)/2 · 255.
                let p = self
                    .edge_detector
                    .forward((depth.clone() + 1.0) / 2.0 * 255.0);
                let masked = depth * p.clone();
                let min = masked.clone().min().reshape([1, 1, 1, 1]);
                let max = masked.clone().max().reshape([1, 1, 1, 1]);
                let normalised = (masked - min.clone()) / (max - min + 1e-5);
                (normalised, p)
            }
            EdgeGuidance::Concat => {
                let p = self.edge_detector.forward(depth.clone() * 255.0);
                (Tensor::cat(vec![depth, p.clone()], 1), p)
            }
        }
    }

    /// The whole network, `iters` RAFT iterations after the edge guidance; with `keep_all`
    /// every iteration's full-resolution flow is returned.
    ///
    /// `depth` [B, 1, H, W] in [0, ≈1], `event` [B, 2, H, W] in [0, 1]; H, W multiples of 8
    /// and ≥ [`NetConfig::min_input_size`] (else an error).
    pub fn forward(
        &self,
        depth: Tensor<4>,
        event: Tensor<4>,
        iters: usize,
        keep_all: bool,
    ) -> Result<EdgeGuidedOutput, NetError> {
        self.config.check_depth_event_inputs(&depth, &event)?;
        if iters == 0 {
            return Err(NetError::Config {
                field: "iters",
                value: "0".into(),
                reason: "at least one iteration is needed",
            });
        }
        let (image1, edge_prob) = self.guide(depth);
        let image1 = image1 * 2.0 - 1.0;
        let image2 = self.config.image_input.to_encoder(event);
        let f_d = self.fnet_lidar.forward(image1.clone());
        let f_ev = self.fnet_event.forward(image2);
        let cnet_out = self.cnet.forward(image1);

        // The RAFT loop of EVLoc (§2.2).
        let [b, _, h8, w8] = cnet_out.dims();
        let (mut net, inp) = crate::evloc::split_context(cnet_out, self.config.hidden_dim);
        let pyramid = CorrPyramid::new(f_d.clone(), f_ev, self.config.corr_levels);
        let coords0 = coords_grid(b, h8, w8, &f_d.device());
        let mut coords1 = coords0.clone();
        let context = self.update_block.prepare(inp);
        let mut flow_up_all = Vec::new();
        let mut last = None;
        for _ in 0..iters {
            coords1 = coords1.detach();
            let corr = pyramid.lookup(coords1.clone(), self.config.corr_radius);
            let (new_net, delta_flow) = self.update_block.forward_flow_prepared(
                net,
                &context,
                corr,
                coords1.clone() - coords0.clone(),
            );
            net = new_net;
            let up_mask = self.update_block.up_mask(net.clone());
            coords1 = coords1 + delta_flow;
            let flow8 = coords1.clone() - coords0.clone();
            let flow_up = convex_upsample(flow8.clone(), up_mask);
            if keep_all {
                flow_up_all.push(flow_up.clone());
            }
            last = Some((flow_up, flow8));
        }
        let (flow_up, flow8) = last.expect("iters ≥ 1 was checked");
        Ok(EdgeGuidedOutput {
            flow: FlowOutput {
                flow_up,
                flow8,
                flow_up_all,
            },
            edge_prob,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    #[test]
    fn parameter_counts_match_the_reference() {
        // lear-reference.md §2.10: HEAD `Backbone_Edge` (concat) 21,029,995. Direct Mask = HED
        // (14,713,536 + 1,483) + EVLoc (6,308,704). burn also counts cnet's BatchNorm running
        // mean and variance (2 × 1,440).
        let device = crate::test_device();
        let bn_running = 2 * 1_440;
        let concat =
            BackboneEdge::new(&NetConfig::default(), EdgeGuidance::Concat, &device).unwrap();
        assert_eq!(concat.num_params(), 21_029_995 + bn_running);
        let direct =
            BackboneEdge::new(&NetConfig::default(), EdgeGuidance::DirectMask, &device).unwrap();
        assert_eq!(
            direct.num_params(),
            14_713_536 + 1_483 + 6_308_704 + bn_running
        );
    }

    #[test]
    fn direct_mask_normalises_the_masked_depth_to_the_unit_range() {
        let device = crate::test_device();
        let model =
            BackboneEdge::new(&NetConfig::tiny(), EdgeGuidance::DirectMask, &device).unwrap();
        let depth = Tensor::<4>::random([2, 1, 32, 32], Distribution::Uniform(0.0, 1.0), &device);
        let (guided, p) = model.guide(depth);
        assert_eq!(guided.dims(), [2, 1, 32, 32]);
        assert_eq!(p.dims(), [2, 1, 32, 32]);
        let min = guided.clone().min().into_scalar::<f32>();
        let max = guided.max().into_scalar::<f32>();
        assert!(
            min.abs() < 1e-6 && max > 0.99 && max < 1.0,
            "min {min} max {max}"
        );
    }

    #[test]
    fn concat_feeds_depth_and_edge_map_and_runs() {
        let device = crate::test_device();
        let model = BackboneEdge::new(&NetConfig::tiny(), EdgeGuidance::Concat, &device).unwrap();
        let depth = Tensor::<4>::random([1, 1, 32, 40], Distribution::Uniform(0.0, 1.0), &device);
        let event = Tensor::<4>::random([1, 2, 32, 40], Distribution::Uniform(0.0, 1.0), &device);
        let (guided, p) = model.guide(depth.clone());
        let diff = |a: Tensor<4>, b: Tensor<4>| (a - b).abs().max().into_scalar::<f32>();
        assert_eq!(
            diff(
                guided.clone().slice([0..1, 0..1, 0..32, 0..40]),
                depth.clone()
            ),
            0.0
        );
        assert_eq!(diff(guided.slice([0..1, 1..2, 0..32, 0..40]), p), 0.0);
        let out = model.forward(depth, event, 2, true).unwrap();
        assert_eq!(out.flow.flow_up.dims(), [1, 2, 32, 40]);
        assert_eq!(out.flow.flow_up_all.len(), 2);
        assert_eq!(out.edge_prob.dims(), [1, 1, 32, 40]);
        let bad = Tensor::<4>::zeros([1, 1, 24, 40], &device);
        assert!(
            model
                .forward(
                    bad.clone(),
                    Tensor::zeros([1, 2, 24, 40], &device),
                    1,
                    false
                )
                .is_err()
        );
    }
}
