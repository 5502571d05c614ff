//! The one-pass filtering loop behind [`crate::FilterChain`] (data-formats.md §4.1–4.2,
//! lear-reference.md §6.3): per event one random access to the per-pixel state table, a
//! branch-free decision, and the passed events compacted into the output.

use crate::array::{Events, EventsRef};
use crate::pipeline::FilterStats;
use crate::pixel_state::{PixelStates, Rule};
use crate::prefetch::prefetch;
use crate::stc::StcRule;
use crate::trail::TrailRule;

/// STC then Trail in one pass: both filters' words of a pixel share one 8-byte word (STC low,
/// Trail high), so each event costs one random access to the state table, not two.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StcThenTrail {
    pub(crate) stc: StcRule,
    pub(crate) trail: TrailRule,
}

impl Rule for StcThenTrail {
    type Word = u64;

    #[inline(always)]
    fn step(self, w: u64, rel_t_us: u32, on: bool) -> (u64, bool) {
        let (stc_word, stc_pass) = self.stc.step(w as u32, rel_t_us, on);
        let old_trail = (w >> 32) as u32;
        let (new_trail, trail_pass) = self.trail.step(old_trail, rel_t_us, on);
        // Trail sees only what STC passed: its word changes only then (a mask, not a branch).
        let mask = 0u32.wrapping_sub(u32::from(stc_pass));
        let trail_word = (new_trail & mask) | (old_trail & !mask);
        (
            u64::from(stc_word) | (u64::from(trail_word) << 32),
            stc_pass & trail_pass,
        )
    }
}

/// How many events ahead the state table is prefetched.
const PREFETCH_AHEAD: usize = 16;
/// Events per block of the output compaction (the block's buffers live on the stack, ~6.5 KB).
const BLOCK: usize = 512;

/// Passed events of one block, compacted branch-free, before they are appended to the output.
struct Block {
    t: [i64; BLOCK],
    x: [u16; BLOCK],
    y: [u16; BLOCK],
    p: [u8; BLOCK],
    len: usize,
}

impl Block {
    /// Writes an event at the cursor; it stays (the cursor advances) only if `keep`.
    #[inline(always)]
    fn offer(&mut self, keep: bool, t: i64, x: u16, y: u16, p: u8) {
        let k = self.len % BLOCK;
        self.t[k] = t;
        self.x[k] = x;
        self.y[k] = y;
        self.p[k] = p;
        self.len += usize::from(keep);
    }

    /// Appends the kept events to `out` and empties the block.
    fn drain_into(&mut self, out: &mut Events) {
        let k = self.len;
        out.t.extend_from_slice(&self.t[..k]);
        out.x.extend_from_slice(&self.x[..k]);
        out.y.extend_from_slice(&self.y[..k]);
        out.p.extend_from_slice(&self.p[..k]);
        self.len = 0;
    }
}

/// The filtering loop, branch-free per event so consecutive cache misses on the state table
/// overlap: an out-of-range pixel uses the table's scratch word (index `w·h`) and is counted;
/// every event is written at the block's cursor, which advances only for passed events (only
/// those are copied to `out`, so the output is never written or zeroed beyond its length).
pub(crate) fn run<R: Rule>(
    rule: R,
    states: &mut PixelStates<R::Word>,
    w: usize,
    h: usize,
    events: EventsRef<'_>,
    out: &mut Events,
    stats: &mut FilterStats,
) {
    let n = events.len();
    let scratch = w * h;
    let index = |i: usize| {
        let (x, y) = (events.x[i] as usize, events.y[i] as usize);
        if x < w && y < h { y * w + x } else { scratch }
    };
    let before = out.len();
    let mut out_of_range = 0u64;
    let mut block = Block {
        t: [0; BLOCK],
        x: [0; BLOCK],
        y: [0; BLOCK],
        p: [0; BLOCK],
        len: 0,
    };
    for start in (0..n).step_by(BLOCK) {
        for i in start..(start + BLOCK).min(n) {
            if i + PREFETCH_AHEAD < n {
                prefetch(&states.words, index(i + PREFETCH_AHEAD));
            }
            let (t, p) = (events.t[i], events.p[i]);
            let idx = index(i);
            let inside = idx != scratch;
            out_of_range += u64::from(!inside);
            let rel = states.rel_time_of(t);
            let (word, pass) = rule.step(states.words[idx], rel, p != 0);
            states.words[idx] = word;
            block.offer(inside & pass, t, events.x[i], events.y[i], p);
        }
        block.drain_into(out);
    }
    stats.input += n as u64;
    stats.output += (out.len() - before) as u64;
    stats.out_of_range += out_of_range;
}

/// No filter: every event inside the sensor passes.
pub(crate) fn pass_inside(
    w: usize,
    h: usize,
    events: EventsRef<'_>,
    out: &mut Events,
    stats: &mut FilterStats,
) {
    let before = out.len();
    for i in 0..events.len() {
        let (x, y) = (events.x[i], events.y[i]);
        if (x as usize) < w && (y as usize) < h {
            out.push(events.t[i], x, y, events.p[i]);
        }
    }
    let passed = (out.len() - before) as u64;
    stats.input += events.len() as u64;
    stats.output += passed;
    stats.out_of_range += events.len() as u64 - passed;
}
