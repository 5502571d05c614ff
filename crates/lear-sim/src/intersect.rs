//! Ray–primitive intersection over a validated [`Scene`] (data-formats.md §5.4).
//!
//! [`World`] precomputes each primitive's frame, inverse rotation and hull corners once;
//! the renderer and the LiDAR simulator then cast rays against it. All in the world frame `W`.

use nalgebra::{Point3, Rotation3, Unit, Vector3};

use crate::scene::{Primitive, Scene};
use crate::texture::Texture;

/// The nearest intersection of a ray with the world.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// Ray parameter: distance along the unit direction, m.
    pub s: f64,
    /// Unit surface normal facing the ray origin, world frame.
    pub normal: Vector3<f64>,
    /// Surface coordinates of the hit on its face, m.
    pub ab: [f64; 2],
    /// Identifier of the face: primitive index · 8 + face number (0–5 box faces, 0–2 cylinder
    /// side and caps, 0 planes and rectangles). Changes where a depth or shading edge is.
    pub face_id: u32,
    /// Cosine of the incidence angle, |normal · direction| in (0, 1].
    pub cos_incidence: f64,
}

/// How a primitive intersects rays, in its own precomputed frame.
#[derive(Clone, Debug)]
enum Shape {
    Plane { origin: Point3<f64>, n: Vector3<f64>, ea: Vector3<f64>, eb: Vector3<f64> },
    Rect { center: Point3<f64>, n: Vector3<f64>, ea: Vector3<f64>, eb: Vector3<f64>, half: [f64; 2] },
    Cuboid { center: Point3<f64>, local_from_world: Rotation3<f64>, half: Vector3<f64> },
    Cylinder { base: Point3<f64>, local_from_world: Rotation3<f64>, radius: f64, height: f64 },
}

/// One primitive ready for ray casting.
#[derive(Clone, Debug)]
pub struct Body {
    shape: Shape,
    /// The albedo pattern.
    pub texture: Texture,
    /// Corners of a convex hull of the body, world frame: 4 (rectangles) or 8 (boxes, and the
    /// oriented bounding box of cylinders), indexed so that corners whose indices differ in one
    /// bit share an edge. `None` for infinite planes.
    pub hull: Option<Vec<Point3<f64>>>,
}

/// A scene compiled for ray casting.
#[derive(Clone, Debug)]
pub struct World {
    /// The primitives, in scene order.
    pub bodies: Vec<Body>,
    /// Unit direction towards the light.
    pub light: Vector3<f64>,
    /// Ambient fraction in [0, 1].
    pub ambient: f64,
}

/// Two unit vectors completing `n` to a right-handed orthonormal basis (deterministic).
fn basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if n.z.abs() < 0.9 { Vector3::z() } else { Vector3::x() };
    let ea = helper.cross(n).normalize();
    let eb = n.cross(&ea);
    (ea, eb)
}

/// The 2^k corners `centre ± axes[0] ± axes[1] …`; bit i of the index selects the sign of axis i.
fn corners(centre: &Point3<f64>, axes: &[Vector3<f64>]) -> Vec<Point3<f64>> {
    (0..1usize << axes.len())
        .map(|i| axes.iter().enumerate().fold(*centre, |p, (k, a)| if i >> k & 1 == 1 { p + a } else { p - a }))
        .collect()
}

impl World {
    /// Compiles a validated scene (call [`Scene::validate`] first; unvalidated zero vectors
    /// would give NaN frames).
    pub fn new(scene: &Scene) -> World {
        let bodies = scene
            .primitives
            .iter()
            .map(|p| {
                let (shape, hull) = match p {
                    Primitive::Plane { point, normal, .. } => {
                        let n = Vector3::from(*normal).normalize();
                        let (ea, eb) = basis(&n);
                        (Shape::Plane { origin: Point3::from(*point), n, ea, eb }, None)
                    }
                    Primitive::Rect { center, axis_a, axis_b, size, .. } => {
                        let ea = Vector3::from(*axis_a).normalize();
                        let b = Vector3::from(*axis_b);
                        let eb = (b - ea * ea.dot(&b)).normalize();
                        let n = ea.cross(&eb);
                        let half = [0.5 * size[0], 0.5 * size[1]];
                        let c = Point3::from(*center);
                        let hull = corners(&c, &[ea * half[0], eb * half[1]]);
                        (Shape::Rect { center: c, n, ea, eb, half }, Some(hull))
                    }
                    Primitive::Box { center, size, rotation_deg, .. } => {
                        let [rx, ry, rz] = rotation_deg.map(f64::to_radians);
                        let world_from_local = Rotation3::from_axis_angle(&Vector3::z_axis(), rz)
                            * Rotation3::from_axis_angle(&Vector3::y_axis(), ry)
                            * Rotation3::from_axis_angle(&Vector3::x_axis(), rx);
                        let half = Vector3::from(*size) * 0.5;
                        let c = Point3::from(*center);
                        let m = world_from_local.matrix();
                        let hull = corners(&c, &[m.column(0) * half.x, m.column(1) * half.y, m.column(2) * half.z]);
                        (Shape::Cuboid { center: c, local_from_world: world_from_local.inverse(), half }, Some(hull))
                    }
                    Primitive::Cylinder { base, axis, radius, height, .. } => {
                        let axis = Unit::new_normalize(Vector3::from(*axis));
                        let world_from_local = Rotation3::rotation_between(&Vector3::z(), &axis)
                            .unwrap_or_else(|| Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
                        let b = Point3::from(*base);
                        let centre = b + axis.into_inner() * (0.5 * height);
                        let m = world_from_local.matrix();
                        let hull = corners(&centre, &[m.column(0) * *radius, m.column(1) * *radius, m.column(2) * (0.5 * height)]);
                        let shape = Shape::Cylinder { base: b, local_from_world: world_from_local.inverse(), radius: *radius, height: *height };
                        (shape, Some(hull))
                    }
                };
                Body { shape, texture: p.texture().clone(), hull }
            })
            .collect();
        World {
            bodies,
            light: Vector3::from(scene.light.direction).normalize(),
            ambient: scene.light.ambient,
        }
    }

    /// Nearest hit over all bodies with `s` in (`s_min`, ∞); `d` must be a unit vector.
    pub fn cast(&self, o: &Point3<f64>, d: &Vector3<f64>, s_min: f64) -> Option<Hit> {
        self.cast_among(0..self.bodies.len() as u32, o, d, s_min)
    }

    /// Nearest hit over the listed body indices only (the renderer's per-tile candidates).
    pub fn cast_among(&self, ids: impl IntoIterator<Item = u32>, o: &Point3<f64>, d: &Vector3<f64>, s_min: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for id in ids {
            let s_max = best.as_ref().map_or(f64::INFINITY, |h| h.s);
            if let Some(h) = self.bodies[id as usize].intersect(id, o, d, s_min, s_max) {
                best = Some(h);
            }
        }
        best
    }

    /// Nearest hit over candidates `(z_min, id)` sorted by `z_min`, a lower bound on the camera
    /// depth of any point of body `id`. The ray's parameter s is at least its depth (a unit ray
    /// has d.z ≤ 1), so once the best hit is nearer than the next candidate's `z_min` no later
    /// candidate can win and the search stops.
    pub fn cast_sorted(&self, candidates: &[(f64, u32)], o: &Point3<f64>, d: &Vector3<f64>, s_min: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for &(z_min, id) in candidates {
            let s_max = best.as_ref().map_or(f64::INFINITY, |h| h.s);
            if s_max <= z_min {
                break;
            }
            if let Some(h) = self.bodies[id as usize].intersect(id, o, d, s_min, s_max) {
                best = Some(h);
            }
        }
        best
    }

    /// Shaded intensity of a hit: albedo (box-filtered over footprint `w` m) times the
    /// Lambert + ambient term, in [0, 1].
    pub fn shade(&self, hit: &Hit, w: f64) -> f64 {
        let body = &self.bodies[(hit.face_id / 8) as usize];
        let albedo = body.texture.albedo(hit.ab[0], hit.ab[1], w);
        let lambert = hit.normal.dot(&self.light).max(0.0);
        albedo * (self.ambient + (1.0 - self.ambient) * lambert)
    }
}

impl Body {
    /// Intersection with `s` in (`s_min`, `s_max`), or `None`.
    fn intersect(&self, id: u32, o: &Point3<f64>, d: &Vector3<f64>, s_min: f64, s_max: f64) -> Option<Hit> {
        let make = |s: f64, n: Vector3<f64>, ab: [f64; 2], face: u32| {
            let cos = n.dot(d);
            let n = if cos > 0.0 { -n } else { n };
            Hit { s, normal: n, ab, face_id: id * 8 + face, cos_incidence: cos.abs().max(1e-6) }
        };
        match &self.shape {
            Shape::Plane { origin, n, ea, eb } => {
                let denom = n.dot(d);
                if denom.abs() < 1e-12 {
                    return None;
                }
                let s = (origin - o).dot(n) / denom;
                if s <= s_min || s >= s_max {
                    return None;
                }
                let rel = o + d * s - origin;
                Some(make(s, *n, [rel.dot(ea), rel.dot(eb)], 0))
            }
            Shape::Rect { center, n, ea, eb, half } => {
                let denom = n.dot(d);
                if denom.abs() < 1e-12 {
                    return None;
                }
                let s = (center - o).dot(n) / denom;
                if s <= s_min || s >= s_max {
                    return None;
                }
                let rel = o + d * s - center;
                let (a, b) = (rel.dot(ea), rel.dot(eb));
                if a.abs() > half[0] || b.abs() > half[1] {
                    return None;
                }
                Some(make(s, *n, [a + half[0], b + half[1]], 0))
            }
            Shape::Cuboid { center, local_from_world, half } => {
                let ol = local_from_world * (o - center);
                let dl = local_from_world * d;
                // Slab method, remembering which axis bounds the entry and the exit.
                let (mut t_enter, mut t_exit) = (f64::NEG_INFINITY, f64::INFINITY);
                let (mut axis_enter, mut axis_exit) = (0usize, 0usize);
                for k in 0..3 {
                    if dl[k].abs() < 1e-15 {
                        if ol[k].abs() > half[k] {
                            return None;
                        }
                        continue;
                    }
                    let inv = 1.0 / dl[k];
                    let (t0, t1) = {
                        let a = (-half[k] - ol[k]) * inv;
                        let b = (half[k] - ol[k]) * inv;
                        if a < b { (a, b) } else { (b, a) }
                    };
                    if t0 > t_enter {
                        t_enter = t0;
                        axis_enter = k;
                    }
                    if t1 < t_exit {
                        t_exit = t1;
                        axis_exit = k;
                    }
                }
                if t_enter > t_exit {
                    return None;
                }
                // From outside the entry face is hit; from inside (origin in the box) the exit.
                let (s, k) = if t_enter > s_min { (t_enter, axis_enter) } else { (t_exit, axis_exit) };
                if s <= s_min || s >= s_max {
                    return None;
                }
                let pl = ol + dl * s;
                let sign = if pl[k] > 0.0 { 1.0 } else { -1.0 };
                let mut nl = Vector3::zeros();
                nl[k] = sign;
                let (i, j) = match k {
                    0 => (1, 2),
                    1 => (0, 2),
                    _ => (0, 1),
                };
                let ab = [pl[i] + half[i], pl[j] + half[j]];
                let face = 2 * k as u32 + u32::from(sign > 0.0);
                Some(make(s, local_from_world.inverse() * nl, ab, face))
            }
            Shape::Cylinder { base, local_from_world, radius, height } => {
                let ol = local_from_world * (o - base);
                let dl = local_from_world * d;
                let mut best: Option<(f64, Vector3<f64>, [f64; 2], u32)> = None;
                let mut consider = |s: f64, n: Vector3<f64>, ab: [f64; 2], face: u32| {
                    if s > s_min && s < s_max && best.as_ref().is_none_or(|b| s < b.0) {
                        best = Some((s, n, ab, face));
                    }
                };
                // Side: (ox + s dx)² + (oy + s dy)² = r².
                let qa = dl.x * dl.x + dl.y * dl.y;
                if qa > 1e-15 {
                    let qb = ol.x * dl.x + ol.y * dl.y;
                    let qc = ol.x * ol.x + ol.y * ol.y - radius * radius;
                    let disc = qb * qb - qa * qc;
                    if disc >= 0.0 {
                        let root = disc.sqrt();
                        for s in [(-qb - root) / qa, (-qb + root) / qa] {
                            let p = ol + dl * s;
                            if p.z >= 0.0 && p.z <= *height {
                                let theta = p.y.atan2(p.x);
                                consider(s, Vector3::new(p.x, p.y, 0.0) / *radius, [theta * radius, p.z], 0);
                            }
                        }
                    }
                }
                // Caps at z = 0 and z = height.
                if dl.z.abs() > 1e-15 {
                    for (z, face, nz) in [(0.0, 1, -1.0), (*height, 2, 1.0)] {
                        let s = (z - ol.z) / dl.z;
                        let p = ol + dl * s;
                        if p.x * p.x + p.y * p.y <= radius * radius {
                            consider(s, Vector3::new(0.0, 0.0, nz), [p.x, p.y], face);
                        }
                    }
                }
                let (s, nl, ab, face) = best?;
                Some(make(s, local_from_world.inverse() * nl, ab, face))
            }
        }
    }

    /// Whether `p` (world, m) lies inside the body inflated by `margin` m (planes: less than
    /// `margin` in front of, or anywhere behind, the plane). Used to keep trajectories clear.
    pub fn blocks(&self, p: &Point3<f64>, margin: f64) -> bool {
        match &self.shape {
            Shape::Plane { origin, n, .. } => (p - origin).dot(n) < margin,
            Shape::Rect { center, n, ea, eb, half } => {
                let rel = p - center;
                rel.dot(n).abs() < margin && rel.dot(ea).abs() < half[0] + margin && rel.dot(eb).abs() < half[1] + margin
            }
            Shape::Cuboid { center, local_from_world, half } => {
                let pl = local_from_world * (p - center);
                (0..3).all(|k| pl[k].abs() < half[k] + margin)
            }
            Shape::Cylinder { base, local_from_world, radius, height } => {
                let pl = local_from_world * (p - base);
                pl.x.hypot(pl.y) < radius + margin && pl.z > -margin && pl.z < height + margin
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Light, Region};
    use crate::trajectory::Profile;

    fn world(primitives: Vec<Primitive>) -> World {
        let scene = Scene {
            name: "t".into(),
            profile: Profile::Handheld,
            light: Light { direction: [0.0, 0.0, 1.0], ambient: 0.5 },
            region: Region { min: [0.0; 3], max: [0.0; 3], look_at: [1.0, 0.0, 0.0] },
            primitives,
        };
        scene.validate(std::path::Path::new("t")).unwrap();
        World::new(&scene)
    }

    const GREY: Texture = Texture::Uniform { albedo: 0.5 };

    #[test]
    fn box_and_cylinder_hits_are_on_their_surfaces() {
        let w = world(vec![
            Primitive::Box { center: [5.0, 0.0, 0.0], size: [2.0, 2.0, 2.0], rotation_deg: [0.0, 0.0, 30.0], texture: GREY },
            Primitive::Cylinder { base: [0.0, 5.0, -1.0], axis: [0.0, 0.0, 1.0], radius: 0.5, height: 2.0, texture: GREY },
        ]);
        let o = Point3::origin();
        let h = w.cast(&o, &Vector3::x(), 0.0).unwrap();
        // The rotated box's face: distance to a face at angle 30° from the ray is 1/cos 30°.
        assert!((h.s - (5.0 - 1.0 / 30f64.to_radians().cos())).abs() < 1e-9, "{}", h.s);
        assert_eq!(h.face_id / 8, 0);
        let h = w.cast(&o, &Vector3::y(), 0.0).unwrap();
        assert!((h.s - 4.5).abs() < 1e-9);
        assert_eq!(h.face_id, 8);
        assert!((h.normal - -Vector3::y()).norm() < 1e-9);
        // Looking down onto the cylinder cap from above.
        let h = w.cast(&Point3::new(0.0, 5.0, 3.0), &-Vector3::z(), 0.0).unwrap();
        assert!((h.s - 2.0).abs() < 1e-9);
        assert_eq!(h.face_id, 8 + 2);
        assert!(w.cast(&o, &-Vector3::x(), 0.0).is_none());
    }

    #[test]
    fn blocks_detects_points_inside() {
        let w = world(vec![Primitive::Box { center: [0.0; 3], size: [1.0, 1.0, 1.0], rotation_deg: [0.0; 3], texture: GREY }]);
        assert!(w.bodies[0].blocks(&Point3::new(0.6, 0.0, 0.0), 0.2));
        assert!(!w.bodies[0].blocks(&Point3::new(0.8, 0.0, 0.0), 0.2));
    }
}
