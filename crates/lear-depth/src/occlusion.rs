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

/// Back-projected pixel: ((col − cx)·d/fx, (row − cy)·d/fy, d), in f32 as in the CUDA kernel.
#[derive(Clone, Copy, Default)]
struct Cloud {
    x: f32,
    y: f32,
    z: f32,
}

/// Applies the occlusion filter to a z-buffer (§4.4) and returns the filtered copy: occluded
/// pixels get depth 0 and index [`NO_POINT`], every other pixel is copied unchanged. `camera`
/// gives the intrinsics (fx, fy, cx, cy) of the uncropped image the buffer was rendered with;
/// the image size is the buffer's.
///
/// Speed without changing the result: the windows are clipped once per quadrant instead of
/// testing every neighbour; the best neighbour is found by comparing (c·ŵ)²/|c|² (no square
/// root or division per neighbour) and its cosine then computed as the kernel does; the scan
/// stops as soon as the threshold is out of reach. Decisions agree with a direct transcription
/// of the kernel (tested) up to float rounding in exact near-ties, where the CUDA kernel's own
/// rounding already differs.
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
    // Back-project every pixel once; neighbours read these.
    let cloud: Vec<Cloud> = depth
        .par_iter()
        .enumerate()
        .map(|(k, &d)| {
            let (row, col) = ((k / width) as f32, (k % width) as f32);
            Cloud {
                x: (col - cx) * d / fx,
                y: (row - cy) * d / fy,
                z: d,
            }
        })
        .collect();
    let r = params.radius;
    let threshold = params.threshold;
    // Each quadrant maximum is a cosine: at most 1, plus rounding.
    const MAX_COS: f32 = 1.0 + 1e-5;
    let occluded_at = |x: usize, y: usize| -> bool {
        let v = cloud[x * width + y];
        let norm = (v.x * v.x + v.y * v.y + v.z * v.z).sqrt();
        let (wx, wy, wz) = (-v.x / norm, -v.y / norm, -v.z / norm);
        // Quadrant windows (§4.4) as inclusive row and column ranges, clipped to the image the
        // way the official "break" clips them: a row outside the image is skipped; a left
        // window starting left of column 0 is abandoned on every row (the left-border quirk);
        // a right window is cut at the last column.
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
        let cosine = |c: [f32; 3]| {
            let cn = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
            (c[0] / cn) * wx + (c[1] / cn) * wy + (c[2] / cn) * wz
        };
        let mut sum = 0.0f32;
        for (q, &((r0, r1), cols)) in quadrants.iter().enumerate() {
            let remaining = (3 - q) as f32 * MAX_COS;
            let Some((c0, c1)) = cols else {
                sum += -1.0; // no neighbour: the maximum stays at its initial −1
                if sum + remaining < threshold {
                    return false;
                }
                continue;
            };
            // The neighbour with the largest cosine ĉ·ŵ among those with c·ŵ > 0, found by
            // comparing (c·ŵ)²/|c|² without a square root or division per neighbour.
            let (mut best, mut best_dot, mut best_n2) = (None::<[f32; 3]>, 0.0f32, 1.0f32);
            let mut any = false;
            for xn in r0..=r1 {
                let base = xn * width;
                for yn in c0..=c1 {
                    let k = base + yn;
                    if depth[k] == 0.0 {
                        continue;
                    }
                    let p = cloud[k];
                    let c = [p.x - v.x, p.y - v.y, p.z - v.z];
                    let n2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
                    if n2 == 0.0 {
                        continue; // the pixel itself, or a coincident point
                    }
                    any = true;
                    let dot = c[0] * wx + c[1] * wy + c[2] * wz;
                    if dot > 0.0 && dot * dot * best_n2 > best_dot * best_dot * n2 {
                        (best, best_dot, best_n2) = (Some(c), dot, n2);
                    }
                }
            }
            let max_cos = match best {
                // The official value, computed its way, for the winning neighbour.
                Some(c) => cosine(c),
                None if !any => -1.0,
                None => {
                    // Every cosine is ≤ 0. Skip the exact value when it cannot matter.
                    if sum + remaining < threshold {
                        return false;
                    }
                    let mut m = -1.0f32;
                    for xn in r0..=r1 {
                        for yn in c0..=c1 {
                            let k = xn * width + yn;
                            if depth[k] == 0.0 {
                                continue;
                            }
                            let p = cloud[k];
                            let c = [p.x - v.x, p.y - v.y, p.z - v.z];
                            if c[0] * c[0] + c[1] * c[1] + c[2] * c[2] != 0.0 {
                                m = m.max(cosine(c));
                            }
                        }
                    }
                    m
                }
            };
            sum += max_cos;
            if sum + remaining < threshold {
                return false;
            }
        }
        sum >= threshold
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
