//! The Trail filter of the Metavision SDK, clean-room from data-formats.md §4.2
//! (lear-reference.md §6.3), exact for i64 µs time (stored as 32-bit relative times,
//! [`crate::pixel_state`]).
//!
//! An event passes if its polarity differs from the last *accepted* polarity at its pixel, or if
//! `t − last_t ≥ threshold` (inclusive), where `last_t` is the previous event there, accepted or
//! not; so a trail of events each closer than the threshold is suppressed after its first event.
//!
//! The SDK's initial state (`last_p = 0`, `last_t` very old) has no observable effect here: the
//! first `dt` always exceeds the threshold, so the first event at a pixel passes whatever its
//! polarity. The SDK's u32 storage differs from this i64 implementation by its wrap every
//! 71.6 min and by replacing the stored time's lowest bit with the polarity (a 1 µs error at the
//! threshold); we do not emulate either.

use crate::pixel_state::{PixelStates, Rule, ThresholdError, checked_threshold, rel_time, word};

/// Trail's decision rule on one pixel's word, `rel_t << 3 | last_p`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TrailRule {
    pub(crate) threshold_us: u32,
}

impl Rule for TrailRule {
    type Word = u32;

    #[inline(always)]
    fn step(self, w: u32, rel_t_us: u32, on: bool) -> (u32, bool) {
        let last_p = w & 1;
        let on = u32::from(on);
        let pass = (on != last_p) | (rel_t_us - rel_time(w) >= self.threshold_us);
        // last_p follows accepted events only: a passed event has polarity `on`, a dropped one
        // has `last_p` (selected with a mask, not a branch).
        let mask = 0u32.wrapping_sub(u32::from(pass));
        (word(rel_t_us, (on & mask) | (last_p & !mask)), pass)
    }
}

/// The Trail filter with its per-pixel state; feed events in time order, chunk after chunk.
#[derive(Clone, Debug)]
pub struct Trail {
    width: u32,
    height: u32,
    pub(crate) rule: TrailRule,
    /// One word per pixel, plus a scratch word at the end for out-of-range events.
    pub(crate) states: PixelStates<u32>,
}

impl Trail {
    /// A fresh filter for a `width × height` sensor, threshold in `0..=`
    /// [`crate::pixel_state::MAX_THRESHOLD_US`] µs (LEAR: 10 000 µs, §6.3).
    pub fn new(width: u32, height: u32, threshold_us: i64) -> Result<Self, ThresholdError> {
        let rule = TrailRule {
            threshold_us: checked_threshold(threshold_us)?,
        };
        Ok(Self {
            width,
            height,
            rule,
            // last_p = 0 and "very old", as the SDK starts.
            states: PixelStates::new(
                width as usize * height as usize,
                word(0, 0),
                rule.threshold_us,
            ),
        })
    }

    /// Forgets all per-pixel state.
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
    /// `|t| ≤` [`crate::pixel_state::MAX_ABS_T_US`]) and updates that pixel's state. Events must
    /// come in time order; any non-zero `p` is ON.
    #[inline(always)]
    pub fn accept(&mut self, idx: usize, t_us: i64, p: u8) -> bool {
        self.states.accept(self.rule, idx, t_us, p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(trail: &mut Trail, events: &[(i64, u8)]) -> Vec<(i64, u8)> {
        crate::pixel_state::passed_at_one_pixel(|i, t, p| trail.accept(i, t, p), events)
    }

    #[test]
    fn golden_trail() {
        // data-formats.md §4.2, threshold 1000 µs.
        let ev = [(0, 1), (100, 1), (600, 1), (1700, 1), (1750, 0), (1800, 0)];
        assert_eq!(
            run(&mut Trail::new(1, 1, 1000).unwrap(), &ev),
            vec![(0, 1), (1700, 1), (1750, 0)]
        );
    }

    #[test]
    fn first_event_passes_whatever_its_polarity_and_threshold_is_inclusive() {
        assert_eq!(
            run(
                &mut Trail::new(1, 1, 1000).unwrap(),
                &[(0, 0), (999, 0), (1999, 0)]
            ),
            vec![(0, 0), (1999, 0)]
        );
        assert_eq!(
            run(&mut Trail::new(1, 1, 1000).unwrap(), &[(5, 1), (1005, 1)]),
            vec![(5, 1), (1005, 1)]
        );
    }

    #[test]
    fn a_long_dense_trail_is_suppressed() {
        let ev: Vec<(i64, u8)> = (0..100).map(|i| (i * 900, 1)).collect();
        assert_eq!(run(&mut Trail::new(1, 1, 1000).unwrap(), &ev), vec![(0, 1)]);
    }
}
