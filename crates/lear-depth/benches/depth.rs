//! Depth rendering hot path (architecture.md §4): z-buffer + occlusion filter, 640×360, 1 M
//! points, on all cores, on the workload of `lear bench depth` ([`lear_depth::workload`]).
//! `cargo bench -p lear-depth --bench depth`.

use criterion::{Criterion, criterion_group, criterion_main};
use lear_depth::workload::DepthWorkload;
use lear_depth::{
    DepthRenderer, OcclusionScratch, ZBuffer, ZBufferScratch, occlusion_filter,
    occlusion_filter_into, project_points, render_zbuffer, render_zbuffer_into,
};

fn depth(c: &mut Criterion) {
    let w = DepthWorkload::new(640, 360, 1_000_000, 0);
    let (camera, pose, occlusion) = (&w.camera, &w.pose, &w.params);
    let (width, height) = (camera.width, camera.height);
    let mut group = c.benchmark_group("depth_640x360_1M");
    group.sample_size(30);
    // Reused buffers (DepthRenderer and the *_into functions), as a training loop runs them.
    let mut renderer = DepthRenderer::default();
    group.bench_function("zbuffer+occlusion", |b| {
        b.iter(|| {
            renderer.render_pixels(camera, &w.pixels, Some(occlusion));
        })
    });
    group.bench_function("project+zbuffer+occlusion", |b| {
        b.iter(|| {
            renderer.render_view(camera, pose, &w.points, Some(occlusion));
        })
    });
    let (mut zb_scratch, mut zb_out) = (ZBufferScratch::default(), ZBuffer::empty(0, 0));
    group.bench_function("zbuffer", |b| {
        b.iter(|| render_zbuffer_into(width, height, &w.pixels, &mut zb_scratch, &mut zb_out))
    });
    let (mut occ_scratch, mut occ_out) = (OcclusionScratch::default(), ZBuffer::empty(0, 0));
    group.bench_function("occlusion", |b| {
        b.iter(|| {
            occlusion_filter_into(
                &w.zbuffer,
                camera,
                occlusion,
                &mut occ_scratch,
                &mut occ_out,
            )
        })
    });
    group.bench_function("project", |b| {
        b.iter(|| project_points(camera, pose, &w.points))
    });
    group.bench_function("zbuffer+occlusion_allocating", |b| {
        b.iter(|| occlusion_filter(&render_zbuffer(width, height, &w.pixels), camera, occlusion))
    });
    group.finish();
}

criterion_group!(benches, depth);
criterion_main!(benches);
