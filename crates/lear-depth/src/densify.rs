//! IP-Basic depth completion, `sparse_to_dense` (lear-reference.md §4.6, checklist §12 item 7).
//!
//! LEAR densifies the GT-view z-buffer depth before it masks it by event activity and
//! re-projects it into the initial view to make the GT edge mask ([`crate::edges`]). The chain
//! is IP-Basic's `fill_in_fast` (bilateral blur, no extrapolation) on float32 metres, with the
//! OpenCV operators reproduced by `opencv_filters` and golden-tested against OpenCV
//! 4.10 (`tests/fixtures/densify/`).

use crate::image::DepthImage;
use crate::opencv_filters::{Kernel, bilateral, close, dilate, median_blur5};

/// The `max_depth` LEAR passes to `sparse_to_dense`, m (lear-reference.md §4.6).
pub const SPARSE_TO_DENSE_MAX_DEPTH: f32 = 100.0;

/// Depths above this are valid and get inverted; at or below it a pixel counts as empty (m).
/// numpy compares the float32 image with the Python float 0.1 in float32, so this is `0.1f32`.
pub const VALID_DEPTH_THRESHOLD: f32 = 0.1;

/// `cv2.bilateralFilter` parameters of IP-Basic: diameter d (px), sigmaColor (m), sigmaSpace (px).
const BILATERAL_D: usize = 5;
const BILATERAL_SIGMA_COLOR: f64 = 1.5;
const BILATERAL_SIGMA_SPACE: f64 = 2.0;

/// Bad input to [`sparse_to_dense`].
#[derive(Debug, thiserror::Error, PartialEq)]
#[allow(missing_docs)] // the messages describe the fields
pub enum DensifyError {
    #[error("depth image has {len} values, but {width}×{height} px needs {expected}")]
    SizeMismatch { len: usize, width: usize, height: usize, expected: usize },
    #[error("depth image pixel (row {row}, col {col}) is {value} m: depths must be finite and ≥ 0")]
    BadDepth { row: usize, col: usize, value: f32 },
    #[error("max_depth is {0} m: it must be finite and > 0")]
    BadMaxDepth(f32),
}

/// IP-Basic `sparse_to_dense(D, max_depth)` exactly as lear-reference.md §4.6, on an image of
/// camera-Z depths in metres (0 = no point), returning the dense depth image of the same size:
///
/// 1. invert: pixels > 0.1 become `max_depth − d` (so near points are large and win a dilation);
/// 2. dilate with the 5×5 diamond;
/// 3. morphological close with a 5×5 ones kernel;
/// 4. pixels < 0.1 take the value of a 7×7 ones dilation;
/// 5. `medianBlur`, ksize 5;
/// 6. `bilateralFilter(d = 5, sigmaColor = 1.5, sigmaSpace = 2.0)`;
/// 7. invert back: pixels > 0.1 become `max_depth − d`.
///
/// Quirks kept from the original (lear-reference.md §11.2 item 10, depth is not clipped):
/// depths in (0, 0.1] m are not inverted, so they behave like points at ≈ `max_depth`; depths
/// beyond `max_depth` invert to negative values, which lose every dilation against empty
/// pixels and usually vanish. For inputs in [0, max_depth] the output lies in [0, max_depth].
///
/// Matches OpenCV 4.10 to float32 rounding (the bilateral step sums in another order; see the
/// golden test `full_chain_matches_opencv`). An empty image (all zeros) stays empty; a 0×0
/// image gives a 0×0 image. Errors on NaN, infinite or negative depths, on `data` whose length
/// is not `width × height`, and on a `max_depth` that is not finite and positive.
pub fn sparse_to_dense(depth: &DepthImage, max_depth: f32) -> Result<DepthImage, DensifyError> {
    let (width, height) = (depth.width, depth.height);
    check_depth_image(&depth.data, width, height)?;
    if !max_depth.is_finite() || max_depth <= 0.0 {
        return Err(DensifyError::BadMaxDepth(max_depth));
    }
    if depth.is_empty() {
        return Ok(depth.clone());
    }
    let mut d = depth.data.clone();
    invert_valid(&mut d, max_depth);
    let mut d = dilate(&d, width, height, &Kernel::diamond5());
    d = close(&d, width, height, &Kernel::ones(5));
    fill_empty(&mut d, width, height);
    d = median_blur5(&d, width, height);
    d = bilateral(&d, width, height, BILATERAL_D, BILATERAL_SIGMA_COLOR, BILATERAL_SIGMA_SPACE);
    invert_valid(&mut d, max_depth);
    Ok(DepthImage { width, height, data: d })
}

/// Checks that `depth` is a `width × height` image of finite, non-negative depths.
pub(crate) fn check_depth_image(depth: &[f32], width: usize, height: usize) -> Result<(), DensifyError> {
    let expected = width.checked_mul(height);
    if expected != Some(depth.len()) {
        return Err(DensifyError::SizeMismatch { len: depth.len(), width, height, expected: expected.unwrap_or(usize::MAX) });
    }
    match depth.iter().position(|d| !d.is_finite() || *d < 0.0) {
        Some(i) => Err(DensifyError::BadDepth { row: i / width, col: i % width, value: depth[i] }),
        None => Ok(()),
    }
}

/// Steps 1 and 7: `d[d > 0.1] = max_depth − d[d > 0.1]`, in float32 as numpy does it.
fn invert_valid(d: &mut [f32], max_depth: f32) {
    for v in d.iter_mut().filter(|v| **v > VALID_DEPTH_THRESHOLD) {
        *v = max_depth - *v;
    }
}

/// Step 4: `d[d < 0.1] = cv2.dilate(d, ones(7, 7))[d < 0.1]`, the dilation taken before any
/// pixel is filled.
fn fill_empty(d: &mut [f32], width: usize, height: usize) {
    let dilated = dilate(d, width, height, &Kernel::ones(7));
    for (v, filled) in d.iter_mut().zip(dilated) {
        if *v < VALID_DEPTH_THRESHOLD {
            *v = filled;
        }
    }
}

/// Golden-fixture support shared by this crate's unit tests (style.md §7).
#[cfg(test)]
pub(crate) mod golden {
    use std::path::PathBuf;

    /// Size of the fixture images, rows × cols (`H, W` in `make_densify_fixture.py`).
    pub(crate) const FIXTURE_H: usize = 28;
    /// Columns of the fixture images.
    pub(crate) const FIXTURE_W: usize = 44;

    /// The fixture folder: `$LEAR_FIXTURES/densify`, by default this crate's `tests/fixtures/densify`.
    pub(crate) fn fixture_dir() -> PathBuf {
        let root = std::env::var_os("LEAR_FIXTURES")
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures")));
        root.join("densify")
    }

    /// Reads `<name>.npy` (float32, FIXTURE_H × FIXTURE_W) from the fixture folder.
    pub(crate) fn fixture_array(name: &str) -> Vec<f32> {
        let path = fixture_dir().join(format!("{name}.npy"));
        assert!(
            path.is_file(),
            "missing fixture {} (set LEAR_FIXTURES to the fixtures folder, or rerun make_densify_fixture.py)",
            path.display()
        );
        let bytes = std::fs::read(&path).expect("fixture is readable");
        let npy = npyz::NpyFile::new(&bytes[..]).expect("fixture is an npy file");
        assert_eq!(npy.shape(), &[FIXTURE_H as u64, FIXTURE_W as u64], "shape of {}", path.display());
        npy.into_vec::<f32>().expect("fixture holds float32")
    }

    /// numpy `allclose(actual, expected, rtol, atol)`, reporting the worst element (style.md §7).
    #[track_caller]
    pub(crate) fn assert_close(actual: &[f32], expected: &[f32], atol: f32, rtol: f32) {
        assert_eq!(actual.len(), expected.len(), "length mismatch");
        let (i, excess) = actual
            .iter()
            .zip(expected)
            .map(|(a, b)| if a.is_nan() || b.is_nan() { f32::INFINITY } else { (a - b).abs() - rtol * b.abs() })
            .enumerate()
            .fold((0, f32::NEG_INFINITY), |w, e| if e.1 > w.1 { e } else { w });
        assert!(
            excess <= atol,
            "element {i} (row {}, col {}): actual {} vs expected {} (excess {excess:e} > atol {atol:e})",
            i / FIXTURE_W,
            i % FIXTURE_W,
            actual[i],
            expected[i]
        );
    }

    /// The sparse depth of `scan_input()` in make_densify_fixture.py, m (exact in float32).
    pub(crate) fn scan_input() -> Vec<f32> {
        let mut d = vec![0.0f32; FIXTURE_H * FIXTURE_W];
        for r in 0..FIXTURE_H {
            for c in 0..FIXTURE_W {
                let on_line = r % 3 == 1 && (5 * c + r) % 7 < 4;
                let isolated = (11 * r + 7 * c) % 53 == 0;
                if !(on_line || isolated) {
                    continue;
                }
                let (rf, cf) = (r as f64, c as f64);
                let z = if (8..18).contains(&r) && (10..20).contains(&c) {
                    7.5 + 0.25 * (r % 4) as f64
                } else if c < 26 {
                    30.0 + 0.25 * cf + 0.5 * rf
                } else {
                    4.0 + 0.125 * rf + 0.0625 * (cf - 26.0)
                };
                d[r * FIXTURE_W + c] = z as f32;
            }
        }
        d[FIXTURE_W + 3] = 0.0625;
        d[4 * FIXTURE_W + 30] = 0.1;
        d[22 * FIXTURE_W + 5] = 120.5;
        d[25 * FIXTURE_W + 40] = 101.0;
        d
    }

    /// The dense image of `filter_input()` in make_densify_fixture.py (exact in float32).
    pub(crate) fn filter_input() -> Vec<f32> {
        let mut f = vec![0.0f32; FIXTURE_H * FIXTURE_W];
        for r in 0..FIXTURE_H {
            for c in 0..FIXTURE_W {
                let mut v = ((13 * r + 7 * c) % 29) as f32 * 0.25 + if c >= 20 { 40.0 } else { 0.0 };
                if (r + 2 * c) % 11 == 0 {
                    v = -3.5;
                }
                f[r * FIXTURE_W + c] = v;
            }
        }
        f
    }
}

#[cfg(test)]
mod tests {
    use super::golden::{FIXTURE_H as H, FIXTURE_W as W, assert_close, fixture_array, fixture_dir, scan_input};
    use super::*;
    use crate::opencv_filters::erode;
    use proptest::prelude::*;

    #[test]
    fn fixture_records_its_provenance() {
        let path = fixture_dir().join("provenance.txt");
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("missing {}: {e}", path.display()));
        assert!(text.contains("opencv-python-headless 4.10.0"), "{}: {text}", path.display());
        assert!(text.contains("make_densify_fixture.py"), "{}: {text}", path.display());
    }

    /// Each step is fed OpenCV's output of the step before, so a failure names the step.
    #[test]
    fn each_step_matches_opencv() {
        let mut inverted = scan_input();
        invert_valid(&mut inverted, SPARSE_TO_DENSE_MAX_DEPTH);
        // Max, min and median pick input values: these steps are exact.
        assert_close(&dilate(&inverted, W, H, &Kernel::diamond5()), &fixture_array("chain_dilate"), 0.0, 0.0);
        let dilated = fixture_array("chain_dilate");
        assert_close(&close(&dilated, W, H, &Kernel::ones(5)), &fixture_array("chain_close"), 0.0, 0.0);
        let mut filled = fixture_array("chain_close");
        fill_empty(&mut filled, W, H);
        assert_close(&filled, &fixture_array("chain_fill"), 0.0, 0.0);
        let median = median_blur5(&fixture_array("chain_fill"), W, H);
        assert_close(&median, &fixture_array("chain_median"), 0.0, 0.0);
        // Inverted depths up to ≈ 96 m: a few float32 ulps (ulp(96) ≈ 7.6e-6) from FMA and
        // summation order in OpenCV's AVX2 loop.
        let blurred = bilateral(&fixture_array("chain_median"), W, H, 5, 1.5, 2.0);
        assert_close(&blurred, &fixture_array("chain_bilateral"), 1e-4, 0.0);
        let mut dense = fixture_array("chain_bilateral");
        invert_valid(&mut dense, SPARSE_TO_DENSE_MAX_DEPTH);
        assert_close(&dense, &fixture_array("chain_dense"), 0.0, 0.0);
    }

    /// `sparse_to_dense` on a row-major `width × height` slice, for tests.
    fn densify(d: &[f32], width: usize, height: usize, max_depth: f32) -> Result<Vec<f32>, DensifyError> {
        sparse_to_dense(&DepthImage { width, height, data: d.to_vec() }, max_depth).map(|img| img.data)
    }

    #[test]
    fn full_chain_matches_opencv() {
        let dense = densify(&scan_input(), W, H, SPARSE_TO_DENSE_MAX_DEPTH).expect("valid input");
        // Only the bilateral step rounds differently (see each_step_matches_opencv).
        assert_close(&dense, &fixture_array("chain_dense"), 1e-4, 0.0);
    }

    #[test]
    fn close_is_dilate_then_erode() {
        let src = fixture_array("chain_dilate");
        let k = Kernel::ones(5);
        assert_eq!(close(&src, W, H, &k), erode(&dilate(&src, W, H, &k), W, H, &k));
    }

    #[test]
    fn empty_input_stays_empty() {
        let dense = densify(&vec![0.0; 40 * 30], 40, 30, 100.0).expect("valid input");
        assert!(dense.iter().all(|&d| d == 0.0));
        let none = sparse_to_dense(&DepthImage::new(0, 0, 0.0), 100.0).expect("valid input");
        assert!(none.is_empty() && none.width == 0);
    }

    #[test]
    fn a_single_point_spreads_to_its_neighbourhood() {
        let (w, h) = (25, 21);
        let mut d = vec![0.0f32; w * h];
        d[10 * w + 12] = 12.0;
        let dense = densify(&d, w, h, 100.0).expect("valid input");
        // Diamond, closing and 7×7 fill spread the point over its neighbourhood; the bilateral
        // averages equal values, which costs at most a float32 ulp or two.
        for (r, c) in [(10, 12), (9, 11), (12, 12), (10, 15)] {
            assert!((dense[r * w + c] - 12.0).abs() < 1e-5, "({r}, {c}): {}", dense[r * w + c]);
        }
        // Nothing reaches 12 px (Chebyshev) away.
        assert_eq!(dense[0], 0.0, "a far corner stays empty");
    }

    #[test]
    fn bad_input_is_an_error() {
        assert_eq!(
            densify(&[1.0; 11], 4, 3, 100.0),
            Err(DensifyError::SizeMismatch { len: 11, width: 4, height: 3, expected: 12 })
        );
        let mut d = vec![0.0; 12];
        d[6] = f32::NAN;
        assert!(matches!(densify(&d, 4, 3, 100.0), Err(DensifyError::BadDepth { row: 1, col: 2, .. })));
        d[6] = -1.0;
        assert!(matches!(densify(&d, 4, 3, 100.0), Err(DensifyError::BadDepth { row: 1, col: 2, .. })));
        assert!(matches!(densify(&[0.0; 12], 4, 3, f32::NAN), Err(DensifyError::BadMaxDepth(v)) if v.is_nan()));
        assert!(matches!(densify(&[0.0; 12], 4, 3, 0.0), Err(DensifyError::BadMaxDepth(_))));
        let message = densify(&[1.0; 11], 4, 3, 100.0).unwrap_err().to_string();
        assert!(message.contains("depth image") && message.contains("4×3"), "{message}");
    }

    fn sparse_image() -> impl Strategy<Value = (usize, usize, Vec<f32>)> {
        (1usize..32, 1usize..32).prop_flat_map(|(w, h)| {
            let pixel = prop_oneof![3 => Just(0.0f32), 1 => 0.0f32..=100.0];
            (Just(w), Just(h), proptest::collection::vec(pixel, w * h))
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn output_is_finite_and_within_range((w, h, d) in sparse_image()) {
            let dense = densify(&d, w, h, 100.0).expect("valid input");
            prop_assert_eq!(dense.len(), d.len());
            for v in dense {
                prop_assert!(v.is_finite() && (0.0..=100.0).contains(&v), "value {}", v);
            }
        }

        #[test]
        fn pixels_far_from_every_point_stay_empty((w, h, d) in sparse_image()) {
            // Dilation (2) + closing (at most its 5×5 dilation: 2) + fill (3) + median (2) +
            // bilateral (2): nothing travels more than 11 px (Chebyshev) from an input point.
            let dense = densify(&d, w, h, 100.0).expect("valid input");
            for (i, v) in dense.iter().enumerate() {
                let (r, c) = ((i / w) as isize, (i % w) as isize);
                let near = d.iter().enumerate().any(|(j, &z)| {
                    let (rr, cc) = ((j / w) as isize, (j % w) as isize);
                    z > 0.0 && (rr - r).abs() <= 11 && (cc - c).abs() <= 11
                });
                if !near {
                    prop_assert_eq!(*v, 0.0);
                }
            }
        }
    }
}
