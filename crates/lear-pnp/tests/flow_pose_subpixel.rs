//! The sub-pixel Flow2Pose against the official truncating one (lear-reference.md §8.1) on
//! synthetic frames of the test crop's size: with an exact flow field the official warp keeps a
//! systematic floor (the flow truncated toward zero) that the sub-pixel mode does not have; with
//! noisy flow and outliers the sub-pixel mode is not worse on average.

use lear_pnp::{FlowMatchMode, FlowPoseInput, FlowPoseOutcome, PnpOptions, flow_to_pose};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;

/// The official test crop of a 640×360 frame (M3ED halved): 288×512 at offsets (36, 64).
const H: usize = 288;
const W: usize = 512;
const CALIB: [f64; 4] = [520.0, 520.0, 320.0, 180.0];
const CROP: (f64, f64) = (36.0, 64.0);
const MAX_DEPTH: f64 = 10.0;

/// A frame: normalised depth on 13 % of the pixels of a smooth scene 3–12 m away, and the
/// exact flow of `gt_from_init` at those pixels.
fn frame(gt_from_init: &Isometry3<f64>, rng: &mut Pcg64) -> (Vec<f32>, Vec<f32>) {
    let [fx, fy, cx, cy] = CALIB;
    let (cx, cy) = (cx - CROP.1, cy - CROP.0);
    let mut depth = vec![0.0f32; H * W];
    let mut flow = vec![0.0f32; 2 * H * W];
    let phase: f64 = rng.random_range(0.0..6.0);
    for r in 0..H {
        for c in 0..W {
            if rng.random::<f64>() >= 0.13 {
                continue;
            }
            let z = 7.0 + 3.0 * (c as f64 / W as f64 - 0.5) + 1.5 * (r as f64 * 0.02 + phase).sin() + 0.5 * (c as f64 * 0.05).cos();
            let p_init = Point3::new((c as f64 - cx) * z / fx, (r as f64 - cy) * z / fy, z);
            let p_gt = gt_from_init * p_init;
            let (u, v) = (fx * p_gt.x / p_gt.z + cx, fy * p_gt.y / p_gt.z + cy);
            depth[r * W + c] = (z / MAX_DEPTH) as f32;
            flow[r * W + c] = (u - c as f64) as f32;
            flow[H * W + r * W + c] = (v - r as f64) as f32;
        }
    }
    (depth, flow)
}

/// (rotation error °, translation error cm) of Flow2Pose in `mode` against `gt_from_init`.
fn errors(flow: &[f32], depth: &[f32], mode: FlowMatchMode, gt_from_init: &Isometry3<f64>) -> (f64, f64) {
    let input = FlowPoseInput { flow, depth, height: H, width: W, calib: CALIB, crop_row: CROP.0, crop_col: CROP.1, max_depth: MAX_DEPTH, mode };
    let FlowPoseOutcome::Pose(pose) = flow_to_pose(&input, &PnpOptions::lear_exact()).expect("valid input") else {
        panic!("{mode:?}: no pose");
    };
    let rot = pose.est_from_init.rotation.angle_to(&gt_from_init.rotation).to_degrees();
    let trans = (pose.est_from_init.translation.vector - gt_from_init.translation.vector).norm() * 100.0;
    (rot, trans)
}

/// A 4° / 0.45 m perturbation.
fn perturbation() -> Isometry3<f64> {
    let a = 4.0f64.to_radians() / 3.0f64.sqrt();
    Isometry3::from_parts(Translation3::new(0.3, -0.32, 0.08), UnitQuaternion::from_euler_angles(a, -a, a))
}

#[test]
fn exact_flow_is_recovered_exactly_by_the_subpixel_mode_and_not_by_the_official_one() {
    let gt_from_init = perturbation();
    let mut rng = Pcg64::seed_from_u64(1);
    let (depth, flow) = frame(&gt_from_init, &mut rng);
    let (rot_sub, t_sub) = errors(&flow, &depth, FlowMatchMode::SubPixel, &gt_from_init);
    let (rot_off, t_off) = errors(&flow, &depth, FlowMatchMode::Official, &gt_from_init);
    eprintln!("exact flow: official {rot_off:.4}° / {t_off:.3} cm, sub-pixel {rot_sub:.6}° / {t_sub:.5} cm");
    assert!(rot_sub < 0.01 && t_sub < 0.1, "sub-pixel: {rot_sub}° / {t_sub} cm");
    // The official floor (0.17° / 1.8 cm on this frame; 0.11° / 0.93 cm on the frame where the
    // official code and ours were first compared): well above the sub-pixel mode's.
    assert!(rot_off > 0.03 || t_off > 0.3, "official: {rot_off}° / {t_off} cm shows no floor");
}

#[test]
fn with_noise_and_outliers_the_subpixel_mode_is_not_worse_on_average() {
    let noise = Normal::new(0.0, 0.7).expect("valid");
    let (mut sub, mut off) = ((0.0, 0.0), (0.0, 0.0));
    let cases = 6;
    for seed in 0..cases {
        let mut rng = Pcg64::seed_from_u64(100 + seed);
        let deg = |rng: &mut Pcg64| rng.random_range(-5.0f64..5.0).to_radians();
        let rotation = UnitQuaternion::from_euler_angles(deg(&mut rng), deg(&mut rng), deg(&mut rng));
        let translation = Translation3::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5), rng.random_range(-0.1..0.1));
        let gt_from_init = Isometry3::from_parts(translation, rotation);
        let (depth, mut flow) = frame(&gt_from_init, &mut rng);
        for i in 0..H * W {
            if depth[i] == 0.0 {
                continue;
            }
            for ch in [i, H * W + i] {
                flow[ch] += if rng.random::<f64>() < 0.1 { rng.random_range(-30.0f32..30.0) } else { noise.sample(&mut rng) as f32 };
            }
        }
        let (rs, ts) = errors(&flow, &depth, FlowMatchMode::SubPixel, &gt_from_init);
        let (ro, to) = errors(&flow, &depth, FlowMatchMode::Official, &gt_from_init);
        eprintln!("seed {seed}: official {ro:.4}° / {to:.3} cm, sub-pixel {rs:.4}° / {ts:.3} cm");
        (sub.0, sub.1, off.0, off.1) = (sub.0 + rs, sub.1 + ts, off.0 + ro, off.1 + to);
    }
    let n = cases as f64;
    eprintln!("mean over {cases}: official {:.4}° / {:.3} cm, sub-pixel {:.4}° / {:.3} cm", off.0 / n, off.1 / n, sub.0 / n, sub.1 / n);
    assert!(sub.0 <= off.0 * 1.05 && sub.1 <= off.1 * 1.05, "sub-pixel worse on average: {sub:?} vs official {off:?} (sums)");
}
