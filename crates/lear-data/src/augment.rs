//! Training augmentation of a [`Frame`] (lear-reference.md §7.2 steps 3–4): a left-right mirror
//! and a roll about the optical axis, applied alike to the local map, the event frame and the
//! intrinsics, before the sample is built (so the GT follows).

use nalgebra::{Point3, Rotation3};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::frame::Frame;
use crate::rgb::ColorJitter;

/// Where the mirrored principal point goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MirrorCx {
    /// `cx ← W − 1 − cx`: pixel column c maps to W − 1 − c, exact for intrinsics whose pixel
    /// centres lie on integer coordinates (the calibration convention of M3ED, DSEC and
    /// `lear simulate`): a point the camera sees in column round(u) is seen in the flipped
    /// image's column W − 1 − round(u) after the mirror (the default).
    WidthMinusOne,
    /// `cx ← W − cx`, the official loader: after the mirror every point lands one column right
    /// of its flipped image pixel.
    Official,
}

/// The augmentation settings; the defaults are the official ones with the corrected mirror.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AugmentOptions {
    /// Probability of the mirror (official: 0.5).
    pub mirror_probability: f64,
    /// The mirrored principal point.
    pub mirror_cx: MirrorCx,
    /// Roll range ±degrees (official: 5).
    pub max_roll_deg: f64,
    /// The colour jitter of RGB frames (official `ColorJitter(0.1, 0.1, 0.1)`, §7.3), applied
    /// before the mirror and the roll; event frames are not jittered.
    pub color_jitter: ColorJitter,
}

impl Default for AugmentOptions {
    fn default() -> Self {
        AugmentOptions { mirror_probability: 0.5, mirror_cx: MirrorCx::WidthMinusOne, max_roll_deg: 5.0, color_jitter: ColorJitter::default() }
    }
}

/// One draw of the augmentation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Augmentation {
    /// Mirror left-right.
    pub mirror: bool,
    /// Roll θ, degrees (counter-clockwise in the image).
    pub roll_deg: f64,
}

impl Augmentation {
    /// Draws mirror then roll, in the official order (`rand() > 0.5`, then U(−r, r)).
    pub fn sample<R: Rng + ?Sized>(opts: &AugmentOptions, rng: &mut R) -> Self {
        let mirror = rng.random::<f64>() < opts.mirror_probability;
        let r = opts.max_roll_deg.abs();
        let roll_deg = if r > 0.0 { rng.random_range(-r..r) } else { 0.0 };
        Augmentation { mirror, roll_deg }
    }
}

/// Applies `aug` to `frame`: mirror (X ← −X, image columns reversed, cx per `mirror_cx`), then
/// roll (points by Rz(θ)ᵀ, the image by Pillow's `rotate(θ)`: nearest neighbour about
/// (W/2, H/2), zero fill).
pub fn augment(frame: &Frame, aug: &Augmentation, mirror_cx: MirrorCx) -> Frame {
    let mut out = frame.clone();
    if aug.mirror {
        for p in &mut out.points {
            p.x = -p.x;
        }
        let w = out.camera.width as f64;
        out.camera.cx = match mirror_cx {
            MirrorCx::WidthMinusOne => w - 1.0 - out.camera.cx,
            MirrorCx::Official => w - out.camera.cx,
        };
        let (width, height) = (out.event_frame.width, out.event_frame.height);
        for plane in out.event_frame.data.chunks_exact_mut(width * height) {
            for row in plane.chunks_exact_mut(width) {
                row.reverse();
            }
        }
    }
    if aug.roll_deg != 0.0 {
        let theta = aug.roll_deg.to_radians();
        let rz_t = Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), theta).inverse();
        for p in &mut out.points {
            let q = rz_t * p.cast::<f64>();
            *p = Point3::new(q.x as f32, q.y as f32, q.z as f32);
        }
        out.event_frame = rotate_nearest(&out.event_frame, theta);
    }
    out
}

/// Pillow's `Image.rotate(θ)` with nearest sampling, no expand, zero fill (§7.2 step 4): output
/// pixel (col x, row y) samples the input at x_in = cos θ·(x + ½ − x₀) − sin θ·(y + ½ − y₀) + x₀,
/// y_in = sin θ·(x + ½ − x₀) + cos θ·(y + ½ − y₀) + y₀, centre (x₀, y₀) = (W/2, H/2).
pub fn rotate_nearest(frame: &lear_events::Frame, theta: f64) -> lear_events::Frame {
    let (w, h) = (frame.width, frame.height);
    let (x0, y0) = (w as f64 / 2.0, h as f64 / 2.0);
    let (s, c) = theta.sin_cos();
    let mut out = lear_events::Frame::zeros(frame.channels, h, w);
    for y in 0..h {
        for x in 0..w {
            let (dx, dy) = (x as f64 + 0.5 - x0, y as f64 + 0.5 - y0);
            let (xi, yi) = ((c * dx - s * dy + x0).floor(), (s * dx + c * dy + y0).floor());
            if xi < 0.0 || yi < 0.0 || xi >= w as f64 || yi >= h as f64 {
                continue;
            }
            for ch in 0..frame.channels {
                out.data[(ch * h + y) * w + x] = frame.data[(ch * h + yi as usize) * w + xi as usize];
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use lear_geom::PinholeCamera;

    fn frame() -> Frame {
        let mut ev = lear_events::Frame::zeros(2, 6, 8);
        ev.data[3] = 1.0; // channel 0, row 0, col 3
        Frame {
            sequence: "s".into(),
            camera_side: crate::m3ed::Camera::Left,
            index: 1,
            t_us: 0,
            camera: PinholeCamera::new(10.0, 10.0, 3.0, 2.5, 8, 6),
            points: vec![Point3::new(1.0, 0.5, 4.0)],
            event_frame: ev,
            cam_from_cam0: nalgebra::Isometry3::identity(),
        }
    }

    /// The continuous column u of the frame's first point.
    fn first_point_u(fr: &Frame) -> f64 {
        fr.camera.project_unchecked(&fr.points[0].cast::<f64>()).u
    }

    /// A mirrored point still projects onto the mirrored pixel of its image column.
    #[test]
    fn mirror_keeps_points_on_their_pixels() {
        let f = frame();
        let m = augment(&f, &Augmentation { mirror: true, roll_deg: 0.0 }, MirrorCx::WidthMinusOne);
        assert!((first_point_u(&m) - (f.camera.width as f64 - 1.0 - first_point_u(&f))).abs() < 1e-9);
        assert_eq!(m.event_frame.at(0, 0, 4), 1.0);
        assert_eq!(m.event_frame.at(0, 0, 3), 0.0);
        let o = augment(&f, &Augmentation { mirror: true, roll_deg: 0.0 }, MirrorCx::Official);
        assert!((o.camera.cx - (8.0 - 3.0)).abs() < 1e-12);
    }

    /// The camera sees a point in column round(u) (pixel centres on integers); after the mirror
    /// it must be seen in the flipped column W − 1 − round(u), whatever u's fraction.
    #[test]
    fn mirrored_points_stay_in_their_flipped_columns() {
        let base = frame();
        for k in 0..40 {
            let mut f = base.clone();
            let u = 0.6 + 0.17 * k as f64;
            f.points[0] = Point3::new(((u - f.camera.cx) * 4.0 / f.camera.fx) as f32, 0.5, 4.0);
            let seen = |fr: &Frame| first_point_u(fr).round();
            let flipped = f.camera.width as f64 - 1.0 - seen(&f);
            let exact = augment(&f, &Augmentation { mirror: true, roll_deg: 0.0 }, MirrorCx::WidthMinusOne);
            assert_eq!(seen(&exact), flipped, "u = {u}");
            let official = augment(&f, &Augmentation { mirror: true, roll_deg: 0.0 }, MirrorCx::Official);
            assert_eq!(seen(&official), flipped + 1.0, "u = {u}");
        }
    }

    #[test]
    fn zero_roll_is_identity_and_quarter_turn_moves_pixels() {
        let f = frame();
        assert_eq!(rotate_nearest(&f.event_frame, 0.0), f.event_frame);
        let mut sq = lear_events::Frame::zeros(1, 4, 4);
        sq.data[1] = 1.0; // row 0, col 1
        let r = rotate_nearest(&sq, std::f64::consts::FRAC_PI_2);
        // Counter-clockwise by 90°: the top row moves to the left column.
        let ones: Vec<(usize, usize)> = (0..4).flat_map(|y| (0..4).map(move |x| (y, x))).filter(|&(y, x)| r.at(0, y, x) == 1.0).collect();
        assert_eq!(ones, vec![(2, 0)]);
    }
}
