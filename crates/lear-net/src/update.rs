//! RAFT's update block: motion encoder, separable ConvGRU, flow head and the 0.25-scaled mask
//! head (lear-reference.md §2.4). Field names are the official ones
//! (`update_block.encoder.convc1`, `update_block.gru.convz1`, `update_block.flow_head.conv1`);
//! the official `mask = Sequential(conv, ReLU, conv)` is [`MaskHead`] `{conv1, conv2}`
//! (`mask.0`, `mask.2`).

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::Conv2d;
use burn::tensor::activation::{sigmoid, tanh};
use burn::tensor::{Device, Tensor};

use crate::config::NetConfig;
use crate::conv::{self, ConvInit, conv2d};
use crate::gru_input::{PassOperands, PreparedGru};

const INIT: ConvInit = ConvInit::PytorchDefault;

/// Configuration of a [`SepConvGRU`].
#[derive(Config, Debug)]
pub struct SepConvGRUConfig {
    /// Hidden-state channels (128 for the flow GRU, 256 for LEAR's edge GRU).
    pub hidden_dim: usize,
    /// Input channels (256 for the flow GRU, 512 for LEAR's edge GRU).
    pub input_dim: usize,
}

impl SepConvGRUConfig {
    /// Builds the six convs (each (hidden + input) → hidden), PyTorch default init.
    pub fn init(&self, device: &Device) -> SepConvGRU {
        let (h, cin) = (self.hidden_dim, self.hidden_dim + self.input_dim);
        let horizontal = || conv2d(cin, h, [1, 5], 1, [0, 2], INIT, device);
        let vertical = || conv2d(cin, h, [5, 1], 1, [2, 0], INIT, device);
        SepConvGRU {
            convz1: horizontal(),
            convr1: horizontal(),
            convq1: horizontal(),
            convz2: vertical(),
            convr2: vertical(),
            convq2: vertical(),
        }
    }
}

/// Separable ConvGRU: a horizontal (1×5) then a vertical (5×1) GRU pass, each
/// z = σ(conv_z[h, x]), r = σ(conv_r[h, x]), q = tanh(conv_q[r·h, x]), h ← (1−z)·h + z·q (§2.4).
#[derive(Module, Debug)]
pub struct SepConvGRU {
    /// Update gate, horizontal pass.
    pub convz1: Conv2d,
    /// Reset gate, horizontal pass.
    pub convr1: Conv2d,
    /// Candidate, horizontal pass.
    pub convq1: Conv2d,
    /// Update gate, vertical pass.
    pub convz2: Conv2d,
    /// Reset gate, vertical pass.
    pub convr2: Conv2d,
    /// Candidate, vertical pass.
    pub convq2: Conv2d,
}

impl SepConvGRU {
    /// `h` [N, hidden, H, W], `x` [N, input, H, W] → new `h` [N, hidden, H, W].
    pub fn forward(&self, h: Tensor<4>, x: Tensor<4>) -> Tensor<4> {
        let first = PassOperands::whole(&self.convz1, &self.convr1, &self.convq1);
        let h = gru_pass(&first, h, x.clone());
        let second = PassOperands::whole(&self.convz2, &self.convr2, &self.convq2);
        gru_pass(&second, h, x)
    }

    /// Prepares the GRU for inputs x = [`fixed`, v] whose first part `fixed` [N, F, H, W] stays
    /// the same over many calls (the context features of a recurrence): its contribution to
    /// every convolution is computed here, once (`gru_input`).
    pub fn prepare(&self, fixed: Tensor<4>) -> PreparedGru {
        let fixed_channels = fixed.dims()[1];
        PreparedGru {
            passes: [
                PassOperands::split(&self.convz1, &self.convr1, &self.convq1, fixed.clone()),
                PassOperands::split(&self.convz2, &self.convr2, &self.convq2, fixed),
            ],
            fixed_channels,
        }
    }

    /// [`Self::forward`] of `h` and x = [fixed, `varying`] with the fixed part of `prepared`
    /// ([`Self::prepare`]): the same function, a third fewer multiply-adds for the GRUs of
    /// §2.4, up to float summation order.
    pub fn forward_prepared(
        &self,
        prepared: &PreparedGru,
        h: Tensor<4>,
        varying: Tensor<4>,
    ) -> Tensor<4> {
        let [first, second] = &prepared.passes;
        let h = gru_pass(first, h, varying.clone());
        gru_pass(second, h, varying)
    }
}

/// One GRU pass `h ← h + z·(q − h)` with [z, r] = σ(gates ∗ [h, v] + offset),
/// q = tanh(q ∗ [r·h, v] + offset); on plain f32 Flex tensors (inference) the fused `kernels::flex::gru`
/// loop, on LibTorch tensors (inference) `kernels::libtorch::gru`'s in-place version.
fn gru_pass(pass: &PassOperands, h: Tensor<4>, v: Tensor<4>) -> Tensor<4> {
    #[cfg(feature = "flex")]
    if let Some(h) = crate::kernels::flex::gru::gru_pass(pass, &h, &v) {
        return h;
    }
    #[cfg(feature = "tch")]
    if let Some(h) = crate::kernels::libtorch::gru::gru_pass(pass, &h, &v) {
        return h;
    }
    gru_pass_tensor_ops(pass, h, v)
}

/// [`gru_pass`] in differentiable tensor operations (every backend; training).
fn gru_pass_tensor_ops(pass: &PassOperands, h: Tensor<4>, v: Tensor<4>) -> Tensor<4> {
    let hidden = h.dims()[1];
    let hv = Tensor::cat(vec![h.clone(), v.clone()], 1);
    let gates = sigmoid(pass.conv(hv, pass.gates_weight.clone(), &pass.gates_offset));
    let [b, _, height, width] = gates.dims();
    let z = gates.clone().slice([0..b, 0..hidden, 0..height, 0..width]);
    let r = gates.slice([0..b, hidden..2 * hidden, 0..height, 0..width]);
    let rhv = Tensor::cat(vec![r * h.clone(), v], 1);
    let q = tanh(pass.conv(rhv, pass.q_weight.clone(), &pass.q_offset));
    // (1 − z)·h + z·q, written as h + z·(q − h): one fewer full-size temporary.
    h.clone() + z * (q - h)
}

/// Motion encoder: cor = ReLU(convc2(ReLU(convc1(corr)))), flo = ReLU(convf2(ReLU(convf1(flow)))),
/// out = ReLU(conv[cor, flo]); returns [out, flow] (§2.4 "Motion encoder").
#[derive(Module, Debug)]
pub struct BasicMotionEncoder {
    /// 1×1 conv on the correlation.
    pub convc1: Conv2d,
    /// 3×3 conv on the correlation features.
    pub convc2: Conv2d,
    /// 7×7 conv on the flow.
    pub convf1: Conv2d,
    /// 3×3 conv on the flow features.
    pub convf2: Conv2d,
    /// 3×3 conv on the concatenation, to `motion_dim − 2` channels.
    pub conv: Conv2d,
}

impl BasicMotionEncoder {
    /// Builds the encoder for `config` (corr channels levels·(2r+1)²), PyTorch default init.
    pub fn new(config: &NetConfig, device: &Device) -> Self {
        let [c1, c2] = config.motion_corr_widths;
        let [f1, f2] = config.motion_flow_widths;
        Self {
            convc1: conv2d(config.corr_channels(), c1, [1, 1], 1, [0, 0], INIT, device),
            convc2: conv2d(c1, c2, [3, 3], 1, [1, 1], INIT, device),
            convf1: conv2d(2, f1, [7, 7], 1, [3, 3], INIT, device),
            convf2: conv2d(f1, f2, [3, 3], 1, [1, 1], INIT, device),
            conv: conv2d(
                c2 + f2,
                config.motion_dim - 2,
                [3, 3],
                1,
                [1, 1],
                INIT,
                device,
            ),
        }
    }

    /// `flow` [N, 2, H, W] (1/8 px), `corr` [N, corr channels, H, W] → [N, motion_dim, H, W].
    pub fn forward(&self, flow: Tensor<4>, corr: Tensor<4>) -> Tensor<4> {
        let cor = conv::forward_relu(&self.convc2, conv::forward_relu(&self.convc1, corr));
        let flo = conv::forward_relu(&self.convf2, conv::forward_relu(&self.convf1, flow.clone()));
        let out = conv::forward_relu(&self.conv, Tensor::cat(vec![cor, flo], 1));
        Tensor::cat(vec![out, flow], 1)
    }
}

/// Flow head: conv3×3 → ReLU → conv3×3 to 2 channels: Δ in 1/8 px (§2.4 "Heads").
#[derive(Module, Debug)]
pub struct FlowHead {
    /// hidden → head_dim.
    pub conv1: Conv2d,
    /// head_dim → 2.
    pub conv2: Conv2d,
}

impl FlowHead {
    /// Builds the head `input_dim → hidden_dim → 2`, PyTorch default init.
    pub fn new(input_dim: usize, hidden_dim: usize, device: &Device) -> Self {
        Self {
            conv1: conv2d(input_dim, hidden_dim, [3, 3], 1, [1, 1], INIT, device),
            conv2: conv2d(hidden_dim, 2, [3, 3], 1, [1, 1], INIT, device),
        }
    }

    /// [N, input, H, W] → [N, 2, H, W].
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        conv::forward(&self.conv2, conv::forward_relu(&self.conv1, x))
    }
}

/// Mask head: conv3×3 → ReLU → conv1×1 to 576 = 9·8·8 channels (official `mask.0`, `mask.2`);
/// the update block scales its output by 0.25 (§2.4 "Heads").
#[derive(Module, Debug)]
pub struct MaskHead {
    /// hidden → head_dim, 3×3 (official `mask.0`).
    pub conv1: Conv2d,
    /// head_dim → 576, 1×1 (official `mask.2`).
    pub conv2: Conv2d,
}

/// Channels of the convex-upsampling mask: 9 neighbours × 8 × 8 sub-pixels (§2.6).
pub const UP_MASK_CHANNELS: usize = 9 * 8 * 8;

/// RAFT's BasicUpdateBlock (§2.4): motion encoder, SepConvGRU(hidden, context + motion),
/// flow head, 0.25-scaled mask head.
#[derive(Module, Debug)]
pub struct BasicUpdateBlock {
    /// Motion encoder.
    pub encoder: BasicMotionEncoder,
    /// Flow GRU.
    pub gru: SepConvGRU,
    /// Δ-flow head.
    pub flow_head: FlowHead,
    /// Convex-upsampling mask head.
    pub mask: MaskHead,
}

/// What one update step produces.
#[derive(Debug, Clone)]
pub struct UpdateOutput {
    /// New hidden state [N, hidden, H, W].
    pub net: Tensor<4>,
    /// Convex-upsampling mask [N, 576, H, W], already × 0.25.
    pub up_mask: Tensor<4>,
    /// Flow update Δ [N, 2, H, W] in 1/8 px.
    pub delta_flow: Tensor<4>,
}

impl BasicUpdateBlock {
    /// Builds the block for `config`, PyTorch default init.
    pub fn new(config: &NetConfig, device: &Device) -> Self {
        let hidden = config.hidden_dim;
        Self {
            encoder: BasicMotionEncoder::new(config, device),
            gru: SepConvGRUConfig::new(hidden, config.context_dim + config.motion_dim).init(device),
            flow_head: FlowHead::new(hidden, config.head_dim, device),
            mask: MaskHead {
                conv1: conv2d(hidden, config.head_dim, [3, 3], 1, [1, 1], INIT, device),
                conv2: conv2d(
                    config.head_dim,
                    UP_MASK_CHANNELS,
                    [1, 1],
                    1,
                    [0, 0],
                    INIT,
                    device,
                ),
            },
        }
    }

    /// `net` [N, hidden], `inp` [N, context], `corr` [N, corr channels], `flow` [N, 2]
    /// (all × H × W at 1/8) → new hidden state, 0.25·mask and Δ.
    pub fn forward(
        &self,
        net: Tensor<4>,
        inp: Tensor<4>,
        corr: Tensor<4>,
        flow: Tensor<4>,
    ) -> UpdateOutput {
        let (net, delta_flow) = self.forward_flow(net, inp, corr, flow);
        let up_mask = self.up_mask(net.clone());
        UpdateOutput {
            net,
            up_mask,
            delta_flow,
        }
    }

    /// [`Self::forward`] without the mask head: (new hidden state, Δ). The mask only serves the
    /// convex upsampling, so an iteration whose full-resolution flow nobody reads skips it.
    pub fn forward_flow(
        &self,
        net: Tensor<4>,
        inp: Tensor<4>,
        corr: Tensor<4>,
        flow: Tensor<4>,
    ) -> (Tensor<4>, Tensor<4>) {
        let motion = self.encoder.forward(flow, corr);
        let x = Tensor::cat(vec![inp, motion], 1);
        let net = self.gru.forward(net, x);
        let delta_flow = self.flow_head.forward(net.clone());
        (net, delta_flow)
    }

    /// The flow GRU prepared for the context features `inp` [N, context, H/8, W/8], which are
    /// the first part of its input at every iteration ([`SepConvGRU::prepare`]).
    pub fn prepare(&self, inp: Tensor<4>) -> PreparedGru {
        self.gru.prepare(inp)
    }

    /// [`Self::forward_flow`] with the context features already in `context`
    /// ([`Self::prepare`]): (new hidden state, Δ).
    pub fn forward_flow_prepared(
        &self,
        net: Tensor<4>,
        context: &PreparedGru,
        corr: Tensor<4>,
        flow: Tensor<4>,
    ) -> (Tensor<4>, Tensor<4>) {
        let motion = self.encoder.forward(flow, corr);
        let net = self.gru.forward_prepared(context, net, motion);
        let delta_flow = self.flow_head.forward(net.clone());
        (net, delta_flow)
    }

    /// The mask head on the new hidden state `net`: 0.25 · mask [N, 576, H, W].
    pub fn up_mask(&self, net: Tensor<4>) -> Tensor<4> {
        conv::forward(&self.mask.conv2, conv::forward_relu(&self.mask.conv1, net)) * 0.25
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameter_counts_match_the_reference() {
        // lear-reference.md §2.10: BasicUpdateBlock 3,120,960, GRU 1,475,328; edge GRU 5,899,776.
        let device = crate::test_device();
        let block = BasicUpdateBlock::new(&NetConfig::default(), &device);
        assert_eq!(block.num_params(), 3_120_960);
        assert_eq!(block.gru.num_params(), 1_475_328);
        assert_eq!(block.encoder.convc1.num_params(), 83_200);
        assert_eq!(
            SepConvGRUConfig::new(256, 512).init(&device).num_params(),
            5_899_776
        );
    }

    /// The backend's fast pass (fused Flex loop, in-place LibTorch) against the tensor
    /// formulation, on random weights and states with a batch of 2, both kernel orientations of
    /// the SepConvGRU, whole and split at a fixed input.
    #[test]
    fn fused_gru_pass_equals_the_tensor_formulation() {
        let device = crate::test_device();
        let gru = SepConvGRUConfig::new(6, 5).init(&device);
        let random = |c| {
            Tensor::<4>::random(
                [2, c, 7, 9],
                burn::tensor::Distribution::Normal(0.0, 1.0),
                &device,
            )
        };
        let (h, x) = (random(6), random(5));
        let [b, _, height, width] = x.dims();
        let (fixed, varying) = (
            x.clone().slice([0..b, 0..2, 0..height, 0..width]),
            x.clone().slice([0..b, 2..5, 0..height, 0..width]),
        );
        for (z, r, q) in [
            (&gru.convz1, &gru.convr1, &gru.convq1),
            (&gru.convz2, &gru.convr2, &gru.convq2),
        ] {
            let whole = PassOperands::whole(z, r, q);
            let split = PassOperands::split(z, r, q, fixed.clone());
            let ops = gru_pass_tensor_ops(&whole, h.clone(), x.clone());
            for (pass, v) in [(&whole, &x), (&split, &varying)] {
                let fused = gru_pass(pass, h.clone(), v.clone());
                let diff = (fused - ops.clone()).abs().max().into_scalar::<f32>();
                assert!(diff < 1e-5, "max |diff| {diff}");
                let tensor_ops = gru_pass_tensor_ops(pass, h.clone(), v.clone());
                let diff = (tensor_ops - ops.clone()).abs().max().into_scalar::<f32>();
                assert!(diff < 1e-5, "max |diff| {diff}");
            }
        }
        // The whole GRU, prepared for the fixed part, against the plain forward.
        let prepared = gru.prepare(fixed);
        assert_eq!(prepared.fixed_channels(), 2);
        let diff = (gru.forward_prepared(&prepared, h.clone(), varying) - gru.forward(h, x))
            .abs()
            .max()
            .into_scalar::<f32>();
        assert!(diff < 1e-5, "max |diff| {diff}");
    }

    #[test]
    fn gru_keeps_the_hidden_state_when_z_is_zero() {
        // A very negative update-gate bias makes z ≈ 0, so both passes return h.
        let device = crate::test_device();
        let mut gru = SepConvGRUConfig::new(3, 2).init(&device);
        for conv in [&mut gru.convz1, &mut gru.convz2] {
            conv.weight = conv.weight.clone().map(|w| w.zeros_like());
            conv.bias = conv.bias.clone().map(|b| b.map(|b| b.zeros_like() - 50.0));
        }
        let h = Tensor::<4>::random(
            [1, 3, 4, 6],
            burn::tensor::Distribution::Uniform(-1.0, 1.0),
            &device,
        );
        let x = Tensor::<4>::random(
            [1, 2, 4, 6],
            burn::tensor::Distribution::Uniform(-1.0, 1.0),
            &device,
        );
        let out = gru.forward(h.clone(), x);
        assert!((out - h).abs().max().into_scalar::<f32>() < 1e-6);
    }

    #[test]
    fn update_shapes() {
        let device = crate::test_device();
        let c = NetConfig::tiny();
        let block = BasicUpdateBlock::new(&c, &device);
        let z = |ch| Tensor::<4>::zeros([2, ch, 4, 5], &device);
        let out = block.forward(
            z(c.hidden_dim),
            z(c.context_dim),
            z(c.corr_channels()),
            z(2),
        );
        assert_eq!(out.net.dims(), [2, c.hidden_dim, 4, 5]);
        assert_eq!(out.up_mask.dims(), [2, 576, 4, 5]);
        assert_eq!(out.delta_flow.dims(), [2, 2, 4, 5]);
    }
}
