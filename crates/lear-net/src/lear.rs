//! LEAR, the dual-task network `Backbone_Edge_FF` (lear-reference.md §2.3): the CFF depth encoder
//! ([`EncoderEdgeFusion`]), the event encoder, the context encoder, the correlation enhanced by the
//! 1/8 edge feature, RAFT's update block, and Iterative Feature Refinement (IFR): after each flow
//! update the event features are warped by the new flow and refresh the edge feature e4 through
//! an edge SepConvGRU; the HED decoder turns the edge list into an edge map at every iteration.
//!
//! The same struct with `ifr = false` is the "(a) CFF only" ablation (§1.3, §2.8): the CFF
//! encoder and the decoder applied once to the initial edge list, then plain RAFT iterations
//! (no correlation enhancement, no edge GRU).
//!
//! Field names are the official state-dict names (`fnet_lidar`, `fnet_event`, `cnet`,
//! `update_block`, `edge_detector`, `edge_update_block.gru`, `enhance_corr_layer`).

use std::path::Path;

use burn::config::{Config, config_to_json};
use burn::module::Module;
use burn::nn::conv::Conv2d;
use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Tensor};

use crate::config::NetConfig;
use crate::conv::{ConvInit, conv2d};
use crate::corr::CorrPyramid;
use crate::edge::{DecoderEdge, DecoderEdgeConfig, EdgeFeatures, FixedSideOutputs, VGG_WIDTHS};
use crate::error::NetError;
use crate::evloc::{IterState, Recurrence};
use crate::extractor::{BasicEncoder, BasicEncoderConfig, NormFn};
use crate::fusion::EncoderEdgeFusion;
use crate::gru_input::PreparedGru;
use crate::import::{EVLOC_KEYS, ImportReport, import_pytorch};
use crate::sampling::coords_grid;
use crate::update::{BasicUpdateBlock, SepConvGRU, SepConvGRUConfig};
use crate::upsample::convex_upsample;
use crate::warp::warp;
use crate::weights::{CONFIG_KEY, load_into, read_header, save_model};

/// Every width and count of LEAR: the flow network's ([`NetConfig`]) plus the edge branch's.
/// Defaults are the paper's (27,766,239 parameters, §2.10).
#[derive(Config, Debug, PartialEq)]
pub struct LearConfig {
    /// The RAFT parts: encoders, correlation, update block.
    #[config(default = "NetConfig::new()")]
    pub net: NetConfig,
    /// Widths of the five VGG stages (e1..e5); e4 (index 3) must be even: its first half is
    /// the edge-GRU hidden state, its second half the fixed context (§2.3.3).
    #[config(default = "VGG_WIDTHS")]
    pub edge_widths: [usize; 5],
    /// Iterative Feature Refinement on (LEAR) or off (the "(a) CFF only" ablation, §1.3).
    #[config(default = true)]
    pub ifr: bool,
}

impl Default for LearConfig {
    fn default() -> Self {
        Self::new()
    }
}

impl LearConfig {
    /// A small LEAR for CPU training and gradient checks (inputs ≥ 32 px, multiples of 8).
    pub fn tiny() -> Self {
        Self::new()
            .with_net(NetConfig::tiny())
            .with_edge_widths([4, 6, 8, 10, 12])
    }

    /// Checks every width: the flow network's, all edge widths positive, e4 even.
    pub fn validate(&self) -> Result<(), NetError> {
        self.net.validate()?;
        if let Some(i) = self.edge_widths.iter().position(|&w| w == 0) {
            let field = [
                "edge_widths[0]",
                "edge_widths[1]",
                "edge_widths[2]",
                "edge_widths[3]",
                "edge_widths[4]",
            ][i];
            return Err(NetError::Config {
                field,
                value: "0".into(),
                reason: "must be positive",
            });
        }
        if !self.edge_widths[3].is_multiple_of(2) {
            return Err(NetError::Config {
                field: "edge_widths[3]",
                value: self.edge_widths[3].to_string(),
                reason: "must be even (e4 splits into the edge-GRU hidden state and context)",
            });
        }
        Ok(())
    }

    /// Edge-GRU hidden channels: half of e4 (256 officially).
    pub fn edge_hidden_dim(&self) -> usize {
        self.edge_widths[3] / 2
    }
}

/// `EdgeUpdateBlock` (§2.3.2): the edge SepConvGRU (hidden 256, input 256 context + 256 warped
/// event features); official key `edge_update_block.gru.*`.
#[derive(Module, Debug)]
pub struct EdgeUpdateBlock {
    /// SepConvGRU(hidden = e4/2, input = e4/2 + feature_dim).
    pub gru: SepConvGRU,
}

impl EdgeUpdateBlock {
    /// h_ED′ = GRU(h_ED, concat(c_ED, warped F_EV)); all [N, ·, H/8, W/8].
    pub fn forward(
        &self,
        hidden: Tensor<4>,
        context: Tensor<4>,
        warped_event: Tensor<4>,
    ) -> Tensor<4> {
        self.gru
            .forward(hidden, Tensor::cat(vec![context, warped_event], 1))
    }

    /// The GRU prepared for c_ED ([`SepConvGRU::prepare`]): c_ED is the same at every
    /// iteration (§2.3.3 step 4).
    pub fn prepare(&self, context: Tensor<4>) -> PreparedGru {
        self.gru.prepare(context)
    }

    /// [`Self::forward`] with c_ED already in `context` ([`Self::prepare`]).
    pub fn forward_prepared(
        &self,
        hidden: Tensor<4>,
        context: &PreparedGru,
        warped_event: Tensor<4>,
    ) -> Tensor<4> {
        self.gru.forward_prepared(context, hidden, warped_event)
    }
}

/// LEAR, `Backbone_Edge_FF` (§2.3), or with `config.ifr = false` the CFF-only ablation.
#[derive(Module, Debug)]
pub struct BackboneEdgeFF {
    /// CFF depth encoder: F_D and the edge list.
    pub fnet_lidar: EncoderEdgeFusion,
    /// F_EV: BasicEncoder(2 → feature_dim, instance), or 3 → feature_dim on an RGB frame
    /// ([`crate::ImageInput::Rgb`]).
    pub fnet_event: BasicEncoder,
    /// Context: BasicEncoder(1 → hidden + context, batch) on the depth.
    pub cnet: BasicEncoder,
    /// RAFT update block (§2.4).
    pub update_block: BasicUpdateBlock,
    /// HED decoder (§2.3.4).
    pub edge_detector: DecoderEdge,
    /// Edge GRU (IFR only).
    pub edge_update_block: Option<EdgeUpdateBlock>,
    /// 1×1 conv (corr + e4 = 836 → 324 channels), bias, no activation (IFR only).
    pub enhance_corr_layer: Option<Conv2d>,
    /// The widths and counts this model was built with.
    #[module(skip)]
    pub config: LearConfig,
}

/// The encoder outputs.
#[derive(Debug, Clone)]
pub struct LearEncoded {
    /// F_D [B, feature_dim, H/8, W/8] (`flow_layer5` output).
    pub f_d: Tensor<4>,
    /// F_EV [B, feature_dim, H/8, W/8].
    pub f_ev: Tensor<4>,
    /// Context encoder output before the split [B, hidden + context, H/8, W/8].
    pub cnet_out: Tensor<4>,
    /// The initial edge list [x_edge (size only), e1, e2, e3, e4, e5].
    pub edges: EdgeFeatures,
}

/// What stays fixed during the iterations.
#[derive(Debug, Clone)]
pub struct LearRecurrence {
    /// Correlation pyramid, context features and base grid, as in EVLoc.
    pub flow: Recurrence,
    /// F_EV, warped by the flow at every iteration.
    pub f_ev: Tensor<4>,
    /// The edge list; its e4 is the initial one, replaced per iteration by [h_ED, c_ED].
    pub edges: EdgeFeatures,
    /// c_ED: the second half of the initial e4, fixed for all iterations [B, e4/2, H/8, W/8].
    pub edge_context: Tensor<4>,
    /// The decoder's side maps of e1, e2, e3, e5, which no iteration changes (IFR only). The
    /// iterations read these and `edge_gru_context` rather than `edges` and `edge_context`, so
    /// a caller that replaces those must rebuild these too (`start` does both).
    pub edge_sides: Option<FixedSideOutputs>,
    /// The edge GRU prepared for c_ED, the fixed first part of its input (IFR only).
    pub edge_gru_context: Option<PreparedGru>,
}

/// The recurrent state between iterations.
#[derive(Debug, Clone)]
pub struct LearState {
    /// coords1 and the flow-GRU hidden state.
    pub flow: IterState,
    /// h_ED, the edge-GRU hidden state (first half of e4) [B, e4/2, H/8, W/8].
    pub edge_hidden: Tensor<4>,
}

/// Everything one iteration computes.
#[derive(Debug, Clone)]
pub struct LearIterOutput {
    /// Correlation lookup at the incoming (detached) coords1 [B, 324, H/8, W/8].
    pub corr: Tensor<4>,
    /// The correlation fed to the update block: enhanced with e4 (IFR) or `corr` itself.
    pub corr_enhanced: Tensor<4>,
    /// Convex-upsampling mask (× 0.25) [B, 576, H/8, W/8].
    pub up_mask: Tensor<4>,
    /// State after the iteration (the edge hidden state unchanged without IFR).
    pub state: LearState,
    /// 1/8 flow after the update [B, 2, H/8, W/8].
    pub flow8: Tensor<4>,
    /// Full-resolution flow [B, 2, H, W] (px).
    pub flow_up: Tensor<4>,
    /// warp(F_EV, flow8), the edge-GRU input (IFR only).
    pub warped_event: Option<Tensor<4>>,
    /// Decoder logit (pre-sigmoid) [B, 1, H, W], when the edge map was asked for (IFR only).
    pub edge_logit: Option<Tensor<4>>,
}

/// What one iteration computes before the mask head and the upsampling (see [`LearIterOutput`]).
struct IterParts {
    corr: Tensor<4>,
    corr_enhanced: Tensor<4>,
    state: LearState,
    flow8: Tensor<4>,
    warped_event: Option<Tensor<4>>,
    edge_logit: Option<Tensor<4>>,
}

/// The inference result.
#[derive(Debug, Clone)]
pub struct LearOutput {
    /// Full-resolution flow of the last iteration [B, 2, H, W] (px).
    pub flow_up: Tensor<4>,
    /// 1/8 flow of the last iteration [B, 2, H/8, W/8].
    pub flow8: Tensor<4>,
    /// Edge probability of the last iteration (CFF-only: the single map) [B, 1, H, W].
    pub edge_prob: Tensor<4>,
    /// Every iteration's full-resolution flow (empty unless `keep_all`).
    pub flow_up_all: Vec<Tensor<4>>,
    /// Every iteration's edge probability (empty unless `keep_all`; CFF-only: one map).
    pub edge_prob_all: Vec<Tensor<4>>,
}

impl BackboneEdgeFF {
    /// Builds LEAR (or CFF-only) with `config`'s widths and the official initialisation.
    pub fn new(config: &LearConfig, device: &Device) -> Result<Self, NetError> {
        config.validate()?;
        let net = &config.net;
        let encoder = |cin, cout, norm| {
            BasicEncoderConfig::new(cin, cout, norm)
                .with_widths(net.encoder_widths)
                .init(device)
        };
        let e4 = config.edge_widths[3];
        let hidden = config.edge_hidden_dim();
        let (edge_update_block, enhance_corr_layer) = if config.ifr {
            let gru = SepConvGRUConfig::new(hidden, e4 - hidden + net.feature_dim).init(device);
            let enhance = conv2d(
                net.corr_channels() + e4,
                net.corr_channels(),
                [1, 1],
                1,
                [0, 0],
                ConvInit::PytorchDefault,
                device,
            );
            (Some(EdgeUpdateBlock { gru }), Some(enhance))
        } else {
            (None, None)
        };
        Ok(Self {
            fnet_lidar: EncoderEdgeFusion::new(net, config.edge_widths, device),
            fnet_event: encoder(net.image_input.channels(), net.feature_dim, NormFn::Instance),
            cnet: encoder(1, net.hidden_dim + net.context_dim, NormFn::Batch),
            update_block: BasicUpdateBlock::new(net, device),
            edge_detector: DecoderEdgeConfig::new()
                .with_channels(config.edge_widths)
                .init(device),
            edge_update_block,
            enhance_corr_layer,
            config: config.clone(),
        })
    }

    /// Checks `depth` [B, 1, H, W] and `event` [B, 2, H, W] (same B, H, W; H, W multiples of 8
    /// and ≥ [`NetConfig::min_input_size`]; [`NetConfig::check_depth_event_inputs`]).
    pub fn check_inputs(&self, depth: &Tensor<4>, event: &Tensor<4>) -> Result<(), NetError> {
        self.config.net.check_depth_event_inputs(depth, event)
    }

    /// Runs the encoders on `depth` [B, 1, H, W] in [0, ≈1] and `event` [B, 2, H, W] in [0, 1],
    /// both first mapped to 2x − 1 (§2.3).
    pub fn encode(&self, depth: Tensor<4>, event: Tensor<4>) -> Result<LearEncoded, NetError> {
        self.check_inputs(&depth, &event)?;
        let depth = depth * 2.0 - 1.0;
        let event = self.config.net.image_input.to_encoder(event);
        let (f_d, edges) = self.fnet_lidar.forward(depth.clone());
        Ok(LearEncoded {
            f_d,
            f_ev: self.fnet_event.forward(event),
            cnet_out: self.cnet.forward(depth),
            edges,
        })
    }

    /// The fixed part of the recurrence and the initial state: coords1 = coords0, net = tanh
    /// and inp = ReLU of the context halves, h_ED / c_ED = the halves of the initial e4.
    pub fn start(&self, encoded: &LearEncoded) -> (LearRecurrence, LearState) {
        let [b, _, h, w] = encoded.cnet_out.dims();
        let (net, inp) =
            crate::evloc::split_context(encoded.cnet_out.clone(), self.config.net.hidden_dim);
        let pyramid = CorrPyramid::new(
            encoded.f_d.clone(),
            encoded.f_ev.clone(),
            self.config.net.corr_levels,
        );
        let coords0 = coords_grid(b, h, w, &encoded.f_d.device());
        let e4 = encoded.edges.e4.clone();
        let [_, c4, _, _] = e4.dims();
        let half = self.config.edge_hidden_dim();
        let edge_hidden = e4.clone().slice([0..b, 0..half, 0..h, 0..w]);
        let edge_context = e4.slice([0..b, half..c4, 0..h, 0..w]);
        let rec = LearRecurrence {
            flow: Recurrence {
                pyramid,
                gru_context: self.update_block.prepare(inp.clone()),
                inp,
                coords0: coords0.clone(),
            },
            edge_gru_context: self
                .edge_update_block
                .as_ref()
                .map(|block| block.prepare(edge_context.clone())),
            f_ev: encoded.f_ev.clone(),
            edges: encoded.edges.clone(),
            edge_context,
            edge_sides: self
                .config
                .ifr
                .then(|| self.edge_detector.fixed_sides(&encoded.edges)),
        };
        (
            rec,
            LearState {
                flow: IterState {
                    coords1: coords0,
                    net,
                },
                edge_hidden,
            },
        )
    }

    /// The current e4 = concat(h_ED, c_ED) (hidden first, §2.3.3 step 4).
    fn e4(rec: &LearRecurrence, edge_hidden: Tensor<4>) -> Tensor<4> {
        Tensor::cat(vec![edge_hidden, rec.edge_context.clone()], 1)
    }

    /// One iteration (§2.3.3): detach coords1, look up and (IFR) enhance the correlation with
    /// e4, update, add Δ, upsample; then (IFR) warp F_EV by the new 1/8 flow, refresh h_ED with
    /// the edge GRU and, if `output_edge`, decode the edge list with e4 = [h_ED′, c_ED]
    /// (e5 is not recomputed).
    pub fn step(
        &self,
        rec: &LearRecurrence,
        state: LearState,
        output_edge: bool,
    ) -> LearIterOutput {
        let parts = self.iterate(rec, state, output_edge);
        let up_mask = self.update_block.up_mask(parts.state.flow.net.clone());
        let flow_up = convex_upsample(parts.flow8.clone(), up_mask.clone());
        LearIterOutput {
            corr: parts.corr,
            corr_enhanced: parts.corr_enhanced,
            up_mask,
            state: parts.state,
            flow8: parts.flow8,
            flow_up,
            warped_event: parts.warped_event,
            edge_logit: parts.edge_logit,
        }
    }

    /// One iteration whose full-resolution flow and edge map nobody reads (inference before the
    /// last one): [`Self::step`] without the mask head, the convex upsampling and the decoder;
    /// the same next state (the 1/8 flow, the hidden states and, for IFR, the warp and the edge
    /// GRU still run).
    pub fn advance(&self, rec: &LearRecurrence, state: LearState) -> LearState {
        self.iterate(rec, state, false).state
    }

    /// [`Self::step`] up to, not including, the mask head and the convex upsampling.
    fn iterate(&self, rec: &LearRecurrence, state: LearState, output_edge: bool) -> IterParts {
        let radius = self.config.net.corr_radius;
        let coords1 = state.flow.coords1.detach();
        let corr = rec.flow.pyramid.lookup(coords1.clone(), radius);
        let corr_enhanced = match &self.enhance_corr_layer {
            Some(enhance) => crate::conv::forward(
                enhance,
                Tensor::cat(
                    vec![corr.clone(), Self::e4(rec, state.edge_hidden.clone())],
                    1,
                ),
            ),
            None => corr.clone(),
        };
        let flow = coords1.clone() - rec.flow.coords0.clone();
        let (net, delta_flow) = self.update_block.forward_flow_prepared(
            state.flow.net,
            &rec.flow.gru_context,
            corr_enhanced.clone(),
            flow,
        );
        let coords1 = coords1 + delta_flow;
        let flow8 = coords1.clone() - rec.flow.coords0.clone();
        let (edge_hidden, warped_event, edge_logit) = match &self.edge_update_block {
            Some(block) => {
                let warped = warp(rec.f_ev.clone(), flow8.clone());
                let hidden = match &rec.edge_gru_context {
                    Some(context) => {
                        block.forward_prepared(state.edge_hidden, context, warped.clone())
                    }
                    None => {
                        block.forward(state.edge_hidden, rec.edge_context.clone(), warped.clone())
                    }
                };
                let logit = output_edge.then(|| {
                    let e4 = Self::e4(rec, hidden.clone());
                    match &rec.edge_sides {
                        Some(sides) => self.edge_detector.forward_logit_e4(sides, e4),
                        None => {
                            let mut edges = rec.edges.clone();
                            edges.e4 = e4;
                            self.edge_detector.forward_logit(&edges)
                        }
                    }
                });
                (hidden, Some(warped), logit)
            }
            None => (state.edge_hidden, None, None),
        };
        IterParts {
            corr,
            corr_enhanced,
            state: LearState {
                flow: IterState { coords1, net },
                edge_hidden,
            },
            flow8,
            warped_event,
            edge_logit,
        }
    }

    /// The whole network, `iters` iterations (12 in training, 24 at test time).
    ///
    /// With `keep_all`, every iteration's flow and edge map are returned (the sequence losses
    /// need them; this is also what the official `test_mode=True` computes). Without it only the
    /// last iteration's edge map is decoded: the other decoder runs would not change any output.
    /// CFF-only decodes the initial edge list once.
    ///
    /// `depth` [B, 1, H, W] in [0, ≈1] (Z / max depth), `event` [B, 2, H, W] in [0, 1]; H, W
    /// multiples of 8 and ≥ [`NetConfig::min_input_size`] (else an error).
    pub fn forward(
        &self,
        depth: Tensor<4>,
        event: Tensor<4>,
        iters: usize,
        keep_all: bool,
    ) -> Result<LearOutput, NetError> {
        if iters == 0 {
            return Err(NetError::Config {
                field: "iters",
                value: "0".into(),
                reason: "at least one iteration is needed",
            });
        }
        let encoded = self.encode(depth, event)?;
        let (rec, mut state) = self.start(&encoded);
        let mut flow_up_all = Vec::new();
        let mut edge_prob_all = Vec::new();
        let mut last = None;
        let mut edge_prob = if self.config.ifr {
            None
        } else {
            Some(self.edge_detector.forward(&rec.edges))
        };
        if let (Some(p), true) = (&edge_prob, keep_all) {
            edge_prob_all.push(p.clone());
        }
        for i in 0..iters {
            if !keep_all && i + 1 < iters {
                // Nobody reads this iteration's flow or edge map: skip the mask, upsampling and decoder.
                state = self.advance(&rec, state);
                continue;
            }
            let out = self.step(&rec, state, keep_all || i + 1 == iters);
            state = out.state;
            if let Some(logit) = out.edge_logit {
                let p = sigmoid(logit);
                if keep_all {
                    edge_prob_all.push(p.clone());
                }
                edge_prob = Some(p);
            }
            if keep_all {
                flow_up_all.push(out.flow_up.clone());
            }
            last = Some((out.flow_up, out.flow8));
        }
        let (flow_up, flow8) = last.expect("iters ≥ 1 was checked");
        let edge_prob =
            edge_prob.expect("IFR decodes at the last iteration; CFF-only before the loop");
        Ok(LearOutput {
            flow_up,
            flow8,
            edge_prob,
            flow_up_all,
            edge_prob_all,
        })
    }
}

/// Architecture name of LEAR model files (weights.rs metadata).
pub const LEAR_ARCH: &str = "lear";

/// Imports the authors' LEAR checkpoint (`checkpoint.pth` / `best_model.pth`, a DataParallel
/// state dict as main.py saves it) into a default-config [`BackboneEdgeFF`] on `device`.
///
/// LEAR's own keys (`fnet_lidar.edge_layer*`, `fusion*`, `edge_detector.*`,
/// `edge_update_block.gru.*`, `enhance_corr_layer`) equal our paths, so the mapping is EVLoc's
/// ([`EVLOC_KEYS`]: `module.` prefix, `downsample.0`, the mask head, BatchNorm aliases).
pub fn import_lear(
    path: &Path,
    device: &Device,
) -> Result<(BackboneEdgeFF, ImportReport), NetError> {
    let model = BackboneEdgeFF::new(&LearConfig::default(), device)?;
    import_pytorch(model, path, &EVLOC_KEYS)
}

/// Saves a LEAR model (arch [`LEAR_ARCH`], with its [`LearConfig`]) in our burnpack format.
pub fn save_lear(model: &BackboneEdgeFF, path: &Path) -> Result<(), NetError> {
    save_model(model, LEAR_ARCH, &config_to_json(&model.config), path)
}

/// Loads a LEAR model written by [`save_lear`] onto `device`.
pub fn load_lear(path: &Path, device: &Device) -> Result<BackboneEdgeFF, NetError> {
    let load_err = |message: String| NetError::Load {
        path: path.to_path_buf(),
        message,
    };
    let (arch, config_json) = read_header(path)?;
    if arch != LEAR_ARCH {
        return Err(load_err(format!(
            "the file holds a `{arch}` model, not `{LEAR_ARCH}`"
        )));
    }
    let config: LearConfig = crate::weights::config_from_json(&config_json)
        .map_err(|e| load_err(format!("metadata `{CONFIG_KEY}`: {e}")))?;
    let model = BackboneEdgeFF::new(&config, device)?;
    load_into(model, path)
}

#[cfg(test)]
mod tests;
