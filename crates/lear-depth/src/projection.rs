//! Projection of a point map into a camera: the official `project_withindex_pytorch`
//! (lear-reference.md §4.2) producing the integer-pixel input of the z-buffer.

use lear_geom::PinholeCamera;
use nalgebra::{Isometry3, Point3, Rotation3, Vector3};
use rayon::prelude::*;

/// A visible point at its integer pixel (row ⌊v⌋, col ⌊u⌋) with its depth Z (metres) and the
/// index stored in the index image (usually the point's position in its map).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelDepth {
    /// Row ⌊v⌋.
    pub row: u32,
    /// Column ⌊u⌋.
    pub col: u32,
    /// Camera Z, metres.
    pub depth: f32,
    /// The index written into the index image for this point.
    pub index: i32,
}

/// Points with more entries than this cannot be given their position as an `i32` index.
pub const MAX_POINTS: usize = i32::MAX as usize;

/// The per-point projection of §4.2 for one pose, shared by [`project_points`] and the fused
/// projection + z-buffer of [`DepthRenderer`](crate::DepthRenderer), so both give the same
/// pixels bit for bit. Geometry runs in f64.
pub(crate) struct Projector<'a> {
    camera: &'a PinholeCamera,
    // The rotation as a matrix: 9 multiply-adds per point instead of a quaternion rotation.
    rot: Rotation3<f64>,
    t: Vector3<f64>,
}

impl<'a> Projector<'a> {
    pub(crate) fn new(camera: &'a PinholeCamera, cam_from_b: &Isometry3<f64>) -> Self {
        Projector {
            camera,
            rot: cam_from_b.rotation.to_rotation_matrix(),
            t: cam_from_b.translation.vector,
        }
    }

    /// (row ⌊v⌋, col ⌊u⌋, Z as f32) of a visible point (official rule), else `None`.
    #[inline(always)]
    pub(crate) fn pixel(&self, p: &Point3<f32>) -> Option<(u32, u32, f32)> {
        let p_cam = self.rot * Point3::new(p.x as f64, p.y as f64, p.z as f64) + self.t;
        self.camera
            .project_to_pixel(&p_cam)
            .map(|(px, z)| (px.row as u32, px.col as u32, z as f32))
    }
}

/// Transforms `points` (frame `b`) by `cam_from_b` and keeps the visible ones by the official
/// rule ([`PinholeCamera::project`]: Z ≥ 0, 0.1 ≤ u < W, 0.1 ≤ v < H; Z = 0 never passes), in
/// original point order, each with its position in `points` as index. Geometry runs in f64.
/// Maps with more than [`MAX_POINTS`] points are cut at that length.
pub fn project_points(
    camera: &PinholeCamera,
    cam_from_b: &Isometry3<f64>,
    points: &[Point3<f32>],
) -> Vec<PixelDepth> {
    let points = &points[..points.len().min(MAX_POINTS)];
    let projector = Projector::new(camera, cam_from_b);
    let projector = &projector;
    // Chunks keep the output in point order while running on all cores.
    points
        .par_chunks(16 * 1024)
        .enumerate()
        .flat_map_iter(|(chunk, pts)| {
            let base = chunk * 16 * 1024;
            pts.iter().enumerate().filter_map(move |(i, p)| {
                projector.pixel(p).map(|(row, col, depth)| PixelDepth {
                    row,
                    col,
                    depth,
                    index: (base + i) as i32,
                })
            })
        })
        .collect()
}

/// A mask over all points: true where [`project_points`] keeps the point (the official
/// boolean mask, §4.2).
pub fn visibility_mask(
    camera: &PinholeCamera,
    cam_from_b: &Isometry3<f64>,
    points: &[Point3<f32>],
) -> Vec<bool> {
    points
        .par_iter()
        .map(|p| {
            camera
                .project(&(cam_from_b * Point3::new(p.x as f64, p.y as f64, p.z as f64)))
                .is_some()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_visible_points_in_order_with_their_index() {
        let cam = PinholeCamera::new(100.0, 100.0, 32.0, 24.0, 64, 48);
        let points = [
            Point3::new(0.0, 0.0, 2.0),  // centre → (24, 32)
            Point3::new(0.0, 0.0, -2.0), // behind
            Point3::new(1.0, 0.0, 0.0),  // Z = 0
            Point3::new(0.1, 0.05, 1.0), // (29, 42)
            Point3::new(10.0, 0.0, 1.0), // right of the image
        ];
        let got = project_points(&cam, &Isometry3::identity(), &points);
        assert_eq!(
            got,
            vec![
                PixelDepth {
                    row: 24,
                    col: 32,
                    depth: 2.0,
                    index: 0
                },
                PixelDepth {
                    row: 29,
                    col: 42,
                    depth: 1.0,
                    index: 3
                },
            ]
        );
        assert_eq!(
            visibility_mask(&cam, &Isometry3::identity(), &points),
            vec![true, false, false, true, false]
        );
        assert!(project_points(&cam, &Isometry3::identity(), &[]).is_empty());
    }
}
