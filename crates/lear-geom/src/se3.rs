//! SE(3) helpers on `nalgebra::Isometry3<f64>`: the official code's 4×4 `T(t)·R(q)` building,
//! composition, inversion and decomposition (lear-reference.md §0, §4.1, §12 item 1).
//!
//! Poses are named `a_from_b`: the pose that maps points in frame `b` into frame `a`.

use nalgebra::{Isometry3, Matrix3, Matrix4, Translation3, Vector3};

use crate::rotation::{Quat, unit_quaternion_from_matrix};

/// `T(t)·R(q)`: the pose that rotates by `q` (w, x, y, z; normalised here) and then translates
/// by `t` metres (lear-reference.md §0).
pub fn isometry_from_quat_translation(q: Quat, t: Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(t), q.to_unit_quaternion())
}

/// `T(t)·R(m)` for a rotation matrix `m`, converted with the trace / branch method
/// ([`Quat::from_matrix`]), as the official code does.
pub fn isometry_from_matrix_translation(m: &Matrix3<f64>, t: Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(t), unit_quaternion_from_matrix(m))
}

/// The pose of a homogeneous 4×4 matrix [R | t; 0 0 0 1]. The rotation block goes through
/// [`Quat::from_matrix`], which normalises, so a slightly non-orthonormal R is projected onto a
/// rotation; the bottom row is ignored.
pub fn isometry_from_matrix4(m: &Matrix4<f64>) -> Isometry3<f64> {
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let t: Vector3<f64> = m.fixed_view::<3, 1>(0, 3).into_owned();
    isometry_from_matrix_translation(&r, t)
}

/// The homogeneous 4×4 matrix [R | t; 0 0 0 1] of a pose.
pub fn matrix4_from_isometry(pose: &Isometry3<f64>) -> Matrix4<f64> {
    pose.to_homogeneous()
}

/// `a_from_c = a_from_b · b_from_c`: apply `b_from_c` first, then `a_from_b`.
pub fn compose(a_from_b: &Isometry3<f64>, b_from_c: &Isometry3<f64>) -> Isometry3<f64> {
    a_from_b * b_from_c
}

/// `b_from_a` from `a_from_b`: [Rᵀ | −Rᵀt].
pub fn invert(a_from_b: &Isometry3<f64>) -> Isometry3<f64> {
    a_from_b.inverse()
}

/// Splits a pose into its (w, x, y, z) quaternion, taken from the rotation matrix by the trace /
/// branch method and normalised, and its translation in metres: the official `decompose`
/// behind `rot_error` / `tr_error` (lear-reference.md §5.1).
pub fn decompose(pose: &Isometry3<f64>) -> (Quat, Vector3<f64>) {
    let m = pose.rotation.to_rotation_matrix().into_inner();
    (Quat::from_matrix(&m), pose.translation.vector)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::euler_xyz_to_matrix;
    use nalgebra::Point3;
    use proptest::prelude::*;

    fn pose_strategy() -> impl Strategy<Value = Isometry3<f64>> {
        (
            -3.0f64..3.0,
            -3.0f64..3.0,
            -3.0f64..3.0,
            -10.0f64..10.0,
            -10.0f64..10.0,
            -10.0f64..10.0,
        )
            .prop_map(|(rx, ry, rz, tx, ty, tz)| {
                isometry_from_matrix_translation(
                    &euler_xyz_to_matrix(rx, ry, rz),
                    Vector3::new(tx, ty, tz),
                )
            })
    }

    fn pose_dist(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
        (a.to_homogeneous() - b.to_homogeneous()).abs().max()
    }

    /// T(t)·R: rotate first, then translate. Hand-computed: Rz(90°) then +x maps (1, 0, 0) to (1, 1, 0).
    #[test]
    fn translate_after_rotate() {
        let pose = isometry_from_matrix_translation(
            &euler_xyz_to_matrix(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            Vector3::new(1.0, 0.0, 0.0),
        );
        let p = pose * Point3::new(1.0, 0.0, 0.0);
        assert!((p - Point3::new(1.0, 1.0, 0.0)).norm() < 1e-15);
        let m = matrix4_from_isometry(&pose);
        assert!(pose_dist(&isometry_from_matrix4(&m), &pose) < 1e-15);
    }

    proptest! {
        #[test]
        fn compose_with_inverse_is_identity(a in pose_strategy()) {
            prop_assert!(pose_dist(&compose(&a, &invert(&a)), &Isometry3::identity()) < 1e-12);
            prop_assert!(pose_dist(&compose(&invert(&a), &a), &Isometry3::identity()) < 1e-12);
            prop_assert!(pose_dist(&invert(&invert(&a)), &a) < 1e-12);
        }

        #[test]
        fn compose_is_associative_and_inverts_in_reverse(
            a in pose_strategy(), b in pose_strategy(), c in pose_strategy()
        ) {
            prop_assert!(pose_dist(&compose(&compose(&a, &b), &c), &compose(&a, &compose(&b, &c))) < 1e-9);
            prop_assert!(pose_dist(&invert(&compose(&a, &b)), &compose(&invert(&b), &invert(&a))) < 1e-9);
            let p = Point3::new(0.3, -1.2, 4.0);
            prop_assert!((compose(&a, &b) * p - a * (b * p)).norm() < 1e-9);
        }

        #[test]
        fn decompose_rebuilds_the_pose(a in pose_strategy()) {
            let (q, t) = decompose(&a);
            prop_assert!(pose_dist(&isometry_from_quat_translation(q, t), &a) < 1e-12);
            prop_assert!(pose_dist(&isometry_from_matrix4(&matrix4_from_isometry(&a)), &a) < 1e-12);
        }
    }
}
