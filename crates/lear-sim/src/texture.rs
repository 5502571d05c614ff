//! Procedural textures with analytic box filtering (data-formats.md §5.4).
//!
//! Every texture is a function of the 2-D surface coordinates `(a, b)` of a hit, in metres.
//! The renderer passes the pixel footprint `w` (metres on the surface) and each texture returns
//! its *average* over a `w × w` box around `(a, b)`. Periodic patterns are integrated in closed
//! form, and noise octaves finer than the footprint fade out, so a moving camera sees no
//! aliasing (aliasing would make spurious events: data-formats.md §5.4).

use serde::{Deserialize, Serialize};

/// A procedural albedo pattern in surface coordinates `(a, b)` (metres). Albedos are in [0, 1].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Texture {
    /// One albedo everywhere: depth edges with little texture.
    Uniform {
        /// Albedo in [0, 1].
        albedo: f64,
    },
    /// A checkerboard of squares `size` metres wide.
    Checkers {
        /// Side of one square, m.
        size: f64,
        /// Albedo of the squares containing the origin, in [0, 1].
        albedo_a: f64,
        /// Albedo of the other squares, in [0, 1].
        albedo_b: f64,
    },
    /// Parallel stripes: a square wave of period `period` across the direction `angle_deg`.
    Stripes {
        /// Period of the pattern, m.
        period: f64,
        /// Fraction of the period covered by `albedo_a`, in (0, 1).
        duty: f64,
        /// Direction of the stripes' normal, degrees from the `a` axis towards `b`.
        angle_deg: f64,
        /// Albedo of the stripes, in [0, 1].
        albedo_a: f64,
        /// Albedo between the stripes, in [0, 1].
        albedo_b: f64,
    },
    /// Smooth value noise (fractal sum of octaves) around a mean albedo.
    Noise {
        /// Lattice spacing of the coarsest octave, m.
        cell: f64,
        /// Mean albedo, in [0, 1].
        mean: f64,
        /// Peak deviation from the mean (before clamping to [0, 1]).
        amplitude: f64,
        /// Number of octaves, each twice as fine and half as strong, 1 to 8.
        octaves: u32,
        /// Seed of the lattice values.
        seed: u64,
    },
    /// Running-bond bricks with mortar joints.
    Bricks {
        /// Brick length along `a`, m.
        width: f64,
        /// Brick height along `b`, m.
        height: f64,
        /// Mortar joint width, m (smaller than `width` and `height`).
        mortar: f64,
        /// Mean brick albedo, in [0, 1].
        brick_albedo: f64,
        /// Mortar albedo, in [0, 1].
        mortar_albedo: f64,
        /// Relative spread of the per-brick albedo, in [0, 1).
        variation: f64,
        /// Seed of the per-brick albedo.
        seed: u64,
    },
}

impl Texture {
    /// Mean of the albedo over a `w × w` box (m) centred on `(a, b)` (m). `w = 0` samples the
    /// point. Always in [0, 1] for a validated texture.
    pub fn albedo(&self, a: f64, b: f64, w: f64) -> f64 {
        let value = match *self {
            Texture::Uniform { albedo } => albedo,
            Texture::Checkers { size, albedo_a, albedo_b } => {
                // The checker is 0.5 + 0.5·sq(a)·sq(b); a separable box filter of a product of
                // functions of a and of b is the product of the filtered factors.
                let sa = 2.0 * box_pulse(a, w, 2.0 * size, 0.5) - 1.0;
                let sb = 2.0 * box_pulse(b, w, 2.0 * size, 0.5) - 1.0;
                let frac_a = 0.5 + 0.5 * sa * sb;
                albedo_b + (albedo_a - albedo_b) * frac_a
            }
            Texture::Stripes { period, duty, angle_deg, albedo_a, albedo_b } => {
                let (s, c) = angle_deg.to_radians().sin_cos();
                let x = c * a + s * b;
                // Footprint along the stripe normal; the box's extent along a rotated axis
                // is between w and √2·w, so w is a slight under-blur.
                let frac_a = box_pulse(x, w, period, duty);
                albedo_b + (albedo_a - albedo_b) * frac_a
            }
            Texture::Noise { cell, mean, amplitude, octaves, seed } => {
                mean + amplitude * fractal_noise(a, b, w, cell, octaves, seed)
            }
            Texture::Bricks { width, height, mortar, brick_albedo, mortar_albedo, variation, seed } => {
                let row = (b / height).floor();
                let shift = if row.rem_euclid(2.0) == 1.0 { 0.5 * width } else { 0.0 };
                let col = ((a + shift) / width).floor();
                // Mortar occupies the first `mortar` metres of each period in both directions.
                let joint_b = box_pulse(b, w, height, mortar / height);
                let joint_a = box_pulse(a + shift, w, width, mortar / width);
                let joint = 1.0 - (1.0 - joint_a) * (1.0 - joint_b);
                let tone = 1.0 + variation * (2.0 * lattice_value(col as i64, row as i64, seed) - 1.0);
                joint * mortar_albedo + (1.0 - joint) * brick_albedo * tone
            }
        };
        value.clamp(0.0, 1.0)
    }
}

/// ∫₀ˣ of a pulse train of period `period` that is 1 on the first `duty·period` of each period.
fn pulse_integral(x: f64, period: f64, duty: f64) -> f64 {
    let cycles = (x / period).floor();
    let rest = x - cycles * period;
    cycles * duty * period + rest.min(duty * period)
}

/// Mean of the pulse train over `[x − w/2, x + w/2]` (the analytic box filter).
fn box_pulse(x: f64, w: f64, period: f64, duty: f64) -> f64 {
    if w <= 1e-9 * period {
        let rest = x - (x / period).floor() * period;
        return if rest < duty * period { 1.0 } else { 0.0 };
    }
    (pulse_integral(x + 0.5 * w, period, duty) - pulse_integral(x - 0.5 * w, period, duty)) / w
}

/// A hash of a lattice point to [0, 1) (SplitMix64 finaliser: cheap, well mixed, seedable).
pub(crate) fn lattice_value(i: i64, j: i64, seed: u64) -> f64 {
    let mut z = seed
        .wrapping_add((i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add((j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// Bilinear value noise with smoothstep weights, in [−1, 1].
fn value_noise(a: f64, b: f64, seed: u64) -> f64 {
    let (fa, fb) = (a.floor(), b.floor());
    let (i, j) = (fa as i64, fb as i64);
    let smooth = |t: f64| t * t * (3.0 - 2.0 * t);
    let (sa, sb) = (smooth(a - fa), smooth(b - fb));
    let v00 = lattice_value(i, j, seed);
    let v10 = lattice_value(i + 1, j, seed);
    let v01 = lattice_value(i, j + 1, seed);
    let v11 = lattice_value(i + 1, j + 1, seed);
    let v0 = v00 + (v10 - v00) * sa;
    let v1 = v01 + (v11 - v01) * sa;
    2.0 * (v0 + (v1 - v0) * sb) - 1.0
}

/// Fractal value noise in about [−1, 1]. An octave whose lattice spacing is below two footprints
/// fades out linearly and is gone at one footprint: its box-filtered mean is near zero anyway,
/// and keeping it would alias.
fn fractal_noise(a: f64, b: f64, w: f64, cell: f64, octaves: u32, seed: u64) -> f64 {
    let mut sum = 0.0;
    let mut norm = 0.0;
    let mut spacing = cell;
    let mut weight = 1.0;
    for octave in 0..octaves {
        let fade = ((spacing / w.max(1e-12)) - 1.0).clamp(0.0, 1.0);
        if fade > 0.0 {
            let octave_seed = seed.wrapping_add(u64::from(octave).wrapping_mul(0x632B_E59B_D9B4_E019));
            sum += weight * fade * value_noise(a / spacing, b / spacing, octave_seed);
        }
        norm += weight;
        spacing *= 0.5;
        weight *= 0.5;
    }
    sum / norm
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Numerical box filter by dense sampling, to check the analytic one.
    fn sampled_mean(t: &Texture, a: f64, b: f64, w: f64) -> f64 {
        let n = 200;
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..n {
                let da = (i as f64 + 0.5) / n as f64 - 0.5;
                let db = (j as f64 + 0.5) / n as f64 - 0.5;
                s += t.albedo(a + da * w, b + db * w, 0.0);
            }
        }
        s / (n * n) as f64
    }

    #[test]
    fn checkers_box_filter_matches_sampling() {
        let t = Texture::Checkers { size: 0.3, albedo_a: 0.9, albedo_b: 0.1 };
        for &(a, b, w) in &[(0.05, 0.17, 0.2), (0.29, 0.31, 0.05), (1.0, -0.4, 0.7)] {
            let exact = t.albedo(a, b, w);
            let sampled = sampled_mean(&t, a, b, w);
            assert!((exact - sampled).abs() < 5e-3, "({a}, {b}, {w}): {exact} vs {sampled}");
        }
        // A footprint of many squares averages to the mean albedo.
        assert!((t.albedo(0.1, 0.2, 6.0) - 0.5).abs() < 0.05);
    }

    #[test]
    fn stripes_and_bricks_box_filter_match_sampling() {
        let stripes = Texture::Stripes { period: 0.2, duty: 0.3, angle_deg: 0.0, albedo_a: 0.8, albedo_b: 0.2 };
        let exact = stripes.albedo(0.05, 0.0, 0.13);
        assert!((exact - sampled_mean(&stripes, 0.05, 0.0, 0.13)).abs() < 5e-3);
        let bricks = Texture::Bricks {
            width: 0.25,
            height: 0.08,
            mortar: 0.015,
            brick_albedo: 0.6,
            mortar_albedo: 0.9,
            variation: 0.0,
            seed: 1,
        };
        let exact = bricks.albedo(0.12, 0.04, 0.03);
        assert!((exact - sampled_mean(&bricks, 0.12, 0.04, 0.03)).abs() < 1e-2);
    }

    #[test]
    fn noise_is_bounded_and_fades_with_footprint() {
        let t = Texture::Noise { cell: 0.5, mean: 0.5, amplitude: 0.4, octaves: 4, seed: 7 };
        let mut max_dev: f64 = 0.0;
        for i in 0..500 {
            let v = t.albedo(i as f64 * 0.037, i as f64 * 0.011, 0.0);
            assert!((0.0..=1.0).contains(&v));
            max_dev = max_dev.max((v - 0.5).abs());
        }
        assert!(max_dev > 0.05, "noise has no contrast");
        // A footprint larger than the coarsest cell leaves the mean only.
        assert_eq!(t.albedo(0.3, 0.7, 1.0), 0.5);
    }
}
