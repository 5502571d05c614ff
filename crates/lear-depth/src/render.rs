//! The whole depth rendering of one view: projection (§4.2) → z-buffer (§4.3) → occlusion
//! filter (§4.4), the chain every depth image of the official pipeline goes through.

use lear_geom::PinholeCamera;
use nalgebra::{Isometry3, Point3};

use crate::occlusion::{OcclusionParams, occlusion_filter};
use crate::projection::project_points;
use crate::zbuffer::{ZBuffer, render_zbuffer};

/// Renders `points` (frame `b`) as seen by `camera` at `cam_from_b`: the visible points
/// ([`project_points`]) z-buffered at the camera's full size ([`render_zbuffer`]; the index
/// image holds each point's position in `points`), then occlusion-filtered when `occlusion` is
/// given ([`occlusion_filter`]; the official pipeline always filters, with
/// [`OcclusionParams::default`]). An empty map gives an empty image.
pub fn render_view(
    camera: &PinholeCamera,
    cam_from_b: &Isometry3<f64>,
    points: &[Point3<f32>],
    occlusion: Option<&OcclusionParams>,
) -> ZBuffer {
    let visible = project_points(camera, cam_from_b, points);
    let zbuffer = render_zbuffer(camera.width, camera.height, &visible);
    match occlusion {
        Some(params) => occlusion_filter(&zbuffer, camera, params),
        None => zbuffer,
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
