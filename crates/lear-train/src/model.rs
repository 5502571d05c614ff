//! The trainable networks behind one interface: what the trainer and the evaluation need of
//! EVLoc ([`BackboneEvent`]), LEAR and CFF-only ([`BackboneEdgeFF`]) and Direct Mask
//! ([`BackboneEdge`]); the oracle is EVLoc on a different input.

use std::path::Path;
use std::time::Instant;

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use lear_data::ImageKind;
use lear_net::{BackboneEdge, BackboneEdgeFF, BackboneEvent, EdgeGuidance, ImageInput, NetError};

use crate::config::{Arch, NetSize};
use crate::error::{Result, TrainError};

/// A training forward pass: every iteration's full-resolution flow, and the edge maps the
/// edge loss reads (none for EVLoc and the oracle).
pub struct Predictions {
    /// Flow of each iteration [B, 2, H, W] (px).
    pub flows: Vec<Tensor<4>>,
    /// Edge probability maps [B, 1, H, W]: one per IFR iteration (LEAR), or the single map of
    /// CFF-only and Direct Mask.
    pub edges: Vec<Tensor<4>>,
}

/// An inference pass with its time split (Table III).
pub struct Inference {
    /// The last iteration's flow [B, 2, H, W] (px).
    pub flow: Tensor<4>,
    /// Every iteration's flow, when asked for (figures).
    pub flows: Vec<Tensor<4>>,
    /// Every edge map, when asked for and the network has them.
    pub edges: Vec<Tensor<4>>,
    /// Feature and context encoding, ms (Direct Mask: includes its HED).
    pub encode_ms: f64,
    /// The flow iterations, ms.
    pub iterate_ms: f64,
}

/// What the trainer and the evaluation need of a network.
pub trait FlowNet: Module + Sized + 'static {
    /// Builds the network of `arch` at `size` for frames of `image` on `device` (weights from
    /// the device's RNG).
    fn build(arch: Arch, size: NetSize, image: ImageKind, device: &Device) -> Result<Self>;

    /// The training forward pass: `iters` iterations, everything the losses read.
    fn predict(&self, depth: Tensor<4>, event: Tensor<4>, iters: usize) -> std::result::Result<Predictions, NetError>;

    /// Inference with the encoding and the iterations timed apart; `keep_all` keeps every
    /// iteration's flow and edge map.
    fn infer(&self, depth: Tensor<4>, event: Tensor<4>, iters: usize, keep_all: bool) -> std::result::Result<Inference, NetError>;
}

/// The network input of frames of `image`.
pub fn image_input(image: ImageKind) -> ImageInput {
    match image {
        ImageKind::Events => ImageInput::Events,
        ImageKind::Rgb => ImageInput::Rgb,
    }
}

/// The frames a network of input `input` reads ([`image_input`]'s inverse).
pub fn image_kind(input: ImageInput) -> ImageKind {
    match input {
        ImageInput::Events => ImageKind::Events,
        ImageInput::Rgb => ImageKind::Rgb,
    }
}

/// Waits until `t` is computed (a device may run asynchronously) by reading one number of it.
fn sync(t: &Tensor<4>) {
    let _ = t.clone().sum().into_scalar::<f32>();
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

impl FlowNet for BackboneEvent {
    fn build(arch: Arch, size: NetSize, image: ImageKind, device: &Device) -> Result<Self> {
        match arch {
            Arch::Evloc | Arch::Oracle | Arch::I2dloc => Ok(BackboneEvent::new(&size.net().with_image_input(image_input(image)), device)?),
            other => Err(TrainError::Invalid { path: "arch".into(), what: format!("{other} is not an EVLoc network") }),
        }
    }

    fn predict(&self, depth: Tensor<4>, event: Tensor<4>, iters: usize) -> std::result::Result<Predictions, NetError> {
        let out = self.forward(depth, event, iters, true)?;
        Ok(Predictions { flows: out.flow_up_all, edges: Vec::new() })
    }

    fn infer(&self, depth: Tensor<4>, event: Tensor<4>, iters: usize, keep_all: bool) -> std::result::Result<Inference, NetError> {
        if iters == 0 {
            return Err(NetError::Config { field: "iters", value: "0".into(), reason: "at least one iteration is needed" });
        }
        let t0 = Instant::now();
        let encoded = self.encode(depth, event)?;
        sync(&encoded.cnet_out);
        let encode_ms = ms(t0);
        let t1 = Instant::now();
        let (rec, mut state) = self.start(&encoded);
        let mut flows = Vec::new();
        let mut last = None;
        for i in 0..iters {
            if !keep_all && i + 1 < iters {
                state = self.advance(&rec, state); // no mask head, no upsampling
                continue;
            }
            let out = self.step(&rec, state);
            state = out.state;
            if keep_all {
                flows.push(out.flow_up.clone());
            }
            last = Some(out.flow_up);
        }
        let flow = last.expect("iters ≥ 1");
        sync(&flow);
        Ok(Inference { flow, flows, edges: Vec::new(), encode_ms, iterate_ms: ms(t1) })
    }
}

impl FlowNet for BackboneEdgeFF {
    fn build(arch: Arch, size: NetSize, image: ImageKind, device: &Device) -> Result<Self> {
        let config = match arch {
            Arch::Lear => size.lear(),
            Arch::Cff => size.lear().with_ifr(false),
            other => return Err(TrainError::Invalid { path: "arch".into(), what: format!("{other} is not a LEAR network") }),
        };
        let net = config.net.clone().with_image_input(image_input(image));
        Ok(BackboneEdgeFF::new(&config.with_net(net), device)?)
    }

    fn predict(&self, depth: Tensor<4>, event: Tensor<4>, iters: usize) -> std::result::Result<Predictions, NetError> {
        let out = self.forward(depth, event, iters, true)?;
        Ok(Predictions { flows: out.flow_up_all, edges: out.edge_prob_all })
    }

    fn infer(&self, depth: Tensor<4>, event: Tensor<4>, iters: usize, keep_all: bool) -> std::result::Result<Inference, NetError> {
        if iters == 0 {
            return Err(NetError::Config { field: "iters", value: "0".into(), reason: "at least one iteration is needed" });
        }
        let t0 = Instant::now();
        let encoded = self.encode(depth, event)?;
        sync(&encoded.cnet_out);
        let encode_ms = ms(t0);
        let t1 = Instant::now();
        let (rec, mut state) = self.start(&encoded);
        let mut flows = Vec::new();
        let mut edges = Vec::new();
        if !self.config.ifr && keep_all {
            edges.push(self.edge_detector.forward(&rec.edges));
        }
        let mut last = None;
        for i in 0..iters {
            if !keep_all && i + 1 < iters {
                state = self.advance(&rec, state); // no mask head, upsampling or decoder
                continue;
            }
            let out = self.step(&rec, state, keep_all && (i + 1 == iters || self.config.ifr));
            state = out.state;
            if let (true, Some(logit)) = (keep_all, out.edge_logit) {
                edges.push(burn::tensor::activation::sigmoid(logit));
            }
            if keep_all {
                flows.push(out.flow_up.clone());
            }
            last = Some(out.flow_up);
        }
        let flow = last.expect("iters ≥ 1");
        sync(&flow);
        Ok(Inference { flow, flows, edges, encode_ms, iterate_ms: ms(t1) })
    }
}

impl FlowNet for BackboneEdge {
    fn build(arch: Arch, size: NetSize, image: ImageKind, device: &Device) -> Result<Self> {
        match arch {
            Arch::DirectMask => Ok(BackboneEdge::new(&size.net().with_image_input(image_input(image)), EdgeGuidance::DirectMask, device)?),
            other => Err(TrainError::Invalid { path: "arch".into(), what: format!("{other} is not the Direct Mask network") }),
        }
    }

    fn predict(&self, depth: Tensor<4>, event: Tensor<4>, iters: usize) -> std::result::Result<Predictions, NetError> {
        let out = self.forward(depth, event, iters, true)?;
        Ok(Predictions { flows: out.flow.flow_up_all, edges: vec![out.edge_prob] })
    }

    fn infer(&self, depth: Tensor<4>, event: Tensor<4>, iters: usize, keep_all: bool) -> std::result::Result<Inference, NetError> {
        // The HED runs inside `forward`: the whole pass counts as iterations here.
        let t1 = Instant::now();
        let out = self.forward(depth, event, iters, keep_all)?;
        sync(&out.flow.flow_up);
        let edges = if keep_all { vec![out.edge_prob] } else { Vec::new() };
        Ok(Inference { flow: out.flow.flow_up, flows: out.flow.flow_up_all, edges, encode_ms: f64::NAN, iterate_ms: ms(t1) })
    }
}

/// Loads the weights of a checkpoint's `model.bpk` (burnpack with burn's parameter ids, written by
/// [`save_weights`]) into a freshly built `M`.
pub fn load_weights<M: FlowNet>(arch: Arch, size: NetSize, image: ImageKind, path: &Path, device: &Device) -> Result<M> {
    let model = M::build(arch, size, image, device)?;
    model.try_load_file(path).map_err(|e| TrainError::Record { path: path.to_path_buf(), what: format!("model weights: {e}") })
}

/// Writes `model`'s weights (and BatchNorm statistics) with their parameter ids.
pub fn save_weights<M: FlowNet>(model: &M, path: &Path) -> Result<()> {
    // burn keeps a BatchNorm's latest running-statistics update in a per-thread slot and folds
    // it into the value a record reads only on the next update or a sync; `valid()` syncs every
    // running state in place (they are shared). Without it a checkpoint would hold the
    // statistics of one step earlier, and a resumed run would drift from an uninterrupted one.
    let _ = model.valid();
    model.clone().save_file(path).map_err(|e| TrainError::Record { path: path.to_path_buf(), what: format!("model weights: {e}") })
}
