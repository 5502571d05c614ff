//! EVLoc, the baseline network `Backbone_Event` (lear-reference.md §2.2): two unshared feature
//! encoders (depth, events), a BatchNorm context encoder on the depth, the all-pairs correlation
//! and N RAFT update iterations with convex upsampling.
//!
//! Field names are the official state-dict names (`fnet_lidar`, `fnet_event`, `cnet`,
//! `update_block`), see [`crate::import`] for the few remaps.
//!
//! Train and eval: the only layers whose behaviour depends on the mode are `cnet`'s BatchNorms.
//! They use batch statistics (and update the running ones) when the model lives on an autodiff
//! device with its training flags on (`model.train()`), and the running statistics otherwise
//! (a plain device, or `model.valid()`); InstanceNorm always uses per-sample statistics.

use burn::module::Module;
use burn::tensor::activation::{relu, tanh};
use burn::tensor::{Device, Tensor};

use crate::config::NetConfig;
use crate::corr::CorrPyramid;
use crate::error::NetError;
use crate::extractor::{BasicEncoder, BasicEncoderConfig, NormFn};
use crate::gru_input::PreparedGru;
use crate::sampling::coords_grid;
use crate::update::BasicUpdateBlock;
use crate::upsample::convex_upsample;

/// The EVLoc network (`Backbone_Event`, §2.2).
#[derive(Module, Debug)]
pub struct BackboneEvent {
    /// F_D: BasicEncoder(1 → feature_dim, instance) on the depth.
    pub fnet_lidar: BasicEncoder,
    /// F_EV: BasicEncoder(2 → feature_dim, instance) on the event frame (separate weights), or
    /// BasicEncoder(3 → feature_dim) on an RGB frame ([`crate::ImageInput::Rgb`], I2D-Loc).
    pub fnet_event: BasicEncoder,
    /// Context: BasicEncoder(1 → hidden + context, batch) on the depth.
    pub cnet: BasicEncoder,
    /// RAFT update block (§2.4).
    pub update_block: BasicUpdateBlock,
    /// The widths and counts this model was built with.
    #[module(skip)]
    pub config: NetConfig,
}

/// The three encoder outputs (all at 1/8 resolution).
#[derive(Debug, Clone)]
pub struct Encoded {
    /// F_D = `fnet_lidar` output [B, feature_dim, H/8, W/8].
    pub f_d: Tensor<4>,
    /// F_EV = `fnet_event` output [B, feature_dim, H/8, W/8].
    pub f_ev: Tensor<4>,
    /// Context encoder output before the split [B, hidden + context, H/8, W/8].
    pub cnet_out: Tensor<4>,
}

/// What stays fixed during the iterations: correlation pyramid, context features, base grid.
#[derive(Debug, Clone)]
pub struct Recurrence {
    /// Correlation pyramid of (F_D, F_EV).
    pub pyramid: CorrPyramid,
    /// inp = ReLU(context half of `cnet_out`) [B, context, H/8, W/8].
    pub inp: Tensor<4>,
    /// coords0: the 1/8 pixel grid [B, 2, H/8, W/8].
    pub coords0: Tensor<4>,
    /// The flow GRU prepared for `inp`, the fixed first part of its input
    /// ([`BasicUpdateBlock::prepare`](crate::BasicUpdateBlock::prepare)); the iterations read
    /// this, not `inp`, so a caller that replaces `inp` must prepare it again.
    pub gru_context: PreparedGru,
}

/// The recurrent state between iterations.
#[derive(Debug, Clone)]
pub struct IterState {
    /// coords1 [B, 2, H/8, W/8]: grid + accumulated flow (x, y in 1/8 px).
    pub coords1: Tensor<4>,
    /// Flow-GRU hidden state `net` [B, hidden, H/8, W/8].
    pub net: Tensor<4>,
}

/// Everything one iteration computes.
#[derive(Debug, Clone)]
pub struct IterOutput {
    /// Correlation lookup at the (detached) incoming coords1 [B, corr channels, H/8, W/8].
    pub corr: Tensor<4>,
    /// Convex-upsampling mask (× 0.25) [B, 576, H/8, W/8].
    pub up_mask: Tensor<4>,
    /// State after the update.
    pub state: IterState,
    /// 1/8 flow coords1 − coords0 after the update [B, 2, H/8, W/8].
    pub flow8: Tensor<4>,
    /// Full-resolution flow [B, 2, H, W] in px.
    pub flow_up: Tensor<4>,
}

/// The inference result (§2.2 step 3, `test_mode=True`, plus optionally every iteration).
#[derive(Debug, Clone)]
pub struct FlowOutput {
    /// Full-resolution flow of the last iteration [B, 2, H, W] (px).
    pub flow_up: Tensor<4>,
    /// 1/8 flow of the last iteration [B, 2, H/8, W/8] (1/8 px).
    pub flow8: Tensor<4>,
    /// Full-resolution flow of every iteration (empty unless asked for; training uses all).
    pub flow_up_all: Vec<Tensor<4>>,
}

impl BackboneEvent {
    /// Builds EVLoc with `config`'s widths and RAFT's initialisation.
    pub fn new(config: &NetConfig, device: &Device) -> Result<Self, NetError> {
        config.validate()?;
        let widths = config.encoder_widths;
        let encoder = |cin, cout, norm| {
            BasicEncoderConfig::new(cin, cout, norm)
                .with_widths(widths)
                .init(device)
        };
        Ok(Self {
            fnet_lidar: encoder(1, config.feature_dim, NormFn::Instance),
            fnet_event: encoder(config.image_input.channels(), config.feature_dim, NormFn::Instance),
            cnet: encoder(1, config.hidden_dim + config.context_dim, NormFn::Batch),
            update_block: BasicUpdateBlock::new(config, device),
            config: config.clone(),
        })
    }

    /// Checks the inputs: `depth` [B, 1, H, W], `event` [B, 2, H, W], H and W multiples of 8 and
    /// at least [`NetConfig::min_input_size`] ([`NetConfig::check_depth_event_inputs`]).
    pub fn check_inputs(&self, depth: &Tensor<4>, event: &Tensor<4>) -> Result<(), NetError> {
        self.config.check_depth_event_inputs(depth, event)
    }

    /// Runs the three encoders on `depth` [B, 1, H, W] in [0, ≈1] and `event` [B, 2, H, W] in
    /// [0, 1], both first mapped to 2x − 1 (§2.2).
    pub fn encode(&self, depth: Tensor<4>, event: Tensor<4>) -> Result<Encoded, NetError> {
        self.check_inputs(&depth, &event)?;
        let depth = depth * 2.0 - 1.0;
        let event = self.config.image_input.to_encoder(event);
        Ok(Encoded {
            f_d: self.fnet_lidar.forward(depth.clone()),
            f_ev: self.fnet_event.forward(event),
            cnet_out: self.cnet.forward(depth),
        })
    }

    /// Builds the fixed part of the recurrence and the initial state (coords1 = coords0,
    /// net = tanh(first `hidden_dim` channels), inp = ReLU(the rest)).
    pub fn start(&self, encoded: &Encoded) -> (Recurrence, IterState) {
        let [b, _, h, w] = encoded.cnet_out.dims();
        let (net, inp) = split_context(encoded.cnet_out.clone(), self.config.hidden_dim);
        let pyramid = CorrPyramid::new(
            encoded.f_d.clone(),
            encoded.f_ev.clone(),
            self.config.corr_levels,
        );
        let coords0 = coords_grid(b, h, w, &encoded.f_d.device());
        let state = IterState {
            coords1: coords0.clone(),
            net,
        };
        (
            Recurrence {
                pyramid,
                gru_context: self.update_block.prepare(inp.clone()),
                inp,
                coords0,
            },
            state,
        )
    }

    /// One iteration (§2.2 step 2): detach coords1, look up the correlation, update, add Δ,
    /// upsample convexly.
    pub fn step(&self, rec: &Recurrence, state: IterState) -> IterOutput {
        let (corr, net, coords1) = self.advance_parts(rec, state);
        let up_mask = self.update_block.up_mask(net.clone());
        let flow8 = coords1.clone() - rec.coords0.clone();
        let flow_up = convex_upsample(flow8.clone(), up_mask.clone());
        IterOutput {
            corr,
            up_mask,
            state: IterState { coords1, net },
            flow8,
            flow_up,
        }
    }

    /// One iteration whose full-resolution flow nobody reads (inference before the last one):
    /// [`Self::step`] without the mask head and the convex upsampling, the same next state.
    pub fn advance(&self, rec: &Recurrence, state: IterState) -> IterState {
        let (_, net, coords1) = self.advance_parts(rec, state);
        IterState { coords1, net }
    }

    /// [`Self::advance`] with the correlation it looked up: (the correlation, the new hidden
    /// state, the new coords1).
    fn advance_parts(&self, rec: &Recurrence, state: IterState) -> (Tensor<4>, Tensor<4>, Tensor<4>) {
        let coords1 = state.coords1.detach();
        let corr = rec.pyramid.lookup(coords1.clone(), self.config.corr_radius);
        let flow = coords1.clone() - rec.coords0.clone();
        let (net, delta_flow) = self.update_block.forward_flow_prepared(
            state.net,
            &rec.gru_context,
            corr.clone(),
            flow,
        );
        (corr, net, coords1 + delta_flow)
    }

    /// The whole network: `iters` iterations (12 in training, 24 at test time). With `keep_all`
    /// every iteration's full-resolution flow is returned (for the sequence loss).
    ///
    /// `depth` [B, 1, H, W] in [0, ≈1] (Z / max depth, 0 = no return), `event` [B, 2, H, W] in
    /// [0, 1]; H, W multiples of 8 and ≥ [`NetConfig::min_input_size`] (else an error).
    pub fn forward(
        &self,
        depth: Tensor<4>,
        event: Tensor<4>,
        iters: usize,
        keep_all: bool,
    ) -> Result<FlowOutput, NetError> {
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
        let mut last = None;
        for i in 0..iters {
            if !keep_all && i + 1 < iters {
                // Nobody reads this iteration's full-resolution flow: skip its mask and upsampling.
                state = self.advance(&rec, state);
                continue;
            }
            let out = self.step(&rec, state);
            state = out.state.clone();
            if keep_all {
                flow_up_all.push(out.flow_up.clone());
            }
            last = Some((out.flow_up, out.flow8));
        }
        let (flow_up, flow8) = last.expect("iters ≥ 1 was checked");
        Ok(FlowOutput {
            flow_up,
            flow8,
            flow_up_all,
        })
    }
}

/// RAFT's split of the context encoder's output (§2.2): the initial hidden state
/// net = tanh(the first `hidden` channels) and the context input inp = ReLU(the rest).
pub(crate) fn split_context(cnet_out: Tensor<4>, hidden: usize) -> (Tensor<4>, Tensor<4>) {
    let [b, c, h, w] = cnet_out.dims();
    let net = tanh(cnet_out.clone().slice([0..b, 0..hidden, 0..h, 0..w]));
    let inp = relu(cnet_out.slice([0..b, hidden..c, 0..h, 0..w]));
    (net, inp)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    #[test]
    fn advance_reaches_the_state_step_reaches() {
        let device = crate::test_device();
        let data = |t: Tensor<4>| t.into_data().try_to_vec::<f32>().unwrap();
        let model = BackboneEvent::new(&NetConfig::tiny(), &device).unwrap();
        let d = Tensor::<4>::random([1, 1, 32, 40], Distribution::Uniform(0.0, 1.0), &device);
        let e = Tensor::<4>::random([1, 2, 32, 40], Distribution::Uniform(0.0, 1.0), &device);
        let encoded = model.encode(d, e).unwrap();
        let (rec, state) = model.start(&encoded);
        let stepped = model.step(&rec, model.step(&rec, state.clone()).state).state;
        let advanced = model.advance(&rec, model.advance(&rec, state));
        assert_eq!(data(stepped.coords1), data(advanced.coords1));
        assert_eq!(data(stepped.net), data(advanced.net));
    }

    #[test]
    fn parameter_count_matches_the_reference() {
        let device = crate::test_device();
        let model = BackboneEvent::new(&NetConfig::default(), &device).unwrap();
        // lear-reference.md §2.10, plus the running mean and variance of cnet's 1,440 BN channels,
        // which burn counts as parameters.
        assert_eq!(model.num_params(), 6_308_704 + 2 * 1_440);
    }

    #[test]
    fn rgb_input_is_i2dlocs_encoder_on_the_unmapped_frame() {
        let device = crate::test_device();
        let rgb = NetConfig::tiny().with_image_input(crate::ImageInput::Rgb);
        let model = BackboneEvent::new(&rgb, &device).unwrap();
        let events = BackboneEvent::new(&NetConfig::tiny(), &device).unwrap();
        // One more input channel in fnet_event's 7×7 stem (8 output channels in `tiny`).
        assert_eq!(model.num_params(), events.num_params() + 7 * 7 * 8);
        assert_eq!(
            BackboneEvent::new(&NetConfig::default().with_image_input(crate::ImageInput::Rgb), &device).unwrap().num_params(),
            6_308_704 + 2 * 1_440 + 7 * 7 * 64
        );
        let d = Tensor::<4>::random([1, 1, 32, 40], Distribution::Uniform(0.0, 1.0), &device);
        // ImageNet-normalised values, some negative.
        let image = Tensor::<4>::random([1, 3, 32, 40], Distribution::Uniform(-2.0, 2.5), &device);
        let encoded = model.encode(d.clone(), image.clone()).unwrap();
        let data = |t: Tensor<4>| t.into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(data(encoded.f_ev), data(model.fnet_event.forward(image)));
        assert_eq!(model.forward(d.clone(), Tensor::zeros([1, 3, 32, 40], &device), 2, false).unwrap().flow_up.dims(), [1, 2, 32, 40]);
        let err = model.forward(d, Tensor::zeros([1, 2, 32, 40], &device), 1, false).unwrap_err().to_string();
        assert!(err.contains("[1, 3, 32, 40]") && err.contains("RGB frame"), "{err}");
    }

    #[test]
    fn rejects_bad_inputs() {
        let device = crate::test_device();
        let model = BackboneEvent::new(&NetConfig::tiny(), &device).unwrap();
        let d = Tensor::<4>::zeros([1, 1, 24, 40], &device);
        let e = Tensor::<4>::zeros([1, 2, 24, 40], &device);
        let err = model.forward(d, e, 1, false).unwrap_err().to_string();
        assert!(err.contains("24×40"), "{err}");
        let d = Tensor::<4>::zeros([1, 1, 32, 40], &device);
        let e = Tensor::<4>::zeros([1, 1, 32, 40], &device);
        assert!(
            model
                .forward(d, e, 1, false)
                .unwrap_err()
                .to_string()
                .contains("event")
        );
    }

    #[test]
    fn forward_shapes_and_iterations() {
        let device = crate::test_device();
        let model = BackboneEvent::new(&NetConfig::tiny(), &device).unwrap();
        let d = Tensor::<4>::random([2, 1, 32, 48], Distribution::Uniform(0.0, 1.0), &device);
        let e = Tensor::<4>::random([2, 2, 32, 48], Distribution::Uniform(0.0, 1.0), &device);
        let out = model.forward(d, e, 3, true).unwrap();
        assert_eq!(out.flow_up.dims(), [2, 2, 32, 48]);
        assert_eq!(out.flow8.dims(), [2, 2, 4, 6]);
        assert_eq!(out.flow_up_all.len(), 3);
        let last = out.flow_up_all[2].clone();
        assert_eq!((last - out.flow_up).abs().max().into_scalar::<f32>(), 0.0);
    }
}
