//! Axis ranges and series preparation shared by the plots: finite bounds, padding, equal
//! aspect, splitting a line at missing (non-finite) points, tick label formats.

/// The smallest and largest finite value, or `None` if there is none.
pub(crate) fn finite_bounds(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values.into_iter().filter(|v| v.is_finite()).fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// The smallest and largest finite value above zero (for a log axis), or `None`.
pub(crate) fn positive_bounds(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    finite_bounds(values.into_iter().filter(|v| *v > 0.0))
}

/// `lo..hi` widened by `fraction` of its span on each side; a zero span becomes
/// `±min_half_span` (or ±10 % of the value, whichever is larger) around the value.
pub(crate) fn padded((lo, hi): (f64, f64), fraction: f64, min_half_span: f64) -> (f64, f64) {
    let span = hi - lo;
    if span > 0.0 && span.is_finite() {
        (lo - fraction * span, hi + fraction * span)
    } else {
        let half = min_half_span.max(0.1 * lo.abs());
        (lo - half, hi + half)
    }
}

/// `lo..hi` widened by a factor on each side on a log axis (both bounds > 0); a zero span
/// becomes one decade around the value.
/// At most [`MAX_DECADES`] decades are kept, below the top: smaller values fall off the axis.
pub(crate) fn padded_log((lo, hi): (f64, f64)) -> (f64, f64) {
    let (lo, hi) = if hi > lo { (lo / 1.3, hi * 1.3) } else { (lo / 3.0, hi * 3.0) };
    (lo.max(hi / 10f64.powf(MAX_DECADES)), hi)
}

/// Whether plotters can draw an axis over `lo..hi`: both finite, `lo < hi`, the span finite
/// and not lost in rounding (above 1e-9 of the magnitude), the magnitude below 1e100 (plotters'
/// tick computation asserts or loops forever on spans that overflow).
pub(crate) fn plottable((lo, hi): (f64, f64)) -> bool {
    let magnitude = lo.abs().max(hi.abs());
    lo.is_finite() && hi.is_finite() && lo < hi && magnitude < 1e100 && (hi - lo) > 1e-9 * magnitude
}

/// At most this many decades on a log axis (plotters' tick computation is slow over hundreds).
pub(crate) const MAX_DECADES: f64 = 12.0;

/// Widens the x or the y range so that one data unit has the same length in pixels on both
/// axes of a `width_px` × `height_px` plotting area (both ranges keep their centres).
pub(crate) fn equal_aspect(x: (f64, f64), y: (f64, f64), width_px: u32, height_px: u32) -> ((f64, f64), (f64, f64)) {
    let (w, h) = (f64::from(width_px.max(1)), f64::from(height_px.max(1)));
    let scale = ((x.1 - x.0) / w).max((y.1 - y.0) / h);
    let widen = |(lo, hi): (f64, f64), px: f64| {
        let (centre, half) = (0.5 * (lo + hi), 0.5 * scale * px);
        (centre - half, centre + half)
    };
    (widen(x, w), widen(y, h))
}

/// Clamps each point to the axis ranges `x`, `y` widened by their span on each side (by their
/// ratio, on a log y axis): points off the panel stay off it (and are clipped), but never so
/// far that plotters' pixel mapping overflows. NaN stays NaN. The ranges must be [`plottable`]
/// (and `y` positive if `log_y`).
pub(crate) fn clamp_to_view(points: &mut [(f64, f64)], x: (f64, f64), y: (f64, f64), log_y: bool) {
    let widen = |(lo, hi): (f64, f64)| (lo - (hi - lo), hi + (hi - lo));
    let (x_lo, x_hi) = widen(x);
    let (y_lo, y_hi) = if log_y { (y.0 / (y.1 / y.0), y.1 * (y.1 / y.0)) } else { widen(y) };
    if !(x_lo < x_hi && y_lo < y_hi) {
        return;
    }
    for p in points {
        *p = (p.0.clamp(x_lo, x_hi), p.1.clamp(y_lo, y_hi));
    }
}

/// The runs of consecutive points with both coordinates finite: a line is drawn per run, so
/// a missing point breaks the line instead of joining its neighbours across the gap.
pub(crate) fn finite_runs(points: &[(f64, f64)]) -> Vec<&[(f64, f64)]> {
    points.split(|(x, y)| !(x.is_finite() && y.is_finite())).filter(|run| !run.is_empty()).collect()
}

/// The (x, y) pairs of two parallel columns, with only finite pairs kept (for points, not
/// lines), where `y` must be positive when `positive` (log axes).
pub(crate) fn finite_pairs(x: &[f64], y: &[f64], positive: bool) -> Vec<(f64, f64)> {
    x.iter().zip(y).map(|(&x, &y)| (x, y)).filter(|(x, y)| x.is_finite() && y.is_finite() && (!positive || *y > 0.0)).collect()
}

/// The centred moving mean of `values` over `window` entries (the finite ones among them);
/// NaN where the value itself is not finite, so gaps stay gaps.
pub(crate) fn moving_mean(values: &[f64], window: usize) -> Vec<f64> {
    let half = window / 2;
    let mut sum = vec![0.0; values.len() + 1];
    let mut count = vec![0usize; values.len() + 1];
    for (i, v) in values.iter().enumerate() {
        let finite = v.is_finite();
        sum[i + 1] = sum[i] + if finite { *v } else { 0.0 };
        count[i + 1] = count[i] + usize::from(finite);
    }
    (0..values.len())
        .map(|i| {
            if !values[i].is_finite() {
                return f64::NAN;
            }
            let (lo, hi) = (i.saturating_sub(half), (i + half + 1).min(values.len()));
            (sum[hi] - sum[lo]) / (count[hi] - count[lo]) as f64
        })
        .collect()
}

/// A tick label for a step count: `950`, `12k`, `1.5M`.
pub(crate) fn format_step(v: f64) -> String {
    let a = v.abs();
    if a >= 1e6 {
        trim_zeros(format!("{:.2}", v / 1e6)) + "M"
    } else if a >= 1e3 {
        trim_zeros(format!("{:.1}", v / 1e3)) + "k"
    } else {
        format!("{v:.0}")
    }
}

/// A tick label for a value spanning decades (losses, learning rates): `3e-4`, `0.25`, `120`.
pub(crate) fn format_general(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".to_string()
    } else if !(1e-2..1e4).contains(&a) {
        let s = format!("{v:.1e}");
        // "3.0e-4" → "3e-4"
        s.replace(".0e", "e")
    } else {
        trim_zeros(format!("{v:.3}"))
    }
}

/// A position tick in metres: [`format_general`], with the rounding residue of a tick at the
/// origin (a `-2.2e-16` from the axis' arithmetic) shown as 0; no trajectory needs micrometres.
pub(crate) fn format_metres(v: f64) -> String {
    format_general(if v.abs() < 1e-6 { 0.0 } else { v })
}

fn trim_zeros(s: String) -> String {
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_skip_non_finite_values() {
        assert_eq!(finite_bounds([f64::NAN, 2.0, -1.0, f64::INFINITY]), Some((-1.0, 2.0)));
        assert_eq!(finite_bounds([f64::NAN]), None);
        assert_eq!(positive_bounds([0.0, -1.0, 0.5, 4.0]), Some((0.5, 4.0)));
    }

    #[test]
    fn padding_handles_a_single_value() {
        assert_eq!(padded((0.0, 10.0), 0.1, 1.0), (-1.0, 11.0));
        assert_eq!(padded((3.0, 3.0), 0.1, 1.0), (2.0, 4.0));
    }

    #[test]
    fn plottable_ranges() {
        assert!(plottable((0.0, 1.0)));
        assert!(plottable((1e20, 1e20 + 1e12)));
        assert!(!plottable((1.0, 1.0)));
        assert!(!plottable((f64::MIN, f64::MAX)));
        assert!(!plottable((0.0, f64::INFINITY)));
        assert!(!plottable((1e20, 1e20 + 1.0)));
        let (lo, hi) = padded_log((1e-300, 1e300));
        assert!((hi / lo).log10() <= MAX_DECADES + 1e-9);
    }

    #[test]
    fn equal_aspect_gives_equal_units_per_pixel() {
        let ((x0, x1), (y0, y1)) = equal_aspect((0.0, 10.0), (0.0, 1.0), 200, 100);
        assert!(((x1 - x0) / 200.0 - (y1 - y0) / 100.0).abs() < 1e-12);
        assert_eq!((x0, x1), (0.0, 10.0));
        assert!((y0 + 2.0).abs() < 1e-12 && (y1 - 3.0).abs() < 1e-12);
    }

    #[test]
    fn clamping_keeps_points_near_the_view() {
        let mut p = [(0.5, f64::MAX), (0.5, f64::NAN), (-1e300, 0.5), (0.5, 0.5)];
        clamp_to_view(&mut p, (0.0, 1.0), (0.0, 1.0), false);
        assert_eq!(p[0], (0.5, 2.0));
        assert!(p[1].1.is_nan());
        assert_eq!(p[2], (-1.0, 0.5));
        assert_eq!(p[3], (0.5, 0.5));
        let mut p = [(0.5, 1e-300)];
        clamp_to_view(&mut p, (0.0, 1.0), (0.1, 10.0), true);
        assert!((p[0].1 - 0.001).abs() < 1e-15);
    }

    #[test]
    fn runs_break_at_missing_points() {
        let p = [(0.0, 0.0), (1.0, 1.0), (f64::NAN, 2.0), (3.0, 3.0)];
        let runs = finite_runs(&p);
        assert_eq!(runs.len(), 2);
        assert_eq!(runs[0].len(), 2);
        assert_eq!(runs[1], &[(3.0, 3.0)]);
    }

    #[test]
    fn moving_mean_keeps_gaps() {
        let m = moving_mean(&[1.0, 3.0, f64::NAN, 5.0, 7.0], 3);
        assert_eq!(m[0], 2.0);
        assert_eq!(m[1], 2.0);
        assert!(m[2].is_nan());
        assert_eq!(m[3], 6.0);
        assert_eq!(m[4], 6.0);
        assert!(moving_mean(&[], 5).is_empty());
    }

    #[test]
    fn tick_labels() {
        assert_eq!(format_step(950.0), "950");
        assert_eq!(format_step(12_000.0), "12k");
        assert_eq!(format_step(1_500_000.0), "1.5M");
        assert_eq!(format_general(3e-4), "3e-4");
        assert_eq!(format_general(0.25), "0.25");
        assert_eq!(format_metres(-2.220446049250313e-16), "0");
        assert_eq!(format_metres(-0.5), "-0.5");
    }
}
