//! Hand-built scenes for the occlusion filter (lear-reference.md §4.4) and a property test
//! against a direct transcription of the kernel.

use super::*;
use crate::image::{DepthImage, IndexImage, NO_POINT};
use proptest::prelude::*;

const W: usize = 40;
const H: usize = 30;

fn camera() -> PinholeCamera {
    PinholeCamera::new(50.0, 50.0, 20.0, 15.0, W, H)
}

/// A far wall at 20 m everywhere, with a sparse near wall at 5 m (every second row and column)
/// over columns `cols` and all rows. Far points show through the gaps, as in a LiDAR scan.
fn two_walls(cols: std::ops::Range<usize>) -> ZBuffer {
    let mut depth = DepthImage::new(W, H, 20.0);
    for row in (0..H).step_by(2) {
        for col in cols.clone().filter(|c| c % 2 == 0) {
            depth[(row, col)] = 5.0;
        }
    }
    let index = IndexImage {
        width: W,
        height: H,
        data: (0..(W * H) as i32).collect(),
    };
    ZBuffer { depth, index }
}

#[test]
fn near_wall_hides_far_wall() {
    let input = two_walls(10..30);
    let out = occlusion_filter(&input, &camera(), &OcclusionParams::default());
    // A far pixel between near points, well inside the near wall: removed.
    assert_eq!(input.depth[(15, 19)], 20.0);
    assert_eq!((out.depth[(15, 19)], out.index[(15, 19)]), (0.0, NO_POINT));
    // Near-wall pixels stay, with their index.
    assert_eq!(
        (out.depth[(14, 20)], out.index[(14, 20)]),
        (5.0, input.index[(14, 20)])
    );
    // Far pixels away from the near wall (more than r = 5 columns) stay.
    assert_eq!(out.depth[(15, 3)], 20.0);
    assert_eq!(out.depth[(15, 36)], 20.0);
    // Every near pixel survives; every far pixel whose four quadrants all reach the near wall is removed.
    for row in 0..H {
        for col in 0..W {
            if input.depth[(row, col)] == 5.0 {
                assert_eq!(
                    out.depth[(row, col)],
                    5.0,
                    "near pixel ({row}, {col}) removed"
                );
            }
        }
    }
    for row in 6..H - 6 {
        for col in 16..24 {
            if input.depth[(row, col)] == 20.0 {
                assert_eq!(out.depth[(row, col)], 0.0, "far pixel ({row}, {col}) kept");
            }
        }
    }
}

/// The "break" quirk: within r columns of the left border the left quadrants are abandoned,
/// so far pixels there are never removed; at the right and top borders they are.
#[test]
fn left_border_quirk() {
    let input = two_walls(0..W);
    let out = occlusion_filter(&input, &camera(), &OcclusionParams::default());
    for row in (1..H - 1).step_by(2) {
        for col in 0..5 {
            assert_eq!(
                out.depth[(row, col)],
                20.0,
                "left-border pixel ({row}, {col}) filtered"
            );
        }
    }
    // Column 5: the window starts at column 0, inside the image: filtered.
    assert_eq!(out.depth[(15, 5)], 0.0);
    // Right border: the columns past W are skipped, the rest of the window still counts
    // (column W − 2: its right quadrants hold columns W − 2 and W − 1 only).
    assert_eq!(input.depth[(15, W - 2)], 20.0);
    assert_eq!(out.depth[(15, W - 2)], 0.0);
    // Top border: rows above the image are skipped, not the whole quadrant.
    assert_eq!(input.depth[(1, 20)], 20.0);
    assert_eq!(out.depth[(1, 20)], 0.0);
    // A zero radius or an unreachable threshold removes nothing.
    let none = OcclusionParams {
        radius: 0,
        threshold: 3.0,
    };
    assert_eq!(occlusion_filter(&input, &camera(), &none), input);
    let strict = OcclusionParams {
        radius: 5,
        threshold: 4.5,
    };
    assert_eq!(occlusion_filter(&input, &camera(), &strict), input);
}

#[test]
fn empty_images() {
    let empty = ZBuffer::empty(0, 0);
    assert_eq!(
        occlusion_filter(&empty, &camera(), &OcclusionParams::default()),
        empty
    );
    let blank = ZBuffer::empty(W, H);
    assert_eq!(
        occlusion_filter(&blank, &camera(), &OcclusionParams::default()),
        blank
    );
}

/// The scalar implementation the SIMD kernel replaced (commit 8d273b1), kept verbatim as the
/// oracle of bit-identical decisions.
fn previous_filter(input: &ZBuffer, camera: &PinholeCamera, params: &OcclusionParams) -> ZBuffer {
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

/// Depth images that exercise the kernel: a rendered synthetic map (far points showing through
/// near ones, ties, many removals), random cells with repeated depths, and blank rows.
fn kernel_scenes() -> Vec<(ZBuffer, PinholeCamera)> {
    use rand::{RngExt, SeedableRng};
    let mut scenes = Vec::new();
    for (seed, (w, h)) in [(37, 23), (64, 48), (101, 7)].into_iter().enumerate() {
        let cam = PinholeCamera::new(
            0.8 * w as f64,
            0.8 * w as f64,
            w as f64 / 2.0 - 0.3,
            h as f64 / 2.0 + 0.2,
            w,
            h,
        );
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed as u64);
        let points = crate::synthetic::frustum_points(&cam, 4 * w * h, 1.0, 60.0, &mut rng);
        let visible =
            crate::projection::project_points(&cam, &nalgebra::Isometry3::identity(), &points);
        scenes.push((crate::zbuffer::render_zbuffer(w, h, &visible), cam));
        let cells: Vec<f32> = (0..w * h)
            .map(|i| match rng.random_range(0..5) {
                0 => 0.0,
                1 => 5.0,
                2 => 20.0 + (i % 3) as f32,
                _ => rng.random_range(1.0f32..30.0),
            })
            .collect();
        let mut depth = DepthImage::from_vec(w, h, cells).expect("shape");
        for col in 0..w {
            depth[(h / 2, col)] = 0.0;
        }
        let index = IndexImage {
            width: w,
            height: h,
            data: (0..(w * h) as i32).collect(),
        };
        scenes.push((ZBuffer { depth, index }, cam));
    }
    scenes
}

/// Every backend (AVX-512 or AVX2 where the CPU has it, AVX2, scalar) gives exactly the
/// output of the previous scalar implementation, for the official and other parameters.
#[test]
fn every_backend_matches_the_previous_implementation() {
    let params = [
        OcclusionParams::default(),
        OcclusionParams {
            radius: 3,
            threshold: 2.2,
        },
        OcclusionParams {
            radius: 1,
            threshold: 1.0,
        },
        OcclusionParams {
            radius: 9,
            threshold: 3.0,
        },
        OcclusionParams {
            radius: 60,
            threshold: 1.5,
        },
        OcclusionParams {
            radius: 5,
            threshold: 0.0,
        },
    ];
    let mut scratch = OcclusionScratch::default();
    let mut out = ZBuffer::empty(0, 0);
    let mut removed = 0;
    for (input, cam) in kernel_scenes() {
        for p in &params {
            let expected = previous_filter(&input, &cam, p);
            for (backend, use_bound) in [
                (kernel::Backend::Best, true),
                (kernel::Backend::Best, false),
                (kernel::Backend::Avx2, true),
                (kernel::Backend::Scalar, true),
            ] {
                filter_with(backend, use_bound, &input, &cam, p, &mut scratch, &mut out);
                let diff: Vec<(usize, f32, f32, f32)> = (0..out.depth.data.len())
                    .filter(|&i| {
                        out.depth.data[i] != expected.depth.data[i]
                            || out.index.data[i] != expected.index.data[i]
                    })
                    .map(|i| {
                        (
                            i,
                            input.depth.data[i],
                            out.depth.data[i],
                            expected.depth.data[i],
                        )
                    })
                    .take(8)
                    .collect();
                assert!(
                    out == expected,
                    "{backend:?}, bound {use_bound}, {p:?}, {}x{} {diff:?}",
                    input.width(),
                    input.height()
                );
            }
            removed += expected
                .depth
                .data
                .iter()
                .zip(&input.depth.data)
                .filter(|(o, i)| **o != **i)
                .count();
        }
    }
    assert!(
        removed > 1000,
        "the scenes must exercise removals, {removed}"
    );
}

/// The reusable buffers give the same result when the image size changes between calls.
#[test]
fn scratch_reuse_across_sizes() {
    let mut scratch = OcclusionScratch::default();
    let mut out = ZBuffer::empty(0, 0);
    let params = OcclusionParams::default();
    for (input, cam) in kernel_scenes().into_iter().rev() {
        occlusion_filter_into(&input, &cam, &params, &mut scratch, &mut out);
        assert_eq!(out, occlusion_filter(&input, &cam, &params));
    }
}

/// A direct transcription of §4.4 (no precomputation, no early exit), evaluated from the
/// unmodified input. Returns whether pixel (x, y) is occluded.
fn reference_occluded(
    d: &DepthImage,
    cam: &PinholeCamera,
    r: isize,
    tau: f32,
    x: isize,
    y: isize,
) -> bool {
    let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
    let bp = |row: isize, col: isize, z: f32| {
        [(col as f32 - cx) * z / fx, (row as f32 - cy) * z / fy, z]
    };
    let z = d[(x as usize, y as usize)];
    let v = bp(x, y, z);
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let wv = [-v[0] / n, -v[1] / n, -v[2] / n];
    let mut sum = 0.0;
    for (rows, cols) in [
        ((-r, 0), (-r, 0)),
        ((0, r), (-r, 0)),
        ((-r, 0), (0, r)),
        ((0, r), (0, r)),
    ] {
        let mut best = -1.0f32;
        for i in rows.0..=rows.1 {
            for j in cols.0..=cols.1 {
                let (a, b) = (x + i, y + j);
                if a < 0 || b < 0 || a >= d.height as isize || b >= d.width as isize {
                    break;
                }
                let zn = d[(a as usize, b as usize)];
                if zn == 0.0 {
                    continue;
                }
                let p = bp(a, b, zn);
                let c = [p[0] - v[0], p[1] - v[1], p[2] - v[2]];
                let cn = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
                if cn == 0.0 {
                    continue;
                }
                best = best.max((c[0] / cn) * wv[0] + (c[1] / cn) * wv[1] + (c[2] / cn) * wv[2]);
            }
        }
        sum += best;
    }
    sum >= tau
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn matches_the_direct_transcription(
        cells in proptest::collection::vec(prop_oneof![Just(0.0f32), 1.0f32..4.0, 20.0f32..30.0], 12 * 10),
        tau in prop_oneof![Just(3.0f32), 1.5f32..3.0],
    ) {
        let (w, h) = (12usize, 10usize);
        let cam = PinholeCamera::new(10.0, 12.0, 6.0, 5.0, w, h);
        let depth = DepthImage::from_vec(w, h, cells).expect("shape");
        let index = IndexImage { width: w, height: h, data: (0..(w * h) as i32).collect() };
        let input = ZBuffer { depth: depth.clone(), index };
        let params = OcclusionParams { radius: 3, threshold: tau };
        let out = occlusion_filter(&input, &cam, &params);
        let mut scratch = OcclusionScratch::default();
        for backend in [kernel::Backend::Avx2, kernel::Backend::Scalar] {
            let mut other = ZBuffer::empty(0, 0);
            filter_with(backend, true, &input, &cam, &params, &mut scratch, &mut other);
            prop_assert!(other == out, "{:?}", backend);
        }
        for x in 0..h {
            for y in 0..w {
                let expect_removed = depth[(x, y)] != 0.0 && reference_occluded(&depth, &cam, 3, tau, x as isize, y as isize);
                let removed = depth[(x, y)] != 0.0 && out.depth[(x, y)] == 0.0;
                prop_assert_eq!(removed, expect_removed, "pixel ({}, {})", x, y);
                if !removed {
                    prop_assert_eq!(out.depth[(x, y)], depth[(x, y)]);
                    prop_assert_eq!(out.index[(x, y)], input.index[(x, y)]);
                } else {
                    prop_assert_eq!(out.index[(x, y)], NO_POINT);
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// The depth bound never changes a decision, on scenes built to sit at its edge: depths
    /// clustered just below and above K·d of each other, focal lengths and radii across the
    /// range where the bound applies, and thresholds down to the lowest it accepts.
    #[test]
    fn depth_bound_changes_no_decision(
        f in 25.0f64..3000.0,
        radius in 1usize..7,
        tau in prop_oneof![Just(3.0f32), 2.8f32..3.5],
        base in 0.5f32..50.0,
        cells in proptest::collection::vec((0usize..4, -1.0f32..1.0), 24 * 14),
    ) {
        let (w, h) = (24usize, 14usize);
        let cam = PinholeCamera::new(f, 1.1 * f, 11.3, 6.8, w, h);
        let params = OcclusionParams { radius, threshold: tau };
        let spread = radius as f64 * (1.0 / (f * f) + 1.0 / (1.21 * f * f)).sqrt();
        let k = (1.0 + 3.0 * spread) as f32;
        // Levels base, base·K^±1 and base·K^2, each jittered by ±2 % of the gap to the next.
        let depth: Vec<f32> = cells
            .iter()
            .map(|&(level, jitter)| match level {
                0 => 0.0,
                l => base * k.powi(l as i32 - 2) * (1.0 + 0.02 * jitter * (k - 1.0)),
            })
            .collect();
        let depth = DepthImage::from_vec(w, h, depth).expect("shape");
        let index = IndexImage { width: w, height: h, data: (0..(w * h) as i32).collect() };
        let input = ZBuffer { depth, index };
        let mut scratch = OcclusionScratch::default();
        let (mut with, mut without) = (ZBuffer::empty(0, 0), ZBuffer::empty(0, 0));
        for backend in [kernel::Backend::Best, kernel::Backend::Scalar] {
            filter_with(backend, true, &input, &cam, &params, &mut scratch, &mut with);
            filter_with(backend, false, &input, &cam, &params, &mut scratch, &mut without);
            prop_assert!(with == without, "{:?}", backend);
        }
        prop_assert!(with == previous_filter(&input, &cam, &params));
    }
}
