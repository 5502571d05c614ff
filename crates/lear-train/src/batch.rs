//! A batch of [`Sample`]s as network tensors: the inputs (§2.2: depth [B, 1, H, W], events
//! [B, 2, H, W] or RGB [B, 3, H, W]) and, when the samples carry GT, the loss targets (§3).

use burn::tensor::{Device, Tensor, TensorData};
use lear_data::Sample;

use crate::config::Arch;
use crate::error::{Result, TrainError};
use crate::loss::{EdgeTargets, FlowTargets};

/// The network inputs and targets of a batch.
#[derive(Clone, Debug)]
pub struct Batch {
    /// The depth the network reads: the depth input, or the oracle depth for [`Arch::Oracle`]
    /// [B, 1, H, W] (Z / max depth).
    pub depth: Tensor<4>,
    /// The event input [B, 2, H, W] in [0, 1], or the ImageNet-normalised RGB input [B, 3, H, W].
    pub event: Tensor<4>,
    /// The same depth as plain data, sample-major (Flow2Pose back-projects it).
    pub depth_values: Vec<f32>,
    /// Flow targets, when the samples have GT.
    pub flow: Option<FlowTargets>,
    /// Edge targets, when the samples have GT.
    pub edges: Option<EdgeTargets>,
    /// Crop height and width.
    pub size: [usize; 2],
}

/// Stacks `samples` (all of one crop size) for `arch` on `device`. Targets are built when every
/// sample has GT; [`Arch::Oracle`] needs it (its input is the GT-masked depth).
pub fn make_batch(samples: &[Sample], arch: Arch, max_flow: f32, device: &Device) -> Result<Batch> {
    let first = samples.first().ok_or_else(|| TrainError::Invalid { path: "batch".into(), what: "no samples".into() })?;
    let (h, w, c) = (first.depth_input.height, first.depth_input.width, first.event_input.channels);
    let hw = h * w;
    let with_gt = samples.iter().all(|s| s.gt.is_some());
    let mut depth = Vec::with_capacity(samples.len() * hw);
    let mut event = Vec::with_capacity(samples.len() * c * hw);
    let mut flow = Vec::with_capacity(if with_gt { samples.len() * 2 * hw } else { 0 });
    let mut edges = Vec::with_capacity(if with_gt { samples.len() * hw } else { 0 });
    for s in samples {
        let bad = |what: String| TrainError::Frame { sequence: s.sequence.clone(), frame: s.index, what };
        if (s.depth_input.height, s.depth_input.width) != (h, w) || (s.event_input.channels, s.event_input.height, s.event_input.width) != (c, h, w) {
            return Err(bad(format!(
                "inputs of {}×{} (image {}×{}×{}) in a batch of {h}×{w} ({c} channels)",
                s.depth_input.height, s.depth_input.width, s.event_input.channels, s.event_input.height, s.event_input.width
            )));
        }
        match (arch, &s.gt) {
            (Arch::Oracle, Some(gt)) => depth.extend_from_slice(&gt.oracle_depth.data),
            (Arch::Oracle, None) => return Err(bad("the oracle reads the GT edge mask, but the sample has no GT".into())),
            _ => depth.extend_from_slice(&s.depth_input.data),
        }
        event.extend_from_slice(&s.event_input.data);
        if with_gt {
            let gt = s.gt.as_ref().expect("checked");
            flow.extend(gt.flow.data.iter().map(|f| f[0]));
            flow.extend(gt.flow.data.iter().map(|f| f[1]));
            edges.extend_from_slice(&gt.edge_mask.data);
        }
    }
    let b = samples.len();
    let depth_values = depth.clone();
    Ok(Batch {
        depth: Tensor::from_data(TensorData::new(depth, [b, 1, h, w]), device),
        event: Tensor::from_data(TensorData::new(event, [b, c, h, w]), device),
        depth_values,
        flow: with_gt.then(|| FlowTargets::new(flow, b, h, w, max_flow, device)),
        edges: with_gt.then(|| EdgeTargets::new(&edges, b, h, w, device)),
        size: [h, w],
    })
}
