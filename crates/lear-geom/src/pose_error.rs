//! Pose errors of a recovered correction, side by side: the correct ones and the official
//! legacy `err_Pose` with its translation bias (lear-reference.md §8.4, §9, §11.2 item 1).
//!
//! Frames as in [`crate::perturbation`]: the true correction is H_s = `gt_from_init`
//! (X_gt = H_s·X_init); PnP estimates it as P = [R̂ | t̂] (x_cam = R̂·X + t̂).

use nalgebra::{Isometry3, Vector3};

use crate::rotation::Quat;
use crate::se3::{decompose, isometry_from_quat_translation};

/// The official `err_Pose(R_pred, T_pred, R_err, T_err)` (lear-reference.md §9):
/// M = inverse(T(T_err)·R(R_err)) · T(T_pred)·R(R_pred); rotation error = the quaternion angle
/// of M in degrees, translation error = 100·‖M[:3, 3]‖ in cm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegacyPoseError {
    /// Quaternion angle of M, degrees (correct).
    pub rotation_deg: f64,
    /// 100·‖M[:3, 3]‖, cm (biased, see [`legacy_err_pose`]).
    pub translation_cm: f64,
}

/// The official `err_Pose`, exactly: `r_pred`, `t_pred` as Flow2Pose returns them (§8.4),
/// `r_err`, `t_err` the loader's `rot_error`, `tr_error` = decompose(H_s⁻¹) (§5.1).
///
/// With §8.4's R_pred = R̂ᵀ, T_pred = −t̂ this is M = [R_s R̂ᵀ | T_s − R_s t̂]: a **perfect**
/// PnP (t̂ = T_s) still reports ‖(I − R_s)·T_s‖ (§11.2 item 1). Kept for comparability with the
/// papers' numbers; report [`CorrectionError`] beside it.
pub fn legacy_err_pose(
    r_pred: Quat,
    t_pred: Vector3<f64>,
    r_err: Quat,
    t_err: Vector3<f64>,
) -> LegacyPoseError {
    let m_gt = isometry_from_quat_translation(r_err, t_err).inverse();
    let m_pred = isometry_from_quat_translation(r_pred, t_pred);
    let m = m_gt * m_pred;
    let (q, t) = decompose(&m);
    LegacyPoseError {
        rotation_deg: q.angle().to_degrees(),
        translation_cm: 100.0 * t.norm(),
    }
}

/// What Flow2Pose returns with `flag = True` (lear-reference.md §8.4): R_pred = conjugate(q̂)
/// = R̂ᵀ and T_pred = −t̂, which is **not** the inverse pose (that would be −R̂ᵀt̂).
pub fn legacy_prediction(est_gt_from_init: &Isometry3<f64>) -> (Quat, Vector3<f64>) {
    let (q, t) = decompose(est_gt_from_init);
    (q.conjugate(), -t)
}

/// The correct errors of a recovered correction P against the true H_s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorrectionError {
    /// angle(R_s·R̂ᵀ), radians.
    pub rotation: f64,
    /// ‖t̂ − T_s‖, metres: the error of the correction's translation (lear-reference.md §9).
    pub translation: f64,
    /// Distance between the estimated and the true camera centres, ‖R̂ᵀt̂ − R_sᵀT_s‖, metres:
    /// the position error of the final pose T_est = T_init·P⁻¹ against T_gt = T_init·H_s⁻¹ (§8.5).
    pub camera_centre: f64,
}

/// The correct errors of `est_gt_from_init` (P) against `true_gt_from_init` (H_s).
pub fn correction_error(
    est_gt_from_init: &Isometry3<f64>,
    true_gt_from_init: &Isometry3<f64>,
) -> CorrectionError {
    let rot_diff = true_gt_from_init.rotation * est_gt_from_init.rotation.inverse();
    let rotation = Quat::from_unit_quaternion(&rot_diff).angle();
    let translation =
        (est_gt_from_init.translation.vector - true_gt_from_init.translation.vector).norm();
    // Camera centre of the GT view in the initial frame: H⁻¹·0.
    let centre = |gt_from_init: &Isometry3<f64>| gt_from_init.inverse().translation.vector;
    let camera_centre = (centre(est_gt_from_init) - centre(true_gt_from_init)).norm();
    CorrectionError {
        rotation,
        translation,
        camera_centre,
    }
}

/// Both metrics of one frame, in report units, side by side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseErrors {
    /// Correct rotation error, degrees (equals the legacy one).
    pub rotation_deg: f64,
    /// Correct translation error ‖t̂ − T_s‖, cm.
    pub translation_cm: f64,
    /// Camera-centre error, cm.
    pub camera_centre_cm: f64,
    /// The official `err_Pose` with §8.4's prediction: rotation (deg) and biased translation (cm).
    pub legacy: LegacyPoseError,
}

/// Evaluates an estimated correction both ways: [`correction_error`] and the official
/// `err_Pose` fed with [`legacy_prediction`] and decompose(H_s⁻¹).
pub fn pose_errors(
    est_gt_from_init: &Isometry3<f64>,
    true_gt_from_init: &Isometry3<f64>,
) -> PoseErrors {
    let correct = correction_error(est_gt_from_init, true_gt_from_init);
    let (r_pred, t_pred) = legacy_prediction(est_gt_from_init);
    let (r_err, t_err) = decompose(&true_gt_from_init.inverse());
    PoseErrors {
        rotation_deg: correct.rotation.to_degrees(),
        translation_cm: 100.0 * correct.translation,
        camera_centre_cm: 100.0 * correct.camera_centre,
        legacy: legacy_err_pose(r_pred, t_pred, r_err, t_err),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::init_pose_csv::read_init_pose_csv;
    use crate::perturbation::Perturbation;
    use nalgebra::Matrix3;

    /// A perfect correction has zero correct error, but the legacy metric reports
    /// ‖(I − R_s)·T_s‖ (lear-reference.md §9).
    #[test]
    fn perfect_correction_shows_the_documented_bias() {
        let p = Perturbation {
            tx: 0.4,
            ty: -0.3,
            tz: 0.08,
            rx: 0.05,
            ry: -0.06,
            rz: 0.07,
        };
        let h_s = p.gt_from_init();
        let e = pose_errors(&h_s, &h_s);
        assert!(
            e.rotation_deg < 1e-6 && e.translation_cm < 1e-12 && e.camera_centre_cm < 1e-12,
            "{e:?}"
        );
        assert!(e.legacy.rotation_deg < 1e-6, "{e:?}");
        let bias = 100.0 * ((Matrix3::identity() - p.rotation_matrix()) * p.translation()).norm();
        assert!(
            (e.legacy.translation_cm - bias).abs() < 1e-9,
            "{} vs {bias}",
            e.legacy.translation_cm
        );
        assert!(
            bias > 1.0,
            "the example must show a visible bias: {bias} cm"
        );
    }

    /// The median legacy translation "error" of a perfect correction over a CSV's rows.
    fn median_legacy_bias_cm(path: &std::path::Path) -> f64 {
        let rows = read_init_pose_csv(path).expect("init-pose CSV");
        let mut legacy: Vec<f64> = rows
            .iter()
            .map(|r| {
                let h_s = r.perturbation.gt_from_init();
                pose_errors(&h_s, &h_s).legacy.translation_cm
            })
            .collect();
        legacy.sort_by(f64::total_cmp);
        legacy[legacy.len() / 2]
    }

    /// On rows sampled the official way (5°, 0.5 m) the bias of a perfect correction has the
    /// documented median (about 2.2–2.7 cm per sequence, lear-reference.md §9).
    #[test]
    fn generated_csv_bias_median() {
        let dir = tempfile::tempdir().expect("temp dir");
        for seed in [3, 4, 5] {
            let path = dir.path().join(format!("test_RT_seq_sim{seed}_5.00_0.50.csv"));
            crate::init_pose_csv::tests::write_generated_csv(
                &path,
                420,
                &crate::perturbation::PerturbationRange::default(),
                seed,
            );
            let median = median_legacy_bias_cm(&path);
            assert!((2.0..3.0).contains(&median), "seed {seed}: median legacy bias {median} cm");
        }
    }

    /// The same on one of the authors' files, where they are present.
    #[test]
    fn authors_csv_bias_median() {
        let Some(dir) = crate::init_pose_csv::tests::authors_dir("authors_csv_bias_median") else {
            return;
        };
        let median =
            median_legacy_bias_cm(&dir.join("M3ED/test_RT_seq_falcon_indoor_flight_3_5.00_0.50.csv"));
        assert!(
            (2.0..3.0).contains(&median),
            "median legacy bias {median} cm"
        );
    }

    /// A pure translation error of the estimate: the correct metric sees exactly it.
    #[test]
    fn translation_error_is_seen_by_the_correct_metric() {
        let p = Perturbation {
            tx: 0.2,
            ty: 0.1,
            tz: -0.05,
            rx: 0.03,
            ry: 0.0,
            rz: -0.02,
        };
        let h_s = p.gt_from_init();
        let est = Isometry3::from_parts(
            (h_s.translation.vector + Vector3::new(0.03, 0.0, -0.04)).into(),
            h_s.rotation,
        );
        let e = pose_errors(&est, &h_s);
        assert!((e.translation_cm - 5.0).abs() < 1e-9, "{e:?}");
        // No rotation error: the centre error equals the translation error.
        assert!((e.camera_centre_cm - 5.0).abs() < 1e-9, "{e:?}");
        assert!(e.rotation_deg < 1e-6);
    }

    /// Rotation error: a 2° extra rotation about y is reported as 2° by both metrics.
    #[test]
    fn rotation_error_in_degrees() {
        let p = Perturbation {
            tx: 0.1,
            ty: 0.0,
            tz: 0.0,
            rx: 0.0,
            ry: 0.0,
            rz: 0.04,
        };
        let h_s = p.gt_from_init();
        let extra = nalgebra::UnitQuaternion::from_euler_angles(0.0, 2f64.to_radians(), 0.0);
        let est = Isometry3::from_parts(h_s.translation, extra * h_s.rotation);
        let e = pose_errors(&est, &h_s);
        assert!(
            (e.rotation_deg - 2.0).abs() < 1e-9 && (e.legacy.rotation_deg - 2.0).abs() < 1e-9,
            "{e:?}"
        );
    }
}
