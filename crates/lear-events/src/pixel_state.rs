//! The per-pixel state tables of the STC and Trail filters (data-formats.md §4.1–4.2): one
//! 32-bit word per pixel and filter, holding the time of the pixel's previous event relative to
//! a moving base, and three flag bits; plus the step shared by both filters' `accept`.
//!
//! Why 32 bits: the filters are bound by one random access per event into a table of
//! 1280 × 720 pixels. With 4-byte words a filter's table is 3.7 MB, and LEAR's STC + Trail chain
//! keeps both filters' words of a pixel in one 8-byte word (one access per event, 7.4 MB)
//! where two i64-time tables took 14.7 MB and two accesses.
//!
//! Word layout: `rel_t << 3 | flags`, `rel_t = last_t − base` in µs (29 bits, so a base lasts
//! 2^29 µs ≈ 9 min of stream). The decisions only ask whether `t − last_t` is within the
//! threshold, so a pixel whose last event is older than `base` can be stored as `rel_t = 0`
//! ("at the base") as long as every later event is more than the threshold after the base.
//! The rebase keeps that true: when an event comes 2^29 µs or more after the base, the base
//! moves to `t − threshold − 1`; times older than the new base clamp to 0, the others shift.
//! A fresh table is all zeros in time ("very old") and takes its base from its first event, so
//! the first `dt` at a pixel always exceeds the threshold, as in the SDK. This is exact with
//! i64 µs time: the SDK's own u32 storage differs (its wrap every 71.6 min and the flags in its
//! stored time's low bits), which we do not emulate.

/// Largest filter threshold, µs (2^27 ≈ 134 s): the rebase needs `threshold + 1` well inside the
/// 2^29 µs span of a word's relative time. The SDK takes a u32 threshold and the IMX636's
/// hardware filter ranges over 1 000–100 000 µs; LEAR uses 10 000 µs.
pub const MAX_THRESHOLD_US: i64 = 1 << 27;
/// Largest |t| the filters accept, µs (checked by [`crate::FilterChain`]): far inside i64, so
/// that `t − threshold − 1` and the "no base yet" test below cannot overflow.
pub const MAX_ABS_T_US: i64 = (1 << 59) - 1;

/// Bits of a word below its relative time.
const FLAG_BITS: u32 = 3;
/// The flag bits of a word.
const FLAG_MASK: u32 = (1 << FLAG_BITS) - 1;
/// Span of a word's relative time, µs.
const REL_SPAN_US: i64 = 1 << (32 - FLAG_BITS);
/// The base of a table that has seen no event: any `t` with |t| ≤ [`MAX_ABS_T_US`] is then
/// 2^63 − 2^59 or more after it, which triggers the first rebase.
const NO_BASE_US: i64 = i64::MIN;

/// A threshold outside `0..=`[`MAX_THRESHOLD_US`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "filter threshold {threshold_us} µs is outside 0..={max} µs (LEAR uses 10 000 µs; the sensor's own filter ranges over 1 000–100 000 µs)",
    max = MAX_THRESHOLD_US
)]
pub struct ThresholdError {
    /// The threshold asked for, µs.
    pub threshold_us: i64,
}

/// Checks a filter threshold and returns it as the u32 the words compare against.
pub(crate) fn checked_threshold(threshold_us: i64) -> Result<u32, ThresholdError> {
    if (0..=MAX_THRESHOLD_US).contains(&threshold_us) {
        Ok(threshold_us as u32)
    } else {
        Err(ThresholdError { threshold_us })
    }
}

/// A per-pixel state word: one filter's `u32`, or the chain's `u64` holding STC's word in its
/// low and Trail's in its high half.
pub(crate) trait StateWord: Copy {
    /// The word after the base moved `delta_us` later (`delta_us ≤ 2^29`): each relative time
    /// drops by `delta_us`, clamped at 0; the flags stay.
    fn rebased(self, delta_us: u32) -> Self;
}

impl StateWord for u32 {
    #[inline(always)]
    fn rebased(self, delta_us: u32) -> Self {
        let rel = (self >> FLAG_BITS).saturating_sub(delta_us);
        (rel << FLAG_BITS) | (self & FLAG_MASK)
    }
}

impl StateWord for u64 {
    #[inline(always)]
    fn rebased(self, delta_us: u32) -> Self {
        let lo = (self as u32).rebased(delta_us);
        let hi = ((self >> 32) as u32).rebased(delta_us);
        u64::from(lo) | (u64::from(hi) << 32)
    }
}

/// The relative time of a word (its previous event, µs after the base).
#[inline(always)]
pub(crate) fn rel_time(word: u32) -> u32 {
    word >> FLAG_BITS
}

/// A word from a relative time and flags (`flags < 8`).
#[inline(always)]
pub(crate) fn word(rel_t_us: u32, flags: u32) -> u32 {
    (rel_t_us << FLAG_BITS) | flags
}

/// A filter's decision rule: from a pixel's word and an event at `rel_t_us` (µs after the base,
/// not before the word's time) with polarity `on`, the new word and whether the event passes.
pub(crate) trait Rule: Copy {
    /// The word type the rule works on.
    type Word: StateWord;
    /// One event; branch-free in the implementations, so that the CPU overlaps the cache misses
    /// of consecutive events.
    fn step(self, word: Self::Word, rel_t_us: u32, on: bool) -> (Self::Word, bool);
}

/// One state word per pixel of a `width × height` sensor plus a scratch word at index
/// `width·height` (for out-of-range events), and the base their relative times count from.
#[derive(Clone, Debug)]
pub(crate) struct PixelStates<W> {
    /// The words, row-major (`y·width + x`), then the scratch word.
    pub(crate) words: Vec<W>,
    /// What a fresh pixel holds (time 0 = very old).
    initial: W,
    /// µs; [`NO_BASE_US`] until the first event.
    base_us: i64,
    /// The largest threshold of the rules on these words, + 1, µs: a new base lies this far
    /// before the event that moves it.
    margin_us: i64,
}

impl<W: StateWord> PixelStates<W> {
    /// A fresh table of `pixels` words (+ scratch) for rules whose largest threshold is
    /// `max_threshold_us` (≤ [`MAX_THRESHOLD_US`]).
    pub(crate) fn new(pixels: usize, initial: W, max_threshold_us: u32) -> Self {
        Self {
            words: vec![initial; pixels + 1],
            initial,
            base_us: NO_BASE_US,
            margin_us: i64::from(max_threshold_us) + 1,
        }
    }

    /// Back to every pixel fresh.
    pub(crate) fn reset(&mut self) {
        self.words.fill(self.initial);
        self.base_us = NO_BASE_US;
    }

    /// `t_us` relative to the base, moving the base first if `t_us` lies 2^29 µs or more after
    /// it (events must come in time order and satisfy |t| ≤ [`MAX_ABS_T_US`]).
    #[inline(always)]
    pub(crate) fn rel_time_of(&mut self, t_us: i64) -> u32 {
        let rel = t_us.wrapping_sub(self.base_us);
        if rel as u64 >= REL_SPAN_US as u64 {
            self.rebase(t_us);
            return (t_us - self.base_us) as u32;
        }
        rel as u32
    }

    /// Moves the base to `t_us − margin` (the cold path of [`Self::rel_time_of`]).
    #[cold]
    #[inline(never)]
    fn rebase(&mut self, t_us: i64) {
        let new_base = t_us - self.margin_us;
        if self.base_us != NO_BASE_US {
            // A base move of 2^29 µs or more makes every time "at the base".
            let delta = (new_base - self.base_us).min(REL_SPAN_US) as u32;
            for w in &mut self.words {
                *w = w.rebased(delta);
            }
        }
        // A table without a base is all fresh: its zero times already mean "very old".
        self.base_us = new_base;
    }

    /// The absolute time of the base, µs (`None` before the first event).
    pub(crate) fn base_us(&self) -> Option<i64> {
        (self.base_us != NO_BASE_US).then_some(self.base_us)
    }

    /// Decides one event at pixel `idx` (in bounds) under `rule` and updates the pixel: the
    /// `accept` of both filters.
    #[inline(always)]
    pub(crate) fn accept<R: Rule<Word = W>>(
        &mut self,
        rule: R,
        idx: usize,
        t_us: i64,
        p: u8,
    ) -> bool {
        let rel = self.rel_time_of(t_us);
        let (w, pass) = rule.step(self.words[idx], rel, p != 0);
        self.words[idx] = w;
        pass
    }
}

/// Merges an STC and a Trail table of the same sensor into the chain's table of 8-byte words
/// (STC low, Trail high) with one base, exactly. Let `T` be the latest time either table holds:
/// the chain's next events come at or after it. The new base is `T − margin` (the larger
/// threshold + 1), so every time within the threshold of a later event is kept and only older
/// ones clamp to "at the base"; the shifted times stay within `margin` of the base.
pub(crate) fn merge(stc: &PixelStates<u32>, trail: &PixelStates<u32>) -> PixelStates<u64> {
    debug_assert_eq!(stc.words.len(), trail.words.len());
    let margin_us = stc.margin_us.max(trail.margin_us);
    let latest = |s: &PixelStates<u32>| {
        s.base_us()
            .map(|b| b + i64::from(s.words.iter().map(|&w| rel_time(w)).max().unwrap_or(0)))
    };
    let base = match (latest(stc), latest(trail)) {
        (None, None) => NO_BASE_US,
        (a, b) => a.max(b).unwrap_or(0) - margin_us,
    };
    // A word's time relative to the new base (a table without a base is all "very old").
    let shifted = |s: &PixelStates<u32>, w: u32| match s.base_us() {
        Some(old) => word(
            (old + i64::from(rel_time(w)) - base).max(0) as u32,
            w & FLAG_MASK,
        ),
        None => w,
    };
    let join = |s: u32, t: u32| u64::from(s) | (u64::from(t) << 32);
    PixelStates {
        words: stc
            .words
            .iter()
            .zip(&trail.words)
            .map(|(&s, &t)| join(shifted(stc, s), shifted(trail, t)))
            .collect(),
        initial: join(stc.initial, trail.initial),
        base_us: base,
        margin_us,
    }
}

/// Test helper shared by the filters' tests: the events `(t, p)` of one pixel (index 0) that
/// `accept` passes.
#[cfg(test)]
pub(crate) fn passed_at_one_pixel(
    mut accept: impl FnMut(usize, i64, u8) -> bool,
    events: &[(i64, u8)],
) -> Vec<(i64, u8)> {
    events
        .iter()
        .copied()
        .filter(|&(t, p)| accept(0, t, p))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rebase_shifts_recent_times_and_clamps_old_ones() {
        let w = word(1000, 0b101);
        assert_eq!(w.rebased(300), word(700, 0b101));
        assert_eq!(w.rebased(1000), word(0, 0b101));
        assert_eq!(w.rebased(5000), word(0, 0b101));
        let pair = u64::from(word(10, 1)) | (u64::from(word(500, 0)) << 32);
        assert_eq!(
            pair.rebased(100),
            u64::from(word(0, 1)) | (u64::from(word(400, 0)) << 32)
        );
    }

    #[test]
    fn base_follows_the_events_and_keeps_their_distances() {
        let mut s = PixelStates::<u32>::new(1, 0, 1000);
        assert_eq!(s.base_us(), None);
        // The first event takes the base to t − 1001.
        assert_eq!(s.rel_time_of(-50), 1001);
        assert_eq!(s.base_us(), Some(-1051));
        s.words[0] = word(1001, 0);
        // 2^29 µs later the base moves and the old time clamps to "at the base".
        let far = -50 + REL_SPAN_US;
        assert_eq!(s.rel_time_of(far), 1001);
        assert_eq!(s.words[0], word(0, 0));
        // A time inside the new span stays exact after the next move.
        s.words[0] = word(1001 + 10, 0); // far + 10
        let t = far + REL_SPAN_US - 2000;
        assert_eq!(s.rel_time_of(t), (t - s.base_us().unwrap()) as u32);
        assert_eq!(s.base_us(), Some(far - 1001));
        let t2 = far + REL_SPAN_US - 1001 + 1;
        s.rel_time_of(t2);
        assert_eq!(s.base_us(), Some(t2 - 1001));
        // far + 10 lies before the new base: clamped.
        assert_eq!(rel_time(s.words[0]), 0);
    }

    #[test]
    fn thresholds_outside_the_range_are_errors() {
        assert_eq!(checked_threshold(0), Ok(0));
        assert_eq!(checked_threshold(MAX_THRESHOLD_US), Ok(1 << 27));
        assert!(checked_threshold(-1).is_err());
        let e = checked_threshold(MAX_THRESHOLD_US + 1).unwrap_err();
        assert!(e.to_string().contains("134217729 µs"), "{e}");
    }
}
