//! The depth benchmark's workload and its timed cases (architecture.md §4, docs/benchmarks.md
//! "Depth"), shared by `lear bench depth`, the `depth_timing` example and the criterion bench
//! so that all three time the same images.

use std::time::Instant;

use lear_geom::PinholeCamera;
use nalgebra::{Isometry3, Point3};
use rand::SeedableRng;

use crate::occlusion::{
    OcclusionParams, OcclusionScratch, occlusion_filter, occlusion_filter_into,
};
use crate::projection::{PixelDepth, project_points};
use crate::render::DepthRenderer;
use crate::synthetic::frustum_points;
use crate::zbuffer::{ZBuffer, ZBufferScratch, render_zbuffer, render_zbuffer_into};

/// One benchmark image: a synthetic map seen by M3ED's `falcon_indoor_flight` left camera at
/// half resolution (fx 517.198, fy 517.368, cx 318.137, cy 182.370 at 640×360, rescaled to the
/// chosen size), from the identity pose, with the official occlusion parameters; its projected
/// pixel list, z-buffer and filtered image are computed once.
#[derive(Clone, Debug)]
pub struct DepthWorkload {
    /// The camera (pixels).
    pub camera: PinholeCamera,
    /// cam_from_map (identity).
    pub pose: Isometry3<f64>,
    /// Occlusion filter parameters (official: r = 5, τ = 3).
    pub params: OcclusionParams,
    /// The map, camera frame, metres: [`frustum_points`] with depths uniform in 1–60 m.
    pub points: Vec<Point3<f32>>,
    /// The visible points at their pixels.
    pub pixels: Vec<PixelDepth>,
    /// The z-buffer of `pixels`.
    pub zbuffer: ZBuffer,
    /// `zbuffer` after the occlusion filter.
    pub filtered: ZBuffer,
}

impl DepthWorkload {
    /// `points` map points for a `width × height` image, drawn from a PCG-64 generator seeded
    /// with `seed` (the benchmark: 1 M points, 640×360, seed 0).
    pub fn new(width: usize, height: usize, points: usize, seed: u64) -> Self {
        let (sx, sy) = (width as f64 / 640.0, height as f64 / 360.0);
        let camera = PinholeCamera::new(
            517.198 * sx,
            517.368 * sy,
            318.137 * sx,
            182.370 * sy,
            width,
            height,
        );
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let points = frustum_points(&camera, points, 1.0, 60.0, &mut rng);
        let pose = Isometry3::identity();
        let params = OcclusionParams::default();
        let pixels = project_points(&camera, &pose, &points);
        let zbuffer = render_zbuffer(width, height, &pixels);
        let filtered = occlusion_filter(&zbuffer, &camera, &params);
        DepthWorkload {
            camera,
            pose,
            params,
            points,
            pixels,
            zbuffer,
            filtered,
        }
    }

    /// Pixels the z-buffer fills.
    pub fn filled(&self) -> usize {
        self.zbuffer.depth.data.iter().filter(|&&d| d > 0.0).count()
    }

    /// Pixels the occlusion filter keeps.
    pub fn kept(&self) -> usize {
        self.filtered
            .depth
            .data
            .iter()
            .filter(|&&d| d > 0.0)
            .count()
    }

    /// A hash of the filtered depth and index images (FNV-style), so that two builds can be
    /// seen to produce the same images.
    pub fn checksum(&self) -> u64 {
        let image = &self.filtered;
        image
            .depth
            .data
            .iter()
            .zip(&image.index.data)
            .fold(0u64, |h, (d, i)| {
                (h ^ (d.to_bits() as u64) ^ ((*i as u32 as u64) << 32))
                    .wrapping_mul(0x100_0000_01b3)
            })
    }
}

/// Median and best of `repeat` (≥ 1) timed calls of `f` after one untimed warm-up, in ms.
pub fn time_ms<T>(repeat: usize, mut f: impl FnMut() -> T) -> (f64, f64) {
    std::hint::black_box(f());
    let mut ms: Vec<f64> = (0..repeat.max(1))
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(f());
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    (ms[ms.len() / 2], ms[0])
}

/// Times the benchmark's cases on `w`, `repeat` runs each, and hands each (name, (median, best)
/// in ms) to `report`, in this order: the target (z-buffer + occlusion of the pixel list with
/// reused buffers, what a training loop runs), projection + z-buffer + occlusion fused, the
/// z-buffer alone, the occlusion filter alone, the projection to a pixel list, and z-buffer +
/// occlusion allocating per call.
pub fn time_cases(w: &DepthWorkload, repeat: usize, mut report: impl FnMut(&str, (f64, f64))) {
    let (camera, params) = (&w.camera, &w.params);
    let (width, height) = (camera.width, camera.height);
    let mut renderer = DepthRenderer::default();
    report(
        "z-buffer + occlusion (target)",
        time_ms(repeat, || {
            renderer.render_pixels(camera, &w.pixels, Some(params));
        }),
    );
    report(
        "project + z-buffer + occlusion (fused)",
        time_ms(repeat, || {
            renderer.render_view(camera, &w.pose, &w.points, Some(params));
        }),
    );
    let (mut zb_scratch, mut zb_out) = (ZBufferScratch::default(), ZBuffer::empty(0, 0));
    report(
        "z-buffer",
        time_ms(repeat, || {
            render_zbuffer_into(width, height, &w.pixels, &mut zb_scratch, &mut zb_out)
        }),
    );
    let (mut occ_scratch, mut occ_out) = (OcclusionScratch::default(), ZBuffer::empty(0, 0));
    report(
        "occlusion filter",
        time_ms(repeat, || {
            occlusion_filter_into(&w.zbuffer, camera, params, &mut occ_scratch, &mut occ_out)
        }),
    );
    report(
        "projection (to a pixel list)",
        time_ms(repeat, || project_points(camera, &w.pose, &w.points)),
    );
    report(
        "z-buffer + occlusion, allocating per call",
        time_ms(repeat, || {
            occlusion_filter(&render_zbuffer(width, height, &w.pixels), camera, params)
        }),
    );
}

/// The target case alone on `w` (z-buffer + occlusion of the pixel list, reused buffers).
pub fn time_target(w: &DepthWorkload, repeat: usize) -> (f64, f64) {
    let mut renderer = DepthRenderer::default();
    time_ms(repeat, || {
        renderer.render_pixels(&w.camera, &w.pixels, Some(&w.params));
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn workload_is_seeded_and_every_case_is_reported() {
        let a = DepthWorkload::new(64, 36, 5000, 3);
        let b = DepthWorkload::new(64, 36, 5000, 3);
        assert_eq!(a.checksum(), b.checksum());
        assert_ne!(a.checksum(), DepthWorkload::new(64, 36, 5000, 4).checksum());
        assert!(a.kept() > 0 && a.kept() < a.filled() && a.filled() <= 64 * 36);
        assert_eq!(a.camera.fx, 517.198 * 0.1);
        let mut names = Vec::new();
        time_cases(&a, 1, |name, (median, best)| {
            assert!(best <= median && best >= 0.0);
            names.push(name.to_string());
        });
        assert_eq!(names.len(), 6);
        assert_eq!(names[0], "z-buffer + occlusion (target)");
        let (median, best) = time_target(&a, 3);
        assert!(best <= median);
    }
}
