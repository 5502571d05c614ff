//! Hand-built scenes for the occlusion filter (lear-reference.md §4.4) and a property test
//! against a direct transcription of the kernel.

use super::*;
use crate::image::{DepthImage, IndexImage};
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
