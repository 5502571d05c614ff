//! Spinning multi-beam LiDAR simulation and the global map (data-formats.md §1.5, §5.5).
//!
//! An OS1-64-like scanner: 64 beams at elevations spread evenly over the vertical field of view,
//! `columns` azimuth steps per sweep at 10 Hz. Each column is fired at its own time, from the
//! platform's pose at that time (the sensor moves during a sweep); ranges get Gaussian noise.
//!
//! The global map is built as M3ED's `<seq>_global.pcd` is ([`GlobalMap`]): each sweep is
//! voxel-downsampled on its own at [`LidarConfig::voxel_m`] (FasterLIO's per-scan filter, 0.2 m,
//! applied in the LiDAR frame at the start of the sweep), moved into the map frame L0 (the LiDAR
//! frame at the first ground-truth pose, FasterLIO's world frame) and appended: the map is the
//! concatenation of every scan in sweep order, with no global downsampling, so every surface is
//! seen by tens of scans and the map's density grows with the sequence's length. Each voxel keeps
//! the measured point nearest to its centre ([`VoxelMap`], the rule of FasterLIO's incremental
//! map; the PCL `VoxelGrid` of its scan filter keeps the centroid instead), so every map point is
//! a real measurement and lies on a surface within the range noise. A positive
//! [`LidarConfig::map_voxel_m`] adds a global voxel filter over the concatenation to bound the
//! map's size; that departs from M3ED.

use std::collections::HashMap;

use nalgebra::{Isometry3, Point3, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::intersect::World;

/// Scanner parameters (data-formats.md §5.5; defaults are OS1-64-like).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarConfig {
    /// Number of beams (rows).
    pub beams: usize,
    /// Azimuth steps per sweep (columns).
    pub columns: usize,
    /// Elevation of the top beam, degrees.
    pub fov_up_deg: f64,
    /// Elevation of the bottom beam, degrees (negative is down).
    pub fov_down_deg: f64,
    /// Sweep period, µs (100 000 = 10 Hz).
    pub sweep_us: i64,
    /// Shortest kept range, m.
    pub min_range_m: f64,
    /// Longest kept range, m.
    pub max_range_m: f64,
    /// Standard deviation of the range noise, m.
    pub range_sigma_m: f64,
    /// Voxel size of the per-sweep filter, m (FasterLIO's scan filter: 0.2): each sweep keeps
    /// one point per voxel of its own LiDAR frame before it joins the map.
    pub voxel_m: f64,
    /// Voxel size of an optional global filter over the concatenated sweeps, m. 0 (the default)
    /// means none: the map is every downsampled sweep, like M3ED's `<seq>_global.pcd`. A positive
    /// value keeps one point per voxel of L0 (the one nearest the centre, ordered by voxel) to
    /// bound the map's size on long sequences; this departs from M3ED, and a value ≥ `voxel_m`
    /// gives a map about as sparse as a single grid (far sparser than M3ED's).
    pub map_voxel_m: f64,
}

impl Default for LidarConfig {
    fn default() -> Self {
        LidarConfig {
            beams: 64,
            columns: 1024,
            fov_up_deg: 16.6,
            fov_down_deg: -16.6,
            sweep_us: 100_000,
            min_range_m: 0.5,
            max_range_m: 120.0,
            range_sigma_m: 0.015,
            voxel_m: 0.2,
            map_voxel_m: 0.0,
        }
    }
}

/// One LiDAR return.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LidarPoint {
    /// Position, in the frame the containing collection states, m.
    pub p: Point3<f64>,
    /// Unit surface normal (analytic, from the primitive), same frame.
    pub normal: Vector3<f64>,
    /// Return intensity: the surface albedo · 255.
    pub intensity: f32,
}

/// Casts one sweep starting at `t_start_us`; `world_from_lidar(t_us)` gives the sensor pose at
/// any time. Returns the points in the world frame. Deterministic for (`seed`, `sweep_index`).
pub fn sweep(
    world: &World,
    config: &LidarConfig,
    world_from_lidar: &(dyn Fn(i64) -> Isometry3<f64> + Sync),
    t_start_us: i64,
    seed: u64,
    sweep_index: u64,
) -> Vec<LidarPoint> {
    let beams = config.beams.max(1);
    let elevations: Vec<f64> = (0..beams)
        .map(|b| {
            let f = if beams == 1 { 0.5 } else { b as f64 / (beams - 1) as f64 };
            (config.fov_up_deg + f * (config.fov_down_deg - config.fov_up_deg)).to_radians()
        })
        .collect();
    let noise = Normal::new(0.0, config.range_sigma_m.max(0.0)).ok().filter(|_| config.range_sigma_m > 0.0);
    let columns: Vec<Vec<LidarPoint>> = (0..config.columns)
        .into_par_iter()
        .map(|c| {
            let t_us = t_start_us + config.sweep_us * c as i64 / config.columns as i64;
            let pose = world_from_lidar(t_us);
            let origin = Point3::from(pose.translation.vector);
            let azimuth = std::f64::consts::TAU * c as f64 / config.columns as f64;
            let mut rng = Pcg64Mcg::seed_from_u64(
                seed ^ sweep_index.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (c as u64).wrapping_mul(0xD1B5_4A32_D192_ED03),
            );
            let mut out = Vec::with_capacity(beams);
            for &e in &elevations {
                let d_lidar = Vector3::new(e.cos() * azimuth.cos(), e.cos() * azimuth.sin(), e.sin());
                let d = pose.rotation * d_lidar;
                let Some(hit) = world.cast(&origin, &d, 1e-6) else { continue };
                let range = hit.s + noise.map_or(0.0, |n| n.sample(&mut rng));
                if range < config.min_range_m || range > config.max_range_m {
                    continue;
                }
                let body = &world.bodies[(hit.face_id / 8) as usize];
                out.push(LidarPoint {
                    p: origin + d * range,
                    normal: hit.normal,
                    intensity: (body.texture.albedo(hit.ab[0], hit.ab[1], 0.0) * 255.0) as f32,
                });
            }
            out
        })
        .collect();
    columns.into_iter().flatten().collect()
}

/// A voxel-downsampled point map: per voxel, the point nearest to the voxel centre.
#[derive(Clone, Debug)]
pub struct VoxelMap {
    voxel_m: f64,
    cells: HashMap<[i64; 3], (f64, LidarPoint)>,
}

impl VoxelMap {
    /// An empty map with voxels of `voxel_m` metres.
    pub fn new(voxel_m: f64) -> VoxelMap {
        VoxelMap { voxel_m, cells: HashMap::new() }
    }

    /// Adds points (already in the map frame).
    pub fn insert(&mut self, points: impl IntoIterator<Item = LidarPoint>) {
        for point in points {
            let scaled = point.p.coords / self.voxel_m;
            let key = [scaled.x.floor() as i64, scaled.y.floor() as i64, scaled.z.floor() as i64];
            let centre = Vector3::new(key[0] as f64 + 0.5, key[1] as f64 + 0.5, key[2] as f64 + 0.5) * self.voxel_m;
            let dist2 = (point.p.coords - centre).norm_squared();
            self.cells
                .entry(key)
                .and_modify(|best| {
                    if dist2 < best.0 {
                        *best = (dist2, point);
                    }
                })
                .or_insert((dist2, point));
        }
    }

    /// Number of occupied voxels.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Whether no point was kept.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// The kept points, ordered by voxel index (deterministic, unlike the hash map's order).
    pub fn points(&self) -> Vec<LidarPoint> {
        let mut cells: Vec<_> = self.cells.iter().collect();
        cells.sort_unstable_by_key(|(k, _)| **k);
        cells.into_iter().map(|(_, (_, p))| *p).collect()
    }
}

/// Voxel-downsamples one scan at `voxel_m` (the frame is the points'): per voxel, the point
/// nearest to its centre, ordered by voxel index.
pub fn voxel_downsample(points: impl IntoIterator<Item = LidarPoint>, voxel_m: f64) -> Vec<LidarPoint> {
    let mut grid = VoxelMap::new(voxel_m);
    grid.insert(points);
    grid.points()
}

/// The global map in L0, built sweep by sweep as M3ED's `<seq>_global.pcd` is (module docs).
#[derive(Clone, Debug)]
pub struct GlobalMap {
    scan_voxel_m: f64,
    store: MapStore,
}

#[derive(Clone, Debug)]
enum MapStore {
    /// `map_voxel_m` = 0: the downsampled sweeps, concatenated in order.
    Concatenated(Vec<LidarPoint>),
    /// `map_voxel_m` > 0: the global filter, applied as the sweeps arrive. The nearest-to-centre
    /// rule does not depend on the order the points come in (ties keep the earlier point), so this
    /// equals filtering the concatenation at the end, without ever holding it.
    Filtered(VoxelMap),
}

impl GlobalMap {
    /// An empty map with `config`'s per-sweep filter (`voxel_m`) and global filter (`map_voxel_m`).
    pub fn new(config: &LidarConfig) -> GlobalMap {
        let store = if config.map_voxel_m > 0.0 {
            MapStore::Filtered(VoxelMap::new(config.map_voxel_m))
        } else {
            MapStore::Concatenated(Vec::new())
        };
        GlobalMap { scan_voxel_m: config.voxel_m, store }
    }

    /// Adds one sweep: `points` in the LiDAR frame of the sweep, `map_from_lidar` that frame's
    /// pose in L0. The sweep is voxel-downsampled in its own frame, then moved into L0.
    pub fn add_sweep(&mut self, points: impl IntoIterator<Item = LidarPoint>, map_from_lidar: &Isometry3<f64>) {
        let scan = to_frame(voxel_downsample(points, self.scan_voxel_m), map_from_lidar);
        match &mut self.store {
            MapStore::Concatenated(all) => all.extend(scan),
            MapStore::Filtered(grid) => grid.insert(scan),
        }
    }

    /// Number of map points so far.
    pub fn len(&self) -> usize {
        match &self.store {
            MapStore::Concatenated(all) => all.len(),
            MapStore::Filtered(grid) => grid.len(),
        }
    }

    /// Whether the map holds no point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The map points in L0: the sweeps in order, each in voxel order (`map_voxel_m` = 0), or the
    /// global filter's points in voxel order.
    pub fn into_points(self) -> Vec<LidarPoint> {
        match self.store {
            MapStore::Concatenated(all) => all,
            MapStore::Filtered(grid) => grid.points(),
        }
    }
}

/// Moves points into another frame: `to_from_from` applied to positions and normals.
pub fn to_frame<'a>(
    points: impl IntoIterator<Item = LidarPoint> + 'a,
    to_from_from: &'a Isometry3<f64>,
) -> impl Iterator<Item = LidarPoint> + 'a {
    points.into_iter().map(move |p| LidarPoint {
        p: to_from_from * p.p,
        normal: to_from_from.rotation * p.normal,
        intensity: p.intensity,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Light, Primitive, Region, Scene};
    use crate::texture::Texture;
    use crate::trajectory::Profile;
    use nalgebra::{Translation3, UnitQuaternion};

    /// Distance from `p` to the surface of an axis-aligned box (centre `c`, half sizes `h`).
    fn box_surface_distance(p: &Point3<f64>, c: [f64; 3], h: [f64; 3]) -> f64 {
        let q: Vec<f64> = (0..3).map(|k| (p[k] - c[k]).abs() - h[k]).collect();
        let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
        let inside = q.iter().cloned().fold(f64::NEG_INFINITY, f64::max).min(0.0);
        outside + inside.abs()
    }

    fn point(x: f64, y: f64, z: f64) -> LidarPoint {
        LidarPoint { p: Point3::new(x, y, z), normal: Vector3::z(), intensity: (x * 10.0) as f32 }
    }

    #[test]
    fn global_map_concatenates_per_sweep_grids_and_filters_on_request() {
        let mut rng = Pcg64Mcg::seed_from_u64(5);
        let uniform = rand_distr::Uniform::new(-1.0, 1.0).unwrap();
        let mut u = || uniform.sample(&mut rng);
        let sweeps: Vec<Vec<LidarPoint>> = (0..3).map(|_| (0..3000).map(|_| point(u(), u(), 0.3 * u())).collect()).collect();
        let poses: Vec<Isometry3<f64>> = (0..3)
            .map(|k| {
                let k = k as f64;
                Isometry3::from_parts(Translation3::new(0.13 * k, -0.07 * k, 0.0), UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3 * k))
            })
            .collect();
        let config = LidarConfig { voxel_m: 0.2, ..LidarConfig::default() };
        let mut map = GlobalMap::new(&config);
        let mut expected = Vec::new();
        for (points, pose) in sweeps.iter().zip(&poses) {
            // Downsampled in the sweep's own frame, then moved: not the same as a grid in the map frame.
            let mut grid = VoxelMap::new(0.2);
            grid.insert(points.iter().copied());
            expected.extend(grid.points().into_iter().map(|p| LidarPoint { p: pose * p.p, normal: pose.rotation * p.normal, ..p }));
            map.add_sweep(points.iter().copied(), pose);
        }
        assert_eq!(map.len(), expected.len());
        let concatenated = map.into_points();
        assert_eq!(concatenated, expected);
        // One grid over the whole map would keep far fewer points.
        assert!(voxel_downsample(expected.iter().copied(), 0.2).len() * 2 < expected.len());
        // The global filter, applied as the sweeps arrive, equals filtering the concatenation.
        let config = LidarConfig { map_voxel_m: 0.05, ..config };
        let mut filtered = GlobalMap::new(&config);
        for (points, pose) in sweeps.iter().zip(&poses) {
            filtered.add_sweep(points.iter().copied(), pose);
        }
        let filtered = filtered.into_points();
        assert_eq!(filtered, voxel_downsample(expected.iter().copied(), 0.05));
        assert!(filtered.len() < expected.len());
    }

    #[test]
    fn map_of_a_box_scene_lies_on_the_faces() {
        // A room (the inside of a 10 × 8 × 4 m box) with a 1 m crate in it.
        let room = ([0.0, 0.0, 2.0], [5.0, 4.0, 2.0]);
        let crate_box = ([2.5, 1.0, 0.5], [0.5, 0.5, 0.5]);
        let grey = Texture::Uniform { albedo: 0.5 };
        let scene = Scene {
            name: "boxes".into(),
            profile: Profile::Handheld,
            light: Light { direction: [0.0, 0.0, 1.0], ambient: 0.5 },
            region: Region { min: [0.0; 3], max: [0.0; 3], look_at: [1.0, 0.0, 0.0] },
            primitives: [room, crate_box]
                .iter()
                .map(|(c, h)| Primitive::Box { center: *c, size: h.map(|v| 2.0 * v), rotation_deg: [0.0; 3], texture: grey.clone() })
                .collect(),
        };
        scene.validate(std::path::Path::new("boxes")).unwrap();
        let world = World::new(&scene);
        // The sensor moves 1 m/s along x and turns at 0.5 rad/s: the motion matters.
        let pose = |t_us: i64| {
            let t = t_us as f64 * 1e-6;
            Isometry3::from_parts(Translation3::new(-1.0 + t, 0.2, 1.5), UnitQuaternion::from_euler_angles(0.02, 0.05, 0.5 * t))
        };
        let config = LidarConfig { columns: 256, range_sigma_m: 0.01, ..LidarConfig::default() };
        let lidar0_from_world = pose(0).inverse();
        let mut map = GlobalMap::new(&config);
        for k in 0..3 {
            let t_us = k * config.sweep_us;
            let pts = sweep(&world, &config, &pose, t_us, 11, k as u64);
            assert!(pts.len() > 256 * 40, "sweep {k}: only {} returns", pts.len());
            let before = map.len();
            map.add_sweep(to_frame(pts, &pose(t_us).inverse()), &(lidar0_from_world * pose(t_us)));
            assert!(map.len() - before > 1000, "sweep {k} added only {} points", map.len() - before);
        }
        let world_from_lidar0 = pose(0);
        let mut on_crate = 0;
        for point in map.into_points() {
            let p_world = world_from_lidar0 * point.p;
            let d = box_surface_distance(&p_world, room.0, room.1).min(box_surface_distance(&p_world, crate_box.0, crate_box.1));
            // 5 σ of the range noise: the noise is along the beam, at most σ·(range error) off the face.
            assert!(d < 0.05, "map point {p_world} is {d} m from every face");
            if box_surface_distance(&p_world, crate_box.0, crate_box.1) < 0.05 {
                on_crate += 1;
            }
        }
        assert!(on_crate > 5, "the crate is missing from the map");
        // Same seed, same map.
        let again = sweep(&world, &config, &pose, 0, 11, 0);
        let first = sweep(&world, &config, &pose, 0, 11, 0);
        assert_eq!(again, first);
    }
}
