//! The initial-pose perturbation H_s of the official loaders (lear-reference.md §4.1, §5.1,
//! §12 item 9).
//!
//! Frames: `gt` is the event camera at the ground-truth pose, `init` the perturbed initial
//! camera. X_gt = H_s·X_init, so H_s is `gt_from_init` and the loader's
//! RT = T(T_err)·R(R_err) = H_s⁻¹ is `init_from_gt`.

use nalgebra::{Isometry3, Vector3};
use rand::{Rng, RngExt};

use crate::rotation::{Quat, euler_xyz_to_matrix, matrix_to_euler_xyz};
use crate::se3::{decompose, isometry_from_matrix_translation};

/// π as the official sampler writes it (`3.141592 / 180.0`), lear-reference.md §5.1.
#[allow(clippy::approx_constant)] // the official truncated value, on purpose
pub const LEGACY_PI: f64 = 3.141592;

/// The official cap on |tz|, metres: tz ~ U(−min(max_t, 0.1), min(max_t, 0.1)).
pub const MAX_TZ: f64 = 0.1;

/// Sampling ranges of the perturbation (`--max_r` degrees, `--max_t` metres; defaults 5°, 0.5 m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PerturbationRange {
    /// Maximum rotation about each axis, degrees.
    pub max_r_deg: f64,
    /// Maximum translation along x and y, metres (z is capped at [`MAX_TZ`]).
    pub max_t: f64,
}

impl Default for PerturbationRange {
    /// LEAR's defaults: 5°, 0.5 m.
    fn default() -> Self {
        PerturbationRange {
            max_r_deg: 5.0,
            max_t: 0.5,
        }
    }
}

/// One perturbation H_s = T(T_s)·R(R_s) with R_s = Rz(rz)·Ry(ry)·Rx(rx): the six numbers of a
/// test-CSV row (lear-reference.md §5.2). Metres and radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Perturbation {
    /// Translation x, metres.
    pub tx: f64,
    /// Translation y, metres.
    pub ty: f64,
    /// Translation z, metres.
    pub tz: f64,
    /// Rotation about x, radians.
    pub rx: f64,
    /// Rotation about y, radians.
    pub ry: f64,
    /// Rotation about z, radians.
    pub rz: f64,
}

/// numpy's `uniform(low, high)`: low + (high − low)·U[0, 1). Unlike `random_range` it also
/// accepts an empty range (max = 0 gives 0), as numpy does.
fn uniform<R: Rng + ?Sized>(rng: &mut R, low: f64, high: f64) -> f64 {
    let unit: f64 = rng.random();
    low + (high - low) * unit
}

impl Perturbation {
    /// The identity perturbation.
    pub const IDENTITY: Perturbation = Perturbation {
        tx: 0.0,
        ty: 0.0,
        tz: 0.0,
        rx: 0.0,
        ry: 0.0,
        rz: 0.0,
    };

    /// Draws a perturbation as the official loader does (lear-reference.md §5.1): rz, ry, rx ~
    /// U(−max_r, max_r) degrees, in that order, each times 3.141592/180; then tx, ty ~
    /// U(−max_t, max_t) and tz ~ U(−min(max_t, 0.1), min(max_t, 0.1)). The generator is not
    /// numpy's, so the values differ from the official ones; the distribution is the same.
    pub fn sample<R: Rng + ?Sized>(range: &PerturbationRange, rng: &mut R) -> Self {
        let r = range.max_r_deg;
        let rz = uniform(rng, -r, r) * (LEGACY_PI / 180.0);
        let ry = uniform(rng, -r, r) * (LEGACY_PI / 180.0);
        let rx = uniform(rng, -r, r) * (LEGACY_PI / 180.0);
        let tx = uniform(rng, -range.max_t, range.max_t);
        let ty = uniform(rng, -range.max_t, range.max_t);
        let max_tz = range.max_t.min(MAX_TZ);
        let tz = uniform(rng, -max_tz, max_tz);
        Perturbation {
            tx,
            ty,
            tz,
            rx,
            ry,
            rz,
        }
    }

    /// The perturbation whose H_s is `gt_from_init`: any initial pose written as the six
    /// numbers of a CSV row (what `lear localize --track` does with a predicted pose).
    /// Inverse of [`Perturbation::gt_from_init`] up to rounding.
    pub fn from_gt_from_init(gt_from_init: &Isometry3<f64>) -> Self {
        let m = gt_from_init.rotation.to_rotation_matrix().into_inner();
        let (rx, ry, rz) = matrix_to_euler_xyz(&m);
        let t = gt_from_init.translation.vector;
        Perturbation { tx: t.x, ty: t.y, tz: t.z, rx, ry, rz }
    }

    /// R_s = mathutils Euler((rx, ry, rz), 'XYZ') = Rz·Ry·Rx.
    pub fn rotation_matrix(&self) -> nalgebra::Matrix3<f64> {
        euler_xyz_to_matrix(self.rx, self.ry, self.rz)
    }

    /// T_s = (tx, ty, tz), metres.
    pub fn translation(&self) -> Vector3<f64> {
        Vector3::new(self.tx, self.ty, self.tz)
    }

    /// H_s = T(T_s)·R(R_s), the pose with X_gt = H_s·X_init.
    pub fn gt_from_init(&self) -> Isometry3<f64> {
        isometry_from_matrix_translation(&self.rotation_matrix(), self.translation())
    }

    /// H_s⁻¹, the loader's RT: X_init = H_s⁻¹·X_gt (lear-reference.md §4.1).
    pub fn init_from_gt(&self) -> Isometry3<f64> {
        self.gt_from_init().inverse()
    }

    /// (R_err, T_err) = decompose(H_s⁻¹): the loader's `rot_error` (w, x, y, z, normalised)
    /// and `tr_error` (metres), lear-reference.md §5.1.
    pub fn rot_tr_error(&self) -> (Quat, Vector3<f64>) {
        decompose(&self.init_from_gt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;
    use rand::SeedableRng;
    use rand_pcg::Pcg64;

    #[test]
    fn samples_stay_in_range_and_are_seeded() {
        let range = PerturbationRange::default();
        let mut rng = Pcg64::seed_from_u64(7);
        let max_r = 5.0 * LEGACY_PI / 180.0;
        let mut max_seen = [0.0f64; 6];
        for _ in 0..2000 {
            let p = Perturbation::sample(&range, &mut rng);
            let vals = [p.tx, p.ty, p.tz, p.rx, p.ry, p.rz];
            for (m, v) in max_seen.iter_mut().zip(vals) {
                *m = m.max(v.abs());
            }
            assert!(p.tx.abs() <= 0.5 && p.ty.abs() <= 0.5 && p.tz.abs() <= 0.1);
            assert!(p.rx.abs() <= max_r && p.ry.abs() <= max_r && p.rz.abs() <= max_r);
        }
        // The ranges are used up to their limits: z is capped at 0.1, not 0.5.
        assert!(max_seen[0] > 0.45 && max_seen[1] > 0.45 && max_seen[2] > 0.09);
        assert!(max_seen[3] > 0.08 && max_seen[4] > 0.08 && max_seen[5] > 0.08);
        let a = Perturbation::sample(&range, &mut Pcg64::seed_from_u64(3));
        let b = Perturbation::sample(&range, &mut Pcg64::seed_from_u64(3));
        assert_eq!(a, b);
    }

    /// A small max_t is not capped further; max_t = 0 gives no translation at all.
    #[test]
    fn tz_cap_is_min_of_max_t_and_a_tenth() {
        let mut rng = Pcg64::seed_from_u64(1);
        let small = PerturbationRange {
            max_r_deg: 0.0,
            max_t: 0.05,
        };
        let mut seen = 0.0f64;
        for _ in 0..500 {
            let p = Perturbation::sample(&small, &mut rng);
            assert_eq!((p.rx, p.ry, p.rz), (0.0, 0.0, 0.0));
            seen = seen.max(p.tz.abs());
        }
        assert!(seen <= 0.05 && seen > 0.045);
        let none = PerturbationRange {
            max_r_deg: 0.0,
            max_t: 0.0,
        };
        assert_eq!(
            Perturbation::sample(&none, &mut rng),
            Perturbation::IDENTITY
        );
    }

    /// The draw order is z, y, x: with the same generator state, the first uniform goes to rz.
    #[test]
    fn rotation_draw_order_is_z_y_x() {
        let range = PerturbationRange {
            max_r_deg: 5.0,
            max_t: 0.5,
        };
        let p = Perturbation::sample(&range, &mut Pcg64::seed_from_u64(11));
        let mut rng = Pcg64::seed_from_u64(11);
        let first = uniform(&mut rng, -5.0, 5.0) * (LEGACY_PI / 180.0);
        let second = uniform(&mut rng, -5.0, 5.0) * (LEGACY_PI / 180.0);
        let third = uniform(&mut rng, -5.0, 5.0) * (LEGACY_PI / 180.0);
        assert_eq!((p.rz, p.ry, p.rx), (first, second, third));
    }

    #[test]
    fn from_gt_from_init_inverts_gt_from_init() {
        let mut rng = Pcg64::seed_from_u64(5);
        let wide = PerturbationRange { max_r_deg: 80.0, max_t: 3.0 };
        for _ in 0..500 {
            let p = Perturbation::sample(&wide, &mut rng);
            let q = Perturbation::from_gt_from_init(&p.gt_from_init());
            for (a, b) in [(p.tx, q.tx), (p.ty, q.ty), (p.tz, q.tz), (p.rx, q.rx), (p.ry, q.ry), (p.rz, q.rz)] {
                assert!((a - b).abs() < 1e-9, "{p:?} came back as {q:?}");
            }
        }
        // Gimbal lock: the angles differ, the pose does not.
        let locked = Perturbation { tx: 0.1, ty: 0.2, tz: 0.3, rx: 0.4, ry: std::f64::consts::FRAC_PI_2, rz: -0.2 };
        let back = Perturbation::from_gt_from_init(&locked.gt_from_init());
        let x = Point3::new(1.0, -2.0, 3.0);
        assert!((back.gt_from_init() * x - locked.gt_from_init() * x).norm() < 1e-9);
    }

    #[test]
    fn init_from_gt_inverts_gt_from_init() {
        let p = Perturbation {
            tx: 0.3,
            ty: -0.2,
            tz: 0.05,
            rx: 0.02,
            ry: -0.07,
            rz: 0.04,
        };
        let x_gt = Point3::new(1.0, 2.0, 10.0);
        let x_init = p.init_from_gt() * x_gt;
        assert!((p.gt_from_init() * x_init - x_gt).norm() < 1e-12);
        let (q, t) = p.rot_tr_error();
        let rebuilt = crate::se3::isometry_from_quat_translation(q, t);
        assert!((rebuilt * x_gt - x_init).norm() < 1e-12);
    }
}
