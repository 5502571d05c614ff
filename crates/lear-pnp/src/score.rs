//! MSAC scoring, the RANSAC hot path: every model is scored on all N points (pnp.md §2.5).
//!
//! The loop runs over structure-of-arrays data in blocks of four independent lanes so the
//! compiler vectorises it; on x86-64 CPUs with AVX2 and FMA a copy compiled for those features
//! is chosen at run time (the workspace builds for baseline x86-64).

use crate::lm::Correspondences;
use crate::pose::CameraPose;

/// MSAC score `Σ min(r², τ²)` (points behind the camera cost `τ²`) and the inlier count
/// (`r² < τ²` and `Z_c > 0`) of `pose` on normalised `data` (pnp.md §2.5).
pub fn msac_score(pose: &CameraPose, data: &Correspondences, sq_threshold: f64) -> (f64, usize) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports AVX2 and FMA (checked just above), which is the only
            // requirement of the `target_feature` function.
            return unsafe { msac_score_avx2(pose, data, sq_threshold) };
        }
    }
    msac_score_kernel(pose, data, sq_threshold)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn msac_score_avx2(pose: &CameraPose, data: &Correspondences, sq_threshold: f64) -> (f64, usize) {
    msac_score_kernel(pose, data, sq_threshold)
}

const LANES: usize = 4;
const CHUNK: usize = 64;

#[inline(always)]
fn msac_score_kernel(pose: &CameraPose, data: &Correspondences, sq_threshold: f64) -> (f64, usize) {
    let r = &pose.rotation;
    let t = &pose.translation;
    let rm = [
        r[(0, 0)], r[(0, 1)], r[(0, 2)],
        r[(1, 0)], r[(1, 1)], r[(1, 2)],
        r[(2, 0)], r[(2, 1)], r[(2, 2)],
    ];
    let (t0, t1, t2) = (t[0], t[1], t[2]);
    let n = data.len();
    let (u, v, x, y, z) = (&data.u[..n], &data.v[..n], &data.x[..n], &data.y[..n], &data.z[..n]);

    // Chunks of CHUNK points: first a pure map (no reduction, so LLVM vectorises it at full
    // width) into per-point costs and inlier flags, then a reduction over four lane accumulators.
    let mut cost = [0.0f64; CHUNK];
    let mut flag = [0.0f64; CHUNK];
    let mut score = [0.0f64; LANES];
    let mut count = [0.0f64; LANES];
    let mut start = 0;
    while start < n {
        let len = CHUNK.min(n - start);
        let end = start + len;
        let (xs, ys, zs) = (&x[start..end], &y[start..end], &z[start..end]);
        let (us, vs) = (&u[start..end], &v[start..end]);
        let (cost, flag) = (&mut cost[..len], &mut flag[..len]);
        for l in 0..len {
            let xc = rm[0] * xs[l] + rm[1] * ys[l] + rm[2] * zs[l] + t0;
            let yc = rm[3] * xs[l] + rm[4] * ys[l] + rm[5] * zs[l] + t1;
            let zc = rm[6] * xs[l] + rm[7] * ys[l] + rm[8] * zs[l] + t2;
            let inv_z = 1.0 / zc;
            let ru = xc * inv_z - us[l];
            let rv = yc * inv_z - vs[l];
            let r2 = ru * ru + rv * rv;
            // NaN-safe: a NaN residual (zc = 0 with xc = 0) fails `<` and counts as an outlier.
            let inlier = (zc > 0.0) & (r2 < sq_threshold);
            cost[l] = if inlier { r2 } else { sq_threshold };
            flag[l] = if inlier { 1.0 } else { 0.0 };
        }
        let mut c4 = cost.chunks_exact(LANES);
        let mut f4 = flag.chunks_exact(LANES);
        for (c, f) in (&mut c4).zip(&mut f4) {
            for l in 0..LANES {
                score[l] += c[l];
                count[l] += f[l];
            }
        }
        for (c, f) in c4.remainder().iter().zip(f4.remainder()) {
            score[0] += c;
            count[0] += f;
        }
        start = end;
    }
    let total = (score[0] + score[1]) + (score[2] + score[3]);
    // Counts below 2⁵³ are exact in f64.
    (total, (count[0] + count[1] + count[2] + count[3]) as usize)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    #[test]
    fn score_counts_inliers_and_truncates() {
        let pose = CameraPose::from_quaternion(UnitQuaternion::identity(), Vector3::zeros());
        let mut data = Correspondences::with_capacity(6, 1.0, 1.0);
        data.push([0.0, 0.0], [0.0, 0.0, 2.0]); // exact: r² = 0
        data.push([0.1, 0.0], [0.0, 0.0, 2.0]); // r² = 0.01 < 0.04
        data.push([0.3, 0.0], [0.0, 0.0, 2.0]); // r² = 0.09: outlier
        data.push([0.0, 0.0], [0.0, 0.0, -2.0]); // behind
        data.push([0.0, 0.0], [0.0, 0.0, 0.0]); // on the camera centre: NaN residual
        data.push([0.0, 0.1], [0.0, 0.0, 1.0]); // r² = 0.01
        let (score, inliers) = msac_score(&pose, &data, 0.04);
        assert_eq!(inliers, 3);
        assert!((score - (0.0 + 0.01 + 0.04 + 0.04 + 0.04 + 0.01)).abs() < 1e-15);
        // The portable kernel agrees with the dispatched one.
        let (s2, i2) = msac_score_kernel(&pose, &data, 0.04);
        assert_eq!(i2, inliers);
        assert!((s2 - score).abs() < 1e-15);
    }
}
