//! The training losses (lear-reference.md §3): the flow sequence loss of I2D-Loc and the edge
//! sequence loss, exactly as the official code computes them by default, the paper's
//! class-balanced BCE as an option, and the total 1·flow + 100·edge.
//!
//! The masks and class weights depend only on the ground truth, so they are computed here on
//! the host from plain data ([`FlowTargets`], [`EdgeTargets`]) and enter the graph as constants.

use burn::tensor::{Device, Tensor, TensorData};

use crate::config::{EdgeLossKind, LossConfig};

/// The flow ground truth of a batch as the loss needs it (§3.1).
#[derive(Clone, Debug)]
pub struct FlowTargets {
    /// GT flow [B, 2, H, W] (px; (0, 0) = no GT).
    pub flow: Tensor<4>,
    /// valid = m ∧ ‖g‖ < max_flow, as 0/1 [B, 1, H, W].
    pub valid: Tensor<4>,
    /// Per sample, 1 / (Σ m + 1e-5), m = the non-zero-GT mask, `[B]`.
    pub inv_count: Tensor<1>,
    /// Σ valid over the batch (the EPE metric's pixel count).
    pub valid_pixels: usize,
}

impl FlowTargets {
    /// From channel-first GT flows `flow` [B·2·H·W] (sample-major) on `device`.
    pub fn new(flow: Vec<f32>, batch: usize, height: usize, width: usize, max_flow: f32, device: &Device) -> Self {
        let hw = height * width;
        assert_eq!(flow.len(), batch * 2 * hw, "GT flow of a {batch}×2×{height}×{width} batch");
        let mut valid = vec![0.0f32; batch * hw];
        let mut inv_count = Vec::with_capacity(batch);
        let mut valid_pixels = 0;
        for b in 0..batch {
            let (u, v) = (&flow[b * 2 * hw..b * 2 * hw + hw], &flow[b * 2 * hw + hw..(b + 1) * 2 * hw]);
            let mut nonzero = 0usize;
            for i in 0..hw {
                if u[i] != 0.0 || v[i] != 0.0 {
                    nonzero += 1;
                    if (u[i] * u[i] + v[i] * v[i]).sqrt() < max_flow {
                        valid[b * hw + i] = 1.0;
                        valid_pixels += 1;
                    }
                }
            }
            // Official: Loss_reg / (Σ m + 1e-5), in float32.
            inv_count.push(1.0 / (nonzero as f32 + 1e-5));
        }
        FlowTargets {
            flow: Tensor::from_data(TensorData::new(flow, [batch, 2, height, width]), device),
            valid: Tensor::from_data(TensorData::new(valid, [batch, 1, height, width]), device),
            inv_count: Tensor::from_data(TensorData::new(inv_count, [batch]), device),
            valid_pixels,
        }
    }
}

/// The per-pixel end-point error ‖f − g‖₂ [B, 1, H, W], with PyTorch's `norm` gradient at a
/// zero difference (0 instead of burn's NaN from √0).
pub fn end_point_error(pred: Tensor<4>, gt: Tensor<4>) -> Tensor<4> {
    let squared = (pred - gt).square().sum_dim(1);
    let zero = squared.clone().equal_elem(0.0);
    squared.mask_fill(zero.clone(), 1.0).sqrt().mask_fill(zero, 0.0)
}

/// The flow sequence loss (§3.1): Σᵢ γ^(N−i) · mean_b [Σ_pixels valid·‖fᵢ − g‖₂ / (Σ m + 1e-5)],
/// and the training EPE metric: the mean EPE of the last prediction over the batch's valid
/// pixels (NaN when there is none). `preds` are the N full-resolution flows [B, 2, H, W].
pub fn flow_sequence_loss(preds: &[Tensor<4>], targets: &FlowTargets, gamma: f64) -> (Tensor<1>, Tensor<1>) {
    let n = preds.len();
    assert!(n > 0, "at least one prediction");
    let mut total: Option<Tensor<1>> = None;
    let mut last_epe_sum = None;
    for (i, pred) in preds.iter().enumerate() {
        let weight = gamma.powi((n - 1 - i) as i32);
        let epe = end_point_error(pred.clone(), targets.flow.clone()) * targets.valid.clone();
        let [b, _, h, w] = epe.dims();
        let per_sample = epe.clone().reshape([b, h * w]).sum_dim(1).reshape([b]) * targets.inv_count.clone();
        let term = per_sample.mean() * weight;
        total = Some(match total {
            Some(t) => t + term,
            None => term,
        });
        if i + 1 == n {
            last_epe_sum = Some(epe.detach().sum());
        }
    }
    let epe_metric = last_epe_sum.expect("n > 0") / targets.valid_pixels as f32;
    (total.expect("n > 0"), epe_metric)
}

/// The edge ground truth of a batch: I_ED as 0/1 and its class counts over the whole batch.
#[derive(Clone, Debug)]
pub struct EdgeTargets {
    /// y ∈ {0, 1} [B, 1, H, W].
    pub mask: Tensor<4>,
    /// Edge pixels in the batch.
    pub positives: usize,
    /// Non-edge pixels in the batch.
    pub negatives: usize,
}

impl EdgeTargets {
    /// From the batch's masks, sample-major [B·H·W].
    pub fn new(mask: &[bool], batch: usize, height: usize, width: usize, device: &Device) -> Self {
        assert_eq!(mask.len(), batch * height * width, "edge masks of a {batch}×{height}×{width} batch");
        let positives = mask.iter().filter(|&&m| m).count();
        let values: Vec<f32> = mask.iter().map(|&m| f32::from(u8::from(m))).collect();
        EdgeTargets {
            mask: Tensor::from_data(TensorData::new(values, [batch, 1, height, width]), device),
            positives,
            negatives: mask.len() - positives,
        }
    }
}

/// Why an edge term was left out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgeSkip {
    /// The batch has no edge pixel: the official weight N_neg/N_pos is infinite (NaN loss).
    NoEdgePixels,
    /// Every pixel is an edge: both official weights are 0 (0/0).
    OnlyEdgePixels,
}

/// One prediction's edge loss. `Official` (§3.2): the weighted cross-entropy over the
/// "logits" [1 − p, p], i.e. per pixel −log σ(±(2p − 1)), weights w₀ = β = N_neg/N and
/// w₁ = β/(1 − β) = N_neg/N_pos, weighted mean. `BalancedBce` (the paper's HED loss):
/// −mean[β·y·log p + (1 − β)(1 − y)·log(1 − p)] with β = N_neg/N, p clamped to [1e-6, 1 − 1e-6].
fn edge_term(prob: Tensor<4>, targets: &EdgeTargets, kind: EdgeLossKind) -> Tensor<1> {
    let y = targets.mask.clone();
    let total = (targets.positives + targets.negatives) as f64;
    let beta = targets.negatives as f64 / total;
    match kind {
        EdgeLossKind::Official => {
            let (w0, w1) = (beta, beta / (1.0 - beta));
            let d = prob * 2.0 - 1.0;
            // −log softmax([1 − p, p])₁ = log(1 + e^{−d}); class 0: log(1 + e^{d}); d ∈ [−1, 1].
            let loss_pos = d.clone().neg().exp().log1p();
            let loss_neg = d.exp().log1p();
            let weighted = loss_pos * y.clone() * w1 + loss_neg * (y.neg() + 1.0) * w0;
            let weight_sum = w1 * targets.positives as f64 + w0 * targets.negatives as f64;
            weighted.sum() / weight_sum as f32
        }
        EdgeLossKind::BalancedBce => {
            let p = prob.clamp(1e-6, 1.0 - 1e-6);
            let pos = p.clone().log() * y.clone() * beta;
            let neg = (p.neg() + 1.0).log() * (y.neg() + 1.0) * (1.0 - beta);
            (pos + neg).mean().neg()
        }
    }
}

/// The edge sequence loss Σᵢ γ^(N−i)·ℓᵢ over the N edge maps `probs` [B, 1, H, W] (σ outputs),
/// and the last map's ℓ_N (the logged `edge_loss`); or why it was skipped.
pub fn edge_sequence_loss(
    probs: &[Tensor<4>],
    targets: &EdgeTargets,
    kind: EdgeLossKind,
    gamma: f64,
) -> Result<(Tensor<1>, Tensor<1>), EdgeSkip> {
    if targets.positives == 0 {
        return Err(EdgeSkip::NoEdgePixels);
    }
    if targets.negatives == 0 {
        return Err(EdgeSkip::OnlyEdgePixels);
    }
    let n = probs.len();
    assert!(n > 0, "at least one edge map");
    let mut total: Option<Tensor<1>> = None;
    let mut last = None;
    for (i, p) in probs.iter().enumerate() {
        let term = edge_term(p.clone(), targets, kind);
        if i + 1 == n {
            last = Some(term.clone().detach());
        }
        let weighted = term * gamma.powi((n - 1 - i) as i32);
        total = Some(match total {
            Some(t) => t + weighted,
            None => weighted,
        });
    }
    Ok((total.expect("n > 0"), last.expect("n > 0")))
}

/// The losses of one step: the total to differentiate and its parts.
#[derive(Clone, Debug)]
pub struct StepLoss {
    /// 1·L_flow + edge_weight·L_edge (the edge term absent when skipped).
    pub total: Tensor<1>,
    /// L_flow.
    pub flow: Tensor<1>,
    /// ℓ_N of the edge loss, when there is one.
    pub edge_last: Option<Tensor<1>>,
    /// Mean EPE of the last flow over the valid pixels (px).
    pub epe: Tensor<1>,
    /// Why the edge term was skipped, if it was (the network has edges but the batch cannot
    /// weigh them).
    pub edge_skipped: Option<EdgeSkip>,
}

/// The total loss (§3.3) of `flows` and, for networks with an edge branch, `edges`.
pub fn step_loss(flows: &[Tensor<4>], edges: &[Tensor<4>], flow_targets: &FlowTargets, edge_targets: Option<&EdgeTargets>, config: &LossConfig) -> StepLoss {
    let (flow, epe) = flow_sequence_loss(flows, flow_targets, config.gamma);
    let (mut total, mut edge_last, mut edge_skipped) = (flow.clone(), None, None);
    if let (false, Some(targets)) = (edges.is_empty(), edge_targets) {
        match edge_sequence_loss(edges, targets, config.edge_loss, config.gamma) {
            Ok((edge, last)) => {
                total = total + edge * config.edge_weight;
                edge_last = Some(last);
            }
            Err(skip) => edge_skipped = Some(skip),
        }
    }
    StepLoss { total, flow, edge_last, epe, edge_skipped }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn device() -> Device {
        Device::flex().autodiff()
    }

    fn scalar(t: Tensor<1>) -> f64 {
        f64::from(t.into_scalar::<f32>())
    }

    fn t4(v: Vec<f32>, shape: [usize; 4], device: &Device) -> Tensor<4> {
        Tensor::from_data(TensorData::new(v, shape), device)
    }

    /// A 1×2×1×3 case by hand: GT (3, 4), (0, 0), (500, 0); predictions (0, 0) everywhere and
    /// then (3, 0) everywhere. m counts pixels 0 and 2; valid is pixel 0 only (‖(500, 0)‖ ≥ 400).
    #[test]
    fn flow_loss_by_hand() {
        let d = device();
        let targets = FlowTargets::new(vec![3.0, 0.0, 500.0, 4.0, 0.0, 0.0], 1, 1, 3, 400.0, &d);
        assert_eq!(targets.valid_pixels, 1);
        let p1 = t4(vec![0.0; 6], [1, 2, 1, 3], &d);
        let p2 = t4(vec![3.0, 3.0, 3.0, 0.0, 0.0, 0.0], [1, 2, 1, 3], &d);
        let (loss, epe) = flow_sequence_loss(&[p1, p2], &targets, 0.8);
        // ℓ₁ = 5 / (2 + 1e-5), ℓ₂ = 4 / (2 + 1e-5); L = 0.8·ℓ₁ + ℓ₂.
        let want = 0.8 * 5.0 / (2.0 + 1e-5) + 4.0 / (2.0 + 1e-5);
        assert!((scalar(loss) - want).abs() < 1e-5, "{want}");
        assert!((scalar(epe) - 4.0).abs() < 1e-6);
    }

    /// A batch of two averages the per-sample losses, each normalised by its own count.
    #[test]
    fn flow_loss_normalises_per_sample() {
        let d = device();
        // Sample 0: one GT pixel (1, 0) of two; sample 1: both GT (0, 2).
        let gt = vec![1.0, 0.0, 0.0, 0.0, /* */ 0.0, 0.0, 2.0, 2.0];
        let targets = FlowTargets::new(gt, 2, 1, 2, 400.0, &d);
        let pred = t4(vec![0.0; 8], [2, 2, 1, 2], &d);
        let (loss, epe) = flow_sequence_loss(&[pred], &targets, 0.8);
        let want = 0.5 * (1.0 / (1.0 + 1e-5) + 4.0 / (2.0 + 1e-5));
        assert!((scalar(loss) - want).abs() < 1e-5);
        assert!((scalar(epe) - 5.0 / 3.0).abs() < 1e-6, "pooled over the batch's 3 valid pixels");
    }

    /// A prediction equal to the GT has a finite (zero) gradient, as PyTorch's `norm` gives.
    #[test]
    fn exact_prediction_has_a_finite_gradient() {
        let d = device();
        let targets = FlowTargets::new(vec![2.0, 0.0, 1.0, 0.0], 1, 1, 2, 400.0, &d);
        let pred = t4(vec![2.0, 5.0, 1.0, 1.0], [1, 2, 1, 2], &d).require_grad();
        let (loss, _) = flow_sequence_loss(std::slice::from_ref(&pred), &targets, 0.8);
        let grads = loss.backward();
        let g = pred.grad(&grads).unwrap().into_data().try_into_vec_as::<f32>().unwrap();
        assert!(g.iter().all(|v| v.is_finite()), "{g:?}");
        assert_eq!(g[0], 0.0);
    }

    /// The official edge CE by hand: p = (0.9, 0.2, 0.6), y = (1, 0, 0): N_pos 1, N_neg 2,
    /// β = 2/3, w₀ = 2/3, w₁ = 2.
    #[test]
    fn official_edge_loss_by_hand() {
        let d = device();
        let targets = EdgeTargets::new(&[true, false, false], 1, 1, 3, &d);
        let p = t4(vec![0.9, 0.2, 0.6], [1, 1, 1, 3], &d);
        let sp = |x: f64| (1.0 + x.exp()).ln();
        let l = [2.0 * sp(-(2.0 * 0.9 - 1.0)), 2.0 / 3.0 * sp(2.0 * 0.2 - 1.0), 2.0 / 3.0 * sp(2.0 * 0.6 - 1.0)];
        let want = l.iter().sum::<f64>() / (2.0 + 2.0 * 2.0 / 3.0);
        let (total, last) = edge_sequence_loss(&[p.clone(), p], &targets, EdgeLossKind::Official, 0.8).unwrap();
        assert!((scalar(last) - want).abs() < 1e-6, "{want}");
        assert!((scalar(total) - 1.8 * want).abs() < 1e-5);
        // The effective probability σ(2p − 1) never reaches 0 or 1: the loss stays above 0.
        let perfect = t4(vec![1.0, 0.0, 0.0], [1, 1, 1, 3], &d);
        let (_, floor) = edge_sequence_loss(&[perfect], &targets, EdgeLossKind::Official, 0.8).unwrap();
        assert!((scalar(floor) - sp(-1.0)).abs() < 1e-6);
    }

    #[test]
    fn balanced_bce_by_hand() {
        let d = device();
        let targets = EdgeTargets::new(&[true, false, false, false], 1, 1, 4, &d);
        let p = t4(vec![0.7, 0.1, 0.2, 0.5], [1, 1, 1, 4], &d);
        let beta = 0.75;
        let want = -(beta * 0.7f64.ln() + (1.0 - beta) * (0.9f64.ln() + 0.8f64.ln() + 0.5f64.ln())) / 4.0;
        let (_, last) = edge_sequence_loss(&[p], &targets, EdgeLossKind::BalancedBce, 0.8).unwrap();
        assert!((scalar(last) - want).abs() < 1e-6, "{want}");
    }

    /// A frame without edges gives a finite loss: the edge term is skipped and reported.
    #[test]
    fn no_edge_pixels_skip_the_edge_term() {
        let d = device();
        let flow = FlowTargets::new(vec![1.0, 0.0, 0.0, 0.0], 1, 1, 2, 400.0, &d);
        let edges = EdgeTargets::new(&[false, false], 1, 1, 2, &d);
        let pred = t4(vec![0.0; 4], [1, 2, 1, 2], &d);
        let prob = t4(vec![0.3, 0.4], [1, 1, 1, 2], &d);
        let out = step_loss(&[pred], &[prob], &flow, Some(&edges), &LossConfig::default());
        assert_eq!(out.edge_skipped, Some(EdgeSkip::NoEdgePixels));
        assert!(out.edge_last.is_none());
        let total = scalar(out.total);
        assert!(total.is_finite() && (total - 1.0 / (1.0 + 1e-5)).abs() < 1e-5, "{total}");
        let all = EdgeTargets::new(&[true, true], 1, 1, 2, &d);
        let prob = t4(vec![0.3, 0.4], [1, 1, 1, 2], &d);
        assert_eq!(edge_sequence_loss(&[prob], &all, EdgeLossKind::Official, 0.8).unwrap_err(), EdgeSkip::OnlyEdgePixels);
    }

    /// The total is flow + 100·edge.
    #[test]
    fn total_weighs_the_edge_loss_by_one_hundred() {
        let d = device();
        let flow = FlowTargets::new(vec![1.0, 0.0, 0.0, 0.0], 1, 1, 2, 400.0, &d);
        let edges = EdgeTargets::new(&[true, false], 1, 1, 2, &d);
        let pred = t4(vec![0.0; 4], [1, 2, 1, 2], &d);
        let prob = t4(vec![0.6, 0.4], [1, 1, 1, 2], &d);
        let out = step_loss(&[pred], &[prob], &flow, Some(&edges), &LossConfig::default());
        let (f, e) = (scalar(out.flow), scalar(out.edge_last.unwrap()));
        assert!((scalar(out.total) - (f + 100.0 * e)).abs() < 1e-4);
    }
}
