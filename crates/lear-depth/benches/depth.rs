//! Depth rendering hot path (architecture.md §4): z-buffer + occlusion filter, 640×360, 1 M
//! points, on all cores. `cargo bench -p lear-depth --bench depth`.

use criterion::{Criterion, criterion_group, criterion_main};
use lear_depth::{
    DepthRenderer, OcclusionParams, OcclusionScratch, ZBuffer, ZBufferScratch, occlusion_filter,
    occlusion_filter_into, project_points, render_zbuffer, render_zbuffer_into,
    synthetic::frustum_points,
};
use lear_geom::PinholeCamera;
use nalgebra::Isometry3;
use rand::SeedableRng;

fn depth(c: &mut Criterion) {
    // M3ED falcon_indoor_flight left camera at half resolution (640×360).
    let camera = PinholeCamera::new(517.198, 517.368, 318.137, 182.370, 640, 360);
    let points = frustum_points(
        &camera,
        1_000_000,
        1.0,
        60.0,
        &mut rand_pcg::Pcg64::seed_from_u64(0),
    );
    let pose = Isometry3::identity();
    let occlusion = OcclusionParams::default();
    let pixels = project_points(&camera, &pose, &points);
    let zbuffer = render_zbuffer(camera.width, camera.height, &pixels);
    let mut group = c.benchmark_group("depth_640x360_1M");
    group.sample_size(30);
    // Reused buffers (DepthRenderer and the *_into functions), as a training loop runs them.
    let mut renderer = DepthRenderer::default();
    group.bench_function("zbuffer+occlusion", |b| {
        b.iter(|| {
            renderer.render_pixels(&camera, &pixels, Some(&occlusion));
        })
    });
    group.bench_function("project+zbuffer+occlusion", |b| {
        b.iter(|| {
            renderer.render_view(&camera, &pose, &points, Some(&occlusion));
        })
    });
    let (mut zb_scratch, mut zb_out) = (ZBufferScratch::default(), ZBuffer::empty(0, 0));
    group.bench_function("zbuffer", |b| {
        b.iter(|| {
            render_zbuffer_into(
                camera.width,
                camera.height,
                &pixels,
                &mut zb_scratch,
                &mut zb_out,
            )
        })
    });
    let (mut occ_scratch, mut occ_out) = (OcclusionScratch::default(), ZBuffer::empty(0, 0));
    group.bench_function("occlusion", |b| {
        b.iter(|| {
            occlusion_filter_into(
                &zbuffer,
                &camera,
                &occlusion,
                &mut occ_scratch,
                &mut occ_out,
            )
        })
    });
    group.bench_function("project", |b| {
        b.iter(|| project_points(&camera, &pose, &points))
    });
    group.bench_function("zbuffer+occlusion_allocating", |b| {
        b.iter(|| {
            occlusion_filter(
                &render_zbuffer(camera.width, camera.height, &pixels),
                &camera,
                &occlusion,
            )
        })
    });
    group.finish();
}

criterion_group!(benches, depth);
criterion_main!(benches);
