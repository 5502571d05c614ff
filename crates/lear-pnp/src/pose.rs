//! The camera pose used inside the solver: `x_cam = R·X_world + t` (PoseLib's `CameraPose`
//! convention, lear-reference.md §0 "P = [R̂ | t̂]"), converted to `Isometry3` at the API boundary.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A rigid `cam_from_world` transform kept as a rotation matrix (for fast scoring) and the unit
/// quaternion it came from (for the multiplicative LM update, pnp.md §2.9).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    /// Rotation world → camera as a unit quaternion (w, x, y, z), Hamilton.
    pub quaternion: UnitQuaternion<f64>,
    /// The same rotation as a matrix.
    pub rotation: Matrix3<f64>,
    /// Translation, metres: `x_cam = R·X + t`.
    pub translation: Vector3<f64>,
}

impl CameraPose {
    /// The identity pose (PoseLib's initial best model, pnp.md §2.2).
    pub fn identity() -> Self {
        Self::from_quaternion(UnitQuaternion::identity(), Vector3::zeros())
    }

    /// A pose from a unit quaternion and a translation.
    pub fn from_quaternion(quaternion: UnitQuaternion<f64>, translation: Vector3<f64>) -> Self {
        Self { quaternion, rotation: *quaternion.to_rotation_matrix().matrix(), translation }
    }

    /// A pose from a rotation matrix (assumed orthonormal, e.g. from P3P) and a translation.
    /// The quaternion is extracted and the matrix rebuilt from it, so both stay consistent.
    pub fn from_matrix(rotation: &Matrix3<f64>, translation: Vector3<f64>) -> Self {
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*rotation));
        // Renormalise: a P3P rotation is orthonormal only to rounding.
        let q = UnitQuaternion::new_normalize(q.into_inner());
        Self::from_quaternion(q, translation)
    }

    /// The pose as an `Isometry3` (`cam_from_world`).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.translation), self.quaternion)
    }

    /// The pose of an `Isometry3` `cam_from_world`.
    pub fn from_isometry(cam_from_world: &Isometry3<f64>) -> Self {
        Self::from_quaternion(cam_from_world.rotation, cam_from_world.translation.vector)
    }

    /// `R·X + t`.
    #[inline]
    pub fn transform(&self, p_world: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p_world + self.translation
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isometry_round_trip() {
        let q = UnitQuaternion::from_euler_angles(0.3, -1.2, 2.5);
        let pose = CameraPose::from_quaternion(q, Vector3::new(1.0, -2.0, 0.5));
        let back = CameraPose::from_isometry(&pose.to_isometry());
        assert!((back.rotation - pose.rotation).norm() < 1e-15);
        let x = Vector3::new(0.2, 0.7, -3.0);
        assert!((pose.to_isometry() * nalgebra::Point3::from(x) - nalgebra::Point3::from(pose.transform(&x))).norm() < 1e-14);
        let from_m = CameraPose::from_matrix(&pose.rotation, pose.translation);
        assert!((from_m.rotation - pose.rotation).norm() < 1e-14);
    }
}
