//! The whole depth rendering of one view: projection (§4.2) → z-buffer (§4.3) → occlusion
//! filter (§4.4), the chain every depth image of the official pipeline goes through.

use lear_geom::PinholeCamera;
use nalgebra::{Isometry3, Point3};
use rayon::prelude::*;

use crate::occlusion::{OcclusionParams, OcclusionScratch, occlusion_filter_into};
use crate::projection::{MAX_POINTS, PixelDepth, Projector};
use crate::zbuffer::{ZBuffer, ZBufferScratch, render_zbuffer_into, resolve, scatter};

/// Renders `points` (frame `b`) as seen by `camera` at `cam_from_b`: the visible points
/// ([`project_points`](crate::project_points)) z-buffered at the camera's full size
/// ([`render_zbuffer`](crate::render_zbuffer); the index image holds each point's position in
/// `points`), then occlusion-filtered when `occlusion` is given
/// ([`occlusion_filter`](crate::occlusion_filter); the official pipeline always filters, with
/// [`OcclusionParams::default`]). An empty map gives an empty image. Allocates its buffers;
/// a loop over many views should keep a [`DepthRenderer`].
pub fn render_view(
    camera: &PinholeCamera,
    cam_from_b: &Isometry3<f64>,
    points: &[Point3<f32>],
    occlusion: Option<&OcclusionParams>,
) -> ZBuffer {
    let mut renderer = DepthRenderer::default();
    renderer.render_view(camera, cam_from_b, points, occlusion);
    renderer.into_image()
}

/// The depth rendering of §4.2–§4.4 with its buffers kept between calls: after the first
/// image of a given size, rendering allocates nothing. Results are those of the free functions
/// ([`render_view`], [`render_zbuffer`](crate::render_zbuffer) +
/// [`occlusion_filter`](crate::occlusion_filter)), bit for bit. Runs on all rayon threads.
///
/// ```
/// # use lear_depth::{DepthRenderer, OcclusionParams};
/// # use lear_geom::PinholeCamera;
/// # use nalgebra::{Isometry3, Point3};
/// let camera = PinholeCamera::new(100.0, 100.0, 32.0, 24.0, 64, 48);
/// let mut renderer = DepthRenderer::default();
/// let points = [Point3::new(0.0f32, 0.0, 2.0)];
/// let view = renderer.render_view(&camera, &Isometry3::identity(), &points, Some(&OcclusionParams::default()));
/// assert_eq!((view.depth[(24, 32)], view.index[(24, 32)]), (2.0, 0));
/// ```
#[derive(Clone, Debug)]
pub struct DepthRenderer {
    zbuffer_scratch: ZBufferScratch,
    occlusion_scratch: OcclusionScratch,
    /// The z-buffer before the occlusion filter.
    unfiltered: ZBuffer,
    /// The filtered z-buffer.
    filtered: ZBuffer,
    /// Which of the two the last call returned.
    last_filtered: bool,
}

impl Default for DepthRenderer {
    fn default() -> Self {
        DepthRenderer {
            zbuffer_scratch: ZBufferScratch::default(),
            occlusion_scratch: OcclusionScratch::default(),
            unfiltered: ZBuffer::empty(0, 0),
            filtered: ZBuffer::empty(0, 0),
            last_filtered: false,
        }
    }
}

impl DepthRenderer {
    /// [`render_view`] into the renderer's buffers: projection and z-buffer fused (each point
    /// is read once and never stored as a pixel list), then the occlusion filter when
    /// `occlusion` is given. The result is valid until the next call.
    pub fn render_view(
        &mut self,
        camera: &PinholeCamera,
        cam_from_b: &Isometry3<f64>,
        points: &[Point3<f32>],
        occlusion: Option<&OcclusionParams>,
    ) -> &ZBuffer {
        let points = &points[..points.len().min(MAX_POINTS)];
        let (width, height) = (camera.width, camera.height);
        let projector = Projector::new(camera, cam_from_b);
        let (chunk, keys) = self.zbuffer_scratch.ready(points.len(), width * height);
        points
            .par_chunks(chunk)
            .zip(keys.par_iter_mut())
            .enumerate()
            .for_each(|(task, (pts, keys))| {
                let base = task * chunk;
                for (i, p) in pts.iter().enumerate() {
                    if let Some((row, col, depth)) = projector.pixel(p) {
                        scatter(
                            keys,
                            width,
                            height,
                            row as usize,
                            col as usize,
                            depth,
                            (base + i) as i32,
                        );
                    }
                }
            });
        resolve(keys, width, height, &mut self.unfiltered);
        self.finish(camera, occlusion)
    }

    /// The z-buffer of already projected `pixels` (§4.3) at the camera's size, then the
    /// occlusion filter (§4.4) when `occlusion` is given: [`render_zbuffer`](crate::render_zbuffer)
    /// followed by [`occlusion_filter`](crate::occlusion_filter), into the renderer's buffers.
    /// The result is valid until the next call.
    pub fn render_pixels(
        &mut self,
        camera: &PinholeCamera,
        pixels: &[PixelDepth],
        occlusion: Option<&OcclusionParams>,
    ) -> &ZBuffer {
        render_zbuffer_into(
            camera.width,
            camera.height,
            pixels,
            &mut self.zbuffer_scratch,
            &mut self.unfiltered,
        );
        self.finish(camera, occlusion)
    }

    /// The image of the last call, moved out of the renderer.
    pub fn into_image(self) -> ZBuffer {
        if self.last_filtered {
            self.filtered
        } else {
            self.unfiltered
        }
    }

    fn finish(&mut self, camera: &PinholeCamera, occlusion: Option<&OcclusionParams>) -> &ZBuffer {
        self.last_filtered = occlusion.is_some();
        match occlusion {
            Some(params) => {
                occlusion_filter_into(
                    &self.unfiltered,
                    camera,
                    params,
                    &mut self.occlusion_scratch,
                    &mut self.filtered,
                );
                &self.filtered
            }
            None => &self.unfiltered,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_map_gives_an_empty_image() {
        let cam = PinholeCamera::new(100.0, 100.0, 32.0, 24.0, 64, 48);
        let zb = render_view(
            &cam,
            &Isometry3::identity(),
            &[],
            Some(&OcclusionParams::default()),
        );
        assert_eq!(zb, ZBuffer::empty(64, 48));
    }

    /// The renderer (fused projection + z-buffer, reused buffers) gives exactly the chain of
    /// free functions, across calls with different sizes, poses and occlusion settings, with
    /// points behind the camera, outside the image and beyond 1000 m.
    #[test]
    fn renderer_matches_the_free_functions() {
        use crate::{occlusion_filter, project_points, render_zbuffer, synthetic::frustum_points};
        use rand::SeedableRng;
        let mut renderer = DepthRenderer::default();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let params = OcclusionParams::default();
        for (w, h, n) in [
            (64, 48, 200_000),
            (33, 17, 3000),
            (64, 48, 50_000),
            (8, 4, 0),
        ] {
            let cam = PinholeCamera::new(
                0.9 * w as f64,
                0.9 * w as f64,
                w as f64 / 2.0,
                h as f64 / 2.0,
                w,
                h,
            );
            let mut points = frustum_points(&cam, n, 0.5, 40.0, &mut rng);
            points.extend([
                Point3::new(0.0, 0.0, -3.0),
                Point3::new(50.0, 0.0, 1.0),
                Point3::new(0.0, 0.0, 2000.0),
            ]);
            let pose = Isometry3::new(
                nalgebra::Vector3::new(0.05, -0.02, 0.1),
                nalgebra::Vector3::new(0.01, -0.02, 0.015),
            );
            let pixels = project_points(&cam, &pose, &points);
            let zbuffer = render_zbuffer(w, h, &pixels);
            let filtered = occlusion_filter(&zbuffer, &cam, &params);
            assert_eq!(
                renderer.render_view(&cam, &pose, &points, Some(&params)),
                &filtered
            );
            assert_eq!(renderer.render_view(&cam, &pose, &points, None), &zbuffer);
            assert_eq!(
                renderer.render_pixels(&cam, &pixels, Some(&params)),
                &filtered
            );
            assert_eq!(render_view(&cam, &pose, &points, Some(&params)), filtered);
            if n > 100_000 {
                assert!(
                    filtered.depth.data.iter().filter(|&&d| d == 0.0).count() > w * h / 4,
                    "the filter must remove pixels"
                );
            }
        }
        assert_eq!(renderer.into_image(), ZBuffer::empty(8, 4));
    }

    #[test]
    fn renders_through_the_pose() {
        let cam = PinholeCamera::new(100.0, 100.0, 32.0, 24.0, 64, 48);
        // A point 2 m in front of a camera placed 1 m behind the origin.
        let cam_from_world = Isometry3::translation(0.0, 0.0, 1.0);
        let zb = render_view(&cam, &cam_from_world, &[Point3::new(0.1, 0.0, 1.0)], None);
        assert_eq!((zb.depth[(24, 37)], zb.index[(24, 37)]), (2.0, 0));
        assert_eq!(zb.depth.data.iter().filter(|&&d| d != 0.0).count(), 1);
    }
}
