//! Time windows over sorted timestamps: exact by binary search, coarse via the datasets'
//! millisecond indices (`ms_map_idx`, `ms_to_idx`: data-formats.md §1.2, §1.6, §2.2), and the
//! official LEAR window rule (lear-reference.md §6.2).

use std::ops::Range;

/// Indices of the events with `t0_us ≤ t < t1_us` in sorted `t` (empty if `t1_us ≤ t0_us`).
pub fn by_time(t: &[i64], t0_us: i64, t1_us: i64) -> Range<usize> {
    let start = t.partition_point(|&v| v < t0_us);
    let end = t.partition_point(|&v| v < t1_us).max(start);
    start..end
}

/// A superset of the events in `[t0_us, t1_us)` from a millisecond index, where
/// `ms_idx[k]` is the first event with `t ≥ k·1000 µs` (M3ED's `ms_map_idx`, DSEC's
/// `ms_to_idx`, both on the file's own clock), `n_events` the number of events. Trim it
/// exactly with [`by_time`] on the timestamps of that range (data-formats.md §1.6).
/// Milliseconds past the index's end (M3ED's final partial ms has no entry) reach `n_events`.
/// An empty window (`t1 ≤ t0`) gives an empty range near `t0`.
pub fn by_ms_index(ms_idx: &[u64], n_events: usize, t0_us: i64, t1_us: i64) -> Range<usize> {
    // `past_end` is used for milliseconds after the last entry: for the start, the last entry
    // (the events of the final partial ms come after it); for the end, all events.
    let lookup = |k: i64, past_end: usize| -> usize {
        if k <= 0 {
            0
        } else {
            usize::try_from(k)
                .ok()
                .and_then(|k| ms_idx.get(k))
                .map_or(past_end, |&i| (i as usize).min(n_events))
        }
    };
    let last_entry = ms_idx.last().map_or(0, |&i| (i as usize).min(n_events));
    let start = lookup(t0_us.div_euclid(1000), last_entry);
    let end = lookup(
        t1_us.div_euclid(1000) + i64::from(t1_us.rem_euclid(1000) != 0),
        n_events,
    );
    start..end.max(start)
}

/// The official `find_near_index` choice: of the two bisection neighbours of `value`, the
/// nearer (ties go to the later one, the first event `≥ value`).
fn nearest(t: &[i64], value: i64) -> usize {
    let i = t.partition_point(|&v| v < value);
    // In i128: corrupt timestamps near the ends of i64 must not overflow the distances.
    if i > 0 && (i == t.len() || i128::from(value) - i128::from(t[i - 1]) < i128::from(t[i]) - i128::from(value)) {
        i - 1
    } else {
        i
    }
}

/// The event range of one LEAR frame (lear-reference.md §6.2): the `window_us` (100 000 µs)
/// before `t_cur_us`. `idx_start` is the event nearest to `t_cur − window`. With
/// `idx_cur_quirk` (the official behaviour, default in the CLI) the end is
/// `bisect_left(t_cur) − 1`, dropping the last event before `t_cur`; without it the end is
/// `bisect_left(t_cur)`, i.e. all events with `t < t_cur`.
pub fn official(t: &[i64], t_cur_us: i64, window_us: i64, idx_cur_quirk: bool) -> Range<usize> {
    let start = nearest(t, t_cur_us.saturating_sub(window_us));
    let before = t.partition_point(|&v| v < t_cur_us);
    let end = if idx_cur_quirk {
        before.saturating_sub(1)
    } else {
        before
    };
    start..end.max(start)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn by_time_is_half_open() {
        let t = [0, 10, 10, 20, 30];
        assert_eq!(by_time(&t, 10, 30), 1..4);
        assert_eq!(by_time(&t, 11, 11), 3..3);
        assert_eq!(by_time(&t, 40, 10), 5..5);
        assert_eq!(by_time(&t, -5, 100), 0..5);
    }

    #[test]
    fn ms_index_gives_a_superset_that_trims_to_the_exact_window() {
        let t: Vec<i64> = (0..5000).map(|i| i * 3 + (i % 7)).collect();
        let last = *t.last().unwrap();
        let ms: Vec<u64> = (0..last / 1000)
            .map(|k| t.partition_point(|&v| v < k * 1000) as u64)
            .collect();
        for (t0, t1) in [
            (0, 1),
            (999, 1001),
            (1500, 7200),
            (12_000, 20_000),
            (14_990, 16_000),
            (13_999, 14_001),
            (14_500, 14_600),
            (-50, 10),
            (3000, 3000),
        ] {
            let coarse = by_ms_index(&ms, t.len(), t0, t1);
            let exact = by_time(&t, t0, t1);
            let trimmed = by_time(&t[coarse.clone()], t0, t1);
            assert_eq!(
                coarse.start + trimmed.start..coarse.start + trimmed.end,
                exact,
                "[{t0}, {t1})"
            );
        }
    }

    #[test]
    fn official_window_rule() {
        // t_cur = 1000, window 100 → min_t = 900; nearest to 900 among 890 / 905 is 905 (idx 2).
        let t = [800, 890, 905, 950, 999, 1000, 1001];
        assert_eq!(official(&t, 1000, 100, true), 2..4);
        assert_eq!(official(&t, 1000, 100, false), 2..5);
        // 897 is nearer to 900 than 905.
        let t = [800, 897, 905, 1000];
        assert_eq!(official(&t, 1000, 100, false), 1..3);
        // A tie goes to the first event at or after min_t.
        let t = [895, 905, 1000];
        assert_eq!(official(&t, 1000, 100, false), 1..2);
        // Empty and degenerate inputs.
        assert_eq!(official(&[], 1000, 100, true), 0..0);
        assert_eq!(official(&[5000], 1000, 100, true), 0..0);
    }
}
