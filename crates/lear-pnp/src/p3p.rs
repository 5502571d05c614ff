//! Minimal absolute-pose solver (P3P) following the conic-pencil construction of Ding, Yang,
//! Larsson, Olsson, Åström, *Revisiting the P3P Problem* (CVPR 2023), as summarised in pnp.md §2.4.
//!
//! Unknowns are the depths `λ_i > 0` with `λ_i b_i = R X_i + t`. The three distance constraints
//! `‖λ_i b_i − λ_j b_j‖² = a_ij` give two homogeneous quadrics `A`, `B` in `λ`; a degenerate member
//! `A + sB` of their pencil is a pair of planes through the origin, which we split with the
//! adjugate trick. Intersecting each plane with one quadric gives up to two depth directions per
//! plane, the third constraint fixes the scale, Newton polishes, and the pose follows from the
//! depths. Differences from the paper's code: every real root of the cubic is tried until one
//! splits into real planes (a unique real root always does), and no early exit on the second plane.

use nalgebra::{Matrix3, Vector3};

use crate::pose::CameraPose;

/// Up to four P3P solutions, stored inline so the RANSAC loop does not allocate.
#[derive(Debug, Clone)]
pub struct P3pSolutions {
    poses: [CameraPose; 4],
    len: usize,
}

impl Default for P3pSolutions {
    fn default() -> Self {
        Self { poses: [CameraPose::identity(); 4], len: 0 }
    }
}

impl P3pSolutions {
    /// The solutions found, in the order they were produced.
    pub fn as_slice(&self) -> &[CameraPose] {
        &self.poses[..self.len]
    }

    fn push(&mut self, pose: CameraPose) {
        if self.len < 4 {
            self.poses[self.len] = pose;
            self.len += 1;
        }
    }
}

/// Solves P3P for three unit bearing vectors `bearings` (camera frame) and their world points
/// `points_world` (metres). Writes every real solution with positive depths into `out`
/// (cleared first); degenerate input (coincident or collinear points, non-finite values) gives none.
pub fn p3p(bearings: &[Vector3<f64>; 3], points_world: &[Vector3<f64>; 3], out: &mut P3pSolutions) {
    out.len = 0;
    let [b0, b1, b2] = bearings;
    let [x0, x1, x2] = points_world;
    let d01 = x0 - x1;
    let d02 = x0 - x2;
    let d12 = x1 - x2;
    let (a01, a02, a12) = (d01.norm_squared(), d02.norm_squared(), d12.norm_squared());
    let a_max = a01.max(a02).max(a12);
    if !(a_max.is_finite() && a_max > 0.0) {
        return;
    }
    // Collinear or coincident world points: the rotation about their line is undetermined.
    let cross = d01.cross(&d02);
    if !(cross.norm_squared() > 1e-20 * a01 * a02) || a01.min(a02).min(a12) <= 1e-24 * a_max {
        return;
    }
    let (m01, m02, m12) = (b0.dot(b1), b0.dot(b2), b1.dot(b2));
    if !(m01.is_finite() && m02.is_finite() && m12.is_finite()) {
        return;
    }

    // λᵀ M_ij λ = a_ij, with M_ij the quadratic form of ‖λ_i b_i − λ_j b_j‖².
    let m_01 = Matrix3::new(1.0, -m01, 0.0, -m01, 1.0, 0.0, 0.0, 0.0, 0.0);
    let m_02 = Matrix3::new(1.0, 0.0, -m02, 0.0, 0.0, 0.0, -m02, 0.0, 1.0);
    let m_12 = Matrix3::new(0.0, 0.0, 0.0, 0.0, 1.0, -m12, 0.0, -m12, 1.0);
    // Homogeneous quadrics (scale-free): a12·E01 − a01·E12 and a12·E02 − a02·E12, over a_max.
    let quad_a = (m_01 * a12 - m_12 * a01) / a_max;
    let quad_b = (m_02 * a12 - m_12 * a02) / a_max;

    // det(A + sB) = det A + s·tr(adj(A)·B) + s²·tr(adj(B)·A) + s³·det B.
    let adj_a = adjugate(&quad_a);
    let adj_b = adjugate(&quad_b);
    let c0 = quad_a.determinant();
    let c1 = (adj_a * quad_b).trace();
    let c2 = (adj_b * quad_a).trace();
    let c3 = quad_b.determinant();
    let mut roots = [0.0; 3];
    let num_roots = cubic_real_roots(c3, c2, c1, c0, &mut roots);

    // The scale comes from the longest side (best conditioned).
    let (scale_form, scale_a) = if a12 >= a01 && a12 >= a02 {
        (m_12, a12)
    } else if a01 >= a02 {
        (m_01, a01)
    } else {
        (m_02, a02)
    };
    let eq = DistanceEquations { m01, m02, m12, a01, a02, a12 };

    // A cubic whose leading coefficient vanishes has its root at s = ∞: B itself is degenerate.
    let scale_c = c0.abs().max(c1.abs()).max(c2.abs()).max(c3.abs());
    let infinite_root = c3.abs() <= 1e-12 * scale_c;
    let candidates = roots[..num_roots].iter().map(|&s| Some(s)).chain(infinite_root.then_some(None));
    for root in candidates {
        // Degenerate conic C, and the quadric Q to intersect its planes with: on a plane of C,
        // A = −s·B, so intersect with B when |s| ≤ 1 and with A otherwise.
        let (conic, other) = match root {
            Some(s) => (quad_a + quad_b * s, if s.abs() <= 1.0 { &quad_b } else { &quad_a }),
            None => (quad_b, &quad_a),
        };
        let Some((p, q)) = split_degenerate_conic(&conic) else { continue };
        for plane in [p, q] {
            intersect_plane(&plane, other, &scale_form, scale_a, &eq, bearings, points_world, out);
        }
        break;
    }
}

/// The three distance equations `λ_i² + λ_j² − 2 m_ij λ_i λ_j = a_ij`.
struct DistanceEquations {
    m01: f64,
    m02: f64,
    m12: f64,
    a01: f64,
    a02: f64,
    a12: f64,
}

impl DistanceEquations {
    fn residual(&self, l: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            l[0] * l[0] + l[1] * l[1] - 2.0 * self.m01 * l[0] * l[1] - self.a01,
            l[0] * l[0] + l[2] * l[2] - 2.0 * self.m02 * l[0] * l[2] - self.a02,
            l[1] * l[1] + l[2] * l[2] - 2.0 * self.m12 * l[1] * l[2] - self.a12,
        )
    }

    /// Up to 5 Newton steps on the three equations (pnp.md §2.4 step 5).
    fn polish(&self, l: &mut Vector3<f64>) {
        let tol = 1e-13 * self.a01.max(self.a02).max(self.a12);
        for _ in 0..5 {
            let r = self.residual(l);
            if r.abs().sum() < tol {
                break;
            }
            let j = Matrix3::new(
                2.0 * (l[0] - self.m01 * l[1]),
                2.0 * (l[1] - self.m01 * l[0]),
                0.0,
                2.0 * (l[0] - self.m02 * l[2]),
                0.0,
                2.0 * (l[2] - self.m02 * l[0]),
                0.0,
                2.0 * (l[1] - self.m12 * l[2]),
                2.0 * (l[2] - self.m12 * l[1]),
            );
            let Some(step) = j.lu().solve(&r) else { break };
            let next = *l - step;
            if !(next.iter().all(|v| v.is_finite())) {
                break;
            }
            *l = next;
        }
    }
}

/// Intersects the plane `planeᵀλ = 0` with the quadric `λᵀQλ = 0`, scales each direction with
/// `λᵀ M λ = a`, and pushes the poses of the all-positive depth vectors.
#[allow(clippy::too_many_arguments)]
fn intersect_plane(
    plane: &Vector3<f64>,
    quadric: &Matrix3<f64>,
    scale_form: &Matrix3<f64>,
    scale_a: f64,
    eq: &DistanceEquations,
    bearings: &[Vector3<f64>; 3],
    points_world: &[Vector3<f64>; 3],
    out: &mut P3pSolutions,
) {
    // Solve the plane for its largest coefficient: λ = μ₁ e₁ + μ₂ e₂.
    let k = plane.iamax();
    if plane[k] == 0.0 || !plane[k].is_finite() {
        return;
    }
    let (i1, i2) = match k {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let mut e1 = Vector3::zeros();
    e1[i1] = 1.0;
    e1[k] = -plane[i1] / plane[k];
    let mut e2 = Vector3::zeros();
    e2[i2] = 1.0;
    e2[k] = -plane[i2] / plane[k];
    let q11 = e1.dot(&(quadric * e1));
    let q12 = e1.dot(&(quadric * e2));
    let q22 = e2.dot(&(quadric * e2));
    // q11 μ₁² + 2 q12 μ₁μ₂ + q22 μ₂² = 0
    let disc = q12 * q12 - q11 * q22;
    if !(disc >= 0.0) {
        return;
    }
    let sq = disc.sqrt();
    let directions: [Vector3<f64>; 2] = if q11.abs() >= q22.abs() {
        if q11 == 0.0 {
            return;
        }
        [e1 * ((-q12 + sq) / q11) + e2, e1 * ((-q12 - sq) / q11) + e2]
    } else {
        [e1 + e2 * ((-q12 + sq) / q22), e1 + e2 * ((-q12 - sq) / q22)]
    };
    for (n, d) in directions.iter().enumerate() {
        if n == 1 && sq == 0.0 {
            break; // double root: one direction
        }
        let form = d.dot(&(scale_form * d));
        if !(form > 0.0) {
            continue;
        }
        let mut depths = d * (scale_a / form).sqrt();
        if depths[0] < 0.0 {
            depths = -depths;
        }
        if !(depths[0] > 0.0 && depths[1] > 0.0 && depths[2] > 0.0) {
            continue;
        }
        eq.polish(&mut depths);
        if !(depths[0] > 0.0 && depths[1] > 0.0 && depths[2] > 0.0) {
            continue;
        }
        if let Some(pose) = pose_from_depths(&depths, bearings, points_world) {
            out.push(pose);
        }
    }
}

/// Pose from the depths: `R = [v₁, v₂, v₁×v₂]·[X₀₁, X₀₂, X₀₁×X₀₂]⁻¹`, `t = λ₀b₀ − R X₀`
/// (pnp.md §2.4 step 6).
fn pose_from_depths(
    depths: &Vector3<f64>,
    bearings: &[Vector3<f64>; 3],
    points_world: &[Vector3<f64>; 3],
) -> Option<CameraPose> {
    let c0 = bearings[0] * depths[0];
    let v1 = c0 - bearings[1] * depths[1];
    let v2 = c0 - bearings[2] * depths[2];
    let x01 = points_world[0] - points_world[1];
    let x02 = points_world[0] - points_world[2];
    let y = Matrix3::from_columns(&[v1, v2, v1.cross(&v2)]);
    let x = Matrix3::from_columns(&[x01, x02, x01.cross(&x02)]);
    let x_inv = x.try_inverse()?;
    let rotation = y * x_inv;
    let translation = c0 - rotation * points_world[0];
    if !(rotation.iter().all(|v| v.is_finite()) && translation.iter().all(|v| v.is_finite())) {
        return None;
    }
    Some(CameraPose::from_matrix(&rotation, translation))
}

/// Adjugate (transposed cofactor matrix) of a 3×3 matrix.
fn adjugate(m: &Matrix3<f64>) -> Matrix3<f64> {
    let c = |r0: usize, r1: usize, c0: usize, c1: usize| m[(r0, c0)] * m[(r1, c1)] - m[(r0, c1)] * m[(r1, c0)];
    Matrix3::new(
        c(1, 2, 1, 2),
        -c(0, 2, 1, 2),
        c(0, 1, 1, 2),
        -c(1, 2, 0, 2),
        c(0, 2, 0, 2),
        -c(0, 1, 0, 2),
        c(1, 2, 0, 1),
        -c(0, 2, 0, 1),
        c(0, 1, 0, 1),
    )
}

/// Splits a degenerate symmetric conic `C = p qᵀ + q pᵀ` into its two real planes `(p, q)`.
/// `adj(C) = −(p×q)(p×q)ᵀ`: a positive diagonal means the planes are complex conjugates (no real
/// split, `None`). Adding the cross-product matrix of `±(p×q)` makes `C` rank one, `2 p qᵀ`.
fn split_degenerate_conic(conic: &Matrix3<f64>) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let adj = adjugate(conic);
    let diag = adj.diagonal();
    let i = diag.iamax();
    let scale = conic.abs().max();
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    let rank_one = if diag[i].abs() <= 1e-24 * scale * scale {
        // Rank one already (a double plane): C = σ p pᵀ.
        *conic
    } else if diag[i] < 0.0 {
        let beta = (-diag[i]).sqrt();
        let z = adj.column(i) / beta;
        let skew = Matrix3::new(0.0, -z[2], z[1], z[2], 0.0, -z[0], -z[1], z[0], 0.0);
        conic + skew
    } else {
        return None;
    };
    let (mut best, mut row, mut col) = (0.0, 0, 0);
    for r in 0..3 {
        for c in 0..3 {
            let v = rank_one[(r, c)].abs();
            if v > best {
                best = v;
                row = r;
                col = c;
            }
        }
    }
    if !(best > 0.0) {
        return None;
    }
    Some((rank_one.column(col).into_owned(), rank_one.row(row).transpose()))
}

/// Real roots of `c3 s³ + c2 s² + c1 s + c0`, written into `roots`; returns how many. Lower-degree
/// polynomials (vanishing leading coefficients) are handled. Each root gets two Newton steps.
pub(crate) fn cubic_real_roots(c3: f64, c2: f64, c1: f64, c0: f64, roots: &mut [f64; 3]) -> usize {
    let scale = c3.abs().max(c2.abs()).max(c1.abs()).max(c0.abs());
    if !(scale > 0.0 && scale.is_finite()) {
        return 0;
    }
    let n = if c3.abs() <= 1e-12 * scale {
        quadratic_real_roots(c2, c1, c0, roots, scale)
    } else {
        let (a, b, c) = (c2 / c3, c1 / c3, c0 / c3);
        // Depressed cubic y³ + p y + q = 0 with s = y − a/3.
        let p = b - a * a / 3.0;
        let q = 2.0 * a * a * a / 27.0 - a * b / 3.0 + c;
        let disc = 0.25 * q * q + p * p * p / 27.0;
        let shift = -a / 3.0;
        if disc > 0.0 {
            let sq = disc.sqrt();
            // Pick the sign that avoids cancellation.
            let u = (-0.5 * q - q.signum() * sq).cbrt();
            let v = if u != 0.0 { -p / (3.0 * u) } else { 0.0 };
            roots[0] = u + v + shift;
            1
        } else if p == 0.0 {
            roots[0] = shift;
            1
        } else {
            let r = (-p / 3.0).sqrt();
            let cos_phi = (1.5 * q / (p * r)).clamp(-1.0, 1.0);
            let phi = cos_phi.acos();
            for (k, root) in roots.iter_mut().enumerate() {
                *root = 2.0 * r * (phi / 3.0 - 2.0 * std::f64::consts::PI * k as f64 / 3.0).cos() + shift;
            }
            3
        }
    };
    for root in roots[..n].iter_mut() {
        for _ in 0..2 {
            let f = ((c3 * *root + c2) * *root + c1) * *root + c0;
            let df = (3.0 * c3 * *root + 2.0 * c2) * *root + c1;
            if df != 0.0 && df.is_finite() {
                let next = *root - f / df;
                if next.is_finite() {
                    *root = next;
                }
            }
        }
    }
    n
}

fn quadratic_real_roots(a: f64, b: f64, c: f64, roots: &mut [f64; 3], scale: f64) -> usize {
    if a.abs() <= 1e-12 * scale {
        if b.abs() <= 1e-12 * scale {
            return 0;
        }
        roots[0] = -c / b;
        return 1;
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return 0;
    }
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    roots[0] = q / a;
    if q == 0.0 {
        return 1;
    }
    roots[1] = c / q;
    2
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::SplitMix64;
    use nalgebra::UnitQuaternion;

    fn uniform(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A random camera and three points in front of it.
    fn random_problem(rng: &mut SplitMix64) -> (CameraPose, [Vector3<f64>; 3], [Vector3<f64>; 3]) {
        let axis = Vector3::new(uniform(rng, -1.0, 1.0), uniform(rng, -1.0, 1.0), uniform(rng, -1.0, 1.0));
        let q = UnitQuaternion::from_scaled_axis(axis * 3.0);
        let t = Vector3::new(uniform(rng, -2.0, 2.0), uniform(rng, -2.0, 2.0), uniform(rng, -2.0, 2.0));
        let pose = CameraPose::from_quaternion(q, t);
        let mut bearings = [Vector3::zeros(); 3];
        let mut world = [Vector3::zeros(); 3];
        for i in 0..3 {
            let p_cam = Vector3::new(uniform(rng, -1.0, 1.0), uniform(rng, -1.0, 1.0), 1.0) * uniform(rng, 1.0, 10.0);
            bearings[i] = p_cam.normalize();
            world[i] = pose.rotation.transpose() * (p_cam - t);
        }
        (pose, bearings, world)
    }

    #[test]
    fn recovers_true_pose_and_all_solutions_are_valid() {
        let mut rng = SplitMix64::new(42);
        let mut out = P3pSolutions::default();
        let mut worst: f64 = 0.0;
        for _ in 0..2000 {
            let (truth, bearings, world) = random_problem(&mut rng);
            p3p(&bearings, &world, &mut out);
            assert!(!out.as_slice().is_empty(), "no solution");
            // Every solution reprojects the three points exactly (it is a real solution) ...
            for s in out.as_slice() {
                assert!((s.rotation.transpose() * s.rotation - Matrix3::identity()).norm() < 1e-8);
                for i in 0..3 {
                    let z = s.transform(&world[i]);
                    assert!(z.z > 0.0);
                    assert!((z.normalize() - bearings[i]).norm() < 1e-6, "solution does not fit");
                }
            }
            // ... and the true pose is among them.
            let best = out
                .as_slice()
                .iter()
                .map(|s| (s.rotation - truth.rotation).norm() + (s.translation - truth.translation).norm())
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(best);
        }
        assert!(worst < 1e-6, "true pose missed by {worst}");
    }

    /// All real solutions: no fewer than a brute-force scan of the depth ratio finds.
    #[test]
    fn finds_every_real_solution() {
        let mut rng = SplitMix64::new(3);
        let mut out = P3pSolutions::default();
        let mut multi = 0;
        for _ in 0..300 {
            let (_, bearings, world) = random_problem(&mut rng);
            p3p(&bearings, &world, &mut out);
            // The scan finds sign changes only, so it is a lower bound (it misses tangencies and
            // roots beside the branch point); our solutions are checked to be real and distinct.
            let expected = brute_force_count(&bearings, &world);
            let found = out.as_slice();
            assert!(found.len() >= expected, "found {} solutions, the scan {expected}", found.len());
            for (i, a) in found.iter().enumerate() {
                for b in &found[..i] {
                    assert!((a.rotation - b.rotation).norm() + (a.translation - b.translation).norm() > 1e-6, "duplicate");
                }
            }
            multi += usize::from(expected > 1);
        }
        assert!(multi > 10, "test too easy: {multi} problems with several solutions");
    }

    /// Counts real positive solutions by scanning λ₁ = x·λ₀ and solving the rest in closed form:
    /// from E01, λ₀ is fixed by x; from E02 two λ₂ candidates; E12's residual changes sign at a
    /// solution.
    fn brute_force_count(b: &[Vector3<f64>; 3], x: &[Vector3<f64>; 3]) -> usize {
        let a01 = (x[0] - x[1]).norm_squared();
        let a02 = (x[0] - x[2]).norm_squared();
        let a12 = (x[1] - x[2]).norm_squared();
        let (m01, m02, m12) = (b[0].dot(&b[1]), b[0].dot(&b[2]), b[1].dot(&b[2]));
        let residual = |ratio: f64, branch: f64| -> Option<f64> {
            let denom = 1.0 + ratio * ratio - 2.0 * m01 * ratio;
            let l0 = (a01 / denom).sqrt();
            let l1 = ratio * l0;
            // λ₂² − 2 m02 λ₀ λ₂ + λ₀² − a02 = 0
            let disc = m02 * m02 * l0 * l0 - (l0 * l0 - a02);
            if disc < 0.0 {
                return None;
            }
            let l2 = m02 * l0 + branch * disc.sqrt();
            if l2 <= 0.0 {
                return None;
            }
            Some(l1 * l1 + l2 * l2 - 2.0 * m12 * l1 * l2 - a12)
        };
        let mut count = 0;
        for branch in [1.0, -1.0] {
            let steps = 400_000;
            let mut prev: Option<f64> = None;
            for k in 1..steps {
                let ratio = 50.0 * k as f64 / steps as f64;
                let r = residual(ratio, branch);
                if let (Some(p), Some(c)) = (prev, r)
                    && p.signum() != c.signum()
                {
                    count += 1;
                }
                prev = r;
            }
        }
        count
    }

    #[test]
    fn degenerate_input_gives_no_solution() {
        let mut out = P3pSolutions::default();
        let b = [Vector3::z(), Vector3::new(0.1, 0.0, 1.0).normalize(), Vector3::new(0.0, 0.1, 1.0).normalize()];
        let collinear = [Vector3::new(0.0, 0.0, 5.0), Vector3::new(1.0, 0.0, 5.0), Vector3::new(2.0, 0.0, 5.0)];
        p3p(&b, &collinear, &mut out);
        assert!(out.as_slice().is_empty());
        let coincident = [Vector3::new(0.0, 0.0, 5.0); 3];
        p3p(&b, &coincident, &mut out);
        assert!(out.as_slice().is_empty());
        let nan = [Vector3::new(f64::NAN, 0.0, 5.0), Vector3::new(1.0, 0.0, 5.0), Vector3::new(0.0, 1.0, 5.0)];
        p3p(&b, &nan, &mut out);
        assert!(out.as_slice().is_empty());
    }

    #[test]
    fn cubic_roots() {
        let mut r = [0.0; 3];
        // (s − 1)(s − 2)(s + 3) = s³ − 7s + 6
        assert_eq!(cubic_real_roots(1.0, 0.0, -7.0, 6.0, &mut r), 3);
        let mut sorted = r;
        sorted.sort_by(f64::total_cmp);
        for (a, b) in sorted.iter().zip([-3.0, 1.0, 2.0]) {
            assert!((a - b).abs() < 1e-12);
        }
        // s³ + s + 1: one real root ≈ −0.6823278
        assert_eq!(cubic_real_roots(1.0, 0.0, 1.0, 1.0, &mut r), 1);
        assert!((r[0] + 0.682_327_803_828_019_3).abs() < 1e-12);
        // Degenerate to a quadratic: 2s² − 8 = 0.
        assert_eq!(cubic_real_roots(0.0, 2.0, 0.0, -8.0, &mut r), 2);
    }
}
