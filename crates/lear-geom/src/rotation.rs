//! Rotation conventions of the official code (lear-reference.md §0, §9, §12 item 1):
//! mathutils Euler `'XYZ'` (R = Rz·Ry·Rx) and (w, x, y, z) Hamilton quaternions.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// `mathutils.Euler((rx, ry, rz), 'XYZ').to_matrix()` = Rz(rz)·Ry(ry)·Rx(rx), angles in radians
/// (lear-reference.md §0). Equal to scipy `Rotation.from_euler('xyz', [rx, ry, rz])` (extrinsic).
pub fn euler_xyz_to_matrix(rx: f64, ry: f64, rz: f64) -> Matrix3<f64> {
    let (sx, cx) = rx.sin_cos();
    let (sy, cy) = ry.sin_cos();
    let (sz, cz) = rz.sin_cos();
    let rot_x = Matrix3::new(1.0, 0.0, 0.0, 0.0, cx, -sx, 0.0, sx, cx);
    let rot_y = Matrix3::new(cy, 0.0, sy, 0.0, 1.0, 0.0, -sy, 0.0, cy);
    let rot_z = Matrix3::new(cz, -sz, 0.0, sz, cz, 0.0, 0.0, 0.0, 1.0);
    rot_z * rot_y * rot_x
}

/// The angles (rx, ry, rz) of [`euler_xyz_to_matrix`] for a rotation matrix `m`, radians, with
/// ry in [−π/2, π/2]. At ry = ±π/2 (gimbal lock) rx is set to 0 and rz carries the rotation.
pub fn matrix_to_euler_xyz(m: &Matrix3<f64>) -> (f64, f64, f64) {
    let ry = (-m[(2, 0)]).clamp(-1.0, 1.0).asin();
    let cy = ry.cos();
    if cy > 1e-9 {
        (m[(2, 1)].atan2(m[(2, 2)]), ry, m[(1, 0)].atan2(m[(0, 0)]))
    } else {
        (0.0, ry, (-m[(0, 1)]).atan2(m[(1, 1)]))
    }
}

/// A quaternion stored as (w, x, y, z), Hamilton convention (lear-reference.md §0): the order of
/// the official code's `quaternion_from_matrix`, `quatmultiply` and the `rot_error` tensors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quat {
    /// Scalar part.
    pub w: f64,
    /// First vector component (about x).
    pub x: f64,
    /// Second vector component (about y).
    pub y: f64,
    /// Third vector component (about z).
    pub z: f64,
}

impl Quat {
    /// The identity rotation (1, 0, 0, 0).
    pub const IDENTITY: Quat = Quat {
        w: 1.0,
        x: 0.0,
        y: 0.0,
        z: 0.0,
    };

    /// Builds a quaternion from its (w, x, y, z) components, unnormalised.
    pub const fn new(w: f64, x: f64, y: f64, z: f64) -> Self {
        Quat { w, x, y, z }
    }

    /// The components as an array in (w, x, y, z) order.
    pub fn to_array(self) -> [f64; 4] {
        [self.w, self.x, self.y, self.z]
    }

    /// Rotation matrix to quaternion by the trace / largest-diagonal branch method, then
    /// normalised (lear-reference.md §9 "The quaternion comes from the matrix by the standard
    /// trace / branch method"). The sign is whatever the branch gives (w > 0 in the trace branch),
    /// as in the official code; it does not change the rotation or [`Quat::angle`].
    pub fn from_matrix(m: &Matrix3<f64>) -> Self {
        let trace = m[(0, 0)] + m[(1, 1)] + m[(2, 2)];
        let q = if trace > 0.0 {
            let s = (trace + 1.0).sqrt() * 2.0; // s = 4w
            Quat::new(
                0.25 * s,
                (m[(2, 1)] - m[(1, 2)]) / s,
                (m[(0, 2)] - m[(2, 0)]) / s,
                (m[(1, 0)] - m[(0, 1)]) / s,
            )
        } else if m[(0, 0)] > m[(1, 1)] && m[(0, 0)] > m[(2, 2)] {
            let s = (1.0 + m[(0, 0)] - m[(1, 1)] - m[(2, 2)]).sqrt() * 2.0; // s = 4x
            Quat::new(
                (m[(2, 1)] - m[(1, 2)]) / s,
                0.25 * s,
                (m[(0, 1)] + m[(1, 0)]) / s,
                (m[(0, 2)] + m[(2, 0)]) / s,
            )
        } else if m[(1, 1)] > m[(2, 2)] {
            let s = (1.0 + m[(1, 1)] - m[(0, 0)] - m[(2, 2)]).sqrt() * 2.0; // s = 4y
            Quat::new(
                (m[(0, 2)] - m[(2, 0)]) / s,
                (m[(0, 1)] + m[(1, 0)]) / s,
                0.25 * s,
                (m[(1, 2)] + m[(2, 1)]) / s,
            )
        } else {
            let s = (1.0 + m[(2, 2)] - m[(0, 0)] - m[(1, 1)]).sqrt() * 2.0; // s = 4z
            Quat::new(
                (m[(1, 0)] - m[(0, 1)]) / s,
                (m[(0, 2)] + m[(2, 0)]) / s,
                (m[(1, 2)] + m[(2, 1)]) / s,
                0.25 * s,
            )
        };
        q.normalized()
    }

    /// The rotation matrix of this quaternion after normalisation (a zero quaternion gives NaN).
    pub fn to_matrix(self) -> Matrix3<f64> {
        let Quat { w, x, y, z } = self.normalized();
        Matrix3::new(
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        )
    }

    /// Euclidean norm of the four components.
    pub fn norm(self) -> f64 {
        (self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z).sqrt()
    }

    /// This quaternion divided by its norm.
    pub fn normalized(self) -> Self {
        let n = self.norm();
        Quat::new(self.w / n, self.x / n, self.y / n, self.z / n)
    }

    /// Conjugate (w, −x, −y, −z): the inverse rotation of a unit quaternion (`quatinv`).
    pub fn conjugate(self) -> Self {
        Quat::new(self.w, -self.x, -self.y, -self.z)
    }

    /// Hamilton product self ⊗ r (`quatmultiply(q, r)`, lear-reference.md §0): the rotation
    /// `r` first, then `self`.
    pub fn hamilton(self, r: Quat) -> Self {
        let q = self;
        Quat::new(
            q.w * r.w - q.x * r.x - q.y * r.y - q.z * r.z,
            q.w * r.x + q.x * r.w + q.y * r.z - q.z * r.y,
            q.w * r.y - q.x * r.z + q.y * r.w + q.z * r.x,
            q.w * r.z + q.x * r.y - q.y * r.x + q.z * r.w,
        )
    }

    /// Rotation angle relative to the identity, radians in [0, π]: 2·atan2(‖v‖, |w|)
    /// (lear-reference.md §9, `err_Pose`).
    pub fn angle(self) -> f64 {
        let v = (self.x * self.x + self.y * self.y + self.z * self.z).sqrt();
        2.0 * v.atan2(self.w.abs())
    }

    /// The same rotation as a nalgebra unit quaternion (nalgebra stores (x, y, z, w) inside).
    pub fn to_unit_quaternion(self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_quaternion(Quaternion::new(self.w, self.x, self.y, self.z))
    }

    /// From a nalgebra unit quaternion, keeping its sign.
    pub fn from_unit_quaternion(q: &UnitQuaternion<f64>) -> Self {
        Quat::new(q.w, q.i, q.j, q.k)
    }
}

/// The rotation of a matrix as a nalgebra unit quaternion, through [`Quat::from_matrix`], so the
/// whole workspace shares one matrix-to-quaternion rule.
pub fn unit_quaternion_from_matrix(m: &Matrix3<f64>) -> UnitQuaternion<f64> {
    Quat::from_matrix(m).to_unit_quaternion()
}

/// The rotation matrix of a rotation vector (axis · angle, radians), for tests and samplers.
pub fn matrix_from_axis_angle(axis_angle: &Vector3<f64>) -> Matrix3<f64> {
    Rotation3::new(*axis_angle).into_inner()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_mat_close(a: &Matrix3<f64>, b: &Matrix3<f64>, atol: f64) {
        let worst = (a - b).abs().max();
        assert!(worst <= atol, "matrices differ by {worst:e}:\n{a}\n{b}");
    }

    /// Expected values from scipy 1.17.1 in a scratch venv (outside the repo):
    /// `Rotation.from_euler('xyz', [0.1, -0.2, 0.3]).as_matrix()` and `.as_quat(scalar_first=True)`.
    /// scipy's lower-case 'xyz' (extrinsic) equals mathutils Euler 'XYZ' (lear-reference.md §0).
    #[test]
    fn euler_matches_scipy() {
        let m = euler_xyz_to_matrix(0.1, -0.2, 0.3);
        let expected = Matrix3::new(
            SCIPY_M[0], SCIPY_M[1], SCIPY_M[2], SCIPY_M[3], SCIPY_M[4], SCIPY_M[5], SCIPY_M[6],
            SCIPY_M[7], SCIPY_M[8],
        );
        assert_mat_close(&m, &expected, 1e-12);
        let q = Quat::from_matrix(&m);
        for (a, b) in q.to_array().iter().zip(SCIPY_Q) {
            assert!(
                (a - b).abs() < 1e-12,
                "quaternion {q:?} vs scipy {SCIPY_Q:?}"
            );
        }
    }

    /// scipy 1.17.1 / numpy 2.4.6: `Rotation.from_euler('xyz', [0.1, -0.2, 0.3]).as_matrix().ravel()`.
    const SCIPY_M: [f64; 9] = [
        0.9362933635841991,
        -0.3129918257854679,
        -0.1593450793079779,
        0.2896294776255155,
        0.9447024859948941,
        -0.1537919979889642,
        0.19866933079506124,
        0.0978433950072557,
        0.9751703272018157,
    ];
    /// scipy 1.17.1: `Rotation.from_euler('xyz', [0.1, -0.2, 0.3]).as_quat(scalar_first=True)`.
    const SCIPY_Q: [f64; 4] = [
        0.9818561728660808,
        0.06407134770607116,
        -0.09115754934299071,
        0.15343930202422257,
    ];

    /// Hand-computed: Rz(90°) maps x to y; the quaternion is (cos 45°, 0, 0, sin 45°).
    #[test]
    fn quarter_turn_about_z_by_hand() {
        let m = euler_xyz_to_matrix(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let e_y = m * Vector3::x();
        assert!((e_y - Vector3::y()).norm() < 1e-15);
        let q = Quat::from_matrix(&m);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((q.w - h).abs() < 1e-15 && (q.z - h).abs() < 1e-15 && q.x.abs() < 1e-15);
        assert!((q.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }

    /// Every branch of the trace method: rotations by π about x, y and z (trace = −1).
    #[test]
    fn half_turns_take_each_branch() {
        for (axis, expected) in [
            (Vector3::x(), Quat::new(0.0, 1.0, 0.0, 0.0)),
            (Vector3::y(), Quat::new(0.0, 0.0, 1.0, 0.0)),
            (Vector3::z(), Quat::new(0.0, 0.0, 0.0, 1.0)),
        ] {
            let m = matrix_from_axis_angle(&(axis * std::f64::consts::PI));
            let q = Quat::from_matrix(&m);
            for (a, b) in q.to_array().iter().zip(expected.to_array()) {
                assert!((a - b).abs() < 1e-8, "{q:?} vs {expected:?}");
            }
            assert_mat_close(&q.to_matrix(), &m, 1e-12);
            assert!((q.angle() - std::f64::consts::PI).abs() < 1e-8);
        }
    }

    /// Hamilton product: i ⊗ j = k, j ⊗ i = −k (Hamilton's rules), and the product's matrix is
    /// the matrix product.
    #[test]
    fn hamilton_product() {
        let i = Quat::new(0.0, 1.0, 0.0, 0.0);
        let j = Quat::new(0.0, 0.0, 1.0, 0.0);
        assert_eq!(i.hamilton(j), Quat::new(0.0, 0.0, 0.0, 1.0));
        assert_eq!(j.hamilton(i), Quat::new(0.0, 0.0, 0.0, -1.0));
        let a = euler_xyz_to_matrix(0.3, 0.1, -0.7);
        let b = euler_xyz_to_matrix(-0.2, 0.5, 0.4);
        let qa = Quat::from_matrix(&a);
        let qb = Quat::from_matrix(&b);
        assert_mat_close(&qa.hamilton(qb).to_matrix(), &(a * b), 1e-12);
        assert_mat_close(&qa.conjugate().to_matrix(), &a.transpose(), 1e-12);
    }

    proptest::proptest! {
        #[test]
        fn matrix_quat_round_trip(ax in -3.0f64..3.0, ay in -3.0f64..3.0, az in -3.0f64..3.0) {
            let m = matrix_from_axis_angle(&Vector3::new(ax, ay, az));
            let q = Quat::from_matrix(&m);
            proptest::prop_assert!((q.norm() - 1.0).abs() < 1e-12);
            proptest::prop_assert!((q.to_matrix() - m).abs().max() < 1e-10);
            let nq = unit_quaternion_from_matrix(&m);
            proptest::prop_assert!((nq.to_rotation_matrix().into_inner() - m).abs().max() < 1e-10);
        }
    }
}
