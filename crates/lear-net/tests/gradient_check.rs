//! Gradient check: on a tiny EVLoc (NetConfig::tiny, 32×40 input, BatchNorm in training mode),
//! the autodiff gradient of a loss on the full-resolution flow matches central finite differences for parameters spread over the network: the encoders
//! (through the correlation volume and the gather lookup), the context BatchNorm, the GRU, the
//! flow head and the mask head (through the convex upsampling).
//!
//! One iteration: from the second on, the network detaches coords1 on purpose (RAFT, §2.2), so
//! its gradient is not the derivative of the forward function a finite difference measures.

mod common;

use burn::module::Param;
use burn::tensor::{Device, Tensor, TensorData};
use lear_net::{BackboneEvent, NetConfig, apply_formula};

const H: usize = 32;
const W: usize = 40;

fn input(channels: usize, a: f32, device: &Device) -> Tensor<4> {
    let n = channels * H * W;
    let v: Vec<f32> = (0..n).map(|i| 0.5 + 0.5 * (a * i as f32).sin()).collect();
    Tensor::from_data(TensorData::new(v, [1, channels, H, W]), device)
}

fn loss(model: &BackboneEvent, device: &Device) -> Tensor<1> {
    let out = model
        .forward(input(1, 0.37, device), input(2, 0.11, device), 1, true)
        .expect("valid input");
    let n = 2 * H * W;
    let weights: Vec<f32> = (0..n).map(|i| (0.013 * i as f32).cos()).collect();
    let weights = Tensor::<4>::from_data(TensorData::new(weights, [1, 2, H, W]), device);
    out.flow_up_all
        .into_iter()
        .map(|f| (f * weights.clone()).mean())
        .reduce(|a, b| a + b)
        .expect("1 iteration")
}

/// A parameter of the model, selected by a closure, and one flat element index in it.
type Select = fn(&mut BackboneEvent) -> &mut Param<Tensor<4>>;

fn nudge(model: &BackboneEvent, select: Select, index: usize, delta: f32) -> BackboneEvent {
    let mut m = model.clone();
    let p = select(&mut m);
    let t = p.val();
    let dims = t.dims();
    let n: usize = dims.iter().product();
    let mut d = vec![0.0f32; n];
    d[index] = delta;
    let bump = Tensor::<4>::from_data(TensorData::new(d, dims), &t.device());
    *p = p.clone().map(|w| w + bump);
    m
}

#[test]
fn backward_matches_finite_differences() {
    let device = common::device().autodiff();
    let model = BackboneEvent::new(&NetConfig::tiny(), &device).expect("tiny config");
    // Deterministic weights: the parity formula over our own names.
    let (model, _) = apply_formula(model, &lear_net::evloc_official_key).expect("formula");

    // Each parameter is checked at the element with the largest gradient, so that the check
    // is well above the float32 noise of the finite difference.
    let checks: [(&str, Select); 7] = [
        ("fnet_lidar.conv1.weight", |m| {
            &mut m.fnet_lidar.conv1.weight
        }),
        ("fnet_event.conv2.weight", |m| {
            &mut m.fnet_event.conv2.weight
        }),
        ("cnet.conv2.weight", |m| &mut m.cnet.conv2.weight),
        ("cnet.layer3.1.conv2.weight", |m| {
            &mut m.cnet.layer3[1].conv2.weight
        }),
        ("update_block.gru.convq1.weight", |m| {
            &mut m.update_block.gru.convq1.weight
        }),
        ("update_block.flow_head.conv2.weight", |m| {
            &mut m.update_block.flow_head.conv2.weight
        }),
        ("update_block.mask.conv2.weight", |m| {
            &mut m.update_block.mask.conv2.weight
        }),
    ];

    let grads = loss(&model, &device).backward();
    // 3e-3: large enough for float32 rounding, small enough for the ReLU kinks of the stem
    // (fnet_lidar.conv1 moves by ±10 % between 1e-2 and 1e-3, about the analytic value).
    let eps = 3e-3f32;
    for (name, select) in checks {
        let mut m = model.clone();
        let analytic = select(&mut m)
            .val()
            .grad(&grads)
            .unwrap_or_else(|| panic!("{name}: no gradient"));
        let analytic: Vec<f32> = analytic.into_data().try_into_vec_as().expect("float");
        let (index, analytic) =
            analytic
                .iter()
                .copied()
                .enumerate()
                .fold((0, 0.0f32), |best, (i, g)| {
                    if g.abs() > best.1.abs() { (i, g) } else { best }
                });
        let plus = loss(&nudge(&model, select, index, eps), &device).into_scalar::<f32>();
        let minus = loss(&nudge(&model, select, index, -eps), &device).into_scalar::<f32>();
        let numeric = (plus - minus) / (2.0 * eps);
        println!("{name}[{index}]: analytic {analytic:.6e}, finite difference {numeric:.6e}");
        assert!(
            analytic.abs() > 1e-4,
            "{name}[{index}]: gradient {analytic:e} too small to check"
        );
        let tol = 0.03 * analytic.abs().max(numeric.abs()) + 1e-5;
        assert!(
            (analytic - numeric).abs() <= tol,
            "{name}[{index}]: analytic {analytic:e} vs finite difference {numeric:e}"
        );
    }
}
