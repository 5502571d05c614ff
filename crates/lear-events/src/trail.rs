//! The Trail filter of the Metavision SDK, clean-room from data-formats.md §4.2
//! (lear-reference.md §6.3), with i64 µs time.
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

use crate::stc::NEVER_US;

/// The Trail filter with its per-pixel state; feed events in time order, chunk after chunk.
#[derive(Clone)]
pub struct Trail {
    width: u32,
    height: u32,
    threshold_us: i64,
    /// One packed state per pixel, `last_t << 2 | last_p`, plus a scratch slot at the end.
    pub(crate) state: Vec<u64>,
}

impl Trail {
    /// A fresh filter for a `width × height` sensor (LEAR: threshold 10 000 µs, §6.3).
    pub fn new(width: u32, height: u32, threshold_us: i64) -> Self {
        let mut s = Self {
            width,
            height,
            threshold_us,
            state: Vec::new(),
        };
        s.reset();
        s
    }

    /// Forgets all per-pixel state.
    pub fn reset(&mut self) {
        self.state.clear();
        self.state.resize(
            self.width as usize * self.height as usize + 1,
            (NEVER_US << 2) as u64,
        );
    }

    /// Sensor width, px.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Sensor height, px.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The new packed state and the decision for an event (t, p) at a pixel in state `s`,
    /// branch-free.
    #[inline(always)]
    pub(crate) fn step(&self, s: u64, t_us: i64, p: u8) -> (u64, bool) {
        let last_t = (s as i64) >> 2;
        let last_p = s & 3;
        let pass = (u64::from(p) != last_p) | (t_us - last_t >= self.threshold_us);
        let new_p = if pass { u64::from(p) } else { last_p };
        ((((t_us << 2) as u64) | new_p), pass)
    }

    /// Decides one event at pixel index `idx = y·width + x` (the caller checked the bounds and
    /// `|t| ≤` [`crate::stc::MAX_ABS_T_US`]) and updates that pixel's state. Events must come
    /// in time order.
    #[inline(always)]
    pub fn accept(&mut self, idx: usize, t_us: i64, p: u8) -> bool {
        let (s, pass) = self.step(self.state[idx], t_us, p);
        self.state[idx] = s;
        pass
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(trail: &mut Trail, events: &[(i64, u8)]) -> Vec<(i64, u8)> {
        events
            .iter()
            .copied()
            .filter(|&(t, p)| trail.accept(0, t, p))
            .collect()
    }

    #[test]
    fn golden_trail() {
        // data-formats.md §4.2, threshold 1000 µs.
        let ev = [(0, 1), (100, 1), (600, 1), (1700, 1), (1750, 0), (1800, 0)];
        assert_eq!(
            run(&mut Trail::new(1, 1, 1000), &ev),
            vec![(0, 1), (1700, 1), (1750, 0)]
        );
    }

    #[test]
    fn first_event_passes_whatever_its_polarity_and_threshold_is_inclusive() {
        assert_eq!(
            run(&mut Trail::new(1, 1, 1000), &[(0, 0), (999, 0), (1999, 0)]),
            vec![(0, 0), (1999, 0)]
        );
        assert_eq!(
            run(&mut Trail::new(1, 1, 1000), &[(5, 1), (1005, 1)]),
            vec![(5, 1), (1005, 1)]
        );
    }

    #[test]
    fn a_long_dense_trail_is_suppressed() {
        let ev: Vec<(i64, u8)> = (0..100).map(|i| (i * 900, 1)).collect();
        assert_eq!(run(&mut Trail::new(1, 1, 1000), &ev), vec![(0, 1)]);
    }
}
