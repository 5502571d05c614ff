//! The GT edge mask I_ED of LEAR (`push_fuse`, lear-reference.md §4.6, checklist §12 item 8)
//! and the oracle masked depth (`push_use_mask`, §4.7).
//!
//! I_ED is the paper's π(P_edge, T_init⁻¹·T_gt) followed by binarisation: the GT-view depth is
//! densified, kept where events fired, back-projected, moved into the perturbed initial view
//! and rendered there with the z-buffer and occlusion filter; the mask is where depth > 0.

use lear_geom::PinholeCamera;
use nalgebra::{Isometry3, Point3};

use crate::densify::{DensifyError, SPARSE_TO_DENSE_MAX_DEPTH, sparse_to_dense};
use crate::image::{DepthImage, Image};
use crate::occlusion::OcclusionParams;
use crate::render::render_view;
use crate::zbuffer::ZBuffer;

/// A binary image: `true` where the mask is set.
pub type Mask = Image<bool>;

/// Bad input to the edge-mask functions.
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)] // the messages describe the fields
pub enum EdgeError {
    /// An image does not have the size the camera (or another input) says.
    #[error("{what} is {got_width}×{got_height} px, but {width}×{height} px is expected")]
    SizeMismatch { what: &'static str, got_width: usize, got_height: usize, width: usize, height: usize },
    /// A row-major buffer has the wrong number of values.
    #[error("{what} has {len} values, but {width}×{height} px needs {expected}")]
    BufferLength { what: &'static str, len: usize, width: usize, height: usize, expected: usize },
    /// `max_depth` is not a finite positive number.
    #[error("max_depth is {0} m: it must be finite and > 0")]
    BadMaxDepth(f32),
    /// The GT-view depth could not be densified.
    #[error("densifying the GT-view depth")]
    Densify(#[source] DensifyError),
}

/// The GT edge mask and the images it is made from (lear-reference.md §4.6).
#[derive(Clone, Debug, PartialEq)]
pub struct GtEdges {
    /// `sparse_to_dense` of the GT-view depth, m (the `D_gt` that gets masked).
    pub dense_gt_depth: DepthImage,
    /// The initial-view z-buffer (after the occlusion filter) of the masked, re-projected
    /// dense points, m; the index image holds each point's position in row-major pixel order
    /// of the masked pixels.
    pub init_view: ZBuffer,
    /// I_ED: `init_view.depth > 0`, at initial-view pixels.
    pub edge_mask: Mask,
}

/// The event-activity mask of §4.6 step 2: `(channel 0 > 0) ∨ (channel 1 > 0)` of the
/// (augmented, normalised, uncropped) event frame, given as its two row-major channels
/// (`Frame::channel(0)` and `Frame::channel(1)` of lear-events). NaN counts as no event.
pub fn event_activity_mask(channel0: &[f32], channel1: &[f32], width: usize, height: usize) -> Result<Mask, EdgeError> {
    let expected = width * height;
    for (what, channel) in [("event channel 0", channel0), ("event channel 1", channel1)] {
        if channel.len() != expected {
            return Err(EdgeError::BufferLength { what, len: channel.len(), width, height, expected });
        }
    }
    let data = channel0.iter().zip(channel1).map(|(&on, &off)| on > 0.0 || off > 0.0).collect();
    Ok(Mask { width, height, data })
}

/// The GT-view depth image of §4.6 step 1: z-buffer + occlusion filter over all visible
/// `points_gt` (camera frame at the GT pose, metres), at the camera's (uncropped) size.
pub fn gt_view_depth(points_gt: &[Point3<f32>], camera: &PinholeCamera, occlusion: &OcclusionParams) -> DepthImage {
    render_view(camera, &Isometry3::identity(), points_gt, Some(occlusion)).depth
}

/// The GT edge mask I_ED from the GT-view point cloud (§4.6): [`gt_view_depth`], then
/// [`gt_edge_mask_from_depth`].
///
/// `init_from_gt` is RT = H_s⁻¹ (lear-reference.md §4.1), the pose that maps GT-camera points
/// into the initial camera. `event_mask` is [`event_activity_mask`] of the event frame.
pub fn gt_edge_mask(
    points_gt: &[Point3<f32>],
    camera: &PinholeCamera,
    init_from_gt: &Isometry3<f64>,
    event_mask: &Mask,
    occlusion: &OcclusionParams,
) -> Result<GtEdges, EdgeError> {
    let gt_depth = gt_view_depth(points_gt, camera, occlusion);
    gt_edge_mask_from_depth(&gt_depth, camera, init_from_gt, event_mask, occlusion)
}

/// The GT edge mask I_ED from the GT-view depth `gt_depth` (metres, the camera's size), exactly
/// as lear-reference.md §4.6 steps 1–5:
///
/// 1. D = `sparse_to_dense(gt_depth, max_depth = 100)`;
/// 2. keep D where `event_mask` is set;
/// 3. back-project every kept pixel (row r, col c) with D > 0 at the integer pixel, no +0.5:
///    X = (c − cx)·Z/fx, Y = (r − cy)·Z/fy, computed in float32 like the official tensors;
/// 4. move the points by `init_from_gt` (RT = H_s⁻¹), project them with the official
///    visibility rule and truncation, z-buffer, occlusion filter;
/// 5. I_ED = depth > 0.
///
/// Pixels that round-trip through back-projection and truncation can land one column or row
/// off even for RT = identity (X/Z·fx + cx need not come back to exactly c); the official
/// code has the same property, and so does this.
pub fn gt_edge_mask_from_depth(
    gt_depth: &DepthImage,
    camera: &PinholeCamera,
    init_from_gt: &Isometry3<f64>,
    event_mask: &Mask,
    occlusion: &OcclusionParams,
) -> Result<GtEdges, EdgeError> {
    check_size("GT-view depth", gt_depth.width, gt_depth.height, camera.width, camera.height)?;
    check_size("event mask", event_mask.width, event_mask.height, camera.width, camera.height)?;
    if event_mask.data.len() != camera.width * camera.height {
        let (width, height) = (camera.width, camera.height);
        let (len, expected) = (event_mask.data.len(), width * height);
        return Err(EdgeError::BufferLength { what: "event mask", len, width, height, expected });
    }
    let dense_gt_depth = sparse_to_dense(gt_depth, SPARSE_TO_DENSE_MAX_DEPTH).map_err(EdgeError::Densify)?;

    let (fx, fy, cx, cy) = (camera.fx as f32, camera.fy as f32, camera.cx as f32, camera.cy as f32);
    let width = camera.width;
    let points_gt: Vec<Point3<f32>> = dense_gt_depth
        .data
        .iter()
        .zip(&event_mask.data)
        .enumerate()
        .filter(|&(_, (&z, &event))| event && z > 0.0)
        .map(|(i, (&z, _))| {
            let (row, col) = ((i / width) as f32, (i % width) as f32);
            Point3::new((col - cx) * z / fx, (row - cy) * z / fy, z)
        })
        .collect();

    let init_view = render_view(camera, init_from_gt, &points_gt, Some(occlusion));
    let edge_mask = init_view.depth.map(|&d| d > 0.0);
    Ok(GtEdges { dense_gt_depth, init_view, edge_mask })
}

/// The oracle input of §4.7: the sparse initial-view depth (the depth input of §4.5 step 6,
/// in metres) times the binary I_ED, divided by `max_depth` (the `--max_depth` normalisation,
/// 10 m indoors and 100 m outdoors). Not clipped: depths beyond `max_depth` give values > 1
/// (§11.2 item 10, kept).
pub fn oracle_masked_depth(sparse_init_depth: &DepthImage, edge_mask: &Mask, max_depth: f32) -> Result<DepthImage, EdgeError> {
    let (width, height) = (sparse_init_depth.width, sparse_init_depth.height);
    check_size("edge mask", edge_mask.width, edge_mask.height, width, height)?;
    let expected = width * height;
    for (what, len) in [("sparse initial-view depth", sparse_init_depth.data.len()), ("edge mask", edge_mask.data.len())] {
        if len != expected {
            return Err(EdgeError::BufferLength { what, len, width, height, expected });
        }
    }
    if !max_depth.is_finite() || max_depth <= 0.0 {
        return Err(EdgeError::BadMaxDepth(max_depth));
    }
    let data = sparse_init_depth
        .data
        .iter()
        .zip(&edge_mask.data)
        .map(|(&d, &edge)| if edge { d / max_depth } else { 0.0 })
        .collect();
    Ok(DepthImage { width, height, data })
}

fn check_size(what: &'static str, got_width: usize, got_height: usize, width: usize, height: usize) -> Result<(), EdgeError> {
    if (got_width, got_height) != (width, height) {
        return Err(EdgeError::SizeMismatch { what, got_width, got_height, width, height });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    use proptest::prelude::*;

    const W: usize = 64;
    const H: usize = 48;
    /// The near plane covers columns below this; the far plane is everywhere.
    const BOUNDARY_COL: usize = 32;
    /// Rows above this see no surface ("sky"): no points there.
    const SKY_ROWS: usize = 20;
    const NEAR_Z: f64 = 4.0;
    const FAR_Z: f64 = 10.0;

    fn camera() -> PinholeCamera {
        PinholeCamera::new(100.0, 100.0, 32.0, 24.0, W, H)
    }

    /// A near plane (Z = 4 m, left half) in front of a far plane (Z = 10 m), in the GT camera
    /// frame, with one point through the centre of every pixel below the sky; the far plane
    /// continues behind the near one.
    fn two_planes() -> Vec<Point3<f32>> {
        let cam = camera();
        let mut points = Vec::new();
        for row in SKY_ROWS..H {
            for col in 0..W {
                let (u, v) = (col as f64 + 0.5, row as f64 + 0.5);
                let p = cam.backproject_continuous(u, v, FAR_Z);
                points.push(Point3::new(p.x as f32, p.y as f32, p.z as f32));
                if col < BOUNDARY_COL {
                    let p = cam.backproject_continuous(u, v, NEAR_Z);
                    points.push(Point3::new(p.x as f32, p.y as f32, p.z as f32));
                }
            }
        }
        points
    }

    /// Events fire in a band of columns 30..=33 around the depth discontinuity and along a
    /// texture edge of the far plane at column 45, on all rows (also in the sky, where no depth
    /// carries them).
    fn boundary_events() -> Mask {
        let mut on = vec![0.0f32; W * H];
        let mut off = vec![0.0f32; W * H];
        for row in 0..H {
            on[row * W + 30] = 0.4;
            on[row * W + 31] = 0.7;
            off[row * W + 32] = 0.2;
            off[row * W + 33] = 1.0;
            on[row * W + 45] = 0.3;
        }
        event_activity_mask(&on, &off, W, H).expect("sizes match")
    }

    fn translation(x: f64, y: f64, z: f64) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::identity())
    }

    fn columns_set(mask: &Mask, row: usize) -> Vec<usize> {
        (0..mask.width).filter(|&c| mask[(row, c)]).collect()
    }

    #[test]
    fn event_mask_is_either_polarity() {
        let mask = event_activity_mask(&[0.0, 0.5, 0.0, -1.0], &[0.0, 0.0, 0.1, f32::NAN], 2, 2).expect("sizes match");
        assert_eq!(mask.data, vec![false, true, true, false]);
    }

    #[test]
    fn gt_view_depth_sees_the_near_plane_in_front() {
        let depth = gt_view_depth(&two_planes(), &camera(), &OcclusionParams::default());
        assert_eq!(depth[(30, 10)], NEAR_Z as f32);
        assert_eq!(depth[(30, 50)], FAR_Z as f32);
        assert_eq!(depth[(5, 10)], 0.0, "sky");
    }

    /// Counts per row of the edge pixels in `band`, over the rows below the sky.
    fn band_counts(mask: &Mask, band: &std::ops::RangeInclusive<usize>) -> Vec<usize> {
        (SKY_ROWS..H).map(|row| band.clone().filter(|&c| mask[(row, c)]).count()).collect()
    }

    #[test]
    fn densification_fattens_the_near_plane_by_two_columns() {
        // IP-Basic works on inverted depth, so near points win the diamond dilation (+2 px);
        // the closing and the 5×5 median keep that: the near plane ends at column 33, not 31
        // (OpenCV gives the same on this scene; the first row, whose windows see the empty
        // sky, is ragged and skipped).
        let edges = gt_edge_mask(&two_planes(), &camera(), &Isometry3::identity(), &boundary_events(), &OcclusionParams::default())
            .expect("valid input");
        for row in SKY_ROWS + 1..H {
            let d = |c: usize| edges.dense_gt_depth[(row, c)];
            assert!((d(33) - NEAR_Z as f32).abs() < 1e-2, "row {row}: {}", d(33));
            assert!((d(34) - FAR_Z as f32).abs() < 1e-2, "row {row}: {}", d(34));
        }
    }

    /// The edge mask of [`boundary_events`] on [`two_planes`], with the near plane's events
    /// landing in columns `near` and the far plane's in `far`: every edge pixel lies in one of
    /// the bands, with that plane's depth below the sky; the near band holds at least 2 of its 4 event columns
    /// per row on average and the far band's single column is hit on at least 2/3 of the rows
    /// (truncation collisions lose the rest).
    fn assert_edges_on_bands(edges: &GtEdges, near: std::ops::RangeInclusive<usize>, far: std::ops::RangeInclusive<usize>) {
        for row in 0..H {
            let cols = columns_set(&edges.edge_mask, row);
            assert!(cols.iter().all(|c| near.contains(c) || far.contains(c)), "row {row}: {cols:?}");
            // Above the surfaces the depth is the densification's spill: not checked.
            for c in cols.into_iter().filter(|_| row >= SKY_ROWS) {
                let z = if near.contains(&c) { NEAR_Z } else { FAR_Z };
                assert!((edges.init_view.depth[(row, c)] - z as f32).abs() < 1e-2, "row {row}, col {c}");
            }
        }
        let rows = H - SKY_ROWS;
        let near_counts = band_counts(&edges.edge_mask, &near);
        assert!(near_counts.iter().sum::<usize>() >= 2 * rows, "{near_counts:?}");
        let far_counts = band_counts(&edges.edge_mask, &far);
        assert!(far_counts.iter().filter(|&&n| n > 0).count() >= rows * 2 / 3, "{far_counts:?}");
    }

    /// Back-projection at the integer pixel and truncation after re-projection may move a
    /// pixel one column left or one row up (X/Z·fx + cx can come back just below c); two
    /// pixels then share one and a row or column of the band can go empty, as in the official
    /// code. So these tests check where edges appear and roughly how many, not every pixel.
    #[test]
    fn edges_at_the_identity_pose_follow_the_events_on_the_surfaces() {
        let edges = gt_edge_mask(&two_planes(), &camera(), &Isometry3::identity(), &boundary_events(), &OcclusionParams::default())
            .expect("valid input");
        assert_edges_on_bands(&edges, 29..=33, 44..=45);
        for row in 0..H {
            // Densification reaches at most 11 px into the sky: no depth there, so no edges.
            let cols = columns_set(&edges.edge_mask, row);
            assert!(row >= SKY_ROWS - 12 || cols.is_empty(), "row {row}: {cols:?}");
        }
    }

    #[test]
    fn edges_move_with_the_perturbation_by_the_parallax_of_each_plane() {
        // The initial camera sits 0.2 m to the left: X_init = X_gt + 0.2 m, so a point moves
        // right by fx·0.2/Z px: 5 px on the near plane, which after densification owns the
        // event columns 30..=33 (→ 35..=38), and 2 px on the far plane (45 → 47). Truncation
        // may move a pixel one column to the left.
        let edges = gt_edge_mask(&two_planes(), &camera(), &translation(0.2, 0.0, 0.0), &boundary_events(), &OcclusionParams::default())
            .expect("valid input");
        assert_edges_on_bands(&edges, 34..=38, 46..=47);
        // The depth discontinuity is no edge by itself: it now lies near column 40 in the
        // initial view, where no event fired, and nothing is marked there.
        assert!((0..H).all(|r| (39..=45).all(|c| !edges.edge_mask[(r, c)])));
    }

    #[test]
    fn no_events_no_edges() {
        let quiet = Mask::new(W, H, false);
        let edges = gt_edge_mask(&two_planes(), &camera(), &translation(0.1, 0.0, 0.0), &quiet, &OcclusionParams::default())
            .expect("valid input");
        assert!(edges.edge_mask.data.iter().all(|&e| !e));
        assert!(edges.dense_gt_depth.data.iter().any(|&d| d > 0.0), "the densified depth itself is not empty");
    }

    #[test]
    fn an_empty_map_gives_an_empty_mask() {
        let edges = gt_edge_mask(&[], &camera(), &Isometry3::identity(), &boundary_events(), &OcclusionParams::default())
            .expect("valid input");
        assert!(edges.edge_mask.data.iter().all(|&e| !e));
    }

    #[test]
    fn mismatched_sizes_are_errors() {
        let cam = camera();
        let small = Mask::new(W - 1, H, true);
        let err = gt_edge_mask(&two_planes(), &cam, &Isometry3::identity(), &small, &OcclusionParams::default()).unwrap_err();
        assert!(matches!(err, EdgeError::SizeMismatch { what: "event mask", .. }), "{err}");
        let depth = DepthImage::new(W, H + 1, 0.0);
        let err = gt_edge_mask_from_depth(&depth, &cam, &Isometry3::identity(), &boundary_events(), &OcclusionParams::default()).unwrap_err();
        assert!(err.to_string().contains("GT-view depth is 64×49 px"), "{err}");
        let mut broken = boundary_events();
        broken.data.pop();
        let err = gt_edge_mask(&two_planes(), &cam, &Isometry3::identity(), &broken, &OcclusionParams::default()).unwrap_err();
        assert!(matches!(err, EdgeError::BufferLength { what: "event mask", .. }), "{err}");
        assert!(matches!(event_activity_mask(&[0.0; 3], &[0.0; 4], 2, 2), Err(EdgeError::BufferLength { what: "event channel 0", .. })));
        assert!(matches!(
            oracle_masked_depth(&DepthImage::new(3, 2, 1.0), &Mask::new(2, 3, true), 10.0),
            Err(EdgeError::SizeMismatch { what: "edge mask", .. })
        ));
        assert!(matches!(oracle_masked_depth(&DepthImage::new(3, 2, 1.0), &Mask::new(3, 2, true), 0.0), Err(EdgeError::BadMaxDepth(_))));
    }

    #[test]
    fn bad_gt_depth_is_a_densify_error() {
        let mut depth = DepthImage::new(W, H, 0.0);
        depth.data[5] = f32::NAN;
        let err = gt_edge_mask_from_depth(&depth, &camera(), &Isometry3::identity(), &boundary_events(), &OcclusionParams::default()).unwrap_err();
        assert!(matches!(err, EdgeError::Densify(DensifyError::BadDepth { row: 0, col: 5, .. })), "{err}");
    }

    #[test]
    fn oracle_keeps_edge_depths_divided_by_max_depth() {
        let depth = DepthImage::from_vec(3, 1, vec![5.0, 12.0, 0.0]).expect("shape");
        let mask = Mask::from_vec(3, 1, vec![true, true, false]).expect("shape");
        let oracle = oracle_masked_depth(&depth, &mask, 10.0).expect("valid input");
        // Unclipped: 12 m / 10 m = 1.2 (§11.2 item 10).
        assert_eq!(oracle.data, vec![0.5, 1.2, 0.0]);
        let unmasked = Mask::from_vec(3, 1, vec![false, false, true]).expect("shape");
        assert_eq!(oracle_masked_depth(&depth, &unmasked, 10.0).expect("valid").data, vec![0.0; 3]);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(12))]

        #[test]
        fn each_masked_pixel_gives_at_most_one_edge_pixel(
            tx in -0.3f64..0.3, ty in -0.3f64..0.3, tz in -0.1f64..0.1,
            rx in -0.05f64..0.05, ry in -0.05f64..0.05, rz in -0.05f64..0.05,
        ) {
            let init_from_gt = Isometry3::new(Vector3::new(tx, ty, tz), Vector3::new(rx, ry, rz));
            let events = boundary_events();
            let edges = gt_edge_mask(&two_planes(), &camera(), &init_from_gt, &events, &OcclusionParams::default())
                .expect("valid input");
            let sources = edges.dense_gt_depth.data.iter().zip(&events.data).filter(|&(&d, &e)| e && d > 0.0).count();
            let edge_pixels = edges.edge_mask.data.iter().filter(|&&e| e).count();
            prop_assert!(edge_pixels <= sources, "{} edge pixels from {} sources", edge_pixels, sources);
            for (d, e) in edges.init_view.depth.data.iter().zip(&edges.edge_mask.data) {
                prop_assert_eq!(*e, *d > 0.0);
                prop_assert!(d.is_finite());
            }
        }
    }
}
