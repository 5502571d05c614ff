//! The sensor rig: an EVK4-like event camera and an OS1-64-like LiDAR on one platform.
//!
//! The platform's body frame is the LiDAR frame (x forward, y left, z up), so a trajectory's
//! `world_from_body` is `world_from_lidar`. The camera frame is x right, y down, z forward
//! (lear-reference.md §0). `cam_from_lidar` is M3ED's `/ouster/calib/T_to_prophesee_left`
//! (`pl_T_lidar`, data-formats.md §1.2).

use lear_geom::PinholeCamera;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// M3ED `falcon_indoor_flight` left-camera intrinsics at 1280×720 (lear-reference.md §7.2 step 7).
pub const EVK4_INTRINSICS: [f64; 4] = [1034.39696079, 1034.73607278, 636.27410756, 364.73952748];
/// EVK4 / IMX636 full resolution (width, height), pixels.
pub const EVK4_RESOLUTION: [usize; 2] = [1280, 720];

/// The rig: camera intrinsics and the camera–LiDAR extrinsic, and optionally a second event
/// camera to the right of the first (M3ED's stereo pair).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rig {
    /// Event-camera intrinsics (no distortion: the synthetic camera is an ideal pinhole,
    /// written with zero radtan coefficients, data-formats.md §5.4). The right camera has the
    /// same.
    pub camera: PinholeCamera,
    /// Maps LiDAR-frame points into the (left) camera frame (`pl_T_lidar`).
    pub cam_from_lidar: Isometry3<f64>,
    /// Maps right-camera points into the left camera frame (M3ED's
    /// `/prophesee/right/calib/T_to_prophesee_left`); `None` for a single camera.
    pub left_from_right: Option<Isometry3<f64>>,
    /// Maps the standard camera's points into the left camera frame (M3ED's
    /// `/ovc/rgb/calib/T_to_prophesee_left`); `None` without one. It has the event camera's
    /// intrinsics.
    pub left_from_standard: Option<Isometry3<f64>>,
}

impl Rig {
    /// EVK4-like intrinsics scaled to `width × height` (the focal length follows the width, so
    /// the field of view stays about 63° horizontally), and a LiDAR 8 cm above and 3 cm behind the
    /// camera, rotated by a fraction of a degree as a real mount would be.
    pub fn evk4_like(width: usize, height: usize) -> Rig {
        let [fx, fy, cx, cy] = EVK4_INTRINSICS;
        let sx = width as f64 / EVK4_RESOLUTION[0] as f64;
        let sy = height as f64 / EVK4_RESOLUTION[1] as f64;
        // Keep square pixels: one scale for both focal lengths; the principal point stays at the
        // same relative place in the image.
        let camera = PinholeCamera::new(fx * sx, fy * sx, cx * sx, cy * sy, width, height);
        // Axis permutation: camera x = −lidar y, camera y = −lidar z, camera z = lidar x.
        let axes = Rotation3::from_matrix_unchecked(Matrix3::new(0.0, -1.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0));
        let mount = UnitQuaternion::from_euler_angles(0.004, -0.007, 0.003);
        let rotation = UnitQuaternion::from_rotation_matrix(&axes) * mount;
        // The LiDAR origin expressed in the camera frame.
        let lidar_in_cam = Vector3::new(0.0, -0.08, -0.03);
        Rig {
            camera,
            cam_from_lidar: Isometry3::from_parts(Translation3::from(lidar_in_cam), rotation),
            left_from_right: None,
            left_from_standard: None,
        }
    }

    /// The same rig with a right camera `baseline_m` metres along the left camera's x axis
    /// (to its right), parallel to it: a rectified stereo pair, as M3ED's Prophesee cameras
    /// nearly are.
    pub fn with_right_camera(self, baseline_m: f64) -> Rig {
        Rig { left_from_right: Some(Isometry3::translation(baseline_m, 0.0, 0.0)), ..self }
    }

    /// The same rig with a standard camera `baseline_m` metres along the left camera's x axis,
    /// parallel to it (`crate::standard_camera`).
    pub fn with_standard_camera(self, baseline_m: f64) -> Rig {
        Rig { left_from_standard: Some(Isometry3::translation(baseline_m, 0.0, 0.0)), ..self }
    }

    /// `world_from_cam` for a body (= LiDAR) pose `world_from_lidar`.
    pub fn world_from_cam(&self, world_from_lidar: &Isometry3<f64>) -> Isometry3<f64> {
        world_from_lidar * self.cam_from_lidar.inverse()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    #[test]
    fn lidar_forward_is_camera_forward() {
        let rig = Rig::evk4_like(1280, 720);
        assert_eq!(rig.camera.fx, EVK4_INTRINSICS[0]);
        let ahead = rig.cam_from_lidar * Point3::new(10.0, 0.0, 0.0);
        assert!(ahead.z > 9.9 && ahead.x.abs() < 0.1 && ahead.y.abs() < 0.2, "{ahead}");
        let left = rig.cam_from_lidar * Point3::new(0.0, 10.0, 0.0) - rig.cam_from_lidar * Point3::origin();
        assert!(left.x < -9.9, "lidar y (left) must be camera −x: {left}");
    }
}
