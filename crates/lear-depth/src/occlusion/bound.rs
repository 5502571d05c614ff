//! A depth bound that decides most kept pixels of the occlusion filter (lear-reference.md §4.4)
//! without scanning their windows.
//!
//! A pixel is removed only when the sum of its four quadrant maxima reaches τ. Each maximum is
//! at most 1, so with τ = 3 every quadrant must hold a neighbour whose cosine is ≥ 0: a
//! neighbour in front of the pixel, roughly on its ray. A neighbour clearly *behind* the pixel
//! has a clearly negative cosine. Precisely, for a centre at depth d with ray r_v (|r_v| ≥ 1,
//! its z component is 1) and a neighbour at depth d_n ≥ K·d whose ray differs by δ
//! (|δ| ≤ r·√(1/fx² + 1/fy²)), K = 1 + 3|δ|:
//!
//! −cos ≥ (|r_v|(d_n − d) − d_n|δ|) / (|r_v|(d_n − d) + d_n|δ|) ≥ (2 − 3|δ|) / (4 + 3|δ|) = m,
//!
//! from c·v ≥ |r_v|(d_n − d)·|v| − d_n|δ|·|v| and |c| ≤ |r_v|(d_n − d) + d_n|δ| for
//! c = neighbour − centre. So if some quadrant's nearest neighbour is at K·d or beyond, that
//! quadrant's maximum is ≤ −m and the sum is ≤ 3 − m < τ: the pixel is kept, whatever the
//! other neighbours are. The filter drops such pixels from its candidates before scanning
//! (on the benchmark image about four in five of the kept pixels, so far fewer blocks of 16
//! pixels have to scan their whole window). It never changes a decision: m (0.48 at M3ED's intrinsics) is far
//! above the float rounding of the kernel's cosines, and the bound is only used where it holds
//! with that margin ([`keep_ratio`]); the tests compare the outputs with and without it.

use lear_geom::PinholeCamera;
use rayon::prelude::*;

use super::OcclusionParams;
use crate::image::DepthImage;

/// Depths beyond this many metres (and their neighbours) are left to the exact scan: far
/// larger coordinates could overflow the kernel's squared norms in f32.
pub(super) const SAFE_DEPTH: f32 = 1.0e6;

/// Centre depths below this many metres are left to the exact scan: far smaller ones would
/// make the kernel's differences and squares subnormal, where its rounding exceeds the margin.
pub(super) const MIN_SAFE_DEPTH: f32 = 1.0e-6;

/// The ratio K = 1 + 3|δ|max of the bound, or `None` where it does not hold with a margin
/// above rounding: a ray spread |δ|max outside [1e-5, 0.25] (window radius against the focal
/// lengths), or a threshold τ that a sum of 3 − m + rounding could still reach.
pub(super) fn keep_ratio(camera: &PinholeCamera, params: &OcclusionParams) -> Option<f32> {
    let r = params.radius as f64;
    let spread = r * (1.0 / (camera.fx * camera.fx) + 1.0 / (camera.fy * camera.fy)).sqrt();
    if !(1e-5..=0.25).contains(&spread) {
        return None;
    }
    let margin = (2.0 - 3.0 * spread) / (4.0 + 3.0 * spread);
    // The other three maxima may exceed 1 by a few ulps (the kernel allows 1 + 1e-5).
    if 3.0 * (1.0 + 1e-5) - margin + 1e-3 >= params.threshold as f64 {
        return None;
    }
    Some((1.0 + 3.0 * spread) as f32)
}

/// Nearest-neighbour depths of every pixel's window rows: `near` is the depth with empty and
/// NaN pixels as +∞ (the kernel skips them) and implausible ones as −∞ (never bounded), padded
/// left and right; `left[row][col]` is the minimum of `near` over columns col − r..=col and
/// `right[row][col]` over col..=col + r, both padded right so that a SIMD block can read past
/// the last column (lanes there are never candidates).
#[derive(Clone, Debug, Default)]
pub(super) struct NearestDepths {
    near: Vec<f32>,
    left: Vec<f32>,
    right: Vec<f32>,
    /// Floats per row of `near` (pad + width + pad + lanes).
    near_stride: usize,
    /// Floats per row of `left` and `right` (width + lanes).
    stride: usize,
    pad: usize,
    height: usize,
    /// K of [`keep_ratio`].
    pub(super) ratio: f32,
}

impl NearestDepths {
    /// Computes the planes for `depth` with window radius `radius`; `lanes` is the widest
    /// block the kernel reads; `ratio` is [`keep_ratio`]'s K.
    pub(super) fn fill(&mut self, depth: &DepthImage, radius: usize, lanes: usize, ratio: f32) {
        let (width, height) = (depth.width, depth.height);
        let pad = radius.min(width);
        let near_stride = pad + width + pad + lanes;
        let stride = width + lanes;
        (self.near_stride, self.stride, self.pad, self.height) = (near_stride, stride, pad, height);
        self.ratio = ratio;
        self.near.resize(near_stride * height, f32::INFINITY);
        self.left.resize(stride * height, f32::INFINITY);
        self.right.resize(stride * height, f32::INFINITY);
        self.near
            .par_chunks_mut(near_stride)
            .zip(self.left.par_chunks_mut(stride))
            .zip(self.right.par_chunks_mut(stride))
            .enumerate()
            .for_each(|(row, ((near, left), right))| {
                near.fill(f32::INFINITY);
                for (n, &d) in near[pad..pad + width].iter_mut().zip(depth.row(row)) {
                    *n = if d == 0.0 || d.is_nan() {
                        f32::INFINITY
                    } else if d > SAFE_DEPTH && d.is_finite() {
                        f32::NEG_INFINITY
                    } else {
                        d
                    };
                }
                // Loops over whole rows, so they vectorise: the planes hold no NaN.
                left.copy_from_slice(&near[pad..pad + stride]);
                right.copy_from_slice(&near[pad..pad + stride]);
                for j in 1..=pad {
                    let (from_left, from_right) = (&near[pad - j..], &near[pad + j..]);
                    for ((l, r), (&a, &b)) in left
                        .iter_mut()
                        .zip(right.iter_mut())
                        .zip(from_left.iter().zip(from_right))
                    {
                        *l = if a < *l { a } else { *l };
                        *r = if b < *r { b } else { *r };
                    }
                }
            });
    }

    /// Offset of (row, col) in `near`.
    #[inline(always)]
    pub(super) fn near_at(&self, row: usize, col: usize) -> usize {
        row * self.near_stride + self.pad + col
    }

    /// Offset of (row, col) in `left` and `right`.
    #[inline(always)]
    pub(super) fn at(&self, row: usize, col: usize) -> usize {
        row * self.stride + col
    }

    pub(super) fn near(&self) -> &[f32] {
        &self.near
    }

    pub(super) fn left(&self) -> &[f32] {
        &self.left
    }

    pub(super) fn right(&self) -> &[f32] {
        &self.right
    }

    /// Window radius the planes were built for (clamped to the width).
    pub(super) fn pad(&self) -> usize {
        self.pad
    }

    pub(super) fn height(&self) -> usize {
        self.height
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ratio_at_the_official_settings() {
        let cam = PinholeCamera::new(517.198, 517.368, 318.137, 182.370, 640, 360);
        let k = keep_ratio(&cam, &OcclusionParams::default()).expect("bound holds");
        let spread = 5.0 * (2.0f64 / (517.3 * 517.3)).sqrt();
        assert!((k as f64 - (1.0 + 3.0 * spread)).abs() < 1e-4, "{k}");
        // A threshold that 3 − m can reach, or a radius too wide for the focal length: no bound.
        let low = OcclusionParams {
            radius: 5,
            threshold: 2.4,
        };
        assert_eq!(keep_ratio(&cam, &low), None);
        let wide = OcclusionParams {
            radius: 100,
            threshold: 3.0,
        };
        assert_eq!(keep_ratio(&cam, &wide), None);
    }

    #[test]
    fn planes_hold_the_window_minima() {
        let mut depth = DepthImage::new(9, 2, 0.0);
        for (col, d) in [(0, 4.0), (2, 3.0), (5, 7.0), (8, f32::NAN)] {
            depth[(0, col)] = d;
        }
        depth[(1, 4)] = 2.0e7;
        let mut planes = NearestDepths::default();
        planes.fill(&depth, 2, 4, 1.1);
        let left: Vec<f32> = (0..9).map(|c| planes.left()[planes.at(0, c)]).collect();
        let right: Vec<f32> = (0..9).map(|c| planes.right()[planes.at(0, c)]).collect();
        let inf = f32::INFINITY;
        assert_eq!(left, [4.0, 4.0, 3.0, 3.0, 3.0, 7.0, 7.0, 7.0, inf]);
        assert_eq!(right, [3.0, 3.0, 3.0, 7.0, 7.0, 7.0, inf, inf, inf]);
        // Padding past the last column reads as empty.
        assert_eq!(planes.right()[planes.at(0, 9)], inf);
        // An implausible depth blocks the bound around it.
        assert_eq!(planes.left()[planes.at(1, 5)], f32::NEG_INFINITY);
        assert_eq!(planes.near()[planes.near_at(1, 4)], f32::NEG_INFINITY);
    }
}
