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
    let (pose, stats) = lo_msac(&normalised, threshold, &options.ransac);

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
/// (normalised units). Returns the best model and the counters (inlier count = RANSAC's).
fn lo_msac(data: &Correspondences, threshold: f64, options: &RansacOptions) -> (CameraPose, RansacStats) {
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
    (best, stats)
}
