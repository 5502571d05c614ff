//! The network's depth input and the ground-truth flow (`push`, lear-reference.md §4.5,
//! §12 items 5 and 6).
//!
//! Frames: `gt` is the event camera at the ground-truth pose, `init` the perturbed camera;
//! X_init = H_s⁻¹·X_gt, with H_s⁻¹ = `init_from_gt` ([`lear_geom::Perturbation::init_from_gt`]).

use lear_geom::PinholeCamera;
use nalgebra::{Isometry3, Point3};

use crate::image::{DepthImage, FlowImage, NO_POINT};
use crate::occlusion::{OcclusionParams, occlusion_filter};
use crate::projection::PixelDepth;
use crate::render::render_view;
use crate::zbuffer::render_zbuffer;

/// The GT flow of one sample and how many points define it.
#[derive(Clone, Debug, PartialEq)]
pub struct GtFlow {
    /// Per initial-view pixel (Δu, Δv) = (⌊u_gt⌋ − ⌊u_init⌋, ⌊v_gt⌋ − ⌊v_init⌋), integer-valued
    /// pixels; (0, 0) where no point owns the pixel in both views (invalid).
    pub flow: FlowImage,
    /// Points visible in both views (M, the common points).
    pub common_points: usize,
    /// Common points that own a pixel in both views after occlusion filtering (those written).
    pub owners: usize,
}

/// The official GT flow (§4.5 steps 1–5):
/// 1. project X_gt (GT view) and X_init = `init_from_gt`·X_gt (initial view), official rule;
/// 2. common points = visible in both, with ids 1..M in point order;
/// 3. z-buffer + occlusion filter of the common points, once per view;
/// 4. a point is an owner in a view when its id survives in that view's index image;
/// 5. points owning a pixel in both views write (Δu, Δv) at their initial-view pixel.
///
/// Flow goes from a depth-image (initial-pose) pixel to the event-image (GT-pose) pixel. The
/// z-buffer is deterministic (ties → lower id), the official one racy (§4.3).
pub fn gt_flow(
    camera: &PinholeCamera,
    points_gt: &[Point3<f32>],
    init_from_gt: &Isometry3<f64>,
    occlusion: &OcclusionParams,
) -> GtFlow {
    let (w, h) = (camera.width, camera.height);
    let mut flow = FlowImage::new(w, h, [0.0, 0.0]);
    // Steps 1–2: both projections of every point; keep those visible in both.
    let common: Vec<(PixelDepth, PixelDepth)> = points_gt
        .iter()
        .filter_map(|p| {
            let p_gt = Point3::new(p.x as f64, p.y as f64, p.z as f64);
            let (px_gt, z_gt) = camera.project_to_pixel(&p_gt)?;
            let (px_init, z_init) = camera.project_to_pixel(&(init_from_gt * p_gt))?;
            let at = |px: lear_geom::Pixel, z: f64| PixelDepth {
                row: px.row as u32,
                col: px.col as u32,
                depth: z as f32,
                index: 0,
            };
            Some((at(px_gt, z_gt), at(px_init, z_init)))
        })
        .collect();
    let common_points = common.len();
    if common_points == 0 || common_points >= i32::MAX as usize {
        return GtFlow {
            flow,
            common_points,
            owners: 0,
        };
    }
    // Ids 1..M (id 0 is never used, as in the official code).
    let with_ids = |pick: fn(&(PixelDepth, PixelDepth)) -> PixelDepth| -> Vec<PixelDepth> {
        common
            .iter()
            .enumerate()
            .map(|(k, pair)| PixelDepth {
                index: k as i32 + 1,
                ..pick(pair)
            })
            .collect()
    };
    // Step 3: z-buffer + occlusion per view, over the common points only.
    let view_owners = |pixels: Vec<PixelDepth>| -> Vec<bool> {
        let filtered = occlusion_filter(&render_zbuffer(w, h, &pixels), camera, occlusion);
        let mut owns = vec![false; common_points + 1];
        for &id in &filtered.index.data {
            if id != NO_POINT {
                owns[id as usize] = true;
            }
        }
        owns
    };
    let owns_gt = view_owners(with_ids(|p| p.0));
    let owns_init = view_owners(with_ids(|p| p.1));
    // Steps 4–5.
    let mut owners = 0;
    for (k, (gt, init)) in common.iter().enumerate() {
        if owns_gt[k + 1] && owns_init[k + 1] {
            let du = gt.col as f32 - init.col as f32;
            let dv = gt.row as f32 - init.row as f32;
            flow[(init.row as usize, init.col as usize)] = [du, dv];
            owners += 1;
        }
    }
    GtFlow {
        flow,
        common_points,
        owners,
    }
}

/// The network's depth input (§4.5 step 6): z-buffer + occlusion filter of **all** points
/// visible in the initial view, divided by `max_depth` (metres). Empty pixels are 0; values are
/// **not** clipped, so Z > max_depth gives values above 1 (§11.2 item 10).
pub fn depth_input(
    camera: &PinholeCamera,
    points_gt: &[Point3<f32>],
    init_from_gt: &Isometry3<f64>,
    occlusion: &OcclusionParams,
    max_depth: f32,
) -> DepthImage {
    // The official code passes a dummy index 1 for every point; the filtered depth does not
    // depend on the indices, so the point positions from `render_view` give the same image.
    let view = render_view(camera, init_from_gt, points_gt, Some(occlusion));
    view.depth.map(|&d| d / max_depth)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// fx = fy = 100, 64×48, principal point (32, 24).
    fn camera() -> PinholeCamera {
        PinholeCamera::new(100.0, 100.0, 32.0, 24.0, 64, 48)
    }

    /// A fronto-parallel plane at Z = 10 m sampled at every second pixel centre, in the GT view.
    fn plane(cam: &PinholeCamera) -> Vec<Point3<f32>> {
        let mut pts = Vec::new();
        for row in (0..cam.height).step_by(2) {
            for col in (0..cam.width).step_by(2) {
                let p = cam.backproject_continuous(col as f64 + 0.5, row as f64 + 0.5, 10.0);
                pts.push(Point3::new(p.x as f32, p.y as f32, p.z as f32));
            }
        }
        pts
    }

    /// A pure translation t of the camera frame moves every pixel by (fx·tx/Z, fy·ty/Z): with
    /// t = (0.3, −0.2, 0) m at Z = 10 m that is (+3, −2) px in the initial view, so the GT flow at
    /// initial pixel (r − 2, c + 3) is exactly (−3, +2), and 0 elsewhere.
    #[test]
    fn pure_translation_matches_the_analytic_flow() {
        let cam = camera();
        let points = plane(&cam);
        let init_from_gt = Isometry3::translation(0.3, -0.2, 0.0);
        let gt = gt_flow(&cam, &points, &init_from_gt, &OcclusionParams::default());
        let mut expected = FlowImage::new(64, 48, [0.0, 0.0]);
        let mut n = 0;
        for row in (0..48usize).step_by(2) {
            for col in (0..64usize).step_by(2) {
                // GT pixel (row, col) at u = col + 0.5; initial pixel (row − 2, col + 3).
                let (r_init, c_init) = (row as isize - 2, col + 3);
                // Visible in the initial view: v ≥ 0.1 (row ≥ 2 here) and u < 64.
                if r_init >= 0 && c_init < 64 {
                    expected[(r_init as usize, c_init)] = [-3.0, 2.0];
                    n += 1;
                }
            }
        }
        assert_eq!(gt.common_points, n);
        assert_eq!(gt.owners, n, "a single plane hides nothing");
        assert_eq!(gt.flow, expected);
    }

    /// The identity pose has zero flow everywhere, which the official code treats as invalid.
    #[test]
    fn identity_pose_gives_all_invalid_flow() {
        let cam = camera();
        let gt = gt_flow(
            &cam,
            &plane(&cam),
            &Isometry3::identity(),
            &OcclusionParams::default(),
        );
        assert!(gt.owners > 0);
        assert!(gt.flow.data.iter().all(|f| *f == [0.0, 0.0]));
        let empty = gt_flow(
            &cam,
            &[],
            &Isometry3::translation(0.1, 0.0, 0.0),
            &OcclusionParams::default(),
        );
        assert_eq!((empty.common_points, empty.owners), (0, 0));
    }

    /// A point hidden by a nearer point in the initial view does not own a pixel there and
    /// writes no flow; its occluder does.
    #[test]
    fn points_must_own_a_pixel_in_both_views() {
        let cam = camera();
        // Two points on the same initial-view ray after a shift of 0.1 m in x: the near one
        // (Z = 5) lands on the same pixel as the far one (Z = 10) in the initial view.
        let far = cam.backproject_continuous(40.5, 20.5, 10.0);
        let init_from_gt = Isometry3::translation(0.1, 0.0, 0.0);
        // Far point: initial u = 40.5 + 100·0.1/10 = 41.5. Near point with the same initial u:
        // u_gt = 41.5 − 100·0.1/5 = 39.5.
        let near = cam.backproject_continuous(39.5, 20.5, 5.0);
        let points: Vec<Point3<f32>> = [far, near]
            .iter()
            .map(|p| Point3::new(p.x as f32, p.y as f32, p.z as f32))
            .collect();
        let gt = gt_flow(&cam, &points, &init_from_gt, &OcclusionParams::default());
        assert_eq!((gt.common_points, gt.owners), (2, 1));
        // The near point writes Δu = 39 − 41 = −2 at initial pixel (20, 41).
        assert_eq!(gt.flow[(20, 41)], [-2.0, 0.0]);
        assert_eq!(gt.flow.data.iter().filter(|f| **f != [0.0, 0.0]).count(), 1);
    }

    /// Depth input: Z / max_depth, unclipped, over all initially visible points.
    #[test]
    fn depth_input_is_unclipped_depth_over_max_depth() {
        let cam = camera();
        let a = cam.backproject_continuous(10.5, 10.5, 150.0);
        let b = cam.backproject_continuous(30.5, 30.5, 50.0);
        let points: Vec<Point3<f32>> = [a, b]
            .iter()
            .map(|p| Point3::new(p.x as f32, p.y as f32, p.z as f32))
            .collect();
        let d = depth_input(
            &cam,
            &points,
            &Isometry3::identity(),
            &OcclusionParams::default(),
            100.0,
        );
        assert_eq!(d[(10, 10)], 1.5);
        assert_eq!(d[(30, 30)], 0.5);
        assert_eq!(d.data.iter().filter(|&&v| v != 0.0).count(), 2);
        let empty = depth_input(
            &cam,
            &[],
            &Isometry3::identity(),
            &OcclusionParams::default(),
            100.0,
        );
        assert!(empty.data.iter().all(|&v| v == 0.0) && empty.data.len() == 64 * 48);
    }
}
