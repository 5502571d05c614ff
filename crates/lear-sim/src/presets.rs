//! Preset scenes with random variants by seed (issue 4 §1): `indoor`, `corridor`, `outdoor`,
//! `forest`.
//!
//! Each preset mixes texture edges without depth edges (posters, road markings, floor tiles) with
//! depth edges of little texture (uniform furniture in front of similar walls), as real scenes do.

use rand::{Rng, RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::scene::{Light, Primitive, Region, Scene};
use crate::texture::Texture;
use crate::trajectory::Profile;

/// The preset names accepted by [`preset`].
pub const PRESETS: [&str; 4] = ["indoor", "corridor", "outdoor", "forest"];

/// Errors from [`preset`].
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)]
pub enum PresetError {
    #[error("unknown scene preset `{name}` (expected one of indoor, corridor, outdoor, forest)")]
    Unknown { name: String },
}

/// The preset scene `name`, varied by `seed` (the same seed gives the same scene).
pub fn preset(name: &str, seed: u64) -> Result<Scene, PresetError> {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    match name {
        "indoor" => Ok(indoor(&mut rng)),
        "corridor" => Ok(corridor(&mut rng)),
        "outdoor" => Ok(outdoor(&mut rng)),
        "forest" => Ok(forest(&mut rng)),
        _ => Err(PresetError::Unknown { name: name.into() }),
    }
}

fn bx(center: [f64; 3], size: [f64; 3], yaw_deg: f64, texture: Texture) -> Primitive {
    Primitive::Box { center, size, rotation_deg: [0.0, 0.0, yaw_deg], texture }
}

fn rect(center: [f64; 3], axis_a: [f64; 3], axis_b: [f64; 3], size: [f64; 2], texture: Texture) -> Primitive {
    Primitive::Rect { center, axis_a, axis_b, size, texture }
}

fn cyl(base: [f64; 3], axis: [f64; 3], radius: f64, height: f64, texture: Texture) -> Primitive {
    Primitive::Cylinder { base, axis, radius, height, texture }
}

fn uniform(albedo: f64) -> Texture {
    Texture::Uniform { albedo }
}

/// A random texture with features of about `scale` metres.
fn any_texture(rng: &mut impl Rng, scale: f64) -> Texture {
    let mut u = |a: f64, b: f64| rng.random_range(a..b);
    match (u(0.0, 5.0)) as u32 {
        0 => Texture::Checkers { size: scale * u(0.5, 1.5), albedo_a: u(0.55, 0.9), albedo_b: u(0.08, 0.4) },
        1 => Texture::Stripes {
            period: scale * u(0.6, 2.0),
            duty: u(0.2, 0.6),
            angle_deg: u(0.0, 180.0),
            albedo_a: u(0.5, 0.9),
            albedo_b: u(0.1, 0.4),
        },
        2 => Texture::Bricks {
            width: scale * u(1.0, 1.6),
            height: scale * u(0.35, 0.5),
            mortar: scale * 0.06,
            brick_albedo: u(0.3, 0.6),
            mortar_albedo: u(0.7, 0.9),
            variation: u(0.05, 0.3),
            seed: u(0.0, 1e9) as u64,
        },
        3 => uniform(u(0.2, 0.8)),
        _ => Texture::Noise { cell: scale * u(1.0, 3.0), mean: u(0.35, 0.65), amplitude: u(0.15, 0.35), octaves: 4, seed: u(0.0, 1e9) as u64 },
    }
}

fn noise(rng: &mut impl Rng, cell: f64, mean: f64, amplitude: f64) -> Texture {
    Texture::Noise { cell, mean, amplitude, octaves: 4, seed: rng.random_range(0..1u64 << 40) }
}

/// A furnished room, at most 9 × 7 × 3.2 m: tiled floor, textured walls with posters, a table,
/// shelves, crates, a column.
fn indoor(rng: &mut Pcg64Mcg) -> Scene {
    let (lx, ly, lz) = (rng.random_range(6.5..9.0), rng.random_range(5.0..7.0), rng.random_range(2.6..3.2));
    let (hx, hy) = (0.5 * lx, 0.5 * ly);
    let mut p = vec![
        rect([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [lx, ly], Texture::Checkers {
            size: rng.random_range(0.4..0.7),
            albedo_a: 0.75,
            albedo_b: 0.3,
        }),
        rect([0.0, 0.0, lz], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [lx, ly], noise(rng, 1.5, 0.8, 0.08)),
        rect([hx, 0.0, 0.5 * lz], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [ly, lz], Texture::Bricks {
            width: 0.25,
            height: 0.085,
            mortar: 0.012,
            brick_albedo: 0.45,
            mortar_albedo: 0.8,
            variation: 0.25,
            seed: rng.random_range(0..1000),
        }),
        rect([-hx, 0.0, 0.5 * lz], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [ly, lz], noise(rng, 0.8, 0.6, 0.2)),
        rect([0.0, hy, 0.5 * lz], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [lx, lz], uniform(0.62)),
        rect([0.0, -hy, 0.5 * lz], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [lx, lz], noise(rng, 2.0, 0.55, 0.15)),
    ];
    // Posters 5 mm off the walls: texture edges without depth edges.
    for k in 0..rng.random_range(3..6) {
        let (w, h) = (rng.random_range(0.5..1.2), rng.random_range(0.5..1.0));
        let z = rng.random_range(1.0..lz - 0.7);
        let t = any_texture(rng, 0.12);
        p.push(match k % 4 {
            0 => rect([hx - 0.005, rng.random_range(-hy + 1.0..hy - 1.0), z], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [w, h], t),
            1 => rect([-hx + 0.005, rng.random_range(-hy + 1.0..hy - 1.0), z], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [w, h], t),
            2 => rect([rng.random_range(-hx + 1.0..hx - 1.0), hy - 0.005, z], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [w, h], t),
            _ => rect([rng.random_range(-hx + 1.0..hx - 1.0), -hy + 0.005, z], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [w, h], t),
        });
    }
    // A table: a thin top on four legs.
    let (tx, ty) = (rng.random_range(-hx + 1.5..hx - 1.5), rng.random_range(-hy + 1.5..hy - 1.5));
    let yaw = rng.random_range(0.0..90.0);
    p.push(bx([tx, ty, 0.74], [1.4, 0.8, 0.04], yaw, noise(rng, 0.3, 0.5, 0.25)));
    let (s, c) = yaw.to_radians().sin_cos();
    for (dx, dy) in [(-0.62, -0.32), (0.62, -0.32), (-0.62, 0.32), (0.62, 0.32)] {
        let (x, y) = (tx + c * dx - s * dy, ty + s * dx + c * dy);
        p.push(cyl([x, y, 0.0], [0.0, 0.0, 1.0], 0.025, 0.72, uniform(0.25)));
    }
    // Shelves against the walls: uniform, close to the wall's albedo (depth edges, little texture).
    for k in 0..rng.random_range(2..4) {
        let (w, d, h) = (rng.random_range(0.8..1.6), 0.4, rng.random_range(1.2..2.0));
        let along = rng.random_range(-0.5..0.5);
        let shelf = match k % 3 {
            0 => bx([along * (lx - 2.0), hy - 0.2 - 0.01, 0.5 * h], [w, d, h], 0.0, uniform(0.58)),
            1 => bx([along * (lx - 2.0), -hy + 0.21, 0.5 * h], [w, d, h], 0.0, any_texture(rng, 0.2)),
            _ => bx([-hx + 0.21, along * (ly - 2.0), 0.5 * h], [d, w, h], 0.0, uniform(0.4)),
        };
        p.push(shelf);
    }
    // Crates on the floor.
    for _ in 0..rng.random_range(2..5) {
        let size = rng.random_range(0.3..0.7);
        let (x, y) = (rng.random_range(-hx + 0.6..hx - 0.6), rng.random_range(-hy + 0.6..hy - 0.6));
        let t = any_texture(rng, 0.08);
        p.push(bx([x, y, 0.5 * size], [size, size * 1.2, size], rng.random_range(0.0..90.0), t));
    }
    // A column and a floor lamp.
    p.push(cyl([rng.random_range(-hx + 1.0..hx - 1.0), rng.random_range(-hy + 1.0..hy - 1.0), 0.0], [0.0, 0.0, 1.0], 0.2, lz, uniform(0.7)));
    let (lxp, lyp) = (rng.random_range(-hx + 0.8..hx - 0.8), rng.random_range(-hy + 0.8..hy - 0.8));
    p.push(cyl([lxp, lyp, 0.0], [0.0, 0.0, 1.0], 0.02, 1.6, uniform(0.2)));
    p.push(cyl([lxp, lyp, 1.6], [0.0, 0.0, 1.0], 0.18, 0.25, uniform(0.85)));
    Scene {
        name: "indoor".into(),
        profile: Profile::Drone,
        light: Light { direction: [0.3, -0.2, 1.0], ambient: 0.45 },
        region: Region { min: [-hx + 1.3, -hy + 1.3, 1.0], max: [hx - 1.3, hy - 1.3, 1.9], look_at: [0.0, 0.0, 0.9] },
        primitives: p,
    }
}

/// A corridor of 25–35 m with doors, pillars, ceiling lights and pipes.
fn corridor(rng: &mut Pcg64Mcg) -> Scene {
    let (len, w, h) = (rng.random_range(25.0..35.0), rng.random_range(2.2..3.0), rng.random_range(2.8..3.2));
    let hw = 0.5 * w;
    let mut p = vec![
        rect([0.5 * len, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [len, w], Texture::Checkers { size: 0.3, albedo_a: 0.7, albedo_b: 0.35 }),
        rect([0.5 * len, 0.0, h], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [len, w], uniform(0.75)),
        rect([0.5 * len, hw, 0.5 * h], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [len, h], noise(rng, 0.6, 0.6, 0.2)),
        rect([0.5 * len, -hw, 0.5 * h], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [len, h], noise(rng, 1.2, 0.55, 0.15)),
        rect([len, 0.0, 0.5 * h], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [w, h], Texture::Stripes {
            period: 0.4,
            duty: 0.5,
            angle_deg: 0.0,
            albedo_a: 0.8,
            albedo_b: 0.2,
        }),
        rect([0.0, 0.0, 0.5 * h], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [w, h], uniform(0.5)),
    ];
    let mut x = 2.0;
    while x < len - 2.0 {
        let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        match rng.random_range(0..3) {
            // A door 1 cm proud of the wall.
            0 => p.push(rect([x, side * (hw - 0.01), 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.9, 2.0], uniform(rng.random_range(0.15..0.4)))),
            // A pillar: a depth edge with the wall's look.
            1 => p.push(bx([x, side * (hw - 0.15), 0.5 * h], [0.4, 0.3, h], 0.0, uniform(0.6))),
            // A bin or an extinguisher.
            _ => p.push(cyl([x, side * (hw - 0.25), 0.0], [0.0, 0.0, 1.0], 0.15, rng.random_range(0.5..0.9), any_texture(rng, 0.05))),
        }
        // Ceiling light panels: bright rectangles just below the ceiling.
        p.push(rect([x, 0.0, h - 0.01], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.2, 0.3], uniform(0.97)));
        x += rng.random_range(2.0..4.0);
    }
    // Pipes along the ceiling.
    p.push(cyl([0.0, hw - 0.2, h - 0.25], [1.0, 0.0, 0.0], 0.06, len, uniform(0.35)));
    p.push(cyl([0.0, hw - 0.4, h - 0.2], [1.0, 0.0, 0.0], 0.04, len, Texture::Stripes {
        period: 0.5,
        duty: 0.3,
        angle_deg: 0.0,
        albedo_a: 0.8,
        albedo_b: 0.3,
    }));
    Scene {
        name: "corridor".into(),
        profile: Profile::Handheld,
        light: Light { direction: [0.1, 0.2, 1.0], ambient: 0.5 },
        region: Region { min: [1.5, -0.35, 1.3], max: [len - 4.0, 0.35, 1.7], look_at: [len, 0.0, 1.4] },
        primitives: p,
    }
}

/// A 60 m street: asphalt and markings, sidewalks, buildings with windows, parked cars, poles, trees.
fn outdoor(rng: &mut Pcg64Mcg) -> Scene {
    let len = 60.0;
    let road = rng.random_range(7.0..10.0);
    let hr = 0.5 * road;
    let mut p = vec![
        Primitive::Plane { point: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], texture: noise(rng, 2.0, 0.3, 0.1) },
        // Centre line: a texture edge without a depth edge.
        rect([0.5 * len, 0.0, 0.005], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [len, 0.15], Texture::Stripes {
            period: 6.0,
            duty: 0.5,
            angle_deg: 0.0,
            albedo_a: 0.9,
            albedo_b: 0.3,
        }),
    ];
    for side in [1.0, -1.0] {
        p.push(bx([0.5 * len, side * (hr + 1.5), 0.075], [len + 10.0, 3.0, 0.15], 0.0, Texture::Checkers {
            size: 0.5,
            albedo_a: 0.6,
            albedo_b: 0.5,
        }));
        // Buildings.
        let mut x = -5.0;
        while x < len + 5.0 {
            let (bw, bd, bh) = (rng.random_range(6.0..14.0), rng.random_range(6.0..12.0), rng.random_range(6.0..20.0));
            let facade = match rng.random_range(0..3) {
                0 => Texture::Bricks {
                    width: 0.5,
                    height: 0.18,
                    mortar: 0.03,
                    brick_albedo: rng.random_range(0.35..0.6),
                    mortar_albedo: 0.75,
                    variation: 0.2,
                    seed: rng.random_range(0..1000),
                },
                // Windows as a checkerboard of 1.5 m cells.
                1 => Texture::Checkers { size: 1.5, albedo_a: rng.random_range(0.55..0.8), albedo_b: 0.15 },
                _ => {
                    let mean = rng.random_range(0.4..0.7);
                    noise(rng, 3.0, mean, 0.2)
                }
            };
            p.push(bx([x + 0.5 * bw, side * (hr + 3.0 + 0.5 * bd), 0.5 * bh], [bw - 0.3, bd, bh], 0.0, facade));
            x += bw;
        }
        // Parked cars: a body and a cabin.
        let mut x = rng.random_range(0.0..6.0);
        while x < len {
            let colour = rng.random_range(0.1..0.9);
            let y = side * (hr - 1.1);
            p.push(bx([x, y, 0.65], [4.2, 1.8, 0.9], 0.0, uniform(colour)));
            p.push(bx([x - 0.2, y, 1.35], [2.2, 1.6, 0.55], 0.0, uniform(0.15)));
            x += rng.random_range(6.0..14.0);
        }
        // Poles and trees on the sidewalk.
        let mut x = rng.random_range(0.0..5.0);
        while x < len {
            let y = side * (hr + 0.6);
            if rng.random_bool(0.6) {
                p.push(cyl([x, y, 0.15], [0.0, 0.0, 1.0], 0.08, rng.random_range(4.0..7.0), uniform(0.45)));
            } else {
                let trunk = rng.random_range(2.0..3.5);
                p.push(cyl([x, y, 0.15], [0.0, 0.0, 1.0], 0.15, trunk, noise(rng, 0.2, 0.35, 0.2)));
                p.push(cyl([x, y, 0.15 + trunk], [0.0, 0.0, 1.0], rng.random_range(1.0..2.0), rng.random_range(1.5..3.0), noise(rng, 0.4, 0.3, 0.25)));
            }
            x += rng.random_range(5.0..10.0);
        }
    }
    Scene {
        name: "outdoor".into(),
        profile: Profile::Car,
        light: Light { direction: [0.4, 0.3, 1.0], ambient: 0.4 },
        region: Region { min: [0.0, -hr + 2.5, 1.6], max: [len - 5.0, hr - 2.5, 1.6], look_at: [len, 0.0, 1.6] },
        primitives: p,
    }
}

/// Forest-like clutter along a 40 m path: trunks, canopies, bushes, rocks, fallen logs.
fn forest(rng: &mut Pcg64Mcg) -> Scene {
    let mut p = vec![Primitive::Plane { point: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], texture: noise(rng, 1.0, 0.35, 0.25) }];
    let bark = |rng: &mut Pcg64Mcg| {
        let mean = rng.random_range(0.2..0.45);
        noise(rng, 0.15, mean, 0.2)
    };
    for _ in 0..rng.random_range(50..80) {
        let x = rng.random_range(-5.0..50.0);
        let mut y: f64 = rng.random_range(-20.0..20.0);
        if y.abs() < 1.8 {
            y = 1.8f64.copysign(y) + y;
        }
        let r = rng.random_range(0.08..0.35);
        let h = rng.random_range(4.0..14.0);
        let t = bark(rng);
        p.push(cyl([x, y, 0.0], [0.0, 0.0, 1.0], r, h, t));
        if rng.random_bool(0.5) {
            p.push(cyl([x, y, 0.6 * h], [0.0, 0.0, 1.0], rng.random_range(1.0..2.5), 0.4 * h, noise(rng, 0.3, 0.25, 0.2)));
        }
    }
    for _ in 0..rng.random_range(15..30) {
        let (x, y) = (rng.random_range(-5.0..50.0), rng.random_range(-15.0..15.0));
        if f64::abs(y) < 1.5 {
            continue;
        }
        let s = rng.random_range(0.3..1.2);
        let t = any_texture(rng, 0.05);
        p.push(Primitive::Box {
            center: [x, y, 0.3 * s],
            size: [s, s * rng.random_range(0.6..1.4), s * 0.8],
            rotation_deg: [rng.random_range(-15.0..15.0), rng.random_range(-15.0..15.0), rng.random_range(0.0..90.0)],
            texture: t,
        });
    }
    for _ in 0..rng.random_range(2..5) {
        let (x, y) = (rng.random_range(0.0..40.0), rng.random_range(2.5..10.0) * if rng.random_bool(0.5) { 1.0 } else { -1.0 });
        let yaw: f64 = rng.random_range(0.0..std::f64::consts::PI);
        let t = bark(rng);
        p.push(cyl([x, y, 0.2], [yaw.cos(), yaw.sin(), 0.05], 0.2, rng.random_range(3.0..6.0), t));
    }
    Scene {
        name: "forest".into(),
        profile: Profile::Drone,
        light: Light { direction: [0.2, 0.5, 1.0], ambient: 0.35 },
        region: Region { min: [0.0, -0.8, 1.2], max: [35.0, 0.8, 2.5], look_at: [50.0, 0.0, 1.5] },
        primitives: p,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn presets_validate_round_trip_and_vary_by_seed() {
        for name in PRESETS {
            for seed in 0..4 {
                let scene = preset(name, seed).unwrap();
                scene.validate(Path::new(name)).unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
                let again = Scene::from_toml(&scene.to_toml(), Path::new(name)).unwrap();
                assert_eq!(scene, again);
                assert_eq!(preset(name, seed).unwrap(), scene, "{name}: not deterministic");
            }
            assert_ne!(preset(name, 0).unwrap(), preset(name, 1).unwrap(), "{name}: seeds give the same scene");
        }
        assert!(preset("moon", 0).is_err());
    }
}
