//! The per-row SIMD kernel of the occlusion filter (lear-reference.md §4.4).
//!
//! Lanes are neighbouring pixels of one image row (8 with AVX2, 16 with AVX-512, 1 without
//! either; pulp picks at run time). For a window offset (i, j) the lanes' neighbours are the
//! contiguous pixels (x + i, y0 + j ..), one unaligned load per coordinate plane. The ray image
//! is padded with NaN on every side, so no neighbour needs a bounds test: a NaN neighbour gives
//! a NaN score that the maximum ignores, which is what the kernel's "skip depth 0" and its
//! "break" at the top, bottom and right borders do. The left border keeps its quirk explicitly
//! (lanes with y < r have no left quadrants).
//!
//! Every lane computes the same f32 operations in the same order as the scalar code this
//! replaced, with no fused multiply-add, and IEEE division and square root are correctly
//! rounded in every backend, so the decisions are bit-identical on every backend.

use lear_geom::PinholeCamera;
use pulp::{Simd, WithSimd};
use rayon::prelude::*;

use super::OcclusionParams;
use super::bound::{MIN_SAFE_DEPTH, NearestDepths, SAFE_DEPTH};
use crate::image::{DepthImage, NO_POINT};

/// The most f32 lanes of any pulp backend (AVX-512): the right padding a block may read.
pub(super) const MAX_LANES: usize = 16;

/// Back-projection v = ((col − cx)·d/fx, (row − cy)·d/fy, d) of every pixel (§4.4 step 1), as
/// three row-major planes with a border of `pad` NaN pixels above, below and left, and
/// `pad + MAX_LANES` right. Empty pixels (d = 0) are NaN too.
#[derive(Clone, Debug, Default)]
pub(super) struct RayImage {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    /// Floats per padded row.
    stride: usize,
    /// Border width, pixels: the window radius, clamped to the image size.
    pad: usize,
    width: usize,
    height: usize,
}

impl RayImage {
    /// Back-projects `depth` with the intrinsics of `camera`, bordered for windows of `radius`.
    pub(super) fn fill(&mut self, depth: &DepthImage, camera: &PinholeCamera, radius: usize) {
        let (width, height) = (depth.width, depth.height);
        // A window reaching beyond the whole image sees nothing more: clamp the border.
        let pad = radius.min(width.max(height));
        let stride = pad + width + pad + MAX_LANES;
        let len = stride * (height + 2 * pad);
        (self.stride, self.pad, self.width, self.height) = (stride, pad, width, height);
        for plane in [&mut self.x, &mut self.y, &mut self.z] {
            plane.resize(len, f32::NAN);
        }
        let (fx, fy, cx, cy) = (
            camera.fx as f32,
            camera.fy as f32,
            camera.cx as f32,
            camera.cy as f32,
        );
        self.x
            .par_chunks_mut(stride)
            .zip(self.y.par_chunks_mut(stride))
            .zip(self.z.par_chunks_mut(stride))
            .enumerate()
            .for_each(|(padded_row, ((xs, ys), zs))| {
                xs.fill(f32::NAN);
                ys.fill(f32::NAN);
                zs.fill(f32::NAN);
                let Some(row) = padded_row.checked_sub(pad).filter(|&r| r < height) else {
                    return;
                };
                for (col, &d) in depth.row(row).iter().enumerate() {
                    let d = if d == 0.0 { f32::NAN } else { d };
                    xs[pad + col] = (col as f32 - cx) * d / fx;
                    ys[pad + col] = (row as f32 - cy) * d / fy;
                    zs[pad + col] = d;
                }
            });
    }

    /// Offset of pixel (row, col) in the planes.
    #[inline(always)]
    fn at(&self, row: usize, col: usize) -> usize {
        (row + self.pad) * self.stride + col + self.pad
    }
}

/// The instruction set a row is filtered with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Backend {
    /// The widest the CPU has (pulp's run-time detection: AVX-512, AVX2 or scalar).
    Best,
    /// One lane, plain f32 (tests: every backend gives the same decisions).
    #[cfg_attr(not(test), allow(dead_code))]
    Scalar,
    /// AVX2 (8 lanes) where the CPU has it, else scalar (tests).
    #[cfg_attr(not(test), allow(dead_code))]
    Avx2,
}

/// Filters image row `row`: writes the input row (`depth_in`, `index_in`) to `depth_out`,
/// `index_out`, with occluded pixels set to depth 0 and index [`NO_POINT`]. With `bound`
/// (see `bound`), the pixels it proves kept are not scanned.
#[allow(clippy::too_many_arguments)] // one row of three images, plus what to do with it
pub(super) fn filter_row(
    backend: Backend,
    rays: &RayImage,
    bound: Option<&NearestDepths>,
    params: &OcclusionParams,
    row: usize,
    depth_in: &[f32],
    index_in: &[i32],
    depth_out: &mut [f32],
    index_out: &mut [i32],
) {
    depth_out.copy_from_slice(depth_in);
    index_out.copy_from_slice(index_in);
    let kernel = RowKernel {
        rays,
        bound,
        params,
        row,
        depth_in,
        depth_out,
        index_out,
    };
    match backend {
        Backend::Best => pulp::Arch::new().dispatch(kernel),
        Backend::Scalar => Simd::vectorize(pulp::Scalar::new(), kernel),
        Backend::Avx2 => avx2(kernel),
    }
}

#[cfg(target_arch = "x86_64")]
fn avx2(kernel: RowKernel<'_>) {
    match pulp::x86::V3::try_new() {
        Some(simd) => Simd::vectorize(simd, kernel),
        None => Simd::vectorize(pulp::Scalar::new(), kernel),
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn avx2(kernel: RowKernel<'_>) {
    Simd::vectorize(pulp::Scalar::new(), kernel)
}

struct RowKernel<'a> {
    rays: &'a RayImage,
    bound: Option<&'a NearestDepths>,
    params: &'a OcclusionParams,
    row: usize,
    depth_in: &'a [f32],
    depth_out: &'a mut [f32],
    index_out: &'a mut [i32],
}

impl WithSimd for RowKernel<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        let RowKernel {
            rays,
            bound,
            params,
            row,
            depth_in,
            depth_out,
            index_out,
        } = self;
        let lanes = S::F32_LANES;
        assert!(
            lanes <= MAX_LANES,
            "the ray image is padded for {MAX_LANES} lanes"
        );
        let width = rays.width;
        // The scalar kernel's shortcut, kept so that decisions stay identical: a pixel whose
        // open quadrants could not reach τ even with cosines of 1 + 1e-5 is kept (4 open
        // quadrants, or 2 within r columns of the left border).
        let reachable =
            |open: usize| (open as f32) * (1.0 + 1e-5) - ((4 - open) as f32) >= params.threshold;
        if !reachable(4) {
            return;
        }
        let left_closed_reachable = reachable(2);
        for y0 in (0..width).step_by(lanes) {
            let n = lanes.min(width - y0);
            // Candidates: non-zero centre depth (NaN counts, as in the scalar `d != 0`).
            let mut centre = [0f32; MAX_LANES];
            centre[..n].copy_from_slice(&depth_in[y0..y0 + n]);
            if centre[..n].iter().all(|&d| d == 0.0) {
                continue;
            }
            let candidate =
                simd.not_m32s(simd.equal_f32s(load::<S>(&centre, 0), simd.splat_f32s(0.0)));
            // Lanes within r columns of the left border have no left quadrants (the quirk).
            let left_start = params.radius.saturating_sub(y0).min(lanes) as u32;
            // (pulp 0.22.3's AVX-512 `mask_between_m32s(16, 16)` indexes out of bounds: spell
            // the empty mask as (0, 0).)
            let left_open = if left_start as usize == lanes {
                simd.mask_between_m32s(0, 0).mask()
            } else {
                simd.mask_between_m32s(left_start, lanes as u32).mask()
            };
            let candidate = if left_closed_reachable {
                candidate
            } else {
                simd.and_m32s(candidate, left_open)
            };
            let candidate = match bound {
                Some(bound) => {
                    let kept = surely_kept(simd, bound, params.radius, row, y0, &centre);
                    let candidate = simd.and_m32s(candidate, simd.not_m32s(kept));
                    if simd.first_true_m32s(candidate) == lanes {
                        continue;
                    }
                    candidate
                }
                None => candidate,
            };
            let occluded = block(simd, rays, params, row, y0, candidate, left_open);
            let flags = simd.select_f32s(occluded, simd.splat_f32s(1.0), simd.splat_f32s(0.0));
            let flags: &[f32] = bytemuck::cast_slice(std::slice::from_ref(&flags));
            for lane in (0..n).filter(|&l| flags[l] != 0.0) {
                depth_out[y0 + lane] = 0.0;
                index_out[y0 + lane] = NO_POINT;
            }
        }
    }
}

/// Decides the block of pixels (row, y0 ..): the lanes of `candidate` whose four quadrant
/// maxima reach τ. Windows are scanned row distance by row distance k = 0..r (rows row ∓ k);
/// the maxima only grow, so a lane is decided once its sum reaches τ, and the block stops when
/// every candidate is.
#[inline(always)]
fn block<S: Simd>(
    simd: S,
    rays: &RayImage,
    params: &OcclusionParams,
    row: usize,
    y0: usize,
    candidate: S::m32s,
    left_open: S::m32s,
) -> S::m32s {
    let centre = rays.at(row, y0);
    let (vx, vy, vz) = (
        load::<S>(&rays.x, centre),
        load::<S>(&rays.y, centre),
        load::<S>(&rays.z, centre),
    );
    let norm = simd.sqrt_f32s(simd.add_f32s(
        simd.add_f32s(simd.mul_f32s(vx, vx), simd.mul_f32s(vy, vy)),
        simd.mul_f32s(vz, vz),
    ));
    // ŵ = −v/‖v‖, the unit direction from the point towards the camera.
    let w = [vx, vy, vz].map(|v| simd.div_f32s(simd.neg_f32s(v), norm));
    let centre = Centre { v: [vx, vy, vz], w };
    let neg_inf = simd.splat_f32s(f32::NEG_INFINITY);
    let minus_one = simd.splat_f32s(-1.0);
    let tau = simd.splat_f32s(params.threshold);
    // Maxima of the signed squared cosine: Q1 up-left, Q2 down-left, Q3 up-right, Q4 down-right.
    let mut q = [neg_inf; 4];
    let mut occluded = simd.mask_between_m32s(0, 0).mask();
    for k in 0..=rays.pad {
        if k <= row {
            let (left, right) = row_maxima(simd, rays, &centre, row - k, y0);
            q[0] = simd.max_f32s(left, q[0]);
            q[2] = simd.max_f32s(right, q[2]);
            if k == 0 {
                q[1] = simd.max_f32s(left, q[1]);
                q[3] = simd.max_f32s(right, q[3]);
            }
        }
        if k > 0 && row + k < rays.height {
            let (left, right) = row_maxima(simd, rays, &centre, row + k, y0);
            q[1] = simd.max_f32s(left, q[1]);
            q[3] = simd.max_f32s(right, q[3]);
        }
        // cos = sign(s)·√|s|, at least −1; an empty quadrant (s = −∞) gives −1.
        let cos = |s: S::f32s| {
            let magnitude = simd.sqrt_f32s(simd.abs_f32s(s));
            let sign = simd.and_f32s(s, simd.splat_f32s(-0.0));
            simd.max_f32s(simd.or_f32s(magnitude, sign), minus_one)
        };
        let (q1, q2) = (
            simd.select_f32s(left_open, q[0], neg_inf),
            simd.select_f32s(left_open, q[1], neg_inf),
        );
        let sum = simd.add_f32s(
            simd.add_f32s(simd.add_f32s(cos(q1), cos(q2)), cos(q[2])),
            cos(q[3]),
        );
        occluded = simd.or_m32s(
            occluded,
            simd.and_m32s(candidate, simd.greater_than_or_equal_f32s(sum, tau)),
        );
        let open = simd.and_m32s(candidate, simd.not_m32s(occluded));
        if simd.first_true_m32s(open) == S::F32_LANES {
            break;
        }
    }
    occluded
}

/// The lanes of block (row, y0 ..) that the depth bound proves kept (see `bound`): a centre
/// depth d in [10⁻⁶, 10⁶] m and some quadrant whose nearest neighbour lies at K·d or beyond.
/// `centre` holds the block's input depths (0 past the row's end).
#[inline(always)]
fn surely_kept<S: Simd>(
    simd: S,
    bound: &NearestDepths,
    radius: usize,
    row: usize,
    y0: usize,
    centre: &[f32; MAX_LANES],
) -> S::m32s {
    let d = load::<S>(centre, 0);
    let boundable = simd.and_m32s(
        simd.greater_than_or_equal_f32s(d, simd.splat_f32s(MIN_SAFE_DEPTH)),
        simd.less_than_or_equal_f32s(d, simd.splat_f32s(SAFE_DEPTH)),
    );
    // The centre's own row, without the centre: columns y − r..y − 1 and y + 1..y + r.
    let (near, own) = (bound.near(), bound.near_at(row, y0));
    let mut own_left = simd.splat_f32s(f32::INFINITY);
    let mut own_right = own_left;
    for j in 1..=bound.pad() {
        own_left = simd.min_f32s(own_left, load::<S>(near, own - j));
        own_right = simd.min_f32s(own_right, load::<S>(near, own + j));
    }
    // Q1 up-left, Q2 down-left, Q3 up-right, Q4 down-right: rows row ∓ 1..r, whole half-rows.
    let (mut q1, mut q2, mut q3, mut q4) = (own_left, own_left, own_right, own_right);
    let (left, right) = (bound.left(), bound.right());
    for k in 1..=radius.min(bound.height()) {
        if k <= row {
            let at = bound.at(row - k, y0);
            q1 = simd.min_f32s(q1, load::<S>(left, at));
            q3 = simd.min_f32s(q3, load::<S>(right, at));
        }
        if row + k < bound.height() {
            let at = bound.at(row + k, y0);
            q2 = simd.min_f32s(q2, load::<S>(left, at));
            q4 = simd.min_f32s(q4, load::<S>(right, at));
        }
    }
    let farthest = simd.max_f32s(simd.max_f32s(q1, q2), simd.max_f32s(q3, q4));
    let reach = simd.mul_f32s(d, simd.splat_f32s(bound.ratio));
    simd.and_m32s(boundable, simd.greater_than_or_equal_f32s(farthest, reach))
}

/// The centre pixels of a block: v (back-projected) and ŵ = −v/‖v‖, per lane.
struct Centre<V> {
    v: [V; 3],
    w: [V; 3],
}

/// The maxima of the signed squared cosine over the left window columns y − r..y and the
/// right ones y..y + r of image row `xn`, per lane.
#[inline(always)]
fn row_maxima<S: Simd>(
    simd: S,
    rays: &RayImage,
    centre: &Centre<S::f32s>,
    xn: usize,
    y0: usize,
) -> (S::f32s, S::f32s) {
    let r = rays.pad;
    let start = rays.at(xn, y0) - r;
    let mut left = simd.splat_f32s(f32::NEG_INFINITY);
    for k in start..start + r {
        left = simd.max_f32s(score(simd, rays, centre, k), left);
    }
    // Always max(new score, running maximum): x86 `max` returns its second operand when either
    // is NaN, so the running maximum (never NaN) survives a NaN score.
    let own = score(simd, rays, centre, start + r);
    left = simd.max_f32s(own, left);
    let mut right = simd.max_f32s(own, simd.splat_f32s(f32::NEG_INFINITY));
    for k in start + r + 1..=start + 2 * r {
        right = simd.max_f32s(score(simd, rays, centre, k), right);
    }
    (left, right)
}

/// The signed squared cosine s = (c·ŵ)·|c·ŵ| / ‖c‖² of the neighbours at plane offset `k`,
/// c = neighbour − v: monotone in the cosine ĉ·ŵ, so the maximum of s picks the maximum cosine,
/// with one division and no square root. NaN for an empty or padding neighbour and for the
/// pixel itself (c = 0 gives 0/0), which the maximum skips as the kernel skips them.
#[inline(always)]
fn score<S: Simd>(simd: S, rays: &RayImage, centre: &Centre<S::f32s>, k: usize) -> S::f32s {
    let [vx, vy, vz] = centre.v;
    let [wx, wy, wz] = centre.w;
    let a = simd.sub_f32s(load::<S>(&rays.x, k), vx);
    let b = simd.sub_f32s(load::<S>(&rays.y, k), vy);
    let c = simd.sub_f32s(load::<S>(&rays.z, k), vz);
    let n2 = simd.add_f32s(
        simd.add_f32s(simd.mul_f32s(a, a), simd.mul_f32s(b, b)),
        simd.mul_f32s(c, c),
    );
    let dot = simd.add_f32s(
        simd.add_f32s(simd.mul_f32s(a, wx), simd.mul_f32s(b, wy)),
        simd.mul_f32s(c, wz),
    );
    simd.div_f32s(simd.mul_f32s(dot, simd.abs_f32s(dot)), n2)
}

/// `S::F32_LANES` floats of `plane` from offset `k` (unaligned).
#[inline(always)]
fn load<S: Simd>(plane: &[f32], k: usize) -> S::f32s {
    bytemuck::pod_read_unaligned(bytemuck::cast_slice(&plane[k..k + S::F32_LANES]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::DepthImage;

    /// The bound's verdict on the centre of a 7×7 image, radius 2: `neighbour` depth at the
    /// four diagonal corners of the window (one per quadrant), every other pixel empty.
    fn centre_kept(centre: f32, corners: [f32; 4]) -> bool {
        let mut depth = DepthImage::new(7, 7, 0.0);
        depth[(3, 3)] = centre;
        for (d, (row, col)) in corners.into_iter().zip([(1, 1), (5, 1), (1, 5), (5, 5)]) {
            depth[(row, col)] = d;
        }
        let mut bound = NearestDepths::default();
        bound.fill(&depth, 2, MAX_LANES, 1.1);
        let mut block = [0f32; MAX_LANES];
        block[..4].copy_from_slice(&depth.row(3)[3..7]);
        let simd = pulp::Scalar::new();
        let kept = surely_kept(simd, &bound, 2, 3, 3, &block);
        simd.first_true_m32s(kept) == 0
    }

    #[test]
    fn bound_proves_kept_only_with_a_far_quadrant() {
        // Every quadrant has a nearer neighbour: the bound cannot tell.
        assert!(!centre_kept(10.0, [5.0, 5.0, 5.0, 5.0]));
        // One quadrant's only neighbour is at K·d or beyond: kept.
        assert!(centre_kept(10.0, [5.0, 5.0, 5.0, 11.0]));
        assert!(centre_kept(10.0, [11.0, 5.0, 5.0, 5.0]));
        // Just short of K·d: not proven.
        assert!(!centre_kept(10.0, [5.0, 5.0, 5.0, 10.9]));
        // An empty quadrant is as good as a far one; an empty or implausible centre is never bounded.
        assert!(centre_kept(10.0, [5.0, 0.0, 5.0, 5.0]));
        assert!(!centre_kept(0.0, [20.0, 20.0, 20.0, 20.0]));
        assert!(!centre_kept(2.0e6, [0.0, 0.0, 0.0, 0.0]));
        assert!(!centre_kept(1.0e-7, [0.0, 0.0, 0.0, 0.0]));
    }
}
