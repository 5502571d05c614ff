//! Ray-cast rendering of intensity and depth (data-formats.md §5.4).
//!
//! One ray per pixel centre, pixel (col, row) centred on the continuous position (col, row): the
//! convention of calibrated cameras (OpenCV, Kalibr), in which M3ED's intrinsics are given, so
//! that a simulated sequence's intrinsics mean what a recorded one's do. A point the official
//! code projects is then stored at ⌊u⌋ (lear-reference.md §0) while the camera sees it at
//! round(u), as on M3ED; and the official mirror's exact principal point is W − 1 − cx
//! (lear-reference §11.2 item 6), as the augmentation's default assumes.
//!
//! Textures are box-filtered over the pixel's footprint, and pixels whose neighbourhood contains
//! another face (silhouettes, box edges) are re-rendered with N×N rays, so moving edges change
//! intensity smoothly and the event simulator sees no aliasing. Work is split into rows with
//! rayon; each 16×16 tile casts only against the bodies whose hull projects onto it.

use lear_geom::PinholeCamera;
use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;

use crate::intersect::World;

/// Side of the square screen tiles used for culling, pixels.
const TILE: usize = 16;
/// Face id of a pixel whose centre ray hits nothing.
const MISS: u32 = u32::MAX;
/// Rays closer than this to the camera are ignored, m.
const NEAR_M: f64 = 1e-3;

/// Rendering options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Rays per pixel along each axis at face boundaries (1 disables supersampling).
    pub edge_supersample: usize,
    /// Intensity where rays hit nothing (sky), in [0, 1].
    pub background: f64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions { edge_supersample: 3, background: 0.7 }
    }
}

/// A rendered frame, row-major (`[row * width + col]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Linear intensity in [0, 1].
    pub intensity: Vec<f32>,
    /// Depth = camera-frame z of the centre ray's hit, m; `+inf` where nothing is hit (M3ED).
    pub depth: Vec<f32>,
}

/// A renderer for one camera: the camera-frame ray of every pixel centre is computed once.
#[derive(Clone, Debug)]
pub struct Renderer {
    camera: PinholeCamera,
    options: RenderOptions,
    /// Unit ray direction per pixel centre, camera frame.
    rays_cam: Vec<Vector3<f64>>,
}

impl Renderer {
    /// A renderer for `camera` (ideal pinhole, no distortion).
    pub fn new(camera: &PinholeCamera, options: RenderOptions) -> Renderer {
        let (w, h) = (camera.width, camera.height);
        let mut rays_cam = Vec::with_capacity(w * h);
        for row in 0..h {
            for col in 0..w {
                rays_cam.push(ray_through(camera, col as f64, row as f64));
            }
        }
        Renderer { camera: *camera, options, rays_cam }
    }

    /// The camera this renderer was built for.
    pub fn camera(&self) -> &PinholeCamera {
        &self.camera
    }

    /// Renders `world` seen from `world_from_cam`.
    pub fn render(&self, world: &World, world_from_cam: &Isometry3<f64>) -> Frame {
        let cam = &self.camera;
        let (w, h) = (cam.width, cam.height);
        let tiles = self.tile_candidates(world, world_from_cam);
        let tiles_x = w.div_ceil(TILE);
        let origin = Point3::from(world_from_cam.translation.vector);
        // A matrix rotates the per-pixel rays faster than the quaternion.
        let rotation = world_from_cam.rotation.to_rotation_matrix();
        let mut intensity = vec![0f32; w * h];
        let mut depth = vec![f32::INFINITY; w * h];
        let mut faces = vec![MISS; w * h];
        // Pass 1: the centre ray of every pixel.
        intensity
            .par_chunks_mut(w)
            .zip(depth.par_chunks_mut(w))
            .zip(faces.par_chunks_mut(w))
            .enumerate()
            .for_each(|(row, ((irow, drow), frow))| {
                for col in 0..w {
                    let d_cam = &self.rays_cam[row * w + col];
                    let d = rotation * d_cam;
                    let ids = &tiles[(row / TILE) * tiles_x + col / TILE];
                    match world.cast_sorted(ids, &origin, &d, NEAR_M) {
                        Some(hit) => {
                            let footprint = hit.s * d_cam.z / (cam.fx * hit.cos_incidence.max(0.1));
                            irow[col] = world.shade(&hit, footprint) as f32;
                            drow[col] = (hit.s * d_cam.z) as f32;
                            frow[col] = hit.face_id;
                        }
                        None => irow[col] = self.options.background as f32,
                    }
                }
            });
        // Pass 2: supersample the intensity where a neighbour shows another face.
        let n = self.options.edge_supersample;
        if n > 1 {
            let faces = &faces;
            intensity.par_chunks_mut(w).enumerate().for_each(|(row, irow)| {
                for col in 0..w {
                    let f = faces[row * w + col];
                    let r0 = row.saturating_sub(1);
                    let c0 = col.saturating_sub(1);
                    let edge = (r0..(row + 2).min(h)).any(|r| (c0..(col + 2).min(w)).any(|c| faces[r * w + c] != f));
                    if !edge {
                        continue;
                    }
                    let ids = &tiles[(row / TILE) * tiles_x + col / TILE];
                    let mut sum = 0.0;
                    for i in 0..n {
                        for j in 0..n {
                            // The footprint [col − ½, col + ½) × [row − ½, row + ½).
                            let u = col as f64 - 0.5 + (j as f64 + 0.5) / n as f64;
                            let v = row as f64 - 0.5 + (i as f64 + 0.5) / n as f64;
                            let d_cam = ray_through(cam, u, v);
                            let d = rotation * d_cam;
                            sum += match world.cast_sorted(ids, &origin, &d, NEAR_M) {
                                Some(hit) => {
                                    let footprint = hit.s * d_cam.z / (cam.fx * n as f64 * hit.cos_incidence.max(0.1));
                                    world.shade(&hit, footprint)
                                }
                                None => self.options.background,
                            };
                        }
                    }
                    irow[col] = (sum / (n * n) as f64) as f32;
                }
            });
        }
        Frame { width: w, height: h, intensity, depth }
    }

    /// For every tile, the bodies that may be hit by a ray through it: infinite planes, and bodies
    /// whose hull, clipped to the near plane, projects onto the tile (with a pixel's margin).
    fn tile_candidates(&self, world: &World, world_from_cam: &Isometry3<f64>) -> Vec<Vec<(f64, u32)>> {
        let cam = &self.camera;
        let (tiles_x, tiles_y) = (cam.width.div_ceil(TILE), cam.height.div_ceil(TILE));
        let mut tiles = vec![Vec::new(); tiles_x * tiles_y];
        let cam_from_world = world_from_cam.inverse();
        let full = [0.0, cam.width as f64, 0.0, cam.height as f64];
        for (id, body) in world.bodies.iter().enumerate() {
            let id = id as u32;
            let (rect, z_min) = match &body.hull {
                None => (Some(full), f64::NEG_INFINITY),
                Some(hull) => {
                    let corners: Vec<Point3<f64>> = hull.iter().map(|p| cam_from_world * p).collect();
                    let z_min = corners.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
                    (screen_bounds(cam, &corners), z_min)
                }
            };
            let Some([u0, u1, v0, v1]) = rect else { continue };
            let tile_range = |a: f64, b: f64, n: usize| {
                let first = ((a - 1.0) / TILE as f64).floor().max(0.0) as usize;
                let last = (((b + 1.0) / TILE as f64).floor().max(-1.0) as i64).min(n as i64 - 1);
                first..(last + 1).max(0) as usize
            };
            for ty in tile_range(v0, v1, tiles_y) {
                for tx in tile_range(u0, u1, tiles_x) {
                    tiles[ty * tiles_x + tx].push((z_min, id));
                }
            }
        }
        // Nearest-first, for the early exit of `World::cast_sorted`; ties keep scene order.
        for list in &mut tiles {
            list.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        }
        tiles
    }
}

/// Bounding box `[u0, u1, v0, v1]` (pixels) of the projection of a convex hull given by its
/// corners in the camera frame (see [`crate::intersect::Body::hull`]), after clipping it to
/// z ≥ `NEAR_M`: the front corners plus the points where edges cross the near plane. `None` if
/// the hull is entirely behind the camera.
fn screen_bounds(cam: &PinholeCamera, corners: &[Point3<f64>]) -> Option<[f64; 4]> {
    let mut b = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
    let mut add = |p: &Point3<f64>| {
        let (u, v) = (cam.cx + cam.fx * p.x / p.z, cam.cy + cam.fy * p.y / p.z);
        b = [b[0].min(u), b[1].max(u), b[2].min(v), b[3].max(v)];
    };
    let mut any = false;
    for (i, p) in corners.iter().enumerate() {
        if p.z >= NEAR_M {
            add(p);
            any = true;
        }
        // Edges join corners whose indices differ in one bit; visit each once (j > i).
        let mut bit = 1;
        while bit < corners.len() {
            let j = i ^ bit;
            if j > i {
                let q = &corners[j];
                if (p.z - NEAR_M) * (q.z - NEAR_M) < 0.0 {
                    let f = (NEAR_M - p.z) / (q.z - p.z);
                    add(&(p + (q - p) * f));
                }
            }
            bit <<= 1;
        }
    }
    // An edge can only cross the near plane if one of its corners is in front.
    any.then_some(b)
}

/// Unit camera-frame direction through the continuous pixel position (u, v).
fn ray_through(cam: &PinholeCamera, u: f64, v: f64) -> Vector3<f64> {
    cam.backproject_continuous(u, v, 1.0).coords.normalize()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Light, Primitive, Region, Scene};
    use crate::texture::Texture;
    use crate::trajectory::Profile;
    use nalgebra::{Translation3, UnitQuaternion};

    fn scene(primitives: Vec<Primitive>) -> World {
        let s = Scene {
            name: "t".into(),
            profile: Profile::Handheld,
            light: Light { direction: [0.0, 0.0, 1.0], ambient: 1.0 },
            region: Region { min: [0.0; 3], max: [0.0; 3], look_at: [1.0, 0.0, 0.0] },
            primitives,
        };
        s.validate(std::path::Path::new("t")).unwrap();
        World::new(&s)
    }

    #[test]
    fn plane_depth_matches_the_analytic_value() {
        // A tilted plane n·X = d in the world; the camera sits at the origin, rotated a little.
        let n = Vector3::new(0.2, -0.3, 1.0).normalize();
        let d = 4.0;
        let world = scene(vec![Primitive::Plane {
            point: (n * d).into(),
            normal: n.into(),
            texture: Texture::Checkers { size: 0.25, albedo_a: 0.9, albedo_b: 0.1 },
        }]);
        let cam = PinholeCamera::new(140.0, 140.0, 80.0, 60.0, 160, 120);
        let renderer = Renderer::new(&cam, RenderOptions::default());
        let world_from_cam =
            Isometry3::from_parts(Translation3::new(0.3, -0.2, 0.5), UnitQuaternion::from_euler_angles(0.05, -0.1, 0.2));
        let frame = renderer.render(&world, &world_from_cam);
        // Analytic depth: the ray o + s·d_W meets n·X = d at s = (d − n·o)/(n·d_W); z = s·d_C.z.
        let o = world_from_cam.translation.vector;
        let mut worst: f64 = 0.0;
        for row in 0..120 {
            for col in 0..160 {
                let d_cam = cam.backproject_continuous(col as f64, row as f64, 1.0).coords.normalize();
                let d_world = world_from_cam.rotation * d_cam;
                let s = (d - n.dot(&o)) / n.dot(&d_world);
                let z = s * d_cam.z;
                let rendered = f64::from(frame.depth[row * 160 + col]);
                worst = worst.max((rendered - z).abs() / z);
            }
        }
        // f32 storage: relative error ~1e-7.
        assert!(worst < 1e-6, "worst relative depth error {worst}");
        // The checkerboard is there: both albedos appear.
        let (lo, hi) = frame.intensity.iter().fold((1f32, 0f32), |(a, b), &v| (a.min(v), b.max(v)));
        assert!(lo < 0.2 && hi > 0.8, "{lo} {hi}");
    }

    #[test]
    fn miss_is_infinite_and_culling_keeps_hits() {
        let world = scene(vec![Primitive::Box {
            center: [0.0, 0.0, 5.0],
            size: [1.0, 1.0, 1.0],
            rotation_deg: [0.0; 3],
            texture: Texture::Uniform { albedo: 0.5 },
        }]);
        let cam = PinholeCamera::new(100.0, 100.0, 39.9, 30.0, 80, 60);
        let frame = Renderer::new(&cam, RenderOptions::default()).render(&world, &Isometry3::identity());
        // The front face at z = 4.5 spans u in 39.9 ± 100·0.5/4.5 = [28.79, 51.01]; pixel 29 is
        // centred on u = 29.
        assert_eq!(frame.depth[30 * 80 + 40], 4.5);
        assert!(frame.depth[30 * 80 + 5].is_infinite());
        assert_eq!(frame.depth[30 * 80 + 29], 4.5);
        assert!(frame.depth[30 * 80 + 28].is_infinite());
        // The edge pixel 29 is supersampled 3×3 over [28.5, 29.5): one column of sub-rays
        // (u = 28.67) misses, so it is 1/3 background 0.7 and 2/3 albedo 0.5.
        let edge = frame.intensity[30 * 80 + 29];
        assert!((edge - (0.7 / 3.0 + 0.5 * 2.0 / 3.0)).abs() < 1e-6, "{edge}");
    }
}
