//! Closed-loop tracking (`lear localize --track`): each refined pose, propagated by a
//! constant-velocity model, is the next frame's initial pose, and a [`LockMonitor`] tells a
//! refinement that can be trusted from one that cannot, so that a lost track is reported
//! instead of drifting silently. Neither the paper nor the official code evaluates this loop.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

/// The constant-velocity motion model over camera poses `cam_from_cam0`.
#[derive(Clone, Debug, Default)]
pub struct ConstantVelocity {
    /// The last two accepted poses with their times (µs), oldest first.
    history: Vec<(i64, Isometry3<f64>)>,
}

impl ConstantVelocity {
    /// A model that has seen no pose.
    pub fn new() -> Self {
        ConstantVelocity::default()
    }

    /// Records an accepted pose at `t_us`.
    pub fn accept(&mut self, t_us: i64, cam_from_cam0: Isometry3<f64>) {
        self.history.push((t_us, cam_from_cam0));
        if self.history.len() > 2 {
            self.history.remove(0);
        }
    }

    /// The pose predicted at `t_us`: the last pose moved on by the last inter-pose motion,
    /// scaled to the time elapsed (the screw motion's rotation angle and translation scaled
    /// alike, so a fixed rate repeats the last motion exactly). `None` before the first pose.
    pub fn predict(&self, t_us: i64) -> Option<Isometry3<f64>> {
        match self.history.as_slice() {
            [] => None,
            [(_, only)] => Some(*only),
            [(t0, p0), (t1, p1)] => {
                // Δ = p1·p0⁻¹ takes the previous camera into the last one; applied once more
                // (scaled by the time ratio) it predicts the next.
                let delta = p1 * p0.inverse();
                let dt = (t1 - t0) as f64;
                let s = if dt > 0.0 { (t_us - t1) as f64 / dt } else { 1.0 };
                Some(scale_motion(&delta, s) * p1)
            }
            _ => unreachable!("at most two poses are kept"),
        }
    }
}

/// `delta` to the power `s`: the rotation's axis-angle and the translation both scaled by
/// `s` (exact for s = 1 and s = 0; a first-order screw interpolation otherwise).
pub fn scale_motion(delta: &Isometry3<f64>, s: f64) -> Isometry3<f64> {
    let rotation = UnitQuaternion::from_scaled_axis(delta.rotation.scaled_axis() * s);
    Isometry3::from_parts(Translation3::from(delta.translation.vector * s), rotation)
}

/// When a refinement is trusted. The defaults were chosen on held-out synthetic sequences
/// (docs/localize.md).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LockOptions {
    /// Fewest RANSAC inliers of a trusted pose.
    pub min_inliers: usize,
    /// Lowest inliers / matches of a trusted pose.
    pub min_inlier_ratio: f64,
    /// Largest correction of the predicted pose, degrees: a larger jump is not believed.
    pub max_correction_deg: f64,
    /// Largest correction of the predicted pose, metres.
    pub max_correction_m: f64,
    /// Untrusted frames in a row after which the lock is lost and tracking stops.
    pub lost_after: usize,
}

impl Default for LockOptions {
    fn default() -> Self {
        LockOptions { min_inliers: 30, min_inlier_ratio: 0.1, max_correction_deg: 10.0, max_correction_m: 1.0, lost_after: 3 }
    }
}

/// What the monitor made of one frame.
#[derive(Clone, Debug, PartialEq)]
pub enum FrameVerdict {
    /// The refined pose is trusted and becomes the track's pose.
    Locked,
    /// The refinement is not trusted (the reason); the prediction stands in for it.
    Coasting(String),
    /// Too many untrusted frames in a row: the lock is lost (the last reason).
    Lost(String),
}

/// Counts untrusted refinements in a row.
#[derive(Clone, Debug)]
pub struct LockMonitor {
    options: LockOptions,
    bad_in_a_row: usize,
}

impl LockMonitor {
    /// A monitor with `options`.
    pub fn new(options: LockOptions) -> Self {
        LockMonitor { options, bad_in_a_row: 0 }
    }

    /// Judges one frame: `refined` is Flow2Pose's pose (None on failure, with `failure` its
    /// reason), `predicted` the initial pose it corrected, `matches` and `inliers` its counts.
    pub fn judge(
        &mut self,
        predicted: &Isometry3<f64>,
        refined: Option<&Isometry3<f64>>,
        failure: Option<&str>,
        matches: usize,
        inliers: usize,
    ) -> FrameVerdict {
        let o = &self.options;
        let reason = match refined {
            None => Some(failure.unwrap_or("Flow2Pose found no pose").to_string()),
            Some(pose) => {
                let correction = pose * predicted.inverse();
                let deg = correction.rotation.angle().to_degrees();
                let metres = correction.translation.vector.norm();
                let ratio = if matches > 0 { inliers as f64 / matches as f64 } else { 0.0 };
                if inliers < o.min_inliers {
                    Some(format!("{inliers} inliers (fewer than {})", o.min_inliers))
                } else if ratio < o.min_inlier_ratio {
                    Some(format!("inlier ratio {ratio:.3} (below {})", o.min_inlier_ratio))
                } else if deg > o.max_correction_deg || metres > o.max_correction_m {
                    Some(format!("correction of {deg:.2}° / {metres:.3} m (beyond {}° / {} m)", o.max_correction_deg, o.max_correction_m))
                } else {
                    None
                }
            }
        };
        match reason {
            None => {
                self.bad_in_a_row = 0;
                FrameVerdict::Locked
            }
            Some(reason) => {
                self.bad_in_a_row += 1;
                if self.bad_in_a_row >= o.lost_after.max(1) { FrameVerdict::Lost(reason) } else { FrameVerdict::Coasting(reason) }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn pose(t: [f64; 3], r: [f64; 3]) -> Isometry3<f64> {
        Isometry3::new(Vector3::from(t), Vector3::from(r))
    }

    #[test]
    fn constant_velocity_repeats_the_last_motion() {
        let mut cv = ConstantVelocity::new();
        assert!(cv.predict(0).is_none());
        let p0 = pose([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]);
        let step = pose([0.1, -0.02, 0.3], [0.01, 0.02, -0.03]);
        let p1 = step * p0;
        cv.accept(0, p0);
        assert_eq!(cv.predict(100), Some(p0));
        cv.accept(100, p1);
        let p2 = cv.predict(200).unwrap();
        assert!(((step * p1).to_homogeneous() - p2.to_homogeneous()).abs().max() < 1e-12);
        // Half the time, half the screw: twice the half step is the whole step.
        let half = scale_motion(&step, 0.5);
        assert!(((half * half).to_homogeneous() - step.to_homogeneous()).abs().max() < 2e-3);
        let p_half = cv.predict(150).unwrap();
        assert!(((half * p1).to_homogeneous() - p_half.to_homogeneous()).abs().max() < 1e-12);
    }

    #[test]
    fn the_monitor_loses_lock_after_untrusted_frames_in_a_row() {
        let mut m = LockMonitor::new(LockOptions::default());
        let predicted = pose([0.0; 3], [0.0; 3]);
        let near = pose([0.05, 0.0, 0.0], [0.0, 0.01, 0.0]);
        let far = pose([2.0, 0.0, 0.0], [0.0, 0.0, 0.0]);
        assert_eq!(m.judge(&predicted, Some(&near), None, 1000, 500), FrameVerdict::Locked);
        assert!(matches!(m.judge(&predicted, Some(&far), None, 1000, 500), FrameVerdict::Coasting(r) if r.contains("correction")));
        assert!(matches!(m.judge(&predicted, Some(&near), None, 1000, 20), FrameVerdict::Coasting(r) if r.contains("20 inliers")));
        assert!(matches!(m.judge(&predicted, None, Some("3 matches"), 3, 0), FrameVerdict::Lost(r) if r == "3 matches"));
        // A trusted frame resets the count.
        let mut m = LockMonitor::new(LockOptions::default());
        for _ in 0..5 {
            assert!(matches!(m.judge(&predicted, Some(&near), None, 1000, 50), FrameVerdict::Coasting(r) if r.contains("ratio")));
            assert_eq!(m.judge(&predicted, Some(&near), None, 1000, 500), FrameVerdict::Locked);
        }
    }
}
