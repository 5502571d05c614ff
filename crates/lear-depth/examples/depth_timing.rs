//! Median / best timings of the depth hot path, the same cases and synthetic map as
//! `lear bench depth` (crates/lear-cli/src/depth.rs), without building the CLI: for A/B runs of
//! two builds side by side. `cargo run --release -p lear-depth --example depth_timing -- [repeat]`.

use std::time::Instant;

use lear_depth::synthetic::frustum_points;
use lear_depth::{
    DepthRenderer, OcclusionParams, OcclusionScratch, ZBuffer, ZBufferScratch, occlusion_filter,
    occlusion_filter_into, project_points, render_zbuffer, render_zbuffer_into,
};
use lear_geom::PinholeCamera;
use nalgebra::Isometry3;
use rand::SeedableRng;

/// Median and best of `repeat` timed runs (after one warm-up), milliseconds.
fn time_ms<T>(repeat: usize, mut f: impl FnMut() -> T) -> (f64, f64) {
    std::hint::black_box(f());
    let mut ms: Vec<f64> = (0..repeat)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(f());
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    (ms[ms.len() / 2], ms[0])
}

fn main() {
    let repeat: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(30)
        .max(1);
    // M3ED falcon_indoor_flight left camera at half resolution, as `lear bench depth`.
    let camera = PinholeCamera::new(517.198, 517.368, 318.137, 182.370, 640, 360);
    let (width, height) = (camera.width, camera.height);
    let points = frustum_points(
        &camera,
        1_000_000,
        1.0,
        60.0,
        &mut rand_pcg::Pcg64::seed_from_u64(0),
    );
    let pose = Isometry3::identity();
    let params = OcclusionParams::default();
    let pixels = project_points(&camera, &pose, &points);
    let zbuffer = render_zbuffer(width, height, &pixels);
    let filtered = occlusion_filter(&zbuffer, &camera, &params);
    let filled = zbuffer.depth.data.iter().filter(|&&d| d > 0.0).count();
    let kept = filtered.depth.data.iter().filter(|&&d| d > 0.0).count();
    // A checksum of the outputs, so two builds can be seen to give the same images.
    let checksum = filtered
        .depth
        .data
        .iter()
        .zip(&filtered.index.data)
        .fold(0u64, |h, (d, i)| {
            (h ^ (d.to_bits() as u64) ^ ((*i as u32 as u64) << 32)).wrapping_mul(0x100_0000_01b3)
        });
    println!(
        "depth_timing: {} points, {width}x{height}, {} threads, {filled} filled, {kept} kept, \
         checksum {checksum:016x}, median / best of {repeat}",
        points.len(),
        rayon::current_num_threads()
    );
    let report = |name: &str, (median, best): (f64, f64)| {
        println!("  {name:<40} {median:>8.2} ms  (best {best:.2})")
    };
    let mut renderer = DepthRenderer::default();
    report(
        "z-buffer + occlusion (target)",
        time_ms(repeat, || {
            renderer.render_pixels(&camera, &pixels, Some(&params));
        }),
    );
    report(
        "project + z-buffer + occlusion (fused)",
        time_ms(repeat, || {
            renderer.render_view(&camera, &pose, &points, Some(&params));
        }),
    );
    let (mut zb_scratch, mut zb_out) = (ZBufferScratch::default(), ZBuffer::empty(0, 0));
    report(
        "z-buffer",
        time_ms(repeat, || {
            render_zbuffer_into(width, height, &pixels, &mut zb_scratch, &mut zb_out)
        }),
    );
    let (mut occ_scratch, mut occ_out) = (OcclusionScratch::default(), ZBuffer::empty(0, 0));
    report(
        "occlusion filter",
        time_ms(repeat, || {
            occlusion_filter_into(&zbuffer, &camera, &params, &mut occ_scratch, &mut occ_out)
        }),
    );
    let sparse = frustum_points(
        &camera,
        100_000,
        1.0,
        60.0,
        &mut rand_pcg::Pcg64::seed_from_u64(0),
    );
    let sparse_pixels = project_points(&camera, &pose, &sparse);
    report(
        "sparser map (100 k): z-buffer + occlusion",
        time_ms(repeat, || {
            renderer.render_pixels(&camera, &sparse_pixels, Some(&params));
        }),
    );
}
