//! The local map of one GT pose (`tools/m3ed/map2pc.py`, lear-reference.md §7.1): the global
//! map moved into the LiDAR frame at that pose, cropped to a box in front of it, then moved
//! into the camera.
//!
//! The crop is evaluated on a bucketed copy of the map, so a frame touches the buckets near
//! the box instead of every map point: buckets whose bounding sphere misses the box are skipped
//! whole, the others are tested point by point, and the points kept are exactly those of the
//! official per-point test, in map order.

use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};

/// The crop box of §7.1, in the LiDAR frame at the GT pose (x forward, y left, z up; no z
/// limit and no field-of-view test, as in the official tool).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MapRange {
    /// `-1 < x < 10`, `-5 < y < 5` m: the active code, indoor scenes (`--max_depth 10`).
    Indoor,
    /// `-1 < x < 100`, `-25 < y < 25` m: the outdoor scenes (`--max_depth 100`).
    Outdoor,
}

impl MapRange {
    /// (x_min, x_max, y_max) of the box, metres; the y range is symmetric.
    pub fn bounds(self) -> (f64, f64, f64) {
        match self {
            MapRange::Indoor => (-1.0, 10.0, 5.0),
            MapRange::Outdoor => (-1.0, 100.0, 25.0),
        }
    }

    /// The depth normalisation the official scripts pair with this range (§7.1): 10 m or 100 m.
    pub fn max_depth_m(self) -> f32 {
        match self {
            MapRange::Indoor => 10.0,
            MapRange::Outdoor => 100.0,
        }
    }

    fn contains(self, p: &Point3<f64>) -> bool {
        let (x0, x1, y1) = self.bounds();
        p.x > x0 && p.x < x1 && p.y > -y1 && p.y < y1
    }
}

impl std::str::FromStr for MapRange {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "indoor" => Ok(MapRange::Indoor),
            "outdoor" => Ok(MapRange::Outdoor),
            other => Err(format!("range `{other}`: expected `indoor` or `outdoor`")),
        }
    }
}

/// Side of a bucket, metres: small against the boxes, large against the point spacing.
const BUCKET_M: f32 = 2.0;

/// The global map (frame L0) grouped into cubic buckets, each holding its points' indices in
/// map order.
pub struct BucketedMap {
    points: Vec<Point3<f32>>,
    /// (bucket centre in L0, indices of its points in ascending order).
    buckets: Vec<(Point3<f64>, Vec<u32>)>,
}

impl BucketedMap {
    /// Buckets `points` (L0, metres). Points beyond ±2³⁰ buckets are not expected in a map.
    pub fn new(points: Vec<Point3<f32>>) -> Self {
        let mut keyed: Vec<([i32; 3], u32)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| ([0, 1, 2].map(|k| (p[k] / BUCKET_M).floor() as i32), i as u32))
            .collect();
        keyed.sort_unstable();
        let mut buckets: Vec<(Point3<f64>, Vec<u32>)> = Vec::new();
        let mut last: Option<[i32; 3]> = None;
        for (key, i) in keyed {
            if last != Some(key) {
                let c = key.map(|k| (k as f64 + 0.5) * BUCKET_M as f64);
                buckets.push((Point3::new(c[0], c[1], c[2]), Vec::new()));
                last = Some(key);
            }
            buckets.last_mut().expect("just pushed").1.push(i);
        }
        BucketedMap { points, buckets }
    }

    /// The map points, L0.
    pub fn points(&self) -> &[Point3<f32>] {
        &self.points
    }

    /// The local map at one pose: every map point X with `lidar_from_map · X` inside `range`,
    /// returned as `cam_from_lidar · lidar_from_map · X` (camera frame, metres, f32), in map
    /// order (§7.1 steps 1–3).
    pub fn local_map(&self, lidar_from_map: &Isometry3<f64>, cam_from_lidar: &Isometry3<f64>, range: MapRange) -> Vec<Point3<f32>> {
        let (x0, x1, y1) = range.bounds();
        // Half the bucket diagonal, plus a margin for the f32 rounding of the bucket keys.
        let reach = (BUCKET_M as f64) * 3f64.sqrt() / 2.0 + 1e-3;
        let mut kept: Vec<u32> = Vec::new();
        for (centre, members) in &self.buckets {
            let c = lidar_from_map * centre;
            if c.x <= x0 - reach || c.x >= x1 + reach || c.y <= -y1 - reach || c.y >= y1 + reach {
                continue;
            }
            let inside = c.x - reach > x0 && c.x + reach < x1 && c.y - reach > -y1 && c.y + reach < y1;
            for &i in members {
                if inside || range.contains(&(lidar_from_map * self.points[i as usize].cast::<f64>())) {
                    kept.push(i);
                }
            }
        }
        kept.sort_unstable();
        let cam_from_map = cam_from_lidar * lidar_from_map;
        kept.into_iter()
            .map(|i| {
                let p = cam_from_map * self.points[i as usize].cast::<f64>();
                Point3::new(p.x as f32, p.y as f32, p.z as f32)
            })
            .collect()
    }
}

/// The same crop without buckets: the official per-point loop (tests and reference).
pub fn local_map_naive(
    map: &[Point3<f32>],
    lidar_from_map: &Isometry3<f64>,
    cam_from_lidar: &Isometry3<f64>,
    range: MapRange,
) -> Vec<Point3<f32>> {
    map.iter()
        .map(|p| lidar_from_map * p.cast::<f64>())
        .filter(|p| range.contains(p))
        .map(|p| {
            let q = cam_from_lidar * p;
            Point3::new(q.x as f32, q.y as f32, q.z as f32)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use rand::{RngExt, SeedableRng};

    fn cloud(n: usize, seed: u64) -> Vec<Point3<f32>> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        (0..n)
            .map(|_| Point3::new(rng.random_range(-40.0..40.0), rng.random_range(-40.0..40.0), rng.random_range(-5.0..5.0)))
            .collect()
    }

    /// The bucketed crop keeps exactly the points of the per-point loop, in the same order,
    /// for rotated and translated poses and both ranges.
    #[test]
    fn bucketed_crop_equals_the_per_point_crop() {
        let map = cloud(20_000, 1);
        let bucketed = BucketedMap::new(map.clone());
        let cam_from_lidar = Isometry3::from_parts(
            Translation3::new(0.02, -0.08, -0.05),
            UnitQuaternion::from_euler_angles(-std::f64::consts::FRAC_PI_2, 0.0, -std::f64::consts::FRAC_PI_2),
        );
        for (k, range) in [MapRange::Indoor, MapRange::Outdoor, MapRange::Indoor].into_iter().enumerate() {
            let lidar_from_map = Isometry3::from_parts(
                Translation3::new(3.0 * k as f64, -2.0, 0.5),
                UnitQuaternion::from_euler_angles(0.1 * k as f64, -0.05, 0.7 * k as f64 + 0.3),
            );
            let a = bucketed.local_map(&lidar_from_map, &cam_from_lidar, range);
            let b = local_map_naive(&map, &lidar_from_map, &cam_from_lidar, range);
            assert!(!a.is_empty());
            assert_eq!(a, b, "range {range:?}, pose {k}");
        }
    }

    #[test]
    fn box_edges_are_exclusive() {
        let map = vec![
            Point3::new(-1.0, 0.0, 0.0),
            Point3::new(-0.99, 0.0, 0.0),
            Point3::new(9.99, 4.99, 30.0),
            Point3::new(10.0, 0.0, 0.0),
            Point3::new(5.0, -5.0, 0.0),
        ];
        let kept = BucketedMap::new(map).local_map(&Isometry3::identity(), &Isometry3::identity(), MapRange::Indoor);
        assert_eq!(kept, vec![Point3::new(-0.99, 0.0, 0.0), Point3::new(9.99, 4.99, 30.0)]);
    }
}
