//! Correlation lookup (lear-reference.md §2.5) at the M3ED size (1/8 grid 36×64, 256 channels,
//! 4 levels, radius 4): the dedicated gather lookup against RAFT's grid_sample formulation,
//! forward only and forward + backward (to both feature maps).
//!
//! `cargo bench -p lear-net --bench corr_lookup` (Flex; add `--no-default-features --features tch`
//! for LibTorch on CPU).

use burn::tensor::{Device, Distribution, Tensor};
use criterion::{Criterion, criterion_group, criterion_main};
use lear_net::{CorrPyramid, coords_grid};

const H: usize = 36;
const W: usize = 64;
const C: usize = 256;

fn device() -> Device {
    #[cfg(feature = "flex")]
    return Device::flex();
    #[cfg(all(not(feature = "flex"), feature = "tch"))]
    #[allow(deprecated)]
    return Device::libtorch();
}

fn inputs(device: &Device) -> (Tensor<4>, Tensor<4>, Tensor<4>) {
    let f1 = Tensor::<4>::random([1, C, H, W], Distribution::Normal(0.0, 1.0), device);
    let f2 = Tensor::<4>::random([1, C, H, W], Distribution::Normal(0.0, 1.0), device);
    let flow = Tensor::<4>::random([1, 2, H, W], Distribution::Uniform(-6.0, 6.0), device);
    (f1, f2, coords_grid(1, H, W, device) + flow)
}

fn bench(c: &mut Criterion) {
    let device = device();
    let (f1, f2, coords) = inputs(&device);
    let pyramid = CorrPyramid::new(f1.clone(), f2.clone(), 4);
    let mut g = c.benchmark_group("corr_lookup_36x64_r4");
    g.sample_size(20);
    g.bench_function("gather fwd", |b| {
        b.iter(|| pyramid.lookup(coords.clone(), 4).sum().into_scalar::<f32>())
    });
    g.bench_function("grid_sample fwd", |b| {
        b.iter(|| {
            pyramid
                .lookup_grid_sample(coords.clone(), 4)
                .sum()
                .into_scalar::<f32>()
        })
    });

    let ad = device.autodiff();
    let (f1, f2, coords) = inputs(&ad);
    let weights = Tensor::<4>::random([1, 324, H, W], Distribution::Normal(0.0, 1.0), &ad);
    let fwd_bwd = |fast: bool| {
        let f1 = f1.clone().require_grad();
        let f2 = f2.clone().require_grad();
        let p = CorrPyramid::new(f1.clone(), f2.clone(), 4);
        let out = if fast {
            p.lookup(coords.clone(), 4)
        } else {
            p.lookup_grid_sample(coords.clone(), 4)
        };
        let grads = (out * weights.clone()).sum().backward();
        f1.grad(&grads)
            .map(|g| g.sum().into_scalar::<f32>())
            .unwrap_or(0.0)
            + f2.grad(&grads)
                .map(|g| g.sum().into_scalar::<f32>())
                .unwrap_or(0.0)
    };
    g.bench_function("corr + gather fwd+bwd", |b| b.iter(|| fwd_bwd(true)));
    g.bench_function("corr + grid_sample fwd+bwd", |b| b.iter(|| fwd_bwd(false)));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
