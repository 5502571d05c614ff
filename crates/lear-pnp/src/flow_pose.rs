//! LEAR's Flow2Pose (lear-reference.md §8): turn the predicted flow and the sparse initial-view
//! depth into 2D–3D matches, solve the pose with [`estimate_absolute_pose`] using LEAR's exact
//! options, and return both the correct composition and LEAR's legacy prediction.

use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};

use crate::camera::Camera;
use crate::ransac::{AbsolutePose, PnpError, PnpOptions, estimate_absolute_pose};

/// A pixel `(row, col)`.
pub type Pixel = (usize, usize);

/// How Flow2Pose turns the flow into 2D observations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FlowMatchMode {
    /// The official warp (§8.1, [`warp_matches`]): the flow truncated toward zero, the integer
    /// target pixel as the observation, the official z-test with its quirks. Truncation biases
    /// every observation by about half a pixel toward the source: a floor on the accuracy.
    #[default]
    Official,
    /// Sub-pixel ([`subpixel_matches`]): the observation is the source pixel plus the flow,
    /// untruncated; the one-match-per-target z-test is kept on the pixel that contains the
    /// observation, and only its nearest source is kept.
    SubPixel,
}

impl FlowMatchMode {
    /// The name used in options and files: `official` or `subpixel`.
    pub fn name(self) -> &'static str {
        match self {
            FlowMatchMode::Official => "official",
            FlowMatchMode::SubPixel => "subpixel",
        }
    }
}

impl std::fmt::Display for FlowMatchMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for FlowMatchMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "official" => Ok(FlowMatchMode::Official),
            "subpixel" => Ok(FlowMatchMode::SubPixel),
            other => Err(format!("Flow2Pose mode `{other}`: expected official or subpixel")),
        }
    }
}

/// Inputs of Flow2Pose, all on the **cropped** image of `height × width` pixels.
#[derive(Debug, Clone, Copy)]
pub struct FlowPoseInput<'a> {
    /// Full-resolution flow, channel-first `2 × height × width`: channel 0 = Δu (columns),
    /// channel 1 = Δv (rows), px, from the initial-view (depth) pixel to the event pixel.
    pub flow: &'a [f32],
    /// Normalised initial-view depth `height × width` (depth / `max_depth`); 0 = no point.
    pub depth: &'a [f32],
    /// Rows of the crop.
    pub height: usize,
    /// Columns of the crop.
    pub width: usize,
    /// Intrinsics `(fx, fy, cx, cy)` of the **uncropped** image, px.
    pub calib: [f64; 4],
    /// Crop offset along the rows (LEAR's `x`, 36 for M3ED's test crop), px.
    pub crop_row: f64,
    /// Crop offset along the columns (LEAR's `y`, 64 for M3ED), px.
    pub crop_col: f64,
    /// Depth normalisation, metres (`MAX_DEPTH`).
    pub max_depth: f64,
    /// How the flow becomes observations.
    pub mode: FlowMatchMode,
}

/// One correspondence of §8.1–8.2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowMatch {
    /// Source pixel (row, col) in the initial (depth) view.
    pub source: (usize, usize),
    /// Target pixel (row, col) in the event view: the one the observation falls in.
    pub target: (usize, usize),
    /// The 2D observation (x = column, y = row) in the crop, px: the target pixel itself in
    /// the official mode, the source pixel plus the flow in the sub-pixel mode.
    pub observed: Point2<f64>,
    /// The back-projected point in the initial camera frame, metres.
    pub p_init: Point3<f64>,
}

/// A recovered pose.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowPose {
    /// PnP pose `P = [R̂ | t̂]`: maps points of the initial camera frame into the estimated
    /// (event) camera frame, ideally the perturbation `H_s` (lear-reference.md §0).
    pub est_from_init: Isometry3<f64>,
    /// Source pixels (row, col) of the RANSAC inliers (§8.3 "inliers").
    pub inlier_pixels: Vec<(usize, usize)>,
    /// Number of 2D–3D matches given to PnP.
    pub num_matches: usize,
    /// The full PnP result (inlier mask over the matches, RANSAC counters, refinement report).
    pub pnp: AbsolutePose,
}

impl FlowPose {
    /// LEAR's returned prediction with `flag = True` (§8.4): `R_pred = R̂ᵀ`, `T_pred = −t̂`.
    /// Not the inverse pose (that would need `−R̂ᵀt̂`); kept for the legacy metric (§11.2 item 1).
    pub fn legacy_prediction(&self) -> (UnitQuaternion<f64>, Vector3<f64>) {
        (self.est_from_init.rotation.inverse(), -self.est_from_init.translation.vector)
    }

    /// Correct camera-to-world composition `T_est = T_init · P⁻¹` (§8.5).
    pub fn world_from_est(&self, world_from_init: &Isometry3<f64>) -> Isometry3<f64> {
        world_from_init * self.est_from_init.inverse()
    }

    /// Correct world-to-camera composition `E_est = P · E_init` (§8.5).
    pub fn est_from_world(&self, init_from_world: &Isometry3<f64>) -> Isometry3<f64> {
        self.est_from_init * init_from_world
    }
}

/// What Flow2Pose produced.
#[derive(Debug, Clone, PartialEq)]
pub enum FlowPoseOutcome {
    /// A pose (boxed: it is much larger than the other variants).
    Pose(Box<FlowPose>),
    /// Fewer than 4 matches: LEAR flags the frame and returns [`LEAR_FAILURE_PREDICTION`] (§8.2).
    TooFewMatches {
        /// Matches found.
        matches: usize,
    },
    /// RANSAC found fewer than 4 inliers. LEAR would return the identity pose unflagged (§8.3);
    /// we report "no pose" instead.
    NoPose {
        /// Matches given to PnP.
        matches: usize,
        /// RANSAC inliers.
        num_inliers: usize,
    },
}

/// LEAR's `(q, t)` for a flagged frame: `q = (1, 0, 0, 0)`, `t = (1, 1, 1)` (§8.2; EVLoc: zeros).
pub const LEAR_FAILURE_PREDICTION: ([f64; 4], [f64; 3]) = ([1.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0]);

/// Bad Flow2Pose input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[allow(missing_docs)] // fields are described by the messages
pub enum FlowPoseError {
    #[error("field `{field}` has {got} values, expected {expected} for a {height}×{width} crop")]
    Shape { field: &'static str, got: usize, expected: usize, height: usize, width: usize },
    #[error("field `{field}`[{index}] is not finite ({value})")]
    NonFinite { field: &'static str, index: usize, value: f64 },
    #[error("field `{field}`: {reason}")]
    Invalid { field: &'static str, reason: String },
    #[error("PnP failed")]
    Pnp(#[source] PnpError),
}

/// §8.1: the deterministic row-major emulation of `visibility.image_warp_index`.
///
/// The flow is truncated toward zero (`.int()`); a source pixel with non-zero integer flow whose
/// target lies inside the crop competes in the z-test `warp[target] > depth[source]` (warp starts
/// at 1000). Quirks kept on purpose (§8.1, §11.2 item 4): earlier winners are not cleared when a
/// closer source arrives later, sources with depth 0 compete (and win), and a recorded target of
/// (0, 0) is indistinguishable from "none". Returns (source, target) pixels of the kept sources,
/// in row-major order: recorded target ≠ (0, 0) and depth > 0.
pub fn warp_matches(input: &FlowPoseInput) -> Result<Vec<(Pixel, Pixel)>, FlowPoseError> {
    validate(input)?;
    let (h, w) = (input.height, input.width);
    let hw = h * w;
    let mut warp = vec![1000.0f32; hw];
    let mut record = vec![(0usize, 0usize); hw];
    for r in 0..h {
        for c in 0..w {
            let src = r * w + c;
            let du = input.flow[src].trunc() as i64;
            let dv = input.flow[hw + src].trunc() as i64;
            if du == 0 && dv == 0 {
                continue;
            }
            let (tr, tc) = (r as i64 + dv, c as i64 + du);
            if tr < 0 || tc < 0 || tr >= h as i64 || tc >= w as i64 {
                continue;
            }
            let target = tr as usize * w + tc as usize;
            let d = input.depth[src];
            if warp[target] > d {
                warp[target] = d;
                record[src] = (tr as usize, tc as usize);
            }
        }
    }
    Ok((0..hw)
        .filter(|&src| record[src] != (0, 0) && input.depth[src] > 0.0)
        .map(|src| ((src / w, src % w), record[src]))
        .collect())
}

/// The sub-pixel matches of [`FlowMatchMode::SubPixel`]: each source pixel with a point
/// (depth > 0) observes `(col + Δu, row + Δv)`; the target is the pixel containing it
/// (`⌊·⌋`, the convention of the GT flow, §4.5). Targets outside the crop are dropped; of the
/// sources landing in one target pixel only the nearest is kept (ties: the first in row-major
/// order), the official z-test without its quirks. Returns (source, target, observation
/// (x, y)), in row-major source order.
pub fn subpixel_matches(input: &FlowPoseInput) -> Result<Vec<(Pixel, Pixel, Point2<f64>)>, FlowPoseError> {
    validate(input)?;
    let (h, w) = (input.height, input.width);
    let hw = h * w;
    let observe = |src: usize| Point2::new((src % w) as f64 + f64::from(input.flow[src]), (src / w) as f64 + f64::from(input.flow[hw + src]));
    let mut winner = vec![usize::MAX; hw];
    for src in 0..hw {
        let d = input.depth[src];
        if d <= 0.0 {
            continue;
        }
        let observed = observe(src);
        let (tc, tr) = (observed.x.floor(), observed.y.floor());
        if tc < 0.0 || tr < 0.0 || tc >= w as f64 || tr >= h as f64 {
            continue;
        }
        let target = tr as usize * w + tc as usize;
        if winner[target] == usize::MAX || d < input.depth[winner[target]] {
            winner[target] = src;
        }
    }
    let mut matches: Vec<(Pixel, Pixel, Point2<f64>)> = (0..hw)
        .filter(|&t| winner[t] != usize::MAX)
        .map(|t| {
            let src = winner[t];
            ((src / w, src % w), (t / w, t % w), observe(src))
        })
        .collect();
    matches.sort_unstable_by_key(|m| m.0);
    Ok(matches)
}

/// §8.1–8.2: the matches of `input.mode` with their back-projected 3D points, using the
/// crop-adjusted principal point `cx′ = cx − crop_col`, `cy′ = cy − crop_row` and both focal
/// lengths.
pub fn flow_matches(input: &FlowPoseInput) -> Result<Vec<FlowMatch>, FlowPoseError> {
    let pairs: Vec<(Pixel, Pixel, Point2<f64>)> = match input.mode {
        FlowMatchMode::Official => warp_matches(input)?.into_iter().map(|(s, t)| (s, t, Point2::new(t.1 as f64, t.0 as f64))).collect(),
        FlowMatchMode::SubPixel => subpixel_matches(input)?,
    };
    let [fx, fy, cx, cy] = input.calib;
    let (cx_crop, cy_crop) = (cx - input.crop_col, cy - input.crop_row);
    Ok(pairs
        .into_iter()
        .map(|(source, target, observed)| {
            let (r, c) = source;
            let z = f64::from(input.depth[r * input.width + c]) * input.max_depth;
            let p_init = Point3::new((c as f64 - cx_crop) * z / fx, (r as f64 - cy_crop) * z / fy, z);
            FlowMatch { source, target, observed, p_init }
        })
        .collect())
}

/// LEAR's Flow2Pose (§8): matches, then PnP with `options` (use [`PnpOptions::lear_exact`] for
/// LEAR's call) on a SIMPLE_PINHOLE camera `[fx, cx′, cy′]` (fy only builds the 3D points).
pub fn flow_to_pose(input: &FlowPoseInput, options: &PnpOptions) -> Result<FlowPoseOutcome, FlowPoseError> {
    let matches = flow_matches(input)?;
    if matches.len() < 4 {
        return Ok(FlowPoseOutcome::TooFewMatches { matches: matches.len() });
    }
    let [fx, _, cx, cy] = input.calib;
    let camera = Camera::SimplePinhole { f: fx, cx: cx - input.crop_col, cy: cy - input.crop_row };
    let points2d: Vec<Point2<f64>> = matches.iter().map(|m| m.observed).collect();
    let points3d: Vec<Point3<f64>> = matches.iter().map(|m| m.p_init).collect();
    match estimate_absolute_pose(&points2d, &points3d, &camera, options) {
        Ok(pnp) => {
            let inlier_pixels = matches.iter().zip(&pnp.inliers).filter(|(_, b)| **b).map(|(m, _)| m.source).collect();
            Ok(FlowPoseOutcome::Pose(Box::new(FlowPose {
                est_from_init: pnp.cam_from_world,
                inlier_pixels,
                num_matches: matches.len(),
                pnp,
            })))
        }
        Err(PnpError::NoPose { num_inliers, .. }) => Ok(FlowPoseOutcome::NoPose { matches: matches.len(), num_inliers }),
        Err(e) => Err(FlowPoseError::Pnp(e)),
    }
}

/// The isometry of LEAR's `(q, t)` pair (a helper for metrics on legacy predictions).
pub fn isometry_from_legacy(q_wxyz: [f64; 4], t: [f64; 3]) -> Isometry3<f64> {
    let q = UnitQuaternion::new_normalize(nalgebra::Quaternion::new(q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]));
    Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), q)
}

fn validate(input: &FlowPoseInput) -> Result<(), FlowPoseError> {
    let (h, w) = (input.height, input.width);
    let hw = h.checked_mul(w).ok_or(FlowPoseError::Invalid { field: "height×width", reason: "overflows".into() })?;
    let shape = |field, got, expected| FlowPoseError::Shape { field, got, expected, height: h, width: w };
    if input.flow.len() != 2 * hw {
        return Err(shape("flow", input.flow.len(), 2 * hw));
    }
    if input.depth.len() != hw {
        return Err(shape("depth", input.depth.len(), hw));
    }
    let non_finite = |field, values: &[f32]| {
        values
            .iter()
            .position(|v| !v.is_finite())
            .map(|index| FlowPoseError::NonFinite { field, index, value: f64::from(values[index]) })
    };
    if let Some(e) = non_finite("flow", input.flow).or_else(|| non_finite("depth", input.depth)) {
        return Err(e);
    }
    let [fx, fy, cx, cy] = input.calib;
    if !(fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0 && cx.is_finite() && cy.is_finite()) {
        return Err(FlowPoseError::Invalid { field: "calib", reason: format!("need finite intrinsics with fx, fy > 0, got {:?}", input.calib) });
    }
    if !(input.crop_row.is_finite() && input.crop_col.is_finite()) {
        return Err(FlowPoseError::Invalid { field: "crop offset", reason: "not finite".into() });
    }
    if !(input.max_depth.is_finite() && input.max_depth > 0.0) {
        return Err(FlowPoseError::Invalid { field: "max_depth", reason: format!("need a finite value > 0 m, got {}", input.max_depth) });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: usize = 6;
    const W: usize = 8;

    fn input<'a>(flow: &'a [f32], depth: &'a [f32]) -> FlowPoseInput<'a> {
        FlowPoseInput {
            flow,
            depth,
            height: H,
            width: W,
            calib: [100.0, 120.0, 10.0, 8.0],
            crop_row: 2.0,
            crop_col: 3.0,
            max_depth: 10.0,
            mode: FlowMatchMode::Official,
        }
    }

    fn set(flow: &mut [f32], r: usize, c: usize, du: f32, dv: f32) {
        flow[r * W + c] = du;
        flow[H * W + r * W + c] = dv;
    }

    #[test]
    fn warp_quirks() {
        let mut flow = vec![0.0f32; 2 * H * W];
        let mut depth = vec![0.5f32; H * W];
        // (0,0) → (1,2), depth 0.5: first arrival wins.
        set(&mut flow, 0, 0, 2.0, 1.0);
        // (0,1) → (1,2) with depth 0.7: loses the z-test (0.5 < 0.7).
        set(&mut flow, 0, 1, 1.0, 1.0);
        // (1,1) → (1,2) with depth 0.2: closer, wins too; the earlier winner is NOT cleared.
        set(&mut flow, 1, 1, 1.0, 0.0);
        depth[W + 1] = 0.2;
        depth[1] = 0.7;
        // (2,0) has depth 0 and flow → (3,1): it wins the z-test and blocks (3,3) below.
        set(&mut flow, 2, 0, 1.0, 1.0);
        depth[2 * W] = 0.0;
        set(&mut flow, 3, 3, -2.0, 0.0); // → (3,1), depth 0.5 > 0: blocked by the empty source
        // Truncation toward zero: 0.9 and −0.99 become 0 → skipped.
        set(&mut flow, 4, 4, 0.9, -0.99);
        // −1.5 truncates to −1: (4,5) → (3,4).
        set(&mut flow, 4, 5, -1.5, -1.2);
        // Target outside the crop: skipped.
        set(&mut flow, 5, 7, 1.0, 0.0);
        // Target (0,0) is recorded but indistinguishable from "none": dropped.
        set(&mut flow, 1, 0, 0.0, -1.0);
        let pairs = warp_matches(&input(&flow, &depth)).expect("valid input");
        assert_eq!(pairs, vec![((0, 0), (1, 2)), ((1, 1), (1, 2)), ((4, 5), (3, 4))]);
    }

    #[test]
    fn subpixel_rules() {
        let mut flow = vec![0.0f32; 2 * H * W];
        let mut depth = vec![0.5f32; H * W];
        for v in depth.iter_mut().skip(2 * W) {
            *v = 0.0; // rows 2.. have no points
        }
        // (0,0) → (1.25, 2.5): pixel (1, 2). (0,1) → (1.5, 2.75), same pixel, farther: dropped.
        set(&mut flow, 0, 0, 2.5, 1.25);
        set(&mut flow, 0, 1, 1.75, 1.5);
        depth[1] = 0.7;
        // (1,1) → (1.5, 2.25), same pixel and nearest: it wins, and (0,0) is cleared.
        set(&mut flow, 1, 1, 1.25, 0.5);
        depth[W + 1] = 0.2;
        // Small flows are observations too: (0,3) stays at (0.4, 3.3).
        set(&mut flow, 0, 3, 0.3, 0.4);
        // Negative fractions floor, not truncate: (1,5) → (0.8, 4.5), pixel (0, 4), where it is
        // nearer than (0,4)'s own point (zero flow): (0,4) is dropped.
        set(&mut flow, 1, 5, -0.5, -0.2);
        depth[W + 5] = 0.3;
        // Outside the crop: (0,7) → x = 8.0.
        set(&mut flow, 0, 7, 1.0, 0.0);
        // A source without a point never competes: (2,2) → (1.2, 2.0) is ignored.
        set(&mut flow, 2, 2, 0.0, -0.8);
        let got = subpixel_matches(&input(&flow, &depth)).expect("valid input");
        let pixels: Vec<(Pixel, Pixel)> = got.iter().map(|m| (m.0, m.1)).collect();
        let unmoved = |p: Pixel| (p, p);
        let expected = vec![
            unmoved((0, 2)),
            unmoved((0, 3)),
            unmoved((0, 5)),
            unmoved((0, 6)),
            unmoved((1, 0)),
            ((1, 1), (1, 2)),
            unmoved((1, 3)),
            unmoved((1, 4)),
            ((1, 5), (0, 4)),
            unmoved((1, 6)),
            unmoved((1, 7)),
        ];
        assert_eq!(pixels, expected, "row-major, nearest per target, no empty source, nothing outside");
        let observed = |src: Pixel| got.iter().find(|m| m.0 == src).map(|m| (m.2.x, m.2.y));
        assert_eq!(observed((1, 1)), Some((2.25, 1.5)));
        assert_eq!(observed((0, 3)), Some((3.0 + f64::from(0.3f32), f64::from(0.4f32))));
        assert_eq!(observed((1, 5)), Some((4.5, 1.0 + f64::from(-0.2f32))));
    }

    #[test]
    fn deprojection_uses_the_crop_adjusted_principal_point() {
        let mut flow = vec![0.0f32; 2 * H * W];
        let depth = vec![0.25f32; H * W];
        set(&mut flow, 3, 5, 1.0, 0.0);
        let m = flow_matches(&input(&flow, &depth)).expect("valid input");
        assert_eq!(m.len(), 1);
        // Z = 0.25·10; cx′ = 10 − 3 = 7, cy′ = 8 − 2 = 6; X = (5 − 7)·Z/100, Y = (3 − 6)·Z/120.
        let z = 2.5;
        assert_eq!(m[0].p_init, Point3::new(-2.0 * z / 100.0, -3.0 * z / 120.0, z));
        assert_eq!((m[0].source, m[0].target), ((3, 5), (3, 6)));
    }

    #[test]
    fn too_few_matches_and_bad_input() {
        let mut flow = vec![0.0f32; 2 * H * W];
        let depth = vec![0.5f32; H * W];
        set(&mut flow, 1, 1, 1.0, 1.0);
        set(&mut flow, 2, 2, 1.0, 1.0);
        set(&mut flow, 3, 3, 1.0, 1.0);
        let out = flow_to_pose(&input(&flow, &depth), &PnpOptions::default()).expect("valid input");
        assert_eq!(out, FlowPoseOutcome::TooFewMatches { matches: 3 });
        flow[7] = f32::NAN;
        let e = flow_to_pose(&input(&flow, &depth), &PnpOptions::default()).expect_err("NaN flow");
        assert!(e.to_string().contains("flow"), "{e}");
        let short = vec![0.0f32; 5];
        let e = warp_matches(&input(&flow, &short)).expect_err("shape");
        assert!(e.to_string().contains("depth"), "{e}");
        flow[7] = 0.0;
        let mut bad = input(&flow, &depth);
        bad.max_depth = 0.0;
        assert!(warp_matches(&bad).expect_err("max_depth").to_string().contains("max_depth"));
    }

    /// A synthetic frame: depth of a slanted scene seen from the initial camera, the flow of the
    /// perturbation `H_s`, then Flow2Pose must recover `H_s` (integer truncation costs < 1 px).
    #[test]
    fn recovers_the_perturbation() {
        let (h, w) = (96usize, 160usize);
        let calib = [150.0, 150.0, 90.0, 56.0];
        let (crop_row, crop_col) = (4.0, 8.0);
        let (fx, fy, cx, cy) = (calib[0], calib[1], calib[2] - crop_col, calib[3] - crop_row);
        let max_depth = 20.0;
        let gt_from_init = Isometry3::from_parts(
            Translation3::new(0.12, -0.08, 0.05),
            UnitQuaternion::from_euler_angles(0.03, -0.04, 0.02),
        );
        let mut depth = vec![0.0f32; h * w];
        let mut flow = vec![0.0f32; 2 * h * w];
        for r in 0..h {
            for c in 0..w {
                if (r * 7 + c * 3) % 5 != 0 {
                    continue; // sparse depth
                }
                let z = 4.0 + 3.0 * (c as f64 / w as f64) + 2.0 * ((r as f64) * 0.1).sin();
                let p_init = Point3::new((c as f64 - cx) * z / fx, (r as f64 - cy) * z / fy, z);
                let p_gt = gt_from_init * p_init;
                let (u, v) = (fx * p_gt.x / p_gt.z + cx, fy * p_gt.y / p_gt.z + cy);
                depth[r * w + c] = (z / max_depth) as f32;
                flow[r * w + c] = (u - c as f64) as f32;
                flow[h * w + r * w + c] = (v - r as f64) as f32;
            }
        }
        let input = FlowPoseInput { flow: &flow, depth: &depth, height: h, width: w, calib, crop_row, crop_col, max_depth, mode: FlowMatchMode::Official };
        let FlowPoseOutcome::Pose(pose) = flow_to_pose(&input, &PnpOptions::default()).expect("valid input") else {
            panic!("no pose");
        };
        let rot_err = (pose.est_from_init.rotation.inverse() * gt_from_init.rotation).angle().to_degrees();
        let t_err = (pose.est_from_init.translation.vector - gt_from_init.translation.vector).norm();
        // Truncation toward zero biases every flow by up to 1 px towards 0, a systematic error
        // of up to atan(1/150) ≈ 0.38° here; the tolerance allows for it.
        assert!(rot_err < 0.5 && t_err < 0.03, "{rot_err}°, {t_err} m from {} matches", pose.num_matches);
        assert_eq!(pose.inlier_pixels.len(), pose.pnp.stats.num_inliers);

        // Legacy output (R̂ᵀ, −t̂) and the correct compositions.
        let (q_legacy, t_legacy) = pose.legacy_prediction();
        assert!((q_legacy.to_rotation_matrix().matrix() - pose.est_from_init.rotation.to_rotation_matrix().matrix().transpose()).norm() < 1e-12);
        assert_eq!(t_legacy, -pose.est_from_init.translation.vector);
        let world_from_init = Isometry3::from_parts(Translation3::new(1.0, 2.0, 3.0), UnitQuaternion::from_euler_angles(0.5, 0.1, -0.3));
        let world_from_est = pose.world_from_est(&world_from_init);
        let est_from_world = pose.est_from_world(&world_from_init.inverse());
        assert!((world_from_est.inverse().to_homogeneous() - est_from_world.to_homogeneous()).norm() < 1e-12);
        // A point of the initial frame maps through P into the estimated frame.
        let p = Point3::new(0.3, -0.2, 5.0);
        let via_world = est_from_world * (world_from_init * p);
        assert!((via_world - pose.est_from_init * p).norm() < 1e-12);
        assert_eq!(isometry_from_legacy(LEAR_FAILURE_PREDICTION.0, LEAR_FAILURE_PREDICTION.1).translation.vector, Vector3::new(1.0, 1.0, 1.0));
    }
}
