//! The training-step benchmark (`lear bench train`): full steps — forward with the training
//! iterations, the losses, backward, global-norm clipping, the AdamW update — on a fixed
//! synthetic batch, timed after warm-up, with the stage split and the peak memory.
//!
//! The batch follows the shape of a real one: depth at ~5 % of the pixels, events at ~10 %,
//! an integer GT flow on the depth pixels, GT edges on ~30 % of them; every value comes from a
//! counter-based hash, so every backend (and the PyTorch script it is compared with) can make
//! the same kind of input without sharing a generator.

use std::time::Instant;

use burn::tensor::{Device, Tensor, TensorData};
use lear_net::{BackboneEdge, BackboneEdgeFF, BackboneEvent};

use crate::batch::Batch;
use crate::config::{Arch, NetSize, TrainConfig};
use crate::error::Result;
use crate::eval::median;
use crate::loss::{EdgeTargets, FlowTargets};
use crate::model::FlowNet;
use crate::report::peak_rss_mib;
use crate::train::Trainer;

/// What to time.
#[derive(Clone, Debug)]
pub struct StepBenchOptions {
    /// The network.
    pub arch: Arch,
    /// Its widths.
    pub net: NetSize,
    /// Input width and height, px.
    pub size: (usize, usize),
    /// Samples per batch.
    pub batch: usize,
    /// Training iterations.
    pub iters: usize,
    /// Untimed steps first.
    pub warmup: usize,
    /// Timed steps.
    pub steps: usize,
}

/// What was measured.
#[derive(Clone, Debug)]
pub struct StepBenchReport {
    /// Median full step, ms.
    pub median_ms: f64,
    /// Fastest step, ms.
    pub min_ms: f64,
    /// Median forward + losses, ms.
    pub forward_ms: f64,
    /// Median backward, ms.
    pub backward_ms: f64,
    /// Median clipping + AdamW, ms.
    pub optim_ms: f64,
    /// Every timed step, ms.
    pub steps_ms: Vec<f64>,
    /// Peak resident memory of the process, MiB.
    pub peak_rss_mib: f64,
    /// Parameters of the network.
    pub params: usize,
}

/// u ∈ [0, 1) from a counter (splitmix64).
fn unit(i: u64, stream: u64) -> f32 {
    let mut z = i.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
}

/// The synthetic batch of the benchmark on `device`, its image of `channels` (2 events, 3 RGB).
pub fn synthetic_batch(batch: usize, width: usize, height: usize, channels: usize, device: &Device) -> Batch {
    let hw = width * height;
    let depth: Vec<f32> = (0..batch * hw).map(|i| if unit(i as u64, 1) < 0.05 { unit(i as u64, 2) } else { 0.0 }).collect();
    let event: Vec<f32> = (0..batch * channels * hw).map(|i| if unit(i as u64, 3) < 0.1 { unit(i as u64, 4) } else { 0.0 }).collect();
    let mut flow = vec![0.0f32; batch * 2 * hw];
    let mut edges = vec![false; batch * hw];
    for b in 0..batch {
        for p in 0..hw {
            let i = b * hw + p;
            if depth[i] > 0.0 {
                flow[b * 2 * hw + p] = ((unit(i as u64, 5) - 0.5) * 20.0).round();
                flow[b * 2 * hw + hw + p] = ((unit(i as u64, 6) - 0.5) * 20.0).round();
                edges[i] = unit(i as u64, 7) < 0.3;
            }
        }
    }
    Batch {
        depth: Tensor::from_data(TensorData::new(depth.clone(), [batch, 1, height, width]), device),
        event: Tensor::from_data(TensorData::new(event, [batch, channels, height, width]), device),
        depth_values: depth,
        flow: Some(FlowTargets::new(flow, batch, height, width, 400.0, device)),
        edges: Some(EdgeTargets::new(&edges, batch, height, width, device)),
        size: [height, width],
    }
}

/// Times training steps of `options` on `device` (plain; the steps run on its autodiff twin).
pub fn bench_train_step(options: &StepBenchOptions, device: &Device) -> Result<StepBenchReport> {
    match options.arch {
        Arch::Evloc | Arch::Oracle | Arch::I2dloc => bench_with::<BackboneEvent>(options, device),
        Arch::Lear | Arch::Cff => bench_with::<BackboneEdgeFF>(options, device),
        Arch::DirectMask => bench_with::<BackboneEdge>(options, device),
    }
}

fn bench_with<M: FlowNet>(options: &StepBenchOptions, device: &Device) -> Result<StepBenchReport> {
    let (width, height) = options.size;
    let config = TrainConfig {
        arch: options.arch,
        net: options.net,
        crop_width: width,
        crop_height: height,
        batch_size: options.batch,
        train_iters: options.iters,
        steps: options.warmup + options.steps,
        ..TrainConfig::default()
    };
    config.validate(std::path::Path::new("the benchmark flags"))?;
    let mut trainer = Trainer::<M>::new(&config, device)?;
    let batch = synthetic_batch(options.batch, width, height, config.image().channels(), &trainer.device);
    let mut times = Vec::new();
    for s in 0..options.warmup + options.steps {
        let t = Instant::now();
        let stats = trainer.step_batch(&batch, s, 0)?;
        if s >= options.warmup {
            times.push((t.elapsed().as_secs_f64() * 1e3, stats.forward_ms, stats.backward_ms, stats.optim_ms));
        }
    }
    let col = |k: usize| median(&times.iter().map(|t| [t.0, t.1, t.2, t.3][k]).collect::<Vec<_>>());
    Ok(StepBenchReport {
        median_ms: col(0),
        min_ms: times.iter().map(|t| t.0).fold(f64::INFINITY, f64::min),
        forward_ms: col(1),
        backward_ms: col(2),
        optim_ms: col(3),
        steps_ms: times.iter().map(|t| t.0).collect(),
        peak_rss_mib: peak_rss_mib(),
        params: trainer.model.num_params(),
    })
}
