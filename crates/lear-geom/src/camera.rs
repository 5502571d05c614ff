//! The pinhole camera of the official code (lear-reference.md §0, §4.2, §8.2, §12 items 2 and 13):
//! no distortion, the visibility rule u, v ≥ 0.1, u < W, v < H, Z ≥ 0, integer pixels by
//! truncation, back-projection at integer pixels without a +0.5 offset.

use nalgebra::Point3;

/// Pinhole intrinsics in pixels plus the image size the visibility rule tests against.
/// `fx, fy` focal lengths, `(cx, cy)` principal point (column, row), `width × height` pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeCamera {
    /// Focal length along u (columns), pixels.
    pub fx: f64,
    /// Focal length along v (rows), pixels.
    pub fy: f64,
    /// Principal point column, pixels.
    pub cx: f64,
    /// Principal point row, pixels.
    pub cy: f64,
    /// Image width (columns) W.
    pub width: usize,
    /// Image height (rows) H.
    pub height: usize,
}

/// A continuous projection (u = column, v = row, pixels) with its depth Z (camera z, metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    /// Column coordinate u, pixels.
    pub u: f64,
    /// Row coordinate v, pixels.
    pub v: f64,
    /// Depth: the camera-frame Z (not the range), metres.
    pub depth: f64,
}

/// An integer pixel (row, col) = (⌊v⌋, ⌊u⌋).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Pixel {
    /// Row index ⌊v⌋.
    pub row: usize,
    /// Column index ⌊u⌋.
    pub col: usize,
}

/// The official lower bound on u and v, pixels (lear-reference.md §4.2).
pub const MIN_UV: f64 = 0.1;

impl PinholeCamera {
    /// Intrinsics `(fx, fy, cx, cy)` (the official `calib` 4-vector) and the image size.
    pub const fn new(fx: f64, fy: f64, cx: f64, cy: f64, width: usize, height: usize) -> Self {
        PinholeCamera {
            fx,
            fy,
            cx,
            cy,
            width,
            height,
        }
    }

    /// u = fx·X/Z + cx, v = fy·Y/Z + cy, with no visibility test. Z = 0 gives ±inf or NaN.
    pub fn project_unchecked(&self, p_cam: &Point3<f64>) -> Projection {
        Projection {
            u: self.fx * p_cam.x / p_cam.z + self.cx,
            v: self.fy * p_cam.y / p_cam.z + self.cy,
            depth: p_cam.z,
        }
    }

    /// The official visibility rule (lear-reference.md §4.2): Z ≥ 0, u ≥ 0.1, v ≥ 0.1, u < W,
    /// v < H. Written so that NaN fails every comparison: a point at Z = 0 projects to inf or
    /// NaN and is never visible, as in the official code.
    pub fn is_visible(&self, proj: &Projection) -> bool {
        proj.depth >= 0.0
            && proj.u >= MIN_UV
            && proj.v >= MIN_UV
            && proj.u < self.width as f64
            && proj.v < self.height as f64
    }

    /// The projection of a camera-frame point if it is visible ([`PinholeCamera::is_visible`]).
    pub fn project(&self, p_cam: &Point3<f64>) -> Option<Projection> {
        let proj = self.project_unchecked(p_cam);
        self.is_visible(&proj).then_some(proj)
    }

    /// The integer pixel of a visible projection: (⌊v⌋, ⌊u⌋), by truncation (`.int()`),
    /// which equals the floor because u, v ≥ 0.1. `None` for an invisible projection.
    pub fn pixel(&self, proj: &Projection) -> Option<Pixel> {
        // `as usize` truncates toward zero; the visibility test guarantees 0.1 ≤ u < W.
        self.is_visible(proj).then_some(Pixel {
            row: proj.v as usize,
            col: proj.u as usize,
        })
    }

    /// Projection and truncation in one step: the pixel and depth Z of a visible point.
    pub fn project_to_pixel(&self, p_cam: &Point3<f64>) -> Option<(Pixel, f64)> {
        let proj = self.project_unchecked(p_cam);
        self.pixel(&proj).map(|px| (px, proj.depth))
    }

    /// Back-projection of integer pixel (row, col) at depth Z metres: X = (col − cx)·Z/fx,
    /// Y = (row − cy)·Z/fy, with no +0.5 offset (lear-reference.md §0, §4.6 step 3, §8.2).
    pub fn backproject(&self, row: usize, col: usize, depth: f64) -> Point3<f64> {
        self.backproject_continuous(col as f64, row as f64, depth)
    }

    /// Back-projection of a continuous (u, v) at depth Z metres.
    pub fn backproject_continuous(&self, u: f64, v: f64, depth: f64) -> Point3<f64> {
        Point3::new(
            (u - self.cx) * depth / self.fx,
            (v - self.cy) * depth / self.fy,
            depth,
        )
    }

    /// Intrinsics scaled by `factor` (all four of fx, fy, cx, cy multiplied, as the loaders'
    /// `calib / 2` for half resolution, §7.2 step 7); the size becomes round(W·factor) ×
    /// round(H·factor).
    pub fn scaled(&self, factor: f64) -> Self {
        PinholeCamera {
            fx: self.fx * factor,
            fy: self.fy * factor,
            cx: self.cx * factor,
            cy: self.cy * factor,
            width: (self.width as f64 * factor).round() as usize,
            height: (self.height as f64 * factor).round() as usize,
        }
    }

    /// The half-resolution camera of LEAR's M3ED pipeline: [`PinholeCamera::scaled`] by 0.5
    /// (1280×720 → 640×360).
    pub fn half_resolution(&self) -> Self {
        self.scaled(0.5)
    }

    /// The camera of a crop whose top-left corner is (`row_off`, `col_off`) and whose size is
    /// `width × height`: principal point (cx − col_off, cy − row_off) (lear-reference.md §4.8,
    /// §8.2). The official code projects and filters at the uncropped size and only shifts the
    /// principal point for PnP; use this camera for PnP on the crop.
    pub fn cropped(&self, row_off: usize, col_off: usize, width: usize, height: usize) -> Self {
        PinholeCamera {
            cx: self.cx - col_off as f64,
            cy: self.cy - row_off as f64,
            width,
            height,
            ..*self
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// M3ED falcon_indoor_flight left camera at half resolution (lear-reference.md §7.2 step 7).
    fn m3ed_half() -> PinholeCamera {
        PinholeCamera::new(
            1034.39696079,
            1034.73607278,
            636.27410756,
            364.73952748,
            1280,
            720,
        )
        .half_resolution()
    }

    /// A camera with fx = fy = 100 and the principal point at the origin: u = 100·X/Z.
    fn simple() -> PinholeCamera {
        PinholeCamera::new(100.0, 100.0, 0.0, 0.0, 64, 48)
    }

    #[test]
    fn visibility_edge_cases() {
        let cam = simple();
        let at = |u: f64, v: f64| Point3::new(u / 100.0, v / 100.0, 1.0);
        // u = 0.1 and v = 0.1 are inside (≥), just below is outside.
        assert!(cam.project(&at(0.1, 5.0)).is_some());
        assert!(cam.project(&at(5.0, 0.1)).is_some());
        assert!(cam.project(&at(0.0999, 5.0)).is_none());
        // u = W − ε is inside and truncates to column W − 1; u = W is outside.
        let (px, _) = cam
            .project_to_pixel(&at(64.0 - 1e-9, 47.999))
            .expect("inside");
        assert_eq!(px, Pixel { row: 47, col: 63 });
        assert!(cam.project(&at(64.0, 5.0)).is_none());
        assert!(cam.project(&at(5.0, 48.0)).is_none());
        // Z = 0 projects to inf (X > 0), −inf (X < 0) or NaN (X = 0): never visible, also with
        // a principal point that would put NaN-free coordinates inside.
        let centred = PinholeCamera::new(100.0, 100.0, 32.0, 24.0, 64, 48);
        for x in [1.0, -1.0, 0.0] {
            assert!(
                centred.project(&Point3::new(x, 0.0, 0.0)).is_none(),
                "x = {x}"
            );
            assert!(
                centred.project(&Point3::new(x, 0.0, -0.0)).is_none(),
                "x = {x}, z = -0"
            );
        }
        // Behind the camera.
        assert!(centred.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn truncation_is_floor_for_visible_points() {
        let cam = simple();
        let (px, z) = cam
            .project_to_pixel(&Point3::new(0.1299, 0.4001, 1.0))
            .expect("inside");
        assert_eq!(px, Pixel { row: 40, col: 12 });
        assert_eq!(z, 1.0);
    }

    #[test]
    fn half_resolution_and_crop() {
        let cam = m3ed_half();
        assert_eq!((cam.width, cam.height), (640, 360));
        assert!((cam.fx - 517.198480395).abs() < 1e-9);
        assert!((cam.cx - 318.13705378).abs() < 1e-9);
        // Test crop 288×512 at (36, 64) (lear-reference.md §4.8).
        let crop = cam.cropped(36, 64, 512, 288);
        assert!((crop.cx - (318.13705378 - 64.0)).abs() < 1e-9);
        assert!((crop.cy - (182.36976374 - 36.0)).abs() < 1e-9);
        assert_eq!((crop.width, crop.height, crop.fx), (512, 288, cam.fx));
    }

    proptest! {
        /// projection ∘ back-projection = identity on visible pixels.
        #[test]
        fn backproject_then_project_is_identity(row in 1usize..360, col in 1usize..640, z in 0.2f64..200.0) {
            let cam = m3ed_half();
            let p = cam.backproject(row, col, z);
            let proj = cam.project_unchecked(&p);
            prop_assert!((proj.u - col as f64).abs() < 1e-9 && (proj.v - row as f64).abs() < 1e-9);
            prop_assert!((proj.depth - z).abs() < 1e-12);
            // Integer pixels sit exactly on the truncation boundary, so nudge by a safe margin
            // well below one pixel before truncating.
            let nudged = cam.backproject_continuous(col as f64 + 0.25, row as f64 + 0.25, z);
            prop_assert_eq!(cam.project_to_pixel(&nudged).map(|(px, _)| px), Some(Pixel { row, col }));
        }
    }
}
