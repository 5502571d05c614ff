//! Synthetic point maps for benchmarks and tests: seeded, plain data.

use lear_geom::PinholeCamera;
use nalgebra::Point3;
use rand::{Rng, RngExt};

/// `n` points spread uniformly over the image of `camera` at depths uniform in
/// [`near`, `far`) metres, in the camera frame: every point is visible, several share a pixel,
/// and far points show through near ones, which gives the z-buffer and the occlusion filter a
/// LiDAR-like workload (the depth benchmark of architecture.md §4 uses 1 M points at 640×360).
pub fn frustum_points<R: Rng + ?Sized>(
    camera: &PinholeCamera,
    n: usize,
    near: f32,
    far: f32,
    rng: &mut R,
) -> Vec<Point3<f32>> {
    (0..n)
        .map(|_| {
            let u = rng.random_range(0.1..camera.width as f64);
            let v = rng.random_range(0.1..camera.height as f64);
            let z = rng.random_range(near..far) as f64;
            let p = camera.backproject_continuous(u, v, z);
            Point3::new(p.x as f32, p.y as f32, p.z as f32)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn points_are_visible_and_seeded() {
        let cam = PinholeCamera::new(500.0, 500.0, 320.0, 180.0, 640, 360);
        let a = frustum_points(
            &cam,
            1000,
            2.0,
            80.0,
            &mut rand_pcg::Pcg64::seed_from_u64(1),
        );
        let b = frustum_points(
            &cam,
            1000,
            2.0,
            80.0,
            &mut rand_pcg::Pcg64::seed_from_u64(1),
        );
        assert_eq!(a, b);
        let iso = nalgebra::Isometry3::identity();
        // f32 rounding can push a point at the very border out; nearly all stay visible.
        assert!(crate::projection::project_points(&cam, &iso, &a).len() >= 995);
        assert!(a.iter().all(|p| (2.0..80.0).contains(&p.z)));
    }
}
