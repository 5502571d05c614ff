//! Smooth 6-DoF platform trajectories as cumulative cubic B-splines (data-formats.md §5.4).
//!
//! Positions follow a uniform cubic B-spline; orientations the cumulative B-spline on SO(3)
//! (R = R_i · Π_j Exp(B̃_j(u)·Log(R_{j−1}⁻¹R_j))), so the pose is C²-smooth and can be evaluated
//! at any time: kHz for rendering, 10 Hz for the ground truth (like M3ED's `ts`), and per LiDAR
//! column. The pose is `world_from_body`, with the body frame x forward, y left, z up (the LiDAR
//! axes); the camera hangs off the body through the rig extrinsic ([`crate::rig`]).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::intersect::World;
use crate::scene::Region;

/// How the platform moves: speed, knot spacing and attitude freedom.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// A multirotor: about 1 m/s, free yaw, small roll and pitch (M3ED `falcon_*`).
    Drone,
    /// A hand-held rig: slow, jittery attitude.
    Handheld,
    /// A car: forward along the region's longest horizontal axis, yaw follows the heading.
    Car,
}

/// Per-profile motion parameters.
struct Motion {
    knot_dt_s: f64,
    speed_mps: f64,
    yaw_jitter_deg: f64,
    pitch_jitter_deg: f64,
    roll_jitter_deg: f64,
}

impl Profile {
    fn motion(self) -> Motion {
        match self {
            Profile::Drone => Motion { knot_dt_s: 1.0, speed_mps: 0.8, yaw_jitter_deg: 25.0, pitch_jitter_deg: 6.0, roll_jitter_deg: 4.0 },
            Profile::Handheld => Motion { knot_dt_s: 0.6, speed_mps: 0.4, yaw_jitter_deg: 30.0, pitch_jitter_deg: 10.0, roll_jitter_deg: 6.0 },
            Profile::Car => Motion { knot_dt_s: 1.0, speed_mps: 5.0, yaw_jitter_deg: 2.0, pitch_jitter_deg: 0.7, roll_jitter_deg: 0.5 },
        }
    }
}

/// A uniform cumulative cubic B-spline over `world_from_body` control poses.
#[derive(Clone, Debug)]
pub struct Trajectory {
    /// Time between knots, s.
    pub knot_dt_s: f64,
    /// Control positions of the body origin, world frame, m.
    pub positions: Vec<Vector3<f64>>,
    /// Control orientations `world_from_body`.
    pub rotations: Vec<UnitQuaternion<f64>>,
}

/// Cumulative basis B̃_1..3 of the uniform cubic B-spline at u ∈ [0, 1].
fn cumulative_basis(u: f64) -> [f64; 3] {
    let (u2, u3) = (u * u, u * u * u);
    [(5.0 + 3.0 * u - 3.0 * u2 + u3) / 6.0, (1.0 + 3.0 * u + 3.0 * u2 - 2.0 * u3) / 6.0, u3 / 6.0]
}

impl Trajectory {
    /// Builds a spline from control poses (at least 4) spaced `knot_dt_s` apart.
    pub fn from_control_poses(knot_dt_s: f64, poses: &[Isometry3<f64>]) -> Trajectory {
        assert!(poses.len() >= 4 && knot_dt_s > 0.0, "a cubic B-spline needs 4 control poses and a positive knot spacing");
        Trajectory {
            knot_dt_s,
            positions: poses.iter().map(|p| p.translation.vector).collect(),
            rotations: poses.iter().map(|p| p.rotation).collect(),
        }
    }

    /// Length of the time span the spline covers, s.
    pub fn duration_s(&self) -> f64 {
        (self.positions.len() - 3) as f64 * self.knot_dt_s
    }

    /// `world_from_body` at `t_s` seconds (clamped to [0, duration]).
    pub fn world_from_body(&self, t_s: f64) -> Isometry3<f64> {
        let segments = self.positions.len() - 3;
        let x = (t_s / self.knot_dt_s).clamp(0.0, segments as f64);
        let i = (x.floor() as usize).min(segments - 1);
        let u = x - i as f64;
        let b = cumulative_basis(u);
        let mut p = self.positions[i];
        let mut r = self.rotations[i];
        for j in 1..=3 {
            p += b[j - 1] * (self.positions[i + j] - self.positions[i + j - 1]);
            let delta = self.rotations[i + j - 1].inverse() * self.rotations[i + j];
            r *= UnitQuaternion::from_scaled_axis(delta.scaled_axis() * b[j - 1]);
        }
        Isometry3::from_parts(Translation3::from(p), r)
    }

    /// A random trajectory of `duration_s` seconds for `profile` inside `region`, keeping the
    /// control positions at least `clearance` m from every body. Deterministic for the RNG.
    pub fn generate(profile: Profile, region: &Region, world: &World, duration_s: f64, clearance: f64, rng: &mut impl Rng) -> Trajectory {
        let m = profile.motion();
        let knots = (duration_s / m.knot_dt_s).ceil().max(1.0) as usize + 3;
        let lo = Vector3::from(region.min);
        let hi = Vector3::from(region.max);
        let look_at = Vector3::from(region.look_at);
        let free = |p: &Vector3<f64>| !world.bodies.iter().any(|b| b.blocks(&Point3::from(*p), clearance));
        let mut uniform = |a: f64, b: f64| if b > a { rng.random_range(a..b) } else { a };
        let mut positions = Vec::with_capacity(knots);
        let mut headings = Vec::with_capacity(knots);
        match profile {
            Profile::Car => {
                // Drive along the longer horizontal axis of the region, swaying a little.
                let along = if hi.x - lo.x >= hi.y - lo.y { 0 } else { 1 };
                let side = 1 - along;
                let length = hi[along] - lo[along];
                let step = (m.speed_mps * m.knot_dt_s).min(length / knots as f64);
                let lane = 0.5 * (lo[side] + hi[side]);
                for k in 0..knots {
                    let mut p = Vector3::zeros();
                    p[along] = lo[along] + step * k as f64;
                    p[side] = lane + uniform(-0.15, 0.15);
                    p.z = lo.z;
                    positions.push(p);
                    let mut dir = Vector3::zeros();
                    dir[along] = 1.0;
                    headings.push(dir);
                }
            }
            Profile::Drone | Profile::Handheld => {
                let max_step = m.speed_mps * m.knot_dt_s;
                let centre = 0.5 * (lo + hi);
                let mut p = centre;
                for _ in 0..knots {
                    // A bounded random walk; retry steps that leave the region or hit a body.
                    let mut next = p;
                    for _ in 0..64 {
                        let step = Vector3::new(uniform(-1.0, 1.0), uniform(-1.0, 1.0), uniform(-0.5, 0.5)) * max_step;
                        let cand = (p + step).zip_zip_map(&lo, &hi, |v, a, b| v.clamp(a, b));
                        if free(&cand) {
                            next = cand;
                            break;
                        }
                    }
                    p = next;
                    positions.push(p);
                    let to_target = look_at - p;
                    headings.push(if to_target.norm() > 1e-6 { to_target } else { Vector3::x() });
                }
            }
        }
        let rotations = headings
            .iter()
            .map(|dir| {
                let yaw = dir.y.atan2(dir.x) + uniform(-1.0, 1.0) * m.yaw_jitter_deg.to_radians();
                // Body pitch is positive nose-down about y (z up, x forward).
                let pitch_to_target = if profile == Profile::Car { 0.0 } else { -dir.z.atan2(dir.x.hypot(dir.y)) };
                let pitch = (pitch_to_target.clamp(-0.35, 0.35)) + uniform(-1.0, 1.0) * m.pitch_jitter_deg.to_radians();
                let roll = uniform(-1.0, 1.0) * m.roll_jitter_deg.to_radians();
                UnitQuaternion::from_euler_angles(roll, pitch, yaw)
            })
            .collect::<Vec<_>>();
        // Keep consecutive quaternions in one hemisphere so the spline takes the short way.
        let mut rotations_signed: Vec<UnitQuaternion<f64>> = Vec::with_capacity(rotations.len());
        for q in rotations {
            match rotations_signed.last() {
                Some(prev) if prev.coords.dot(&q.coords) < 0.0 => rotations_signed.push(UnitQuaternion::new_unchecked(-q.into_inner())),
                _ => rotations_signed.push(q),
            }
        }
        Trajectory { knot_dt_s: m.knot_dt_s, positions, rotations: rotations_signed }
    }
}

/// Ground-truth sample times at 10 Hz (M3ED's LiDAR rate), µs, from 0 up to `duration_us`.
pub fn gt_times_us(duration_us: i64) -> Vec<i64> {
    (0..).map(|n| n * 100_000).take_while(|&t| t <= duration_us).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::new(x, 0.0, 0.0), UnitQuaternion::from_euler_angles(0.0, 0.0, yaw))
    }

    #[test]
    fn constant_velocity_spline_is_linear() {
        // Control points on a line with constant yaw increments: the B-spline reproduces them
        // (uniform cubic B-splines reproduce linear functions) shifted by one knot.
        let poses: Vec<_> = (0..8).map(|k| pose(k as f64, 0.1 * k as f64)).collect();
        let traj = Trajectory::from_control_poses(0.5, &poses);
        for i in 0..=20 {
            let t = traj.duration_s() * i as f64 / 20.0;
            let p = traj.world_from_body(t);
            let x = 1.0 + t / 0.5;
            assert!((p.translation.vector.x - x).abs() < 1e-9, "t {t}: {}", p.translation.vector.x);
            let yaw = p.rotation.euler_angles().2;
            assert!((yaw - 0.1 * x).abs() < 1e-9, "t {t}: yaw {yaw}");
        }
    }

    #[test]
    fn spline_is_continuous_across_knots() {
        let poses: Vec<_> = (0..7).map(|k| pose((k as f64 * 1.7).sin(), (k as f64 * 0.9).cos())).collect();
        let traj = Trajectory::from_control_poses(1.0, &poses);
        for knot in 1..4 {
            let a = traj.world_from_body(knot as f64 - 1e-7);
            let b = traj.world_from_body(knot as f64 + 1e-7);
            assert!((a.translation.vector - b.translation.vector).norm() < 1e-5);
            assert!(a.rotation.angle_to(&b.rotation) < 1e-5);
        }
    }

    #[test]
    fn gt_times_are_10_hz() {
        assert_eq!(gt_times_us(250_000), vec![0, 100_000, 200_000]);
    }
}
