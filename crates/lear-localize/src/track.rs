//! Closed-loop tracking (`lear localize --track`): each refined pose, propagated by a
//! constant-velocity model, is the next frame's initial pose, and a [`LockMonitor`] tells a
//! refinement that can be trusted from one that cannot, so that a lost track is reported
//! instead of drifting silently. Neither the paper nor the official code evaluates this loop.
//!
//! What a refinement reports about itself (inliers, the size of its correction) cannot tell a
//! network that pulls the pose to the truth from one that barely moves it: both give smooth,
//! rigid-consistent flows. The *convergence probe* can: the frame is refined a second time from
//! a start moved by a fixed offset, and the two refined poses are compared. A network that
//! localises brings both starts to the same pose (their separation shrinks to noise); one that
//! does not keeps them as far apart as they started. The ratio of the two separations is
//! measured from the sensor data alone, and a track whose refinements stop contracting is
//! reported lost instead of drifting on.

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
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
    /// Untrusted frames in a row after which the lock is lost and tracking stops (counted
    /// apart for the probe: failed probes in a row).
    pub lost_after: usize,
    /// The convergence probe runs on every `probe_every`-th frame of the track, its first
    /// included (0: never). Each probe costs a second refinement of its frame.
    pub probe_every: usize,
    /// The probe's second start: the first rotated by this angle, degrees (about an axis drawn
    /// per frame)…
    pub probe_deg: f64,
    /// …and moved by this distance, metres (in a direction drawn per frame).
    pub probe_m: f64,
    /// Largest separation of the two refined poses, as a fraction of the starts' separation
    /// (rotation and translation each), of a converging refinement: 0 for a perfect
    /// localiser, 1 for one that leaves its initial pose as it is.
    pub max_contraction: f64,
}

impl Default for LockOptions {
    fn default() -> Self {
        LockOptions {
            min_inliers: 30,
            min_inlier_ratio: 0.1,
            max_correction_deg: 10.0,
            max_correction_m: 1.0,
            lost_after: 3,
            probe_every: 1,
            probe_deg: 2.0,
            probe_m: 0.2,
            max_contraction: 0.5,
        }
    }
}

impl LockOptions {
    /// Whether the `k`-th frame of the track (0 = its first) is probed.
    pub fn probes(&self, k: usize) -> bool {
        self.probe_every > 0 && k % self.probe_every == 0
    }

    /// The probe's offset for GT frame `id`, applied on the left of the first start
    /// (`second = offset · first`): `probe_deg` about, and `probe_m` along, unit directions
    /// drawn from a generator seeded by `id`, so that a rerun probes alike.
    pub fn probe_offset(&self, id: usize) -> Isometry3<f64> {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(0x9e37_79b9_7f4a_7c15 ^ id as u64);
        let mut direction = || loop {
            let v = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            let n = v.norm();
            if n > 0.1 && n <= 1.0 {
                break Unit::new_normalize(v);
            }
        };
        let axis = direction();
        let along = direction();
        Isometry3::from_parts(
            Translation3::from(along.into_inner() * self.probe_m),
            UnitQuaternion::from_axis_angle(&axis, self.probe_deg.to_radians()),
        )
    }
}

/// What the convergence probe measured on one frame: the separation of the two refined
/// poses over that of their starts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Convergence {
    /// Rotation between the two refined poses over the probe's angle.
    pub rotation_ratio: f64,
    /// Translation between them over the probe's distance.
    pub translation_ratio: f64,
}

impl Convergence {
    /// The ratios of `second` (refined from `offset · first start`) against `first`
    /// (refined from the first start). A refinement that leaves both starts alone gives 1
    /// and 1; one that brings both to the same pose gives 0 and 0.
    pub fn measure(first: &Isometry3<f64>, second: &Isometry3<f64>, offset: &Isometry3<f64>) -> Self {
        let apart = second * first.inverse();
        let ratio = |now: f64, then: f64| if then > 0.0 { now / then } else { 0.0 };
        Convergence {
            rotation_ratio: ratio(apart.rotation.angle(), offset.rotation.angle()),
            translation_ratio: ratio(apart.translation.vector.norm(), offset.translation.vector.norm()),
        }
    }

    /// The larger of the two ratios.
    pub fn worst(&self) -> f64 {
        self.rotation_ratio.max(self.translation_ratio)
    }
}

/// The probe of one frame, as the monitor sees it.
#[derive(Clone, Debug, PartialEq)]
pub enum Probe {
    /// Not probed.
    Skipped,
    /// Both refinements gave a pose.
    Measured(Convergence),
    /// The second refinement gave none (its reason).
    Failed(String),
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
    failed_probes_in_a_row: usize,
}

impl LockMonitor {
    /// A monitor with `options`.
    pub fn new(options: LockOptions) -> Self {
        LockMonitor { options, bad_in_a_row: 0, failed_probes_in_a_row: 0 }
    }

    /// Judges one frame: `refined` is Flow2Pose's pose (None on failure, with `failure` its
    /// reason), `predicted` the initial pose it corrected, `matches` and `inliers` its counts,
    /// `probe` the convergence probe's outcome. Failed probes are counted in a row of their
    /// own, so that frames between probes cannot hide a refinement that does not converge.
    pub fn judge(
        &mut self,
        predicted: &Isometry3<f64>,
        refined: Option<&Isometry3<f64>>,
        failure: Option<&str>,
        matches: usize,
        inliers: usize,
        probe: &Probe,
    ) -> FrameVerdict {
        let o = &self.options;
        let probe_reason = match probe {
            Probe::Skipped => None,
            Probe::Failed(why) => Some(format!("the probe's second refinement failed ({why})")),
            Probe::Measured(c) if c.worst() > o.max_contraction => Some(format!(
                "the refinement does not converge: starts {}° / {} m apart end {:.2}° / {:.3} m apart (ratio {:.2}, above {})",
                o.probe_deg,
                o.probe_m,
                c.rotation_ratio * o.probe_deg,
                c.translation_ratio * o.probe_m,
                c.worst(),
                o.max_contraction
            )),
            Probe::Measured(_) => None,
        };
        match (probe, &probe_reason) {
            (Probe::Skipped, _) => {}
            (_, Some(_)) => self.failed_probes_in_a_row += 1,
            (_, None) => self.failed_probes_in_a_row = 0,
        }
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
                    probe_reason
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
                let lost_after = o.lost_after.max(1);
                if self.bad_in_a_row >= lost_after || self.failed_probes_in_a_row >= lost_after {
                    FrameVerdict::Lost(reason)
                } else {
                    FrameVerdict::Coasting(reason)
                }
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
        assert_eq!(m.judge(&predicted, Some(&near), None, 1000, 500, &Probe::Skipped), FrameVerdict::Locked);
        assert!(matches!(m.judge(&predicted, Some(&far), None, 1000, 500, &Probe::Skipped), FrameVerdict::Coasting(r) if r.contains("correction")));
        assert!(matches!(m.judge(&predicted, Some(&near), None, 1000, 20, &Probe::Skipped), FrameVerdict::Coasting(r) if r.contains("20 inliers")));
        assert!(matches!(m.judge(&predicted, None, Some("3 matches"), 3, 0, &Probe::Skipped), FrameVerdict::Lost(r) if r == "3 matches"));
        // A trusted frame resets the count.
        let mut m = LockMonitor::new(LockOptions::default());
        for _ in 0..5 {
            assert!(matches!(m.judge(&predicted, Some(&near), None, 1000, 50, &Probe::Skipped), FrameVerdict::Coasting(r) if r.contains("ratio")));
            assert_eq!(m.judge(&predicted, Some(&near), None, 1000, 500, &Probe::Skipped), FrameVerdict::Locked);
        }
    }

    #[test]
    fn the_probe_measures_how_far_two_starts_stay_apart() {
        let o = LockOptions::default();
        let offset = o.probe_offset(7);
        assert!((offset.rotation.angle().to_degrees() - o.probe_deg).abs() < 1e-9);
        assert!((offset.translation.vector.norm() - o.probe_m).abs() < 1e-12);
        assert_eq!(offset, o.probe_offset(7), "the offset is a function of the frame");
        assert_ne!(offset, o.probe_offset(8));
        let start = pose([0.3, -0.1, 0.2], [0.02, -0.04, 0.1]);
        let second_start = offset * start;
        // A refinement that does nothing keeps the starts apart: ratios 1.
        let idle = Convergence::measure(&start, &second_start, &offset);
        assert!((idle.rotation_ratio - 1.0).abs() < 1e-9 && (idle.translation_ratio - 1.0).abs() < 1e-9, "{idle:?}");
        // One that reaches the same pose from both: ratios 0.
        let truth = pose([0.25, -0.12, 0.22], [0.0, -0.05, 0.11]);
        assert!(Convergence::measure(&truth, &truth, &offset).worst() < 1e-12);
        // One that removes a fraction f of every error keeps (1 − f) of the separation.
        let pull = |p: &Isometry3<f64>, f: f64| scale_motion(&(truth * p.inverse()), f) * p;
        let c = Convergence::measure(&pull(&start, 0.8), &pull(&second_start, 0.8), &offset);
        assert!((c.rotation_ratio - 0.2).abs() < 0.02 && (c.translation_ratio - 0.2).abs() < 0.05, "{c:?}");
    }

    #[test]
    fn refinements_that_do_not_converge_lose_the_lock_even_between_probes() {
        let o = LockOptions { probe_every: 2, ..LockOptions::default() };
        assert!(o.probes(0) && !o.probes(1) && o.probes(2));
        let mut m = LockMonitor::new(o);
        let predicted = pose([0.0; 3], [0.0; 3]);
        let near = pose([0.05, 0.0, 0.0], [0.0, 0.01, 0.0]);
        let idle = Probe::Measured(Convergence { rotation_ratio: 0.95, translation_ratio: 0.7 });
        let pulled = Probe::Measured(Convergence { rotation_ratio: 0.1, translation_ratio: 0.3 });
        assert_eq!(m.judge(&predicted, Some(&near), None, 1000, 500, &pulled), FrameVerdict::Locked);
        // Idle probes on every second frame, trusted frames between them: the third idle
        // probe in a row loses the lock although no two untrusted frames were adjacent.
        for round in 0..3 {
            let verdict = m.judge(&predicted, Some(&near), None, 1000, 500, &idle);
            match round {
                2 => assert!(matches!(&verdict, FrameVerdict::Lost(r) if r.contains("does not converge") && r.contains("0.95")), "{verdict:?}"),
                _ => assert!(matches!(&verdict, FrameVerdict::Coasting(r) if r.contains("does not converge")), "{verdict:?}"),
            }
            assert_eq!(m.judge(&predicted, Some(&near), None, 1000, 500, &Probe::Skipped), FrameVerdict::Locked);
        }
        // A converging probe resets the probe count.
        let mut m = LockMonitor::new(o);
        for _ in 0..4 {
            assert!(matches!(m.judge(&predicted, Some(&near), None, 1000, 500, &idle), FrameVerdict::Coasting(_)));
            assert!(matches!(m.judge(&predicted, Some(&near), None, 1000, 500, &Probe::Failed("2 matches".into())), FrameVerdict::Coasting(r) if r.contains("2 matches")));
            assert_eq!(m.judge(&predicted, Some(&near), None, 1000, 500, &pulled), FrameVerdict::Locked);
        }
    }
}
