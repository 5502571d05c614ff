//! Scene description: textured primitives in a TOML file (data-formats.md §5.4).
//!
//! A scene is a list of planes, rectangles, boxes and cylinders, each with a procedural
//! [`Texture`], a light, and the region the platform may move in. Files are read with
//! `deny_unknown_fields`, and [`Scene::validate`] names the offending field
//! (`primitive[3].size`) when a value is out of range. The world frame `W` is z-up, in metres.
//!
//! ```toml
//! name = "demo"
//! profile = "handheld"
//! [light]
//! direction = [0.3, 0.2, 1.0]
//! ambient = 0.35
//! [region]
//! min = [-1.0, -1.0, 1.0]
//! max = [1.0, 1.0, 1.8]
//! look_at = [0.0, 0.0, 0.5]
//! [[primitive]]
//! shape = "box"
//! center = [0.0, 0.0, 0.5]
//! size = [1.0, 1.0, 1.0]
//! texture = { kind = "checkers", size = 0.2, albedo_a = 0.9, albedo_b = 0.1 }
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::texture::Texture;
use crate::trajectory::Profile;

/// Errors from reading or validating a scene.
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)] // the messages are the docs
pub enum SceneError {
    #[error("cannot read scene file {path}")]
    Io { path: PathBuf, #[source] source: std::io::Error },
    #[error("scene file {path}: invalid TOML or unknown field")]
    Parse { path: PathBuf, #[source] source: toml::de::Error },
    #[error("scene {path}: field `{field}`: {reason}")]
    Invalid { path: PathBuf, field: String, reason: String },
}

/// A whole synthetic world (data-formats.md §5.4): primitives, light and platform region.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short name, used in sequence names.
    pub name: String,
    /// Motion profile the platform follows in this scene.
    pub profile: Profile,
    /// Directional light.
    pub light: Light,
    /// Where the platform may move, and what it looks at.
    pub region: Region,
    /// The primitives; the nearest hit along a ray wins.
    #[serde(rename = "primitive")]
    pub primitives: Vec<Primitive>,
}

/// A directional light plus ambient term: intensity = albedo·(ambient + (1 − ambient)·max(0, n·l)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Light {
    /// Direction towards the light, world frame (normalised on use).
    pub direction: [f64; 3],
    /// Ambient fraction in [0, 1].
    pub ambient: f64,
}

/// The axis-aligned box (world frame, m) the platform's trajectory stays in, and the point the
/// camera looks at on average.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// Lower corner, m.
    pub min: [f64; 3],
    /// Upper corner, m.
    pub max: [f64; 3],
    /// Point the camera faces on average (drone and handheld profiles), m.
    pub look_at: [f64; 3],
}

/// One textured primitive. Surface coordinates `(a, b)` of each face are in metres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum Primitive {
    /// An infinite plane through `point` with normal `normal` (the side it faces is lit).
    Plane {
        /// A point on the plane, m.
        point: [f64; 3],
        /// Normal (normalised on use).
        normal: [f64; 3],
        /// Albedo pattern.
        texture: Texture,
    },
    /// A finite rectangle (a poster, a door, a road marking): `size[0]` along `axis_a`,
    /// `size[1]` along `axis_b` (orthogonalised against `axis_a`), centred on `center`.
    Rect {
        /// Centre, m.
        center: [f64; 3],
        /// First in-plane direction.
        axis_a: [f64; 3],
        /// Second in-plane direction.
        axis_b: [f64; 3],
        /// Side lengths, m.
        size: [f64; 2],
        /// Albedo pattern.
        texture: Texture,
    },
    /// An oriented box: `size` along its local axes, rotated by `rotation_deg` = (rx, ry, rz) as
    /// R = Rz·Ry·Rx (lear-reference.md §0 "XYZ" Euler), centred on `center`.
    Box {
        /// Centre, m.
        center: [f64; 3],
        /// Edge lengths along the local x, y, z axes, m.
        size: [f64; 3],
        /// Rotation (rx, ry, rz) in degrees.
        #[serde(default)]
        rotation_deg: [f64; 3],
        /// Albedo pattern.
        texture: Texture,
    },
    /// A capped cylinder from `base` along `axis` for `height` metres.
    Cylinder {
        /// Centre of the bottom cap, m.
        base: [f64; 3],
        /// Axis direction (normalised on use); defaults to up.
        #[serde(default = "up")]
        axis: [f64; 3],
        /// Radius, m.
        radius: f64,
        /// Length along the axis, m.
        height: f64,
        /// Albedo pattern.
        texture: Texture,
    },
}

fn up() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

impl Primitive {
    /// The primitive's texture.
    pub fn texture(&self) -> &Texture {
        match self {
            Primitive::Plane { texture, .. }
            | Primitive::Rect { texture, .. }
            | Primitive::Box { texture, .. }
            | Primitive::Cylinder { texture, .. } => texture,
        }
    }
}

impl Scene {
    /// Reads and validates a TOML scene file.
    pub fn from_file(path: &Path) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io { path: path.into(), source })?;
        Scene::from_toml(&text, path)
    }

    /// Parses and validates TOML text; `path` only labels errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Scene, SceneError> {
        let scene: Scene = toml::from_str(text).map_err(|source| SceneError::Parse { path: path.into(), source })?;
        scene.validate(path)?;
        Ok(scene)
    }

    /// The scene as TOML text (what `from_toml` reads back).
    pub fn to_toml(&self) -> String {
        // Serialising plain structs, enums, floats and strings cannot fail.
        toml::to_string_pretty(self).expect("a scene always serialises to TOML")
    }

    /// Checks every value; the error names the field, e.g. `primitive[2].radius`.
    pub fn validate(&self, path: &Path) -> Result<(), SceneError> {
        let bad = |field: String, reason: &str| SceneError::Invalid { path: path.into(), field, reason: reason.into() };
        if self.primitives.is_empty() {
            return Err(bad("primitive".into(), "a scene needs at least one primitive"));
        }
        check_vec(&self.light.direction, true).map_err(|r| bad("light.direction".into(), &r))?;
        unit_interval(self.light.ambient).map_err(|r| bad("light.ambient".into(), &r))?;
        for (name, v) in [("region.min", &self.region.min), ("region.max", &self.region.max), ("region.look_at", &self.region.look_at)] {
            check_vec(v, false).map_err(|r| bad(name.into(), &r))?;
        }
        if (0..3).any(|k| self.region.min[k] > self.region.max[k]) {
            return Err(bad("region.max".into(), "must be ≥ region.min on every axis"));
        }
        for (i, p) in self.primitives.iter().enumerate() {
            let f = |name: &str| format!("primitive[{i}].{name}");
            match p {
                Primitive::Plane { point, normal, .. } => {
                    check_vec(point, false).map_err(|r| bad(f("point"), &r))?;
                    check_vec(normal, true).map_err(|r| bad(f("normal"), &r))?;
                }
                Primitive::Rect { center, axis_a, axis_b, size, .. } => {
                    check_vec(center, false).map_err(|r| bad(f("center"), &r))?;
                    check_vec(axis_a, true).map_err(|r| bad(f("axis_a"), &r))?;
                    check_vec(axis_b, true).map_err(|r| bad(f("axis_b"), &r))?;
                    let a = nalgebra::Vector3::from(*axis_a).normalize();
                    let b = nalgebra::Vector3::from(*axis_b).normalize();
                    if a.cross(&b).norm() < 1e-6 {
                        return Err(bad(f("axis_b"), "is parallel to axis_a"));
                    }
                    positive(size).map_err(|r| bad(f("size"), &r))?;
                }
                Primitive::Box { center, size, rotation_deg, .. } => {
                    check_vec(center, false).map_err(|r| bad(f("center"), &r))?;
                    positive(size).map_err(|r| bad(f("size"), &r))?;
                    check_vec(rotation_deg, false).map_err(|r| bad(f("rotation_deg"), &r))?;
                }
                Primitive::Cylinder { base, axis, radius, height, .. } => {
                    check_vec(base, false).map_err(|r| bad(f("base"), &r))?;
                    check_vec(axis, true).map_err(|r| bad(f("axis"), &r))?;
                    positive(&[*radius]).map_err(|r| bad(f("radius"), &r))?;
                    positive(&[*height]).map_err(|r| bad(f("height"), &r))?;
                }
            }
            validate_texture(p.texture()).map_err(|(field, r)| bad(f(&format!("texture.{field}")), &r))?;
        }
        Ok(())
    }
}

fn check_vec(v: &[f64; 3], nonzero: bool) -> Result<(), String> {
    if v.iter().any(|x| !x.is_finite()) {
        return Err(format!("{v:?} is not finite"));
    }
    if nonzero && v.iter().map(|x| x * x).sum::<f64>() < 1e-18 {
        return Err("must not be the zero vector".into());
    }
    Ok(())
}

fn positive(v: &[f64]) -> Result<(), String> {
    if v.iter().any(|x| !x.is_finite() || *x <= 0.0) {
        return Err(format!("{v:?}: every entry must be a positive length in m"));
    }
    Ok(())
}

fn unit_interval(x: f64) -> Result<(), String> {
    if !(0.0..=1.0).contains(&x) {
        return Err(format!("{x} is not in [0, 1]"));
    }
    Ok(())
}

/// Range checks of a texture; the error is (field, reason).
fn validate_texture(t: &Texture) -> Result<(), (&'static str, String)> {
    let albedo = |field: &'static str, x: f64| unit_interval(x).map_err(|r| (field, r));
    let length = |field: &'static str, x: f64| positive(&[x]).map_err(|r| (field, r));
    match *t {
        Texture::Uniform { albedo: a } => albedo("albedo", a),
        Texture::Checkers { size, albedo_a, albedo_b } => {
            length("size", size)?;
            albedo("albedo_a", albedo_a)?;
            albedo("albedo_b", albedo_b)
        }
        Texture::Stripes { period, duty, angle_deg, albedo_a, albedo_b } => {
            length("period", period)?;
            if !(duty > 0.0 && duty < 1.0) {
                return Err(("duty", format!("{duty} is not in (0, 1)")));
            }
            if !angle_deg.is_finite() {
                return Err(("angle_deg", format!("{angle_deg} is not finite")));
            }
            albedo("albedo_a", albedo_a)?;
            albedo("albedo_b", albedo_b)
        }
        Texture::Noise { cell, mean, amplitude, octaves, .. } => {
            length("cell", cell)?;
            albedo("mean", mean)?;
            albedo("amplitude", amplitude)?;
            if !(1..=8).contains(&octaves) {
                return Err(("octaves", format!("{octaves} is not in 1..=8")));
            }
            Ok(())
        }
        Texture::Bricks { width, height, mortar, brick_albedo, mortar_albedo, variation, .. } => {
            length("width", width)?;
            length("height", height)?;
            length("mortar", mortar)?;
            if mortar >= width.min(height) {
                return Err(("mortar", format!("{mortar} m is not smaller than the brick ({width} × {height} m)")));
            }
            albedo("brick_albedo", brick_albedo)?;
            albedo("mortar_albedo", mortar_albedo)?;
            if !(0.0..1.0).contains(&variation) {
                return Err(("variation", format!("{variation} is not in [0, 1)")));
            }
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
name = "demo"
profile = "handheld"
[light]
direction = [0.3, 0.2, 1.0]
ambient = 0.35
[region]
min = [-1.0, -1.0, 1.0]
max = [1.0, 1.0, 1.8]
look_at = [0.0, 0.0, 0.5]
[[primitive]]
shape = "box"
center = [0.0, 0.0, 0.5]
size = [1.0, 1.0, 1.0]
texture = { kind = "checkers", size = 0.2, albedo_a = 0.9, albedo_b = 0.1 }
[[primitive]]
shape = "cylinder"
base = [2.0, 0.0, 0.0]
radius = 0.1
height = 2.0
texture = { kind = "uniform", albedo = 0.5 }
"#;

    fn err(text: &str) -> String {
        let e = Scene::from_toml(text, Path::new("bad.toml")).expect_err("should be rejected");
        // The Display of the error plus its source, as anyhow would print the chain.
        let mut msg = e.to_string();
        if let Some(s) = std::error::Error::source(&e) {
            msg.push_str(&format!(" / {s}"));
        }
        msg
    }

    #[test]
    fn good_scene_parses_and_round_trips() {
        let scene = Scene::from_toml(GOOD, Path::new("good.toml")).unwrap();
        assert_eq!(scene.primitives.len(), 2);
        assert!(matches!(scene.primitives[1], Primitive::Cylinder { axis: [0.0, 0.0, 1.0], .. }));
        let again = Scene::from_toml(&scene.to_toml(), Path::new("again.toml")).unwrap();
        assert_eq!(scene, again);
    }

    #[test]
    fn bad_values_name_the_field() {
        let m = err(&GOOD.replace("radius = 0.1", "radius = -0.1"));
        assert!(m.contains("primitive[1].radius") && m.contains("bad.toml"), "{m}");
        let m = err(&GOOD.replace("albedo_b = 0.1", "albedo_b = 1.5"));
        assert!(m.contains("primitive[0].texture.albedo_b"), "{m}");
        let m = err(&GOOD.replace("ambient = 0.35", "ambient = 2.0"));
        assert!(m.contains("light.ambient"), "{m}");
        let m = err(&GOOD.replace("max = [1.0, 1.0, 1.8]", "max = [1.0, 1.0, 0.5]"));
        assert!(m.contains("region.max"), "{m}");
    }

    #[test]
    fn unknown_or_missing_fields_are_named() {
        let m = err(&GOOD.replace("size = [1.0, 1.0, 1.0]", "size = [1.0, 1.0, 1.0]\ncolour = 3"));
        assert!(m.contains("colour"), "{m}");
        let m = err(&GOOD.replace("height = 2.0\n", ""));
        assert!(m.contains("height"), "{m}");
        let m = err(&GOOD.replace("kind = \"uniform\"", "kind = \"marble\""));
        assert!(m.contains("marble"), "{m}");
        let m = err(&GOOD.replace("shape = \"cylinder\"", "shape = \"cone\""));
        assert!(m.contains("cone"), "{m}");
    }
}
