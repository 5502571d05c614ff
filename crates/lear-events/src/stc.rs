//! The Spatio-Temporal Contrast filter of the Metavision SDK, clean-room from the semantics of
//! data-formats.md §4.1 (lear-reference.md §6.3), exact for i64 µs time (stored as 32-bit
//! relative times, [`crate::pixel_state`]).
//!
//! Per pixel: the time of the previous event there (accepted or not), its polarity and an
//! "armed" flag. An event of the same polarity as the previous one passes if the pixel is armed
//! and `t − last_t ≤ threshold` (inclusive); with cut-trail that disarms the pixel, so at most one
//! event (the second) passes per same-polarity burst. A polarity change arms the pixel and is
//! itself dropped. Every event updates `last_t`.
//!
//! Differences from the SDK's storage, which we do **not** emulate: the SDK keeps u32
//! timestamps (wrapping every 71.6 min, with wrapping subtraction) with the two flags in their
//! low bits, so its `dt` is off by up to 3 µs; near the threshold (within 4 µs) or across a u32
//! wrap it can decide differently from this implementation, which decides as with i64 µs.

use crate::pixel_state::{PixelStates, Rule, ThresholdError, checked_threshold, rel_time, word};

/// Flag bits of an STC word: `armed << 2 | last_p`, `last_p` 0, 1 or [`NO_POLARITY`].
const ARMED: u32 = 1 << 2;
/// `last_p` of a pixel that has seen no event (only without the SDK initial-state quirk).
const NO_POLARITY: u32 = 2;

/// STC's decision rule on one pixel's word (see the module doc).
#[derive(Clone, Copy, Debug)]
pub(crate) struct StcRule {
    pub(crate) threshold_us: u32,
    pub(crate) cut_trail: bool,
}

impl Rule for StcRule {
    type Word = u32;

    #[inline(always)]
    fn step(self, w: u32, rel_t_us: u32, on: bool) -> (u32, bool) {
        let armed = w & ARMED != 0;
        let same = (w & 3) == u32::from(on);
        let pass = same & armed & (rel_t_us - rel_time(w) <= self.threshold_us);
        // Same polarity: stay armed unless cut-trail just fired; a change arms the pixel.
        // Either way last_p becomes p.
        let new_armed = !same | (armed & !(pass & self.cut_trail));
        (
            word(rel_t_us, u32::from(new_armed) << 2 | u32::from(on)),
            pass,
        )
    }
}

/// The STC filter with its per-pixel state; feed events in time order, chunk after chunk.
#[derive(Clone, Debug)]
pub struct Stc {
    width: u32,
    height: u32,
    pub(crate) rule: StcRule,
    sdk_initial_state: bool,
    /// One word per pixel, plus a scratch word at the end for out-of-range events.
    pub(crate) states: PixelStates<u32>,
}

impl Stc {
    /// A fresh filter for a `width × height` sensor, threshold in `0..=`
    /// [`crate::pixel_state::MAX_THRESHOLD_US`] µs. LEAR uses threshold = 10 000 µs and
    /// `cut_trail = true` (lear-reference.md §6.3). The SDK's initial state is on: every pixel
    /// starts with `last_p = 0` and `armed = !cut_trail`, so with cut-trail a fresh pixel passes
    /// no OFF events until an ON event has occurred there (data-formats.md §4.1).
    pub fn new(
        width: u32,
        height: u32,
        threshold_us: i64,
        cut_trail: bool,
    ) -> Result<Self, ThresholdError> {
        let rule = StcRule {
            threshold_us: checked_threshold(threshold_us)?,
            cut_trail,
        };
        let pixels = width as usize * height as usize;
        Ok(Self {
            width,
            height,
            rule,
            sdk_initial_state: true,
            states: PixelStates::new(pixels, Self::initial(true, cut_trail), rule.threshold_us),
        })
    }

    /// A fresh pixel's word.
    fn initial(sdk_initial_state: bool, cut_trail: bool) -> u32 {
        if sdk_initial_state {
            word(0, if cut_trail { 0 } else { ARMED })
        } else {
            word(0, NO_POLARITY)
        }
    }

    /// Turns the SDK initial-state quirk on (default) or off. Off, a fresh pixel has no
    /// polarity, so its first event counts as a polarity change whatever its polarity: it arms
    /// the pixel and is dropped, and ON and OFF are treated alike. Resets the state.
    pub fn with_sdk_initial_state(mut self, on: bool) -> Self {
        self.sdk_initial_state = on;
        let pixels = self.width as usize * self.height as usize;
        self.states = PixelStates::new(
            pixels,
            Self::initial(on, self.rule.cut_trail),
            self.rule.threshold_us,
        );
        self
    }

    /// Forgets all per-pixel state (the official tool starts fresh for every frame).
    pub fn reset(&mut self) {
        self.states.reset();
    }

    /// Sensor width, px.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Sensor height, px.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Decides one event at pixel index `idx = y·width + x` (the caller checked the bounds and
    /// that `|t| ≤` [`crate::pixel_state::MAX_ABS_T_US`]) and updates that pixel's state.
    /// Events must come in time order; any non-zero `p` is ON.
    #[inline(always)]
    pub fn accept(&mut self, idx: usize, t_us: i64, p: u8) -> bool {
        self.states.accept(self.rule, idx, t_us, p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(stc: &mut Stc, events: &[(i64, u8)]) -> Vec<(i64, u8)> {
        crate::pixel_state::passed_at_one_pixel(|i, t, p| stc.accept(i, t, p), events)
    }

    fn one_pixel(threshold_us: i64, cut_trail: bool) -> Stc {
        Stc::new(1, 1, threshold_us, cut_trail).unwrap()
    }

    const BURSTS: [(i64, u8); 7] = [
        (0, 1),
        (100, 1),
        (200, 1),
        (300, 0),
        (400, 0),
        (5000, 0),
        (5100, 0),
    ];

    #[test]
    fn golden_cut_trail() {
        // data-formats.md §4.1, threshold 1000 µs.
        let mut stc = one_pixel(1000, true);
        assert_eq!(run(&mut stc, &BURSTS), vec![(100, 1), (400, 0)]);
    }

    #[test]
    fn golden_keep_trail() {
        let mut stc = one_pixel(1000, false);
        assert_eq!(
            run(&mut stc, &BURSTS),
            vec![(100, 1), (200, 1), (400, 0), (5100, 0)]
        );
    }

    #[test]
    fn golden_fresh_pixel_off_events() {
        let fresh = [(0, 0), (100, 0)];
        assert!(run(&mut one_pixel(1000, true), &fresh).is_empty());
        assert_eq!(run(&mut one_pixel(1000, false), &fresh), vec![(100, 0)]);
        // Without the SDK quirk the first OFF event arms the pixel like an ON one would.
        let mut stc = one_pixel(1000, true).with_sdk_initial_state(false);
        assert_eq!(run(&mut stc, &fresh), vec![(100, 0)]);
        let mut stc = one_pixel(1000, false).with_sdk_initial_state(false);
        assert_eq!(run(&mut stc, &fresh), vec![(100, 0)]);
        // A fresh ON pixel behaves the same with and without the quirk.
        let on = [(0, 1), (100, 1), (150, 1)];
        assert_eq!(run(&mut one_pixel(1000, true), &on), vec![(100, 1)]);
        assert_eq!(
            run(
                &mut one_pixel(1000, true).with_sdk_initial_state(false),
                &on
            ),
            vec![(100, 1)]
        );
    }

    #[test]
    fn threshold_is_inclusive_and_gaps_reset_last_t() {
        // Keep-trail: a gap over the threshold drops one event, then the trail passes again.
        let ev = [
            (0, 1),
            (1000, 1),
            (2001, 1),
            (2500, 1),
            (3500, 1),
            (4501, 1),
        ];
        assert_eq!(
            run(&mut one_pixel(1000, false), &ev),
            vec![(1000, 1), (2500, 1), (3500, 1)]
        );
        // Cut-trail: the second event at exactly the threshold passes.
        assert_eq!(run(&mut one_pixel(1000, true), &ev[..2]), vec![(1000, 1)]);
        assert!(run(&mut one_pixel(1000, true), &[(0, 1), (1001, 1)]).is_empty());
    }

    #[test]
    fn keep_trail_across_polarity_changes() {
        let ev = [
            (0, 1),
            (10, 1),
            (20, 1),
            (30, 0),
            (40, 1),
            (50, 1),
            (60, 0),
            (70, 0),
        ];
        assert_eq!(
            run(&mut one_pixel(1000, false), &ev),
            vec![(10, 1), (20, 1), (50, 1), (70, 0)]
        );
        assert_eq!(
            run(&mut one_pixel(1000, true), &ev),
            vec![(10, 1), (50, 1), (70, 0)]
        );
    }

    #[test]
    fn reset_restores_the_initial_state() {
        let mut stc = one_pixel(1000, true);
        assert_eq!(run(&mut stc, &BURSTS), vec![(100, 1), (400, 0)]);
        stc.reset();
        assert_eq!(run(&mut stc, &BURSTS), vec![(100, 1), (400, 0)]);
    }
}
