//! Camera models used by the PnP solver: COLMAP/PoseLib `SIMPLE_PINHOLE` and `PINHOLE`
//! (pnp.md §2.1, lear-reference.md §8.3).

use nalgebra::{Point2, Vector2};

/// An undistorted pinhole camera. Pixel coordinates are `(u, v)` = (column, row), in pixels.
///
/// `SimplePinhole` is what LEAR's Flow2Pose passes to PoseLib (lear-reference.md §8.3: params
/// `[fx, cx′, cy′]`, one focal length); `Pinhole` has separate `fx`, `fy` (the anchor harness's
/// `poselib_lear` column).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Camera {
    /// One focal length `f` (px) and the principal point `(cx, cy)` (px).
    SimplePinhole {
        /// Focal length, px.
        f: f64,
        /// Principal point column, px.
        cx: f64,
        /// Principal point row, px.
        cy: f64,
    },
    /// Separate focal lengths `fx`, `fy` (px) and the principal point `(cx, cy)` (px).
    Pinhole {
        /// Focal length along the columns, px.
        fx: f64,
        /// Focal length along the rows, px.
        fy: f64,
        /// Principal point column, px.
        cx: f64,
        /// Principal point row, px.
        cy: f64,
    },
}

impl Camera {
    /// Focal lengths `(fx, fy)` in px.
    pub fn focal_xy(&self) -> (f64, f64) {
        match *self {
            Camera::SimplePinhole { f, .. } => (f, f),
            Camera::Pinhole { fx, fy, .. } => (fx, fy),
        }
    }

    /// Principal point `(cx, cy)` in px.
    pub fn principal_point(&self) -> (f64, f64) {
        match *self {
            Camera::SimplePinhole { cx, cy, .. } | Camera::Pinhole { cx, cy, .. } => (cx, cy),
        }
    }

    /// PoseLib's `Camera::focal()`: the mean of the focal parameters, px. The RANSAC threshold
    /// and the final refinement's units are divided by it (pnp.md §2.1 items 2–3).
    pub fn focal(&self) -> f64 {
        let (fx, fy) = self.focal_xy();
        0.5 * (fx + fy)
    }

    /// Checks that every parameter is finite and the focal lengths are positive.
    pub fn validate(&self) -> Result<(), String> {
        let (fx, fy) = self.focal_xy();
        let (cx, cy) = self.principal_point();
        if !(fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0) {
            return Err(format!("focal length must be finite and > 0 px, got fx {fx}, fy {fy}"));
        }
        if !(cx.is_finite() && cy.is_finite()) {
            return Err(format!("principal point must be finite, got ({cx}, {cy}) px"));
        }
        Ok(())
    }

    /// Normalised image coordinates `((u − cx)/fx, (v − cy)/fy)` of a pixel (pnp.md §2.1 item 1).
    pub fn unproject(&self, pixel: &Point2<f64>) -> Vector2<f64> {
        let (fx, fy) = self.focal_xy();
        let (cx, cy) = self.principal_point();
        Vector2::new((pixel.x - cx) / fx, (pixel.y - cy) / fy)
    }

    /// Pixel of a camera-frame direction `(x/z, y/z)`.
    pub fn project_normalised(&self, xy: &Vector2<f64>) -> Point2<f64> {
        let (fx, fy) = self.focal_xy();
        let (cx, cy) = self.principal_point();
        Point2::new(fx * xy.x + cx, fy * xy.y + cy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unproject_inverts_project() {
        let cam = Camera::Pinhole { fx: 300.0, fy: 320.0, cx: 256.0, cy: 144.0 };
        let px = Point2::new(17.5, 200.25);
        let back = cam.project_normalised(&cam.unproject(&px));
        assert!((back - px).norm() < 1e-12);
        assert_eq!(cam.focal(), 310.0);
    }

    #[test]
    fn simple_pinhole_uses_one_focal() {
        let cam = Camera::SimplePinhole { f: 350.0, cx: 10.0, cy: 20.0 };
        assert_eq!(cam.unproject(&Point2::new(360.0, 370.0)), Vector2::new(1.0, 1.0));
        assert_eq!(cam.focal(), 350.0);
    }

    #[test]
    fn validate_rejects_bad_parameters() {
        assert!(Camera::SimplePinhole { f: 0.0, cx: 0.0, cy: 0.0 }.validate().is_err());
        assert!(Camera::SimplePinhole { f: f64::NAN, cx: 0.0, cy: 0.0 }.validate().is_err());
        assert!(Camera::Pinhole { fx: 1.0, fy: 1.0, cx: f64::INFINITY, cy: 0.0 }.validate().is_err());
        assert!(Camera::Pinhole { fx: 1.0, fy: 2.0, cx: 0.0, cy: 0.0 }.validate().is_ok());
    }
}
