//! The occlusion filter of the official code (`visibility.visibility2`, "visibility_kernel2",
//! from CMRNet / I2D-Loc), exactly as lear-reference.md §4.4 (§12 item 4).
//!
//! A pixel is removed when each of its four quadrant windows holds a neighbour lying almost
//! straight towards the camera from it: the sum of the four maximum cosines must reach the
//! threshold (3.0, i.e. an average cosine ≥ 0.75). Neighbours are read from the unfiltered
//! input, so the result does not depend on the evaluation order; rows run in parallel.
//!
//! The official "break" semantics are kept: scanning a quadrant row, the first neighbour outside
//! the image ends that row. For the left quadrants the scan starts at column y − r, so pixels
//! less than r columns from the **left** border lose those quadrants entirely and are never
//! removed (§11.2 item 13, kept on purpose to match the official ground truth).

use lear_geom::PinholeCamera;
use rayon::prelude::*;

use crate::image::NO_POINT;
use crate::zbuffer::ZBuffer;

/// Parameters of the occlusion filter (`occlusion_kernel`, `occlusion_threshold`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OcclusionParams {
    /// Quadrant window radius r, pixels (official: 5).
    pub radius: usize,
    /// Threshold τ on the sum of the four quadrant maxima (official: 3.0).
    pub threshold: f32,
}

impl Default for OcclusionParams {
    /// The official values: r = 5, τ = 3.0.
    fn default() -> Self {
        OcclusionParams {
            radius: 5,
            threshold: 3.0,
        }
    }
}

/// Applies the occlusion filter to a z-buffer (§4.4) and returns the filtered copy: occluded
/// pixels get depth 0 and index [`NO_POINT`], every other pixel is copied unchanged. `camera`
/// gives the intrinsics (fx, fy, cx, cy) of the uncropped image the buffer was rendered with;
/// the image size is the buffer's.
///
/// Speed without changing the decisions: the windows are clipped once per quadrant instead of
/// testing every neighbour; the quadrant maximum is taken over the signed squared cosine
/// (one division, no square root, no branch per neighbour); the windows are scanned row
/// distance by row distance and the scan stops as soon as the running maxima reach τ. Decisions agree with a direct transcription of the kernel (tested) up to
/// float rounding in exact near-ties, where the CUDA kernel's own rounding already differs.
pub fn occlusion_filter(
    input: &ZBuffer,
    camera: &PinholeCamera,
    params: &OcclusionParams,
) -> ZBuffer {
    let (width, height) = (input.width(), input.height());
    let mut output = input.clone();
    if width == 0 || height == 0 {
        return output;
    }
    let (fx, fy, cx, cy) = (
        camera.fx as f32,
        camera.fy as f32,
        camera.cx as f32,
        camera.cy as f32,
    );
    let depth = &input.depth.data;
    // Back-project every pixel once, structure of arrays so a window row is contiguous. Empty
    // pixels get NaN coordinates: every quantity computed from them is NaN, and `f32::max`
    // ignores NaN, which skips them without a branch (as the kernel's `depth == 0` test does).
    let n = depth.len();
    let (mut px, mut py, mut pz) = (vec![0f32; n], vec![0f32; n], vec![0f32; n]);
    px.par_chunks_mut(width)
        .zip(py.par_chunks_mut(width))
        .zip(pz.par_chunks_mut(width))
        .enumerate()
        .for_each(|(row, ((xs, ys), zs))| {
            for col in 0..width {
                let d = depth[row * width + col];
                let d = if d == 0.0 { f32::NAN } else { d };
                xs[col] = (col as f32 - cx) * d / fx;
                ys[col] = (row as f32 - cy) * d / fy;
                zs[col] = d;
            }
        });
    let r = params.radius;
    let threshold = params.threshold;
    let occluded_at = |x: usize, y: usize| -> bool {
        let k0 = x * width + y;
        let (vx, vy, vz) = (px[k0], py[k0], pz[k0]);
        let norm = (vx * vx + vy * vy + vz * vz).sqrt();
        let (wx, wy, wz) = (-vx / norm, -vy / norm, -vz / norm);
        // Signed squared cosine s = (c·ŵ)·|c·ŵ| / |c|², monotone in the cosine, so the
        // quadrant maximum of s gives the maximum cosine (= sign(s)·√|s|) with one division
        // and no square root per neighbour. The pixel itself (c = 0) gives 0/0 = NaN: skipped,
        // as the kernel skips ‖c‖ = 0.
        let s_row = |xn: usize, c0: usize, c1: usize| -> f32 {
            let base = xn * width;
            let mut m = f32::NEG_INFINITY;
            for k in base + c0..=base + c1 {
                let (a, b, c) = (px[k] - vx, py[k] - vy, pz[k] - vz);
                let n2 = a * a + b * b + c * c;
                let dot = a * wx + b * wy + c * wz;
                m = m.max(dot * dot.abs() / n2);
            }
            m
        };
        // Quadrant windows (§4.4) clipped the way the official "break" clips them: a row outside
        // the image is skipped; a left window starting left of column 0 is abandoned on every
        // row (the left-border quirk); a right window is cut at the last column.
        let rows_up = (x.saturating_sub(r), x);
        let rows_down = (x, (x + r).min(height - 1));
        let cols_left = (y >= r).then(|| (y - r, y));
        let cols_right = Some((y, (y + r).min(width - 1)));
        let quadrants = [
            (rows_up, cols_left),
            (rows_down, cols_left),
            (rows_up, cols_right),
            (rows_down, cols_right),
        ];
        // Scan the four windows one row distance k = 0..r at a time (rows x ∓ k), keeping each
        // window's running maximum. The maxima only grow, so as soon as their cosines already
        // sum to τ the pixel is occluded whatever the remaining rows hold (early accept, exact).
        let cos_of = |s: f32| {
            if s == f32::NEG_INFINITY {
                -1.0
            } else {
                (s.signum() * s.abs().sqrt()).max(-1.0)
            }
        };
        // Windows that hold no neighbour stay at −1; reject when τ is out of reach anyway.
        let open = quadrants.iter().filter(|q| q.1.is_some()).count();
        if (open as f32) * (1.0 + 1e-5) - ((4 - open) as f32) < threshold {
            return false;
        }
        let mut s_max = [f32::NEG_INFINITY; 4];
        for k in 0..=r {
            for (q, &((r0, r1), cols)) in quadrants.iter().enumerate() {
                let Some((c0, c1)) = cols else { continue };
                // Up windows walk x, x − 1, …; down windows x, x + 1, …
                let xn = if q % 2 == 0 {
                    x.checked_sub(k)
                } else {
                    Some(x + k)
                };
                if let Some(xn) = xn.filter(|&xn| xn >= r0 && xn <= r1) {
                    s_max[q] = s_max[q].max(s_row(xn, c0, c1));
                }
            }
            let sum: f32 = s_max.iter().map(|&s| cos_of(s)).sum();
            if sum >= threshold {
                return true;
            }
        }
        false
    };
    output
        .depth
        .data
        .par_chunks_mut(width)
        .zip(output.index.data.par_chunks_mut(width))
        .enumerate()
        .for_each(|(x, (depth_row, index_row))| {
            for y in 0..width {
                if depth[x * width + y] != 0.0 && occluded_at(x, y) {
                    depth_row[y] = 0.0;
                    index_row[y] = NO_POINT;
                }
            }
        });
    output
}

#[cfg(test)]
mod tests;
