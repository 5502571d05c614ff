//! Levenberg–Marquardt refinement of a 6-DoF camera pose with a robust loss (IRLS), as PoseLib's
//! `bundle_adjust` for absolute pose (pnp.md §2.9). Used by the RANSAC local optimisation
//! (truncated loss, 25 iterations) and by the final refinement (Huber, 100 iterations).

use nalgebra::{Matrix6, UnitQuaternion, Vector3, Vector6};

use crate::loss::RobustLoss;
use crate::pose::CameraPose;

/// Options of the LM loop; defaults are PoseLib 2.0.5's `BundleOptions` (pnp.md §2.9).
/// Tolerances are in the units of the residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmOptions {
    /// Maximum LM iterations (accepted and rejected steps).
    pub max_iterations: usize,
    /// Starting damping λ.
    pub initial_lambda: f64,
    /// Lower bound on λ.
    pub min_lambda: f64,
    /// Upper bound on λ.
    pub max_lambda: f64,
    /// Stop when ‖JᵀWr‖ falls below this.
    pub gradient_tol: f64,
    /// Stop when the step ‖δ‖ falls below this.
    pub step_tol: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            initial_lambda: 1e-3,
            min_lambda: 1e-10,
            max_lambda: 1e10,
            gradient_tol: 1e-10,
            step_tol: 1e-8,
        }
    }
}

/// What one LM run did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmReport {
    /// Iterations run (accepted or rejected steps).
    pub iterations: usize,
    /// Robust cost `Σ ρ(‖r_i‖²)` at the start.
    pub initial_cost: f64,
    /// Robust cost at the end.
    pub final_cost: f64,
}

/// 2D–3D correspondences in structure-of-arrays form (the scoring loops vectorise over it).
///
/// The residual of point `i` is `(sx·X_c/Z_c − u_i, sy·Y_c/Z_c − v_i)` with `X_c = R·X_i + t`.
/// For RANSAC, `(u, v)` are normalised image coordinates and `sx = sy = 1`; for the final
/// refinement, they are `(pixel − principal point)/f` and `(sx, sy) = (fx/f, fy/f)`, i.e. the
/// pixel residual divided by `f` (PoseLib's rescaled camera, pnp.md §2.1 item 3).
#[derive(Debug, Clone, Default)]
pub struct Correspondences {
    /// Image coordinate along the columns.
    pub u: Vec<f64>,
    /// Image coordinate along the rows.
    pub v: Vec<f64>,
    /// World X, metres.
    pub x: Vec<f64>,
    /// World Y, metres.
    pub y: Vec<f64>,
    /// World Z, metres.
    pub z: Vec<f64>,
    /// Column scale `sx`.
    pub scale_u: f64,
    /// Row scale `sy`.
    pub scale_v: f64,
}

impl Correspondences {
    /// Empty set with unit scales and room for `n` points.
    pub fn with_capacity(n: usize, scale_u: f64, scale_v: f64) -> Self {
        Self {
            u: Vec::with_capacity(n),
            v: Vec::with_capacity(n),
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            z: Vec::with_capacity(n),
            scale_u,
            scale_v,
        }
    }

    /// Appends one correspondence.
    pub fn push(&mut self, uv: [f64; 2], p_world: [f64; 3]) {
        self.u.push(uv[0]);
        self.v.push(uv[1]);
        self.x.push(p_world[0]);
        self.y.push(p_world[1]);
        self.z.push(p_world[2]);
    }

    /// Number of correspondences.
    pub fn len(&self) -> usize {
        self.u.len()
    }

    /// True if there are none.
    pub fn is_empty(&self) -> bool {
        self.u.is_empty()
    }
}

/// Robust cost `Σ ρ(‖r_i‖²)` over the points in front of the camera (points with `Z_c ≤ 0` are
/// skipped, as in PoseLib).
pub fn robust_cost(pose: &CameraPose, data: &Correspondences, loss: &RobustLoss) -> f64 {
    let r = &pose.rotation;
    let t = &pose.translation;
    let mut cost = 0.0;
    for i in 0..data.len() {
        let (px, py, pz) = (data.x[i], data.y[i], data.z[i]);
        let zc = r[(2, 0)] * px + r[(2, 1)] * py + r[(2, 2)] * pz + t[2];
        if !(zc > 0.0) {
            continue;
        }
        let xc = r[(0, 0)] * px + r[(0, 1)] * py + r[(0, 2)] * pz + t[0];
        let yc = r[(1, 0)] * px + r[(1, 1)] * py + r[(1, 2)] * pz + t[1];
        let inv_z = 1.0 / zc;
        let ru = data.scale_u * xc * inv_z - data.u[i];
        let rv = data.scale_v * yc * inv_z - data.v[i];
        cost += loss.loss(ru * ru + rv * rv);
    }
    cost
}

/// Accumulates the weighted normal equations `H = Σ wᵢ JᵢᵀJᵢ`, `g = Σ wᵢ Jᵢᵀrᵢ` for the step
/// `δ = (ω, δt)`: `R ← R·exp([ω]×)`, `t ← t + R·δt` (pnp.md §2.9).
fn normal_equations(pose: &CameraPose, data: &Correspondences, loss: &RobustLoss) -> (Matrix6<f64>, Vector6<f64>) {
    let r = &pose.rotation;
    let t = &pose.translation;
    // Upper triangle of H, row-major, and g.
    let mut h = [[0.0f64; 6]; 6];
    let mut g = [0.0f64; 6];
    for i in 0..data.len() {
        let p = Vector3::new(data.x[i], data.y[i], data.z[i]);
        let zc = r[(2, 0)] * p.x + r[(2, 1)] * p.y + r[(2, 2)] * p.z + t[2];
        if !(zc > 0.0) {
            continue;
        }
        let xc = r[(0, 0)] * p.x + r[(0, 1)] * p.y + r[(0, 2)] * p.z + t[0];
        let yc = r[(1, 0)] * p.x + r[(1, 1)] * p.y + r[(1, 2)] * p.z + t[1];
        let inv_z = 1.0 / zc;
        let (nx, ny) = (xc * inv_z, yc * inv_z);
        let ru = data.scale_u * nx - data.u[i];
        let rv = data.scale_v * ny - data.v[i];
        let w = loss.weight(ru * ru + rv * rv);
        if w == 0.0 {
            continue;
        }
        // d r / d X_c (2×3) times R gives d r / d δt; d r / d ω = −D [X]× → row X × d.
        let su = data.scale_u * inv_z;
        let sv = data.scale_v * inv_z;
        let du = Vector3::new(
            su * (r[(0, 0)] - nx * r[(2, 0)]),
            su * (r[(0, 1)] - nx * r[(2, 1)]),
            su * (r[(0, 2)] - nx * r[(2, 2)]),
        );
        let dv = Vector3::new(
            sv * (r[(1, 0)] - ny * r[(2, 0)]),
            sv * (r[(1, 1)] - ny * r[(2, 1)]),
            sv * (r[(1, 2)] - ny * r[(2, 2)]),
        );
        let wu = p.cross(&du);
        let wv = p.cross(&dv);
        let ju = [wu.x, wu.y, wu.z, du.x, du.y, du.z];
        let jv = [wv.x, wv.y, wv.z, dv.x, dv.y, dv.z];
        for a in 0..6 {
            let (wa, wb) = (w * ju[a], w * jv[a]);
            for b in a..6 {
                h[a][b] += wa * ju[b] + wb * jv[b];
            }
            g[a] += wa * ru + wb * rv;
        }
    }
    let mut hm = Matrix6::zeros();
    for a in 0..6 {
        for b in a..6 {
            hm[(a, b)] = h[a][b];
            hm[(b, a)] = h[a][b];
        }
    }
    (hm, Vector6::from_column_slice(&g))
}

/// Applies the step `δ = (ω, δt)`: `R ← R·exp([ω]×)`, `t ← t + R·δt`.
fn apply_step(pose: &CameraPose, delta: &Vector6<f64>) -> CameraPose {
    let omega = Vector3::new(delta[0], delta[1], delta[2]);
    let dt = Vector3::new(delta[3], delta[4], delta[5]);
    let q = pose.quaternion * UnitQuaternion::from_scaled_axis(omega);
    let q = UnitQuaternion::new_normalize(q.into_inner());
    CameraPose::from_quaternion(q, pose.translation + pose.rotation * dt)
}

/// Refines `pose` in place by LM on `data` with `loss` (pnp.md §2.9): damping `(H + λI)`,
/// λ ÷ 10 on an accepted step and × 10 on a rejected one, stop on a small gradient, a small
/// step or after `max_iterations`.
pub fn refine_pose(pose: &mut CameraPose, data: &Correspondences, loss: &RobustLoss, options: &LmOptions) -> LmReport {
    let mut lambda = options.initial_lambda;
    let mut cost = robust_cost(pose, data, loss);
    let initial_cost = cost;
    let mut recompute = true;
    let (mut h, mut g) = (Matrix6::zeros(), Vector6::zeros());
    let mut iterations = 0;
    while iterations < options.max_iterations {
        if recompute {
            (h, g) = normal_equations(pose, data, loss);
            if !(g.norm() >= options.gradient_tol) {
                break;
            }
        }
        iterations += 1;
        let mut damped = h;
        for k in 0..6 {
            damped[(k, k)] += lambda;
        }
        let Some(chol) = damped.cholesky() else {
            lambda = (lambda * 10.0).min(options.max_lambda);
            recompute = false;
            continue;
        };
        let delta = -chol.solve(&g);
        if !(delta.norm() >= options.step_tol) {
            break;
        }
        let candidate = apply_step(pose, &delta);
        let new_cost = robust_cost(&candidate, data, loss);
        if new_cost < cost {
            *pose = candidate;
            cost = new_cost;
            lambda = (lambda / 10.0).max(options.min_lambda);
            recompute = true;
        } else {
            lambda = (lambda * 10.0).min(options.max_lambda);
            recompute = false;
        }
    }
    LmReport { iterations, initial_cost, final_cost: cost }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::SplitMix64;

    fn uniform(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn synthetic(rng: &mut SplitMix64, n: usize, noise: f64) -> (CameraPose, Correspondences) {
        let truth = CameraPose::from_quaternion(
            UnitQuaternion::from_euler_angles(0.4, -0.2, 1.3),
            Vector3::new(0.3, -0.5, 2.0),
        );
        let mut data = Correspondences::with_capacity(n, 1.0, 1.0);
        for _ in 0..n {
            let p_cam = Vector3::new(uniform(rng, -1.0, 1.0), uniform(rng, -0.6, 0.6), 1.0) * uniform(rng, 1.0, 20.0);
            let p_world = truth.rotation.transpose() * (p_cam - truth.translation);
            let uv = [p_cam.x / p_cam.z + noise * uniform(rng, -1.0, 1.0), p_cam.y / p_cam.z + noise * uniform(rng, -1.0, 1.0)];
            data.push(uv, [p_world.x, p_world.y, p_world.z]);
        }
        (truth, data)
    }

    #[test]
    fn converges_from_perturbed_starts() {
        let mut rng = SplitMix64::new(11);
        let (truth, data) = synthetic(&mut rng, 200, 0.0);
        for loss in [RobustLoss::Trivial, RobustLoss::Huber(0.01), RobustLoss::Cauchy(0.01), RobustLoss::Truncated(0.5)] {
            for trial in 0..20 {
                let omega = Vector3::new(uniform(&mut rng, -1.0, 1.0), uniform(&mut rng, -1.0, 1.0), uniform(&mut rng, -1.0, 1.0)) * 0.05;
                let dt = Vector3::new(uniform(&mut rng, -1.0, 1.0), uniform(&mut rng, -1.0, 1.0), uniform(&mut rng, -1.0, 1.0)) * 0.1;
                let mut pose = CameraPose::from_quaternion(
                    truth.quaternion * UnitQuaternion::from_scaled_axis(omega),
                    truth.translation + dt,
                );
                let report = refine_pose(&mut pose, &data, &loss, &LmOptions::default());
                let rot_err = (pose.quaternion.inverse() * truth.quaternion).angle();
                let t_err = (pose.translation - truth.translation).norm();
                assert!(rot_err < 1e-7 && t_err < 1e-6, "{loss:?} trial {trial}: {rot_err} rad, {t_err} m after {report:?}");
                assert!(report.final_cost <= report.initial_cost);
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let mut rng = SplitMix64::new(5);
        let (truth, data) = synthetic(&mut rng, 30, 0.01);
        let loss = RobustLoss::Trivial;
        let (_, g) = normal_equations(&truth, &data, &loss);
        // g = Jᵀr = ½ ∇ cost for the trivial loss.
        for k in 0..6 {
            let mut d = Vector6::zeros();
            let h = 1e-7;
            d[k] = h;
            let plus = robust_cost(&apply_step(&truth, &d), &data, &loss);
            d[k] = -h;
            let minus = robust_cost(&apply_step(&truth, &d), &data, &loss);
            let numeric = 0.5 * (plus - minus) / (2.0 * h);
            assert!((numeric - g[k]).abs() < 1e-6 * (1.0 + g[k].abs()), "component {k}: {numeric} vs {}", g[k]);
        }
    }

    #[test]
    fn noisy_least_squares_lowers_cost() {
        let mut rng = SplitMix64::new(9);
        let (truth, data) = synthetic(&mut rng, 500, 0.003);
        let mut pose = truth;
        let report = refine_pose(&mut pose, &data, &RobustLoss::Huber(0.003), &LmOptions::default());
        assert!(report.final_cost < report.initial_cost);
        assert!((pose.translation - truth.translation).norm() < 0.05);
    }

    #[test]
    fn points_behind_are_ignored() {
        let mut data = Correspondences::with_capacity(1, 1.0, 1.0);
        data.push([0.0, 0.0], [0.0, 0.0, -5.0]);
        let mut pose = CameraPose::identity();
        let report = refine_pose(&mut pose, &data, &RobustLoss::Trivial, &LmOptions::default());
        assert_eq!(report.final_cost, 0.0);
        assert_eq!(pose, CameraPose::identity());
    }
}
