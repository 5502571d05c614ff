//! Float32 image filters that reproduce OpenCV 4.10's results bit for bit (morphology, median)
//! or to float rounding (bilateral); the building blocks of IP-Basic's `sparse_to_dense`
//! (lear-reference.md §4.6).
//!
//! Images are single-channel, row-major `&[f32]` slices of `width × height` values, indexed
//! `[row * width + col]`. The callers in this crate check the length; here it is an invariant.
//!
//! Why these are written here and not taken from `imageproc` 0.27 (checked against its source):
//! - `grayscale_dilate` / `grayscale_erode` take arbitrary masks but only 8-bit `GrayImage`s;
//!   depths are float32 metres, and quantising them would move every value.
//! - `median_filter` is 8-bit only (a histogram method). OpenCV's `medianBlur` with ksize 5 on
//!   float32 is an exact median of the 25 neighbours with `BORDER_REPLICATE`.
//! - `bilateral_filter` accepts `Luma<f32>` but differs from OpenCV's `bilateralFilter_32f` in
//!   all four ways that matter: it clamps at the border (OpenCV: `BORDER_REFLECT_101`), sums a
//!   square window (OpenCV: the disc of radius d/2, 13 taps for d = 5, not 25), weighs colour
//!   with Schraudolph's fast `exp` approximation (OpenCV: a 4096-bin table over the image's
//!   value range, linearly interpolated), and weighs the centre like a neighbour (OpenCV: adds
//!   it with weight 1 after the table loop). The test
//!   `imageproc_bilateral_differs_from_opencv` shows the difference on the golden fixture.

use rayon::prelude::*;

/// One of OpenCV's grey-level morphology operators (`cv::dilate`, `cv::erode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Morph {
    /// Maximum over the structuring element.
    Dilate,
    /// Minimum over the structuring element.
    Erode,
}

impl Morph {
    /// The winner of `a` and `b`. Selects rather than f32::max/min (inputs hold no NaN), which
    /// lower to maxps/minps; equal values keep `a`.
    fn pick(self, a: f32, b: f32) -> f32 {
        match self {
            Morph::Dilate => {
                if b > a {
                    b
                } else {
                    a
                }
            }
            Morph::Erode => {
                if b < a {
                    b
                } else {
                    a
                }
            }
        }
    }
}

/// A binary structuring element anchored at its centre (OpenCV's default anchor `(-1, -1)`).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Kernel {
    /// `(d_row, d_col)` offsets of the set pixels, relative to the anchor, in row-major order.
    offsets: Vec<(isize, isize)>,
    /// `Some((rows, cols))` when every pixel of the rectangle is set: then the operator is
    /// separable and runs as a row pass and a column pass (same result, since max is exact).
    full_rect: Option<(usize, usize)>,
}

impl Kernel {
    /// The 5×5 diamond of IP-Basic (`DIAMOND_KERNEL_5`): rows 00100 / 01110 / 11111 / 01110 / 00100.
    pub(crate) fn diamond5() -> Self {
        let offsets = (-2isize..=2)
            .flat_map(|dr| (-2isize..=2).map(move |dc| (dr, dc)))
            .filter(|(dr, dc)| dr.abs() + dc.abs() <= 2)
            .collect();
        Kernel { offsets, full_rect: None }
    }

    /// An all-ones `size × size` kernel (`np.ones((size, size), np.uint8)`); `size` is odd.
    pub(crate) fn ones(size: usize) -> Self {
        debug_assert!(size % 2 == 1, "the anchor of an even kernel is not its centre");
        let r = (size / 2) as isize;
        let offsets = (-r..=r).flat_map(|dr| (-r..=r).map(move |dc| (dr, dc))).collect();
        Kernel { offsets, full_rect: Some((size, size)) }
    }
}

/// `cv2.dilate(src, kernel)`: the maximum over the kernel's in-image pixels.
///
/// OpenCV pads with `BORDER_CONSTANT` and `morphologyDefaultBorderValue()`, which for dilation
/// is −∞ and so never wins: only in-image pixels count. The anchor is always in the image.
pub(crate) fn dilate(src: &[f32], width: usize, height: usize, kernel: &Kernel) -> Vec<f32> {
    morph(src, width, height, kernel, Morph::Dilate)
}

/// `cv2.erode(src, kernel)`: the minimum over the kernel's in-image pixels (the default border
/// value is +∞ for erosion, which never wins either).
pub(crate) fn erode(src: &[f32], width: usize, height: usize, kernel: &Kernel) -> Vec<f32> {
    morph(src, width, height, kernel, Morph::Erode)
}

/// `cv2.morphologyEx(src, cv2.MORPH_CLOSE, kernel)`: dilation, then erosion with the same kernel.
pub(crate) fn close(src: &[f32], width: usize, height: usize, kernel: &Kernel) -> Vec<f32> {
    let dilated = dilate(src, width, height, kernel);
    erode(&dilated, width, height, kernel)
}

fn morph(src: &[f32], width: usize, height: usize, kernel: &Kernel, op: Morph) -> Vec<f32> {
    debug_assert_eq!(src.len(), width * height);
    debug_assert!(kernel.offsets.contains(&(0, 0)), "the anchor belongs to the kernel");
    if src.is_empty() {
        return Vec::new();
    }
    match kernel.full_rect {
        Some((rows, cols)) => {
            let along_rows = morph_1d(src, width, height, cols / 2, 1, op);
            morph_1d(&along_rows, width, height, rows / 2, width, op)
        }
        None => morph_offsets(src, width, height, &kernel.offsets, op),
    }
}

/// One separable pass: along a row (`stride` 1) or a column (`stride` = width), over
/// `[i − radius, i + radius]` clipped to the image. Rows run in parallel.
fn morph_1d(src: &[f32], width: usize, height: usize, radius: usize, stride: usize, op: Morph) -> Vec<f32> {
    let mut out = vec![0.0; src.len()];
    out.par_chunks_mut(width).enumerate().for_each(|(row, out_row)| {
        if stride == 1 {
            let src_row = &src[row * width..][..width];
            for (col, o) in out_row.iter_mut().enumerate() {
                let window = &src_row[col.saturating_sub(radius)..=(col + radius).min(width - 1)];
                *o = window.iter().fold(window[0], |acc, &v| op.pick(acc, v));
            }
        } else {
            // Whole rows at a time, so the inner loop is element-wise and vectorises.
            let (lo, hi) = (row.saturating_sub(radius), (row + radius).min(height - 1));
            out_row.copy_from_slice(&src[lo * width..][..width]);
            for k in lo + 1..=hi {
                pick_into(out_row, &src[k * width..][..width], op);
            }
        }
    });
    out
}

/// `acc[j] = op(acc[j], other[j])` for every j.
fn pick_into(acc: &mut [f32], other: &[f32], op: Morph) {
    for (a, &b) in acc.iter_mut().zip(other) {
        *a = op.pick(*a, b);
    }
}

/// The general case: for each offset, the whole row segment whose shifted pixels are in the
/// image at once (element-wise, so it vectorises). Rows run in parallel.
fn morph_offsets(src: &[f32], width: usize, height: usize, offsets: &[(isize, isize)], op: Morph) -> Vec<f32> {
    let mut out = src.to_vec(); // the anchor (0, 0) is in every kernel used here
    let (w, h) = (width as isize, height as isize);
    out.par_chunks_mut(width).enumerate().for_each(|(row, out_row)| {
        for &(dr, dc) in offsets {
            let r = row as isize + dr;
            if r < 0 || r >= h {
                continue;
            }
            // Columns col with 0 ≤ col + dc < w.
            let (c0, c1) = ((-dc).max(0), (w - dc).min(w));
            if c0 >= c1 {
                continue;
            }
            let src_row = &src[r as usize * width..][..width];
            let shifted = &src_row[(c0 + dc) as usize..(c1 + dc) as usize];
            pick_into(&mut out_row[c0 as usize..c1 as usize], shifted, op);
        }
    });
    out
}

/// `cv2.medianBlur(src, 5)` on float32: the exact median of the 5×5 neighbourhood, with the
/// border replicated (OpenCV's sorting-network path for ksize 3 and 5 clamps row and column
/// indices). Inputs must not hold NaN (the callers reject it).
///
/// Rows run in parallel. Within a row the 25 neighbours of every pixel are laid out as 25
/// row-long planes and reduced by a fixed sequence of compare-exchanges (forgetful selection),
/// which the compiler vectorises across pixels; it picks an input value, so it is exact.
pub(crate) fn median_blur5(src: &[f32], width: usize, height: usize) -> Vec<f32> {
    debug_assert_eq!(src.len(), width * height);
    let mut out = vec![0.0; src.len()];
    if src.is_empty() {
        return out;
    }
    let clamp = |i: isize, len: usize| i.clamp(0, len as isize - 1) as usize;
    out.par_chunks_mut(width).enumerate().for_each_init(
        || vec![0.0f32; 25 * width],
        |planes, (row, out_row)| {
            for (k, plane) in planes.chunks_exact_mut(width).enumerate() {
                let src_row = &src[clamp(row as isize + (k / 5) as isize - 2, height) * width..][..width];
                let dc = (k % 5) as isize - 2;
                for (col, v) in plane.iter_mut().enumerate() {
                    *v = src_row[clamp(col as isize + dc, width)];
                }
            }
            out_row.copy_from_slice(forgetful_median_25(planes, width));
        },
    );
    out
}

/// Sorts two planes pixel-wise: afterwards `planes[a][j] ≤ planes[b][j]` for every j.
fn compare_exchange(planes: &mut [f32], width: usize, a: usize, b: usize) {
    debug_assert!(a != b);
    let (lo, hi) = (a.min(b), a.max(b));
    let (head, tail) = planes.split_at_mut(hi * width);
    let (pa, pb) = (&mut head[lo * width..][..width], &mut tail[..width]);
    let (first, second) = if a < b { (pa, pb) } else { (pb, pa) };
    for (x, y) in first.iter_mut().zip(second.iter_mut()) {
        let (p, q) = (*x, *y);
        // Two independent selects rather than f32::min/max (no NaN here): LLVM lowers these to
        // minps/maxps, about twice as fast as f32::min/max or one shared comparison.
        let lo = if q < p { q } else { p };
        let hi = if p < q { q } else { p };
        *x = lo;
        *y = hi;
    }
}

/// The pixel-wise median of 25 planes of `width` values (their contents are scrambled).
///
/// Forgetful selection: among any n/2 + 2 of the candidates of a median-of-n, the smallest and
/// the largest cannot be the median, so both are dropped and the next plane joins; 14 planes
/// start, 11 rounds shrink the set to 3, whose middle is the median. 168 compare-exchanges.
fn forgetful_median_25(planes: &mut [f32], width: usize) -> &[f32] {
    let mut set: Vec<usize> = (0..14).collect();
    let mut next = 14;
    loop {
        let last = set.len() - 1;
        for i in 1..=last {
            compare_exchange(planes, width, set[0], set[i]); // the minimum to set[0]
        }
        for i in 1..last {
            compare_exchange(planes, width, set[i], set[last]); // the maximum to set[last]
        }
        if set.len() == 3 {
            let median = set[1];
            return &planes[median * width..][..width];
        }
        set.pop();
        set.remove(0);
        set.push(next);
        next += 1;
    }
}

/// Bins per channel of OpenCV's colour-weight table in `bilateralFilter_32f`.
const EXP_BINS: usize = 1 << 12;

/// `cv2.bilateralFilter(src, d, sigma_color, sigma_space)` on float32, single channel,
/// `BORDER_DEFAULT` (= `BORDER_REFLECT_101`), following OpenCV 4.10's `bilateralFilter_32f`:
///
/// - radius = d / 2 (at least 1); the taps are the offsets with √(i² + j²) ≤ radius except the
///   centre, each weighted `exp(−r² / 2σ_s²)` (computed in f64, stored as f32);
/// - colour weights come from a table of 4096 + 2 entries over the image's value range
///   [min, max]: entry i is `exp(−(i / s)² / 2σ_c²)` with s = 4096 / (max − min) in f32, and a
///   weight is the linear interpolation at |v − v₀|·s;
/// - out = (Σ w·v + v₀) / (Σ w + 1): the centre enters once, with weight 1;
/// - an image whose max − min is below `f32::EPSILON` is returned unchanged.
///
/// OpenCV's AVX2 path accumulates with fused multiply-adds, so results agree to a few float32
/// ulps, not bit for bit. Inputs must be finite (the callers reject NaN and ∞).
pub(crate) fn bilateral(src: &[f32], width: usize, height: usize, d: usize, sigma_color: f64, sigma_space: f64) -> Vec<f32> {
    debug_assert_eq!(src.len(), width * height);
    debug_assert!(sigma_color > 0.0 && sigma_space > 0.0);
    let (min, max) = src
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(f64::from(v)), hi.max(f64::from(v))));
    if src.is_empty() || (min - max).abs() < f64::from(f32::EPSILON) {
        return src.to_vec();
    }
    let radius = (d / 2).max(1) as isize;
    let color_coeff = -0.5 / (sigma_color * sigma_color);
    let space_coeff = -0.5 / (sigma_space * sigma_space);

    // The table, with OpenCV's mixed precision: the bin width in f32, the exponent in f64.
    let value_range = (max - min) as f32;
    let scale_index = EXP_BINS as f32 / value_range;
    let mut exp_lut = vec![0.0f32; EXP_BINS + 2];
    let mut last = 1.0f32;
    for (i, entry) in exp_lut.iter_mut().enumerate() {
        if last > 0.0 {
            let val = f64::from(i as f32 / scale_index);
            *entry = (val * val * color_coeff).exp() as f32;
            last = *entry;
        }
    }

    let mut taps: Vec<(isize, isize, f32)> = Vec::new();
    for i in -radius..=radius {
        for j in -radius..=radius {
            let r = ((i * i + j * j) as f64).sqrt();
            if r > radius as f64 || (i == 0 && j == 0) {
                continue;
            }
            taps.push((i, j, (r * r * space_coeff).exp() as f32));
        }
    }

    // OpenCV's copyMakeBorder(radius, BORDER_REFLECT_101): the taps then index without tests.
    let r = radius as usize;
    let padded_width = width + 2 * r;
    let mut padded = vec![0.0f32; padded_width * (height + 2 * r)];
    for (pr, padded_row) in padded.chunks_exact_mut(padded_width).enumerate() {
        let src_row = &src[reflect_101(pr as isize - radius, height) * width..][..width];
        for (pc, v) in padded_row.iter_mut().enumerate() {
            *v = src_row[reflect_101(pc as isize - radius, width)];
        }
    }

    let mut out = vec![0.0; src.len()];
    out.par_chunks_mut(width).enumerate().for_each_init(
        || (vec![0.0f32; width], vec![0.0f32; width]),
        |(sum, wsum), (row, out_row)| {
            sum.fill(0.0);
            wsum.fill(0.0);
            let centre = &padded[(row + r) * padded_width + r..][..width];
            // Taps in the outer loop, as OpenCV does, so each pixel accumulates in tap order.
            for &(di, dj, space_weight) in &taps {
                let start = (row as isize + radius + di) as usize * padded_width + (radius + dj) as usize;
                let neighbour = &padded[start..][..width];
                for (((s, ws), &val), &c) in sum.iter_mut().zip(wsum.iter_mut()).zip(neighbour).zip(centre) {
                    let alpha = (val - c).abs() * scale_index;
                    let idx = (alpha as usize).min(EXP_BINS); // alpha ≥ 0, so `as` truncates = floors
                    let frac = alpha - idx as f32;
                    let w = space_weight * (exp_lut[idx] * (1.0 - frac) + exp_lut[idx + 1] * frac);
                    *ws += w;
                    *s += val * w;
                }
            }
            for (((o, s), ws), c) in out_row.iter_mut().zip(sum.iter()).zip(wsum.iter()).zip(centre) {
                *o = (s + c) / (ws + 1.0);
            }
        },
    );
    out
}

/// OpenCV's `borderInterpolate(p, len, BORDER_REFLECT_101)`: `gfedcb|abcdefgh|gfedcba`.
fn reflect_101(p: isize, len: usize) -> usize {
    if len == 1 {
        return 0;
    }
    let last = len as isize - 1;
    let mut p = p;
    while p < 0 || p > last {
        p = if p < 0 { -p } else { 2 * last - p };
    }
    p as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::densify::golden::{assert_close, fixture_array, filter_input, FIXTURE_H, FIXTURE_W};

    #[test]
    fn diamond_has_the_ip_basic_shape() {
        let k = Kernel::diamond5();
        let mut grid = [[0u8; 5]; 5];
        for (dr, dc) in &k.offsets {
            grid[(dr + 2) as usize][(dc + 2) as usize] = 1;
        }
        let expected = [[0, 0, 1, 0, 0], [0, 1, 1, 1, 0], [1, 1, 1, 1, 1], [0, 1, 1, 1, 0], [0, 0, 1, 0, 0]];
        assert_eq!(grid, expected);
    }

    #[test]
    fn separable_and_offset_morphology_agree() {
        let (w, h) = (FIXTURE_W, FIXTURE_H);
        let src = filter_input();
        for size in [3, 5, 7] {
            let k = Kernel::ones(size);
            for op in [Morph::Dilate, Morph::Erode] {
                let fast = morph(&src, w, h, &k, op);
                let slow = morph_offsets(&src, w, h, &k.offsets, op);
                assert_eq!(fast, slow, "ones({size}) {op:?}");
            }
        }
    }

    #[test]
    fn dilate_ignores_the_border() {
        // A constant negative image stays constant: the border value never wins, unlike a
        // zero-padded dilation, which would lift the border pixels to 0.
        let src = vec![-2.0f32; 6 * 5];
        assert_eq!(dilate(&src, 6, 5, &Kernel::diamond5()), src);
        assert_eq!(erode(&[3.0f32; 30], 6, 5, &Kernel::ones(7)), vec![3.0f32; 30]);
    }

    #[test]
    fn reflect_101_matches_opencv_border_interpolate() {
        // Values of cv2.borderInterpolate(p, len, cv2.BORDER_REFLECT_101).
        assert_eq!([-2, -1, 0, 4, 5, 6].map(|p| reflect_101(p, 5)), [2, 1, 0, 4, 3, 2]);
        assert_eq!([-2, -1, 2, 3].map(|p| reflect_101(p, 2)), [0, 1, 0, 1]);
        assert_eq!(reflect_101(-2, 1), 0);
    }

    #[test]
    fn median_matches_opencv_exactly() {
        let out = median_blur5(&filter_input(), FIXTURE_W, FIXTURE_H);
        // An exact median of the same 25 values: no rounding, so no tolerance.
        assert_close(&out, &fixture_array("median_op"), 0.0, 0.0);
    }

    #[test]
    fn median_equals_a_sorted_median_on_random_images() {
        // An LCG (seeded) gives values with many ties and a few repeated extremes.
        let mut state = 12345u64;
        for (w, h) in [(1, 1), (2, 3), (7, 5), (13, 9)] {
            let src: Vec<f32> = (0..w * h)
                .map(|_| {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    ((state >> 33) % 17) as f32 - 8.0
                })
                .collect();
            let out = median_blur5(&src, w, h);
            for row in 0..h {
                for col in 0..w {
                    let mut window: Vec<f32> = (0..25)
                        .map(|k| {
                            let r = (row as isize + k / 5 - 2).clamp(0, h as isize - 1) as usize;
                            let c = (col as isize + k % 5 - 2).clamp(0, w as isize - 1) as usize;
                            src[r * w + c]
                        })
                        .collect();
                    window.sort_by(f32::total_cmp);
                    assert_eq!(out[row * w + col], window[12], "{w}×{h} at ({row}, {col})");
                }
            }
        }
    }

    #[test]
    fn bilateral_matches_opencv() {
        let out = bilateral(&filter_input(), FIXTURE_W, FIXTURE_H, 5, 1.5, 2.0);
        // Values span [−3.5, 47]; OpenCV sums with FMA in another order, so a few ulps
        // (ulp(47) ≈ 3.8e-6) apart: 5e-5 m absolute.
        assert_close(&out, &fixture_array("bilateral_op"), 5e-5, 0.0);
    }

    #[test]
    fn bilateral_of_a_constant_image_is_the_image() {
        let src = vec![7.25f32; 4 * 3];
        assert_eq!(bilateral(&src, 4, 3, 5, 1.5, 2.0), src);
    }

    #[test]
    fn imageproc_bilateral_differs_from_opencv() {
        // Why bilateral() exists: imageproc 0.27's filter on the same float32 image, with the
        // same radius and sigmas, is far from OpenCV's output (clamped border, square window,
        // approximate exp, centre weighted as a neighbour).
        use image::{ImageBuffer, Luma};
        use imageproc::filter::bilateral::{GaussianEuclideanColorDistance, bilateral_filter};
        let img: ImageBuffer<Luma<f32>, Vec<f32>> =
            ImageBuffer::from_raw(FIXTURE_W as u32, FIXTURE_H as u32, filter_input()).expect("size matches");
        let theirs = bilateral_filter(&img, 2, 2.0, GaussianEuclideanColorDistance::new(1.5)).into_raw();
        let expected = fixture_array("bilateral_op");
        let worst = theirs.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(worst > 1e-2, "imageproc now matches OpenCV to {worst}: consider using it");
    }
}
