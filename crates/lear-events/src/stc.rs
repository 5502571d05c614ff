//! The Spatio-Temporal Contrast filter of the Metavision SDK, clean-room from the semantics of
//! data-formats.md §4.1 (lear-reference.md §6.3), with i64 µs time.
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
//! wrap it can decide differently from this i64 implementation.

/// "Very old": the first `dt` at a pixel is larger than any threshold. Timestamps must satisfy
/// `|t| < 2^59 µs` (about 18 000 years; checked by [`crate::FilterChain`]) so that the packed
/// state below cannot overflow.
pub(crate) const NEVER_US: i64 = -(1 << 59);
/// Largest |t| the packed per-pixel states hold, µs.
pub const MAX_ABS_T_US: i64 = (1 << 59) - 1;
/// `last_p` of a pixel that has seen no event (only without the SDK initial-state quirk).
pub(crate) const NO_POLARITY: u64 = 2;

/// Packs a pixel's state into 8 bytes, `t << 3 | armed << 2 | last_p`, halving the memory
/// traffic of a 16-byte struct (the filters are bound by random access to this table).
#[inline(always)]
fn pack(last_t: i64, armed: bool, last_p: u64) -> u64 {
    ((last_t << 3) as u64) | (u64::from(armed) << 2) | last_p
}

/// The STC filter with its per-pixel state; feed events in time order, chunk after chunk.
#[derive(Clone)]
pub struct Stc {
    width: u32,
    height: u32,
    threshold_us: i64,
    cut_trail: bool,
    sdk_initial_state: bool,
    /// One packed state per pixel, plus a scratch slot at the end for out-of-range events.
    pub(crate) state: Vec<u64>,
}

impl Stc {
    /// A fresh filter for a `width × height` sensor. LEAR uses threshold = 10 000 µs and
    /// `cut_trail = true` (lear-reference.md §6.3). The SDK's initial state is on: every pixel
    /// starts with `last_p = 0` and `armed = !cut_trail`, so with cut-trail a fresh pixel passes
    /// no OFF events until an ON event has occurred there (data-formats.md §4.1).
    pub fn new(width: u32, height: u32, threshold_us: i64, cut_trail: bool) -> Self {
        let mut s = Self {
            width,
            height,
            threshold_us,
            cut_trail,
            sdk_initial_state: true,
            state: Vec::new(),
        };
        s.reset();
        s
    }

    /// Turns the SDK initial-state quirk on (default) or off. Off, a fresh pixel has no
    /// polarity, so its first event counts as a polarity change whatever its polarity: it arms
    /// the pixel and is dropped, and ON and OFF are treated alike.
    pub fn with_sdk_initial_state(mut self, on: bool) -> Self {
        self.sdk_initial_state = on;
        self.reset();
        self
    }

    /// Forgets all per-pixel state (the official tool starts fresh for every frame).
    pub fn reset(&mut self) {
        let init = if self.sdk_initial_state {
            pack(NEVER_US, !self.cut_trail, 0)
        } else {
            pack(NEVER_US, false, NO_POLARITY)
        };
        self.state.clear();
        self.state
            .resize(self.width as usize * self.height as usize + 1, init);
    }

    /// Sensor width, px.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Sensor height, px.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The new packed state and the decision for an event (t, p) at a pixel in state `s`.
    /// Branch-free, so that the CPU overlaps the cache misses of consecutive events.
    #[inline(always)]
    pub(crate) fn step(&self, s: u64, t_us: i64, p: u8) -> (u64, bool) {
        let last_t = (s as i64) >> 3;
        let armed = (s >> 2) & 1 == 1;
        let same = (s & 3) == u64::from(p);
        let pass = same & armed & (t_us - last_t <= self.threshold_us);
        // Same polarity: stay armed unless cut-trail just fired; a change arms the pixel.
        // Either way last_p becomes p.
        let new_armed = !same | (armed & !(pass & self.cut_trail));
        (pack(t_us, new_armed, u64::from(p)), pass)
    }

    /// Decides one event at pixel index `idx = y·width + x` (the caller checked the bounds and
    /// that `|t| ≤` [`MAX_ABS_T_US`]) and updates that pixel's state. Events must come in
    /// time order.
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

    fn run(stc: &mut Stc, events: &[(i64, u8)]) -> Vec<(i64, u8)> {
        events
            .iter()
            .copied()
            .filter(|&(t, p)| stc.accept(0, t, p))
            .collect()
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
        let mut stc = Stc::new(1, 1, 1000, true);
        assert_eq!(run(&mut stc, &BURSTS), vec![(100, 1), (400, 0)]);
    }

    #[test]
    fn golden_keep_trail() {
        let mut stc = Stc::new(1, 1, 1000, false);
        assert_eq!(
            run(&mut stc, &BURSTS),
            vec![(100, 1), (200, 1), (400, 0), (5100, 0)]
        );
    }

    #[test]
    fn golden_fresh_pixel_off_events() {
        let fresh = [(0, 0), (100, 0)];
        assert!(run(&mut Stc::new(1, 1, 1000, true), &fresh).is_empty());
        assert_eq!(
            run(&mut Stc::new(1, 1, 1000, false), &fresh),
            vec![(100, 0)]
        );
        // Without the SDK quirk the first OFF event arms the pixel like an ON one would.
        let mut stc = Stc::new(1, 1, 1000, true).with_sdk_initial_state(false);
        assert_eq!(run(&mut stc, &fresh), vec![(100, 0)]);
        let mut stc = Stc::new(1, 1, 1000, false).with_sdk_initial_state(false);
        assert_eq!(run(&mut stc, &fresh), vec![(100, 0)]);
        // A fresh ON pixel behaves the same with and without the quirk.
        let on = [(0, 1), (100, 1), (150, 1)];
        assert_eq!(run(&mut Stc::new(1, 1, 1000, true), &on), vec![(100, 1)]);
        assert_eq!(
            run(
                &mut Stc::new(1, 1, 1000, true).with_sdk_initial_state(false),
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
            run(&mut Stc::new(1, 1, 1000, false), &ev),
            vec![(1000, 1), (2500, 1), (3500, 1)]
        );
        // Cut-trail: the second event at exactly the threshold passes.
        assert_eq!(
            run(&mut Stc::new(1, 1, 1000, true), &ev[..2]),
            vec![(1000, 1)]
        );
        assert!(run(&mut Stc::new(1, 1, 1000, true), &[(0, 1), (1001, 1)]).is_empty());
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
            run(&mut Stc::new(1, 1, 1000, false), &ev),
            vec![(10, 1), (20, 1), (50, 1), (70, 0)]
        );
        assert_eq!(
            run(&mut Stc::new(1, 1, 1000, true), &ev),
            vec![(10, 1), (50, 1), (70, 0)]
        );
    }

    #[test]
    fn reset_restores_the_initial_state() {
        let mut stc = Stc::new(1, 1, 1000, true);
        assert_eq!(run(&mut stc, &BURSTS), vec![(100, 1), (400, 0)]);
        stc.reset();
        assert_eq!(run(&mut stc, &BURSTS), vec![(100, 1), (400, 0)]);
    }
}
