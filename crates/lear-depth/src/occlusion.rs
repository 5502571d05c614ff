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
    let r = params.radius as isize;
    let threshold = params.threshold;
    // Quadrants as (row offsets, col offsets), each inclusive, rows outer, columns ascending.
    let quadrants = [
        ((-r, 0), (-r, 0)),
        ((0, r), (-r, 0)),
        ((-r, 0), (0, r)),
        ((0, r), (0, r)),
    ];
    let (w, h) = (width as isize, height as isize);
    let occluded_at = |x: isize, y: isize| -> bool {
        let v = cloud[(x * w + y) as usize];
        let norm = (v.x * v.x + v.y * v.y + v.z * v.z).sqrt();
        let (wx, wy, wz) = (-v.x / norm, -v.y / norm, -v.z / norm);
        let mut sum = 0.0f32;
        for (q, &((i0, i1), (j0, j1))) in quadrants.iter().enumerate() {
            let mut max_dot = -1.0f32;
            for i in i0..=i1 {
                for j in j0..=j1 {
                    let (xn, yn) = (x + i, y + j);
                    if xn < 0 || xn >= h || yn < 0 || yn >= w {
                        break; // the official kernel abandons the rest of this row
                    }
                    let k = (xn * w + yn) as usize;
                    if depth[k] == 0.0 {
                        continue;
                    }
                    let p = cloud[k];
                    let (c0, c1, c2) = (p.x - v.x, p.y - v.y, p.z - v.z);
                    let cn = (c0 * c0 + c1 * c1 + c2 * c2).sqrt();
                    if cn == 0.0 {
                        continue; // the pixel itself, or a coincident point
                    }
                    let dot = (c0 / cn) * wx + (c1 / cn) * wy + (c2 / cn) * wz;
                    max_dot = max_dot.max(dot);
                }
            }
            sum += max_dot;
            // Each remaining quadrant adds at most 1 (plus rounding): stop once τ is out of reach.
            let remaining = (3 - q) as f32 * 1.001;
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
                if depth[x * width + y] != 0.0 && occluded_at(x as isize, y as isize) {
                    depth_row[y] = 0.0;
                    index_row[y] = NO_POINT;
                }
            }
        });
    output
}

#[cfg(test)]
mod tests;
