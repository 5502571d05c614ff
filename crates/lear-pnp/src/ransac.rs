//! LO-MSAC RANSAC for absolute pose with PoseLib 2.0.5's parameters, LO trigger and dynamic
//! stopping rule, followed by the final robust refinement (pnp.md §1–2; lear-reference.md §8.3).

use nalgebra::{Isometry3, Point2, Point3, Vector3};

use crate::camera::Camera;
use crate::lm::{Correspondences, LmOptions, LmReport, refine_pose};
use crate::loss::RobustLoss;
use crate::p3p::{P3pSolutions, p3p};
use crate::pose::CameraPose;
use crate::sampler::SplitMix64;
use crate::score::msac_score;

/// RANSAC options; defaults are PoseLib 2.0.5's with LEAR's threshold (pnp.md §1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacOptions {
    /// Inlier threshold on the reprojection error, px (applied as `/f` in normalised units).
    pub max_reproj_error_px: f64,
    /// The loop runs at least this many samples (plus one).
    pub min_iterations: usize,
    /// Hard cap on the samples.
    pub max_iterations: usize,
    /// Confidence of the dynamic stopping rule.
    pub success_prob: f64,
    /// Multiplier of the dynamic trial count.
    pub dyn_num_trials_mult: f64,
    /// Seed of the splitmix64 sampler.
    pub seed: u64,
    /// LM iterations of each local optimisation (truncated loss on all points).
    pub lo_iterations: usize,
}

impl Default for RansacOptions {
    fn default() -> Self {
        Self {
            max_reproj_error_px: 12.0,
            min_iterations: 1000,
            max_iterations: 100_000,
            success_prob: 0.9999,
            dyn_num_trials_mult: 3.0,
            seed: 0,
            lo_iterations: 25,
        }
    }
}

/// Options of the final refinement on the RANSAC inliers (pnp.md §2.8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineOptions {
    /// Robust loss; its scale is in **pixels** (divided by `f` internally, as PoseLib does).
    pub loss: RobustLoss,
    /// LM options; tolerances in PoseLib's refinement units (pixels / f).
    pub lm: LmOptions,
}

/// Everything `estimate_absolute_pose` needs besides the data. `Default` is LEAR's exact call
/// (lear-reference.md §8.3): 12 px, seed 0, Huber with scale 1 px, `gradient_tol` 1e-8, other
/// LM options at PoseLib's defaults (100 iterations, λ₀ 1e-3, step_tol 1e-8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PnpOptions {
    /// RANSAC stage.
    pub ransac: RansacOptions,
    /// Final refinement stage.
    pub refine: RefineOptions,
}

impl Default for PnpOptions {
    fn default() -> Self {
        Self::lear_exact()
    }
}

impl PnpOptions {
    /// LEAR's Flow2Pose call (lear-reference.md §8.3; anchor column `poselib_lear_exact`).
    pub fn lear_exact() -> Self {
        Self {
            ransac: RansacOptions::default(),
            refine: RefineOptions {
                loss: RobustLoss::Huber(1.0),
                lm: LmOptions { gradient_tol: 1e-8, ..LmOptions::default() },
            },
        }
    }

    /// The Python wrapper with only `max_reproj_error = 12` and `loss_type = HUBER`: Huber scale
    /// `0.5 · 12 = 6` px, `gradient_tol` 1e-10 (anchor column `poselib_lear`, pnp.md §2).
    pub fn poselib_wrapper_huber() -> Self {
        Self {
            ransac: RansacOptions::default(),
            refine: RefineOptions { loss: RobustLoss::Huber(6.0), lm: LmOptions::default() },
        }
    }
}

/// Why no pose was returned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[allow(missing_docs)] // fields are described by the messages
pub enum PnpError {
    #[error("{points2d} 2D points but {points3d} 3D points")]
    LengthMismatch { points2d: usize, points3d: usize },
    #[error("need at least 4 correspondences, got {got}")]
    TooFewMatches { got: usize },
    #[error("{field}[{index}] is not finite")]
    NonFinite { field: &'static str, index: usize },
    #[error("camera: {reason}")]
    InvalidCamera { reason: String },
    #[error("invalid option `{field}`: {reason}")]
    InvalidOption { field: &'static str, reason: String },
    #[error("no pose: RANSAC found {num_inliers} inliers (need at least 4) after {iterations} samples")]
    NoPose { num_inliers: usize, iterations: usize },
}

/// Counters of one RANSAC run (PoseLib's `RansacStats`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacStats {
    /// Samples drawn: the loop variable at exit (minimum `min_iterations + 1`).
    pub iterations: usize,
    /// Local optimisations run, including the final one.
    pub refinements: usize,
    /// Size of the returned inlier set.
    pub num_inliers: usize,
    /// `num_inliers / N`.
    pub inlier_ratio: f64,
    /// MSAC score of the RANSAC model (normalised units²).
    pub model_score: f64,
}

/// The result of [`estimate_absolute_pose`].
#[derive(Debug, Clone, PartialEq)]
pub struct AbsolutePose {
    /// The refined pose, `x_cam = R·X_world + t`.
    pub cam_from_world: Isometry3<f64>,
    /// RANSAC inlier mask over the input (computed before the final refinement, as PoseLib).
    pub inliers: Vec<bool>,
    /// RANSAC counters.
    pub stats: RansacStats,
    /// The final refinement's report.
    pub refinement: LmReport,
}

/// Robust absolute pose from 2D pixels and 3D world points: PoseLib 2.0.5's
/// `estimate_absolute_pose` (pnp.md §2). Deterministic for a given `options.ransac.seed`.
///
/// Errors: mismatched lengths, fewer than 4 matches, non-finite values, a bad camera, or
/// fewer than 4 RANSAC inliers ([`PnpError::NoPose`]; e.g. collinear points or all points
/// behind the camera). Never panics on input.
pub fn estimate_absolute_pose(
    points2d_px: &[Point2<f64>],
    points3d_world: &[Point3<f64>],
    camera: &Camera,
    options: &PnpOptions,
) -> Result<AbsolutePose, PnpError> {
    if points2d_px.len() != points3d_world.len() {
        return Err(PnpError::LengthMismatch { points2d: points2d_px.len(), points3d: points3d_world.len() });
    }
    let n = points2d_px.len();
    if n < 4 {
        return Err(PnpError::TooFewMatches { got: n });
    }
    camera.validate().map_err(|reason| PnpError::InvalidCamera { reason })?;
    validate_options(options)?;
    if let Some(index) = points2d_px.iter().position(|p| !(p.x.is_finite() && p.y.is_finite())) {
        return Err(PnpError::NonFinite { field: "points2d", index });
    }
    if let Some(index) = points3d_world.iter().position(|p| !p.coords.iter().all(|v| v.is_finite())) {
        return Err(PnpError::NonFinite { field: "points3d", index });
    }

    // Normalised image coordinates for RANSAC (pnp.md §2.1 item 1).
    let mut normalised = Correspondences::with_capacity(n, 1.0, 1.0);
    for (px, pw) in points2d_px.iter().zip(points3d_world) {
        let xn = camera.unproject(px);
        normalised.push([xn.x, xn.y], [pw.x, pw.y, pw.z]);
    }
    let focal = camera.focal();
    let threshold = options.ransac.max_reproj_error_px / focal;
    let Some((pose, stats)) = lo_msac(&normalised, threshold, &options.ransac) else {
        // No sample gave a model (e.g. all points collinear): PoseLib would return the identity.
        return Err(PnpError::NoPose { num_inliers: 0, iterations: options.ransac.max_iterations });
    };

    let sq_threshold = threshold * threshold;
    let inliers = inlier_mask(&pose, &normalised, sq_threshold);
    let num_inliers = inliers.iter().filter(|&&b| b).count();
    if num_inliers < 4 {
        return Err(PnpError::NoPose { num_inliers, iterations: stats.iterations });
    }

    // Final refinement on the inliers, in pixels / f (pnp.md §2.8).
    let (fx, fy) = camera.focal_xy();
    let (cx, cy) = camera.principal_point();
    let mut inlier_data = Correspondences::with_capacity(num_inliers, fx / focal, fy / focal);
    for (i, _) in inliers.iter().enumerate().filter(|(_, b)| **b) {
        let p = &points2d_px[i];
        let w = &points3d_world[i];
        inlier_data.push([(p.x - cx) / focal, (p.y - cy) / focal], [w.x, w.y, w.z]);
    }
    let mut refined = pose;
    let loss = options.refine.loss.scaled(1.0 / focal);
    let refinement = refine_pose(&mut refined, &inlier_data, &loss, &options.refine.lm);
    Ok(AbsolutePose {
        cam_from_world: refined.to_isometry(),
        inliers,
        stats: RansacStats { num_inliers, inlier_ratio: num_inliers as f64 / n as f64, ..stats },
        refinement,
    })
}

fn validate_options(options: &PnpOptions) -> Result<(), PnpError> {
    let r = &options.ransac;
    let bad = |field: &'static str, reason: &str| Err(PnpError::InvalidOption { field, reason: reason.to_string() });
    if !(r.max_reproj_error_px.is_finite() && r.max_reproj_error_px > 0.0) {
        return bad("max_reproj_error_px", "must be finite and > 0");
    }
    if !(r.success_prob > 0.0 && r.success_prob < 1.0) {
        return bad("success_prob", "must be in (0, 1)");
    }
    if !(r.dyn_num_trials_mult.is_finite() && r.dyn_num_trials_mult > 0.0) {
        return bad("dyn_num_trials_mult", "must be finite and > 0");
    }
    let scale = options.refine.loss.scale();
    if !(scale.is_finite() && scale >= 0.0) {
        return bad("refine.loss", "scale must be finite and >= 0 px");
    }
    Ok(())
}

/// Inlier test of MSAC: squared residual `< τ²` and positive depth (pnp.md §2.5).
fn inlier_mask(pose: &CameraPose, data: &Correspondences, sq_threshold: f64) -> Vec<bool> {
    (0..data.len())
        .map(|i| {
            let z = pose.transform(&Vector3::new(data.x[i], data.y[i], data.z[i]));
            let (ru, rv) = (z.x / z.z - data.u[i], z.y / z.z - data.v[i]);
            z.z > 0.0 && ru * ru + rv * rv < sq_threshold
        })
        .collect()
}

/// PoseLib's dynamic trial count after an LO (pnp.md §2.7).
fn dynamic_max_iterations(inlier_ratio: f64, options: &RansacOptions) -> usize {
    if inlier_ratio >= 0.9999 {
        options.min_iterations
    } else if inlier_ratio <= 0.0001 {
        options.max_iterations
    } else {
        let prob_outlier = 1.0 - inlier_ratio.powi(3);
        let trials = ((1.0 - options.success_prob).ln() / prob_outlier.ln() * options.dyn_num_trials_mult).ceil();
        // Saturating float → integer conversion, as large as needed.
        trials as usize
    }
}

/// The LO-MSAC loop (pnp.md §2.2) on normalised coordinates with threshold `threshold`
/// (normalised units). Returns the best model and the counters (inlier count = RANSAC's), or
/// `None` if no sample produced a model at all.
fn lo_msac(data: &Correspondences, threshold: f64, options: &RansacOptions) -> Option<(CameraPose, RansacStats)> {
    let n = data.len();
    let sq_threshold = threshold * threshold;
    let lo_loss = RobustLoss::Truncated(threshold);
    let lo_options = LmOptions { max_iterations: options.lo_iterations, ..LmOptions::default() };

    let mut rng = SplitMix64::new(options.seed);
    let mut best = CameraPose::identity();
    let mut best_score = f64::MAX;
    let mut best_inliers = 0usize;
    let mut best_minimal_inliers = 0usize;
    let mut best_minimal_score = f64::INFINITY;
    let mut refinements = 0usize;
    let mut dynamic_max = options.max_iterations;
    let mut sample = [0usize; 3];
    let mut solutions = P3pSolutions::default();
    let mut any_model = false;

    let mut iterations = 0usize;
    while iterations < options.max_iterations {
        if iterations > options.min_iterations && iterations > dynamic_max {
            break;
        }
        iterations += 1;
        rng.draw_distinct(n, &mut sample);
        let mut bearings = [Vector3::zeros(); 3];
        let mut world = [Vector3::zeros(); 3];
        for (k, &i) in sample.iter().enumerate() {
            bearings[k] = Vector3::new(data.u[i], data.v[i], 1.0).normalize();
            world[k] = Vector3::new(data.x[i], data.y[i], data.z[i]);
        }
        p3p(&bearings, &world, &mut solutions);
        any_model |= !solutions.as_slice().is_empty();

        let mut pick: Option<CameraPose> = None;
        for model in solutions.as_slice() {
            let (score, inliers) = msac_score(model, data, sq_threshold);
            if inliers > best_minimal_inliers || score < best_minimal_score {
                best_minimal_inliers = best_minimal_inliers.max(inliers);
                best_minimal_score = best_minimal_score.min(score);
                pick = Some(*model);
                if score < best_score {
                    best = *model;
                    best_score = score;
                    best_inliers = inliers;
                }
            }
        }
        let Some(mut refined) = pick else { continue };
        refine_pose(&mut refined, data, &lo_loss, &lo_options);
        refinements += 1;
        let (score, inliers) = msac_score(&refined, data, sq_threshold);
        if score < best_score {
            best = refined;
            best_score = score;
            best_inliers = inliers;
        }
        dynamic_max = dynamic_max_iterations(best_inliers as f64 / n as f64, options);
    }
    // `iterations` counts the samples drawn, which is PoseLib's loop variable at exit (its break
    // test sits at the top of iteration `k`, before sample `k` is drawn).

    if !any_model {
        return None;
    }
    let mut refined = best;
    refine_pose(&mut refined, data, &lo_loss, &lo_options);
    refinements += 1;
    let (score, inliers) = msac_score(&refined, data, sq_threshold);
    if score < best_score {
        best = refined;
        best_score = score;
        best_inliers = inliers;
    }
    let stats = RansacStats {
        iterations,
        refinements,
        num_inliers: best_inliers,
        inlier_ratio: best_inliers as f64 / n as f64,
        model_score: best_score,
    };
    Some((best, stats))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use proptest::prelude::*;

    fn uniform(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    const CAMERA: Camera = Camera::SimplePinhole { f: 350.0, cx: 256.0, cy: 144.0 };

    /// A scene like the anchor's: pixels uniform over 512×288, depths 1–30 m, `outliers`
    /// fraction of random pixels, 1 px noise.
    fn scene(seed: u64, n: usize, outliers: f64) -> (Isometry3<f64>, Vec<Point2<f64>>, Vec<Point3<f64>>) {
        let mut rng = SplitMix64::new(seed);
        let cam_from_world = Isometry3::from_parts(
            Translation3::new(uniform(&mut rng, -3.0, 3.0), uniform(&mut rng, -3.0, 3.0), uniform(&mut rng, -3.0, 3.0)),
            UnitQuaternion::from_euler_angles(uniform(&mut rng, -3.0, 3.0), uniform(&mut rng, -1.5, 1.5), uniform(&mut rng, -3.0, 3.0)),
        );
        let (mut p2, mut p3) = (Vec::new(), Vec::new());
        for i in 0..n {
            let px = Point2::new(uniform(&mut rng, 0.0, 512.0), uniform(&mut rng, 0.0, 288.0));
            let depth = uniform(&mut rng, 1.0, 30.0);
            let xn = CAMERA.unproject(&px);
            let p_cam = Point3::new(xn.x * depth, xn.y * depth, depth);
            p3.push(cam_from_world.inverse() * p_cam);
            let observed = if (i as f64) < outliers * n as f64 {
                Point2::new(uniform(&mut rng, 0.0, 512.0), uniform(&mut rng, 0.0, 288.0))
            } else {
                Point2::new(px.x + uniform(&mut rng, -1.0, 1.0), px.y + uniform(&mut rng, -1.0, 1.0))
            };
            p2.push(observed);
        }
        (cam_from_world, p2, p3)
    }

    #[test]
    fn recovers_pose_with_outliers() {
        for (seed, outliers) in [(1, 0.2), (2, 0.5), (3, 0.8)] {
            let (truth, p2, p3) = scene(seed, 400, outliers);
            let r = estimate_absolute_pose(&p2, &p3, &CAMERA, &PnpOptions::default()).expect("pose");
            let rot = (r.cam_from_world.rotation.inverse() * truth.rotation).angle().to_degrees();
            let centre = (r.cam_from_world.inverse().translation.vector - truth.inverse().translation.vector).norm();
            assert!(rot < 0.5 && centre < 0.05, "seed {seed}: {rot}°, {centre} m");
            let expected_inliers = (400.0 * (1.0 - outliers)) as usize;
            assert!(r.stats.num_inliers >= expected_inliers, "{} inliers", r.stats.num_inliers);
            assert!(r.stats.num_inliers <= expected_inliers + 10);
            // PoseLib's stopping rule: max(1001, k_max + 1) samples.
            let w = r.stats.num_inliers as f64 / 400.0;
            let k_max = (1e-4f64.ln() / (1.0 - w.powi(3)).ln() * 3.0).ceil() as usize;
            assert_eq!(r.stats.iterations, 1001.max(k_max + 1));
            assert!(r.stats.refinements >= 2);
        }
    }

    #[test]
    fn deterministic_for_a_seed() {
        let (_, p2, p3) = scene(5, 300, 0.6);
        let options = PnpOptions::default();
        let a = estimate_absolute_pose(&p2, &p3, &CAMERA, &options).expect("pose");
        let b = estimate_absolute_pose(&p2, &p3, &CAMERA, &options).expect("pose");
        assert_eq!(a, b);
        let mut other = options;
        other.ransac.seed = 12345;
        let c = estimate_absolute_pose(&p2, &p3, &CAMERA, &other).expect("pose");
        // Another seed draws other samples but finds the same inliers here.
        assert_eq!(c.inliers, a.inliers);
    }

    #[test]
    fn too_few_and_mismatched() {
        let (_, p2, p3) = scene(6, 10, 0.0);
        assert_eq!(
            estimate_absolute_pose(&p2[..3], &p3[..3], &CAMERA, &PnpOptions::default()),
            Err(PnpError::TooFewMatches { got: 3 })
        );
        assert_eq!(
            estimate_absolute_pose(&p2[..5], &p3[..4], &CAMERA, &PnpOptions::default()),
            Err(PnpError::LengthMismatch { points2d: 5, points3d: 4 })
        );
        assert_eq!(estimate_absolute_pose(&[], &[], &CAMERA, &PnpOptions::default()), Err(PnpError::TooFewMatches { got: 0 }));
    }

    #[test]
    fn non_finite_coordinates_are_errors() {
        let (_, mut p2, mut p3) = scene(7, 20, 0.0);
        p2[4].y = f64::NAN;
        assert_eq!(
            estimate_absolute_pose(&p2, &p3, &CAMERA, &PnpOptions::default()),
            Err(PnpError::NonFinite { field: "points2d", index: 4 })
        );
        p2[4].y = 1.0;
        p3[7].z = f64::NEG_INFINITY;
        assert_eq!(
            estimate_absolute_pose(&p2, &p3, &CAMERA, &PnpOptions::default()),
            Err(PnpError::NonFinite { field: "points3d", index: 7 })
        );
        let bad_camera = Camera::Pinhole { fx: f64::INFINITY, fy: 1.0, cx: 0.0, cy: 0.0 };
        assert!(matches!(estimate_absolute_pose(&p2, &p3[..20], &bad_camera, &PnpOptions::default()), Err(PnpError::InvalidCamera { .. })));
    }

    #[test]
    fn all_points_behind_the_camera_never_fit() {
        // The 2D points are the projections of points with negative depth, i.e. the image of the
        // point-mirrored set. No proper pose puts all of them in front, so the solver must not
        // panic and must not report the mirrored fit; a partial spurious fit of a few points
        // within 12 px does exist (the 3 of a sample plus chance), so the result is either
        // "no pose" or a pose with a minority of inliers, each in front of the camera.
        let mut rng = SplitMix64::new(8);
        let (mut p2, mut p3) = (Vec::new(), Vec::new());
        for _ in 0..50 {
            let z = -uniform(&mut rng, 1.0, 30.0);
            let p_cam = Point3::new(uniform(&mut rng, -0.7, 0.7) * z, uniform(&mut rng, -0.4, 0.4) * z, z);
            p2.push(CAMERA.project_normalised(&nalgebra::Vector2::new(p_cam.x / p_cam.z, p_cam.y / p_cam.z)));
            p3.push(p_cam);
        }
        match estimate_absolute_pose(&p2, &p3, &CAMERA, &PnpOptions::default()) {
            Err(PnpError::NoPose { .. }) => {}
            Ok(r) => {
                assert!(r.stats.num_inliers < 25, "{} of 50 points fit", r.stats.num_inliers);
                let pose = CameraPose::from_isometry(&r.cam_from_world);
                for (i, _) in r.inliers.iter().enumerate().filter(|(_, b)| **b) {
                    assert!(pose.transform(&p3[i].coords).z > 0.0);
                }
            }
            Err(e) => panic!("unexpected error {e}"),
        }
        // The identity pose (the one that generated the data) puts every point behind: the
        // score counts none as inliers.
        let mut data = Correspondences::with_capacity(50, 1.0, 1.0);
        for (px, pw) in p2.iter().zip(&p3) {
            let xn = CAMERA.unproject(px);
            data.push([xn.x, xn.y], [pw.x, pw.y, pw.z]);
        }
        let t = 12.0 / 350.0;
        let (score, inliers) = msac_score(&CameraPose::identity(), &data, t * t);
        assert_eq!(inliers, 0);
        assert!((score - 50.0 * t * t).abs() < 1e-12);
    }

    #[test]
    fn collinear_points_give_no_pose() {
        // Points on a line in front of the camera, expressed in a world frame that is not the
        // camera's (the identity start must not fit by accident).
        let cam_from_world = Isometry3::from_parts(Translation3::new(0.5, -1.0, 2.0), UnitQuaternion::from_euler_angles(0.3, 0.2, -0.4));
        let p_cam: Vec<Point3<f64>> = (0..30).map(|i| Point3::new(i as f64 * 0.1 - 1.5, 0.05 * i as f64, 5.0 + 0.1 * i as f64)).collect();
        let p2: Vec<Point2<f64>> = p_cam.iter().map(|p| CAMERA.project_normalised(&nalgebra::Vector2::new(p.x / p.z, p.y / p.z))).collect();
        let p3: Vec<Point3<f64>> = p_cam.iter().map(|p| cam_from_world.inverse() * p).collect();
        let r = estimate_absolute_pose(&p2, &p3, &CAMERA, &PnpOptions::default());
        assert!(matches!(r, Err(PnpError::NoPose { num_inliers: 0, .. })), "{r:?}");
    }

    #[test]
    fn dynamic_trials() {
        let o = RansacOptions::default();
        assert_eq!(dynamic_max_iterations(0.2, &o), 3441); // pnp.md §2.7 example
        assert_eq!(dynamic_max_iterations(1.0, &o), 1000);
        assert_eq!(dynamic_max_iterations(0.0, &o), 100_000);
    }

    fn garbage_f64() -> impl Strategy<Value = f64> {
        prop_oneof![
            4 => -1e3f64..1e3,
            1 => Just(f64::NAN),
            1 => Just(f64::INFINITY),
            1 => Just(0.0),
            1 => any::<f64>(),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
        /// Random garbage never panics: an error, or a finite pose with a consistent inlier mask.
        #[test]
        fn garbage_never_panics(
            p2 in proptest::collection::vec((garbage_f64(), garbage_f64()), 0..24),
            p3 in proptest::collection::vec((garbage_f64(), garbage_f64(), garbage_f64()), 0..24),
            f in garbage_f64(),
        ) {
            let p2: Vec<Point2<f64>> = p2.into_iter().map(|(u, v)| Point2::new(u, v)).collect();
            let p3: Vec<Point3<f64>> = p3.into_iter().map(|(x, y, z)| Point3::new(x, y, z)).collect();
            let camera = Camera::SimplePinhole { f, cx: 10.0, cy: 10.0 };
            let mut options = PnpOptions::default();
            options.ransac.max_iterations = 3000; // keeps the hopeless cases short
            if let Ok(r) = estimate_absolute_pose(&p2, &p3, &camera, &options) {
                prop_assert_eq!(r.inliers.len(), p2.len());
                prop_assert!(r.stats.num_inliers >= 4);
                prop_assert!(r.cam_from_world.translation.vector.iter().all(|v| v.is_finite()));
            }
            // Same garbage, clean-length arrays: exercise RANSAC itself.
            let n = p2.len().min(p3.len());
            let _ = estimate_absolute_pose(&p2[..n], &p3[..n], &Camera::SimplePinhole { f: 300.0, cx: 0.0, cy: 0.0 }, &options);
        }
    }
}
