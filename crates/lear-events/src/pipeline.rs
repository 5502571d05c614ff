//! STC then Trail, as LEAR's `event2frame` applies them (lear-reference.md §6.3), streaming over
//! chunks with the per-pixel state carried from one chunk to the next.

use crate::array::{Events, EventsProblem, EventsRef};
use crate::stc::{MAX_ABS_T_US, Stc};
use crate::trail::Trail;

/// Counts of one filtering run (accumulated over chunks).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FilterStats {
    /// Events read.
    pub input: u64,
    /// Events passed.
    pub output: u64,
    /// Events dropped because their pixel lies outside the sensor (counted, not an error: a
    /// stream with a few corrupt coordinates stays usable; the CLI reports the count).
    pub out_of_range: u64,
}

/// An optional STC followed by an optional Trail filter on one sensor.
#[derive(Clone)]
pub struct FilterChain {
    width: u32,
    height: u32,
    stc: Option<Stc>,
    trail: Option<Trail>,
    last_t_us: i64,
    seen: u64,
    stats: FilterStats,
}

impl FilterChain {
    /// A chain on a `width × height` sensor; each filter is optional.
    /// LEAR: `Some(Stc::new(1280, 720, 10_000, true))`, `Some(Trail::new(1280, 720, 10_000))`.
    /// The filters' sizes must be `width × height`.
    pub fn new(width: u32, height: u32, stc: Option<Stc>, trail: Option<Trail>) -> Self {
        debug_assert!(
            stc.as_ref()
                .is_none_or(|s| (s.width(), s.height()) == (width, height))
        );
        debug_assert!(
            trail
                .as_ref()
                .is_none_or(|s| (s.width(), s.height()) == (width, height))
        );
        Self {
            width,
            height,
            stc,
            trail,
            last_t_us: i64::MIN,
            seen: 0,
            stats: FilterStats::default(),
        }
    }

    /// LEAR's chain: STC (cut-trail) and Trail, both at `threshold_us` (10 000 µs in LEAR).
    pub fn lear(width: u32, height: u32, threshold_us: i64) -> Self {
        Self::new(
            width,
            height,
            Some(Stc::new(width, height, threshold_us, true)),
            Some(Trail::new(width, height, threshold_us)),
        )
    }

    /// The counts so far.
    pub fn stats(&self) -> FilterStats {
        self.stats
    }

    /// Forgets the per-pixel state, the time order and the counts.
    pub fn reset(&mut self) {
        if let Some(s) = &mut self.stc {
            s.reset();
        }
        if let Some(t) = &mut self.trail {
            t.reset();
        }
        self.last_t_us = i64::MIN;
        self.seen = 0;
        self.stats = FilterStats::default();
    }

    /// Filters the next chunk, appending the passed events to `out`. Timestamps must not
    /// decrease, within the chunk and from the previous one, and must satisfy
    /// `|t| ≤` [`crate::stc::MAX_ABS_T_US`]: otherwise the error gives the event's index in the
    /// whole stream, and the events before it have been filtered and appended.
    pub fn filter_into(
        &mut self,
        events: EventsRef<'_>,
        out: &mut Events,
    ) -> Result<(), EventsProblem> {
        let lens = [
            events.t.len(),
            events.x.len(),
            events.y.len(),
            events.p.len(),
        ];
        if lens.iter().any(|&l| l != lens[0]) {
            return Err(EventsProblem::Lengths { lens });
        }
        // Validate the time order first (a fast linear scan), then run the branch-free loop on
        // the valid prefix.
        let mut prev = self.last_t_us;
        let mut bad = None;
        for (i, &t) in events.t.iter().enumerate() {
            if t < prev || t.unsigned_abs() > MAX_ABS_T_US as u64 {
                bad = Some(if t < prev {
                    EventsProblem::Unsorted {
                        index: self.seen as usize + i,
                        prev_us: prev,
                        t_us: t,
                    }
                } else {
                    EventsProblem::TimeRange {
                        index: self.seen as usize + i,
                        t_us: t,
                    }
                });
                break;
            }
            prev = t;
        }
        let valid = match bad {
            Some(
                EventsProblem::Unsorted { index, .. } | EventsProblem::TimeRange { index, .. },
            ) => index - self.seen as usize,
            _ => events.len(),
        };
        let part = events.slice(0..valid);
        match (&mut self.stc, &mut self.trail) {
            (Some(stc), Some(trail)) => run(
                self.width,
                self.height,
                part,
                out,
                &mut self.stats,
                Some(stc),
                Some(trail),
            ),
            (Some(stc), None) => run(
                self.width,
                self.height,
                part,
                out,
                &mut self.stats,
                Some(stc),
                None,
            ),
            (None, Some(trail)) => run(
                self.width,
                self.height,
                part,
                out,
                &mut self.stats,
                None,
                Some(trail),
            ),
            (None, None) => run(
                self.width,
                self.height,
                part,
                out,
                &mut self.stats,
                None,
                None,
            ),
        }
        if let Some(&t) = part.t.last() {
            self.last_t_us = t;
        }
        self.seen += valid as u64;
        bad.map_or(Ok(()), Err)
    }

    /// Filters a whole array from a fresh state (the official tool's per-frame use).
    pub fn filter(&mut self, events: EventsRef<'_>) -> Result<Events, EventsProblem> {
        self.reset();
        let mut out = Events::with_capacity(events.len() / 4);
        self.filter_into(events, &mut out)?;
        Ok(out)
    }
}

/// How many events ahead the state tables are prefetched.
const PREFETCH_AHEAD: usize = 16;

/// Hints the CPU to fetch `table[idx]` (a no-op off x86_64).
#[inline(always)]
fn prefetch(table: &[u64], idx: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        let ptr = table.as_ptr().wrapping_add(idx) as *const i8;
        // SAFETY: prefetching is a hint without memory access semantics: any address is allowed.
        unsafe { std::arch::x86_64::_mm_prefetch(ptr, std::arch::x86_64::_MM_HINT_T0) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (table, idx);
}

/// The filtering loop, branch-free per event so consecutive cache misses on the state tables
/// overlap: an out-of-range pixel uses the tables' scratch slot (index `w·h`) and is counted; a
/// Trail state is only committed for events that STC passed (Trail sees STC's output); every
/// event is written at the output cursor, which advances only for passed events.
fn run(
    width: u32,
    height: u32,
    events: EventsRef<'_>,
    out: &mut Events,
    stats: &mut FilterStats,
    mut stc: Option<&mut Stc>,
    mut trail: Option<&mut Trail>,
) {
    let (w, h) = (width as usize, height as usize);
    let n = events.len();
    let scratch = w * h;
    let index = |i: usize| {
        let (x, y) = (events.x[i] as usize, events.y[i] as usize);
        if x < w && y < h { y * w + x } else { scratch }
    };
    let base = out.len();
    out.t.resize(base + n, 0);
    out.x.resize(base + n, 0);
    out.y.resize(base + n, 0);
    out.p.resize(base + n, 0);
    let mut cursor = base;
    let mut out_of_range = 0u64;
    for i in 0..n {
        if i + PREFETCH_AHEAD < n {
            let ahead = index(i + PREFETCH_AHEAD);
            if let Some(s) = stc.as_deref() {
                prefetch(&s.state, ahead);
            }
            if let Some(tr) = trail.as_deref() {
                prefetch(&tr.state, ahead);
            }
        }
        let (t, p) = (events.t[i], events.p[i]);
        let idx = index(i);
        let inside = idx != scratch;
        out_of_range += u64::from(!inside);
        let mut keep = inside;
        if let Some(s) = stc.as_deref_mut() {
            let (new, pass) = s.step(s.state[idx], t, p);
            s.state[idx] = new;
            keep &= pass;
        }
        if let Some(tr) = trail.as_deref_mut() {
            let old = tr.state[idx];
            let (new, pass) = tr.step(old, t, p);
            tr.state[idx] = if keep { new } else { old };
            keep &= pass;
        }
        out.t[cursor] = t;
        out.x[cursor] = events.x[i];
        out.y[cursor] = events.y[i];
        out.p[cursor] = p;
        cursor += usize::from(keep);
    }
    out.t.truncate(cursor);
    out.x.truncate(cursor);
    out.y.truncate(cursor);
    out.p.truncate(cursor);
    stats.input += n as u64;
    stats.output += (cursor - base) as u64;
    stats.out_of_range += out_of_range;
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn events(list: &[(i64, u16, u16, u8)]) -> Events {
        list.iter().copied().collect()
    }

    #[test]
    fn a_burst_split_across_chunks_equals_one_chunk() {
        // Two pixels, bursts straddling every possible split point.
        let ev = events(&[
            (0, 0, 0, 1),
            (50, 1, 0, 0),
            (100, 0, 0, 1),
            (120, 1, 0, 0),
            (200, 0, 0, 1),
            (300, 0, 0, 0),
            (400, 0, 0, 0),
            (450, 1, 0, 1),
            (5000, 0, 0, 0),
            (5100, 0, 0, 0),
            (5200, 1, 0, 1),
            (5300, 1, 0, 1),
        ]);
        for keep_trail in [false, true] {
            let make = || {
                FilterChain::new(
                    2,
                    1,
                    Some(Stc::new(2, 1, 1000, !keep_trail)),
                    Some(Trail::new(2, 1, 1000)),
                )
            };
            let whole = make().filter(ev.as_ref()).unwrap();
            assert!(!whole.is_empty());
            for split in 0..=ev.len() {
                let mut chain = make();
                let mut out = Events::default();
                chain.filter_into(ev.slice(0..split), &mut out).unwrap();
                chain
                    .filter_into(ev.slice(split..ev.len()), &mut out)
                    .unwrap();
                assert_eq!(out, whole, "split at {split}, keep_trail {keep_trail}");
                assert_eq!(chain.stats().input, ev.len() as u64);
            }
        }
    }

    #[test]
    fn lear_chain_on_the_golden_burst() {
        // STC (cut-trail) keeps (100,1) and (400,0); Trail then passes both (polarity change).
        let ev = events(&[
            (0, 0, 0, 1),
            (100, 0, 0, 1),
            (200, 0, 0, 1),
            (300, 0, 0, 0),
            (400, 0, 0, 0),
            (5000, 0, 0, 0),
            (5100, 0, 0, 0),
        ]);
        let out = FilterChain::lear(1, 1, 1000).filter(ev.as_ref()).unwrap();
        assert_eq!(out.t, vec![100, 400]);
        assert_eq!(out.p, vec![1, 0]);
    }

    #[test]
    fn unsorted_input_is_an_error_with_the_global_index() {
        let ev = events(&[(0, 0, 0, 1), (10, 0, 0, 1), (20, 0, 0, 1)]);
        let mut chain = FilterChain::lear(1, 1, 1000);
        let mut out = Events::default();
        chain.filter_into(ev.as_ref(), &mut out).unwrap();
        let back = events(&[(25, 0, 0, 1), (15, 0, 0, 1)]);
        let err = chain.filter_into(back.as_ref(), &mut out).unwrap_err();
        assert_eq!(
            err,
            EventsProblem::Unsorted {
                index: 4,
                prev_us: 25,
                t_us: 15
            }
        );
        let across = events(&[(5, 0, 0, 1)]);
        let err = chain.filter_into(across.as_ref(), &mut out).unwrap_err();
        assert!(
            matches!(
                err,
                EventsProblem::Unsorted {
                    prev_us: 25,
                    t_us: 5,
                    ..
                }
            ),
            "{err:?}"
        );
    }

    #[test]
    fn out_of_range_pixels_are_counted_and_dropped() {
        let ev = events(&[(0, 5, 0, 1), (1, 0, 9, 1), (2, 0, 0, 1), (3, 0, 0, 0)]);
        let mut chain = FilterChain::new(2, 2, None, Some(Trail::new(2, 2, 1000)));
        let out = chain.filter(ev.as_ref()).unwrap();
        assert_eq!(out.t, vec![2, 3]);
        assert_eq!(
            chain.stats(),
            FilterStats {
                input: 4,
                output: 2,
                out_of_range: 2
            }
        );
    }

    fn arb_stream() -> impl Strategy<Value = Events> {
        prop::collection::vec((0i64..3000, 0u16..3, 0u16..2, 0u8..2), 0..200).prop_map(|mut v| {
            let mut t = 0;
            let mut e = Events::default();
            for (dt, x, y, p) in v.drain(..) {
                t += dt % 700;
                e.push(t, x, y, p);
            }
            e
        })
    }

    /// Is `sub` a subsequence of `all` (as (t, x, y, p) tuples)?
    fn is_subsequence(sub: &Events, all: &Events) -> bool {
        let mut j = 0;
        for i in 0..all.len() {
            if j < sub.len()
                && (sub.t[j], sub.x[j], sub.y[j], sub.p[j])
                    == (all.t[i], all.x[i], all.y[i], all.p[i])
            {
                j += 1;
            }
        }
        j == sub.len()
    }

    proptest! {
        #[test]
        fn output_is_a_subsequence(ev in arb_stream(), cut in any::<bool>(), stc in any::<bool>(), trail in any::<bool>(), sdk in any::<bool>()) {
            let mut chain = FilterChain::new(
                3, 2,
                stc.then(|| Stc::new(3, 2, 1000, cut).with_sdk_initial_state(sdk)),
                trail.then(|| Trail::new(3, 2, 1000)),
            );
            let out = chain.filter(ev.as_ref()).unwrap();
            prop_assert!(is_subsequence(&out, &ev));
            prop_assert_eq!(chain.stats().output, out.len() as u64);
        }

        #[test]
        #[allow(clippy::needless_range_loop)] // indexes four parallel columns
        fn cut_trail_passes_at_most_one_event_per_polarity_run(ev in arb_stream(), sdk in any::<bool>()) {
            let mut chain = FilterChain::new(3, 2, Some(Stc::new(3, 2, 1000, true).with_sdk_initial_state(sdk)), None);
            let out = chain.filter(ev.as_ref()).unwrap();
            // Per pixel, number the same-polarity runs of the input; each run may have one survivor.
            let mut run_id = std::collections::HashMap::new();
            let mut last_p = std::collections::HashMap::new();
            let mut run_of = Vec::with_capacity(ev.len());
            for i in 0..ev.len() {
                let px = (ev.x[i], ev.y[i]);
                let id = run_id.entry(px).or_insert(0u32);
                if last_p.insert(px, ev.p[i]) != Some(ev.p[i]) {
                    *id += 1;
                }
                run_of.push((px, *id));
            }
            let mut used = std::collections::HashSet::new();
            let mut j = 0;
            for i in 0..ev.len() {
                if j < out.len() && (out.t[j], out.x[j], out.y[j], out.p[j]) == (ev.t[i], ev.x[i], ev.y[i], ev.p[i]) {
                    prop_assert!(used.insert(run_of[i]), "two events passed in run {:?}", run_of[i]);
                    j += 1;
                }
            }
        }

        #[test]
        fn any_chunking_equals_one_chunk(ev in arb_stream(), cuts in prop::collection::vec(0usize..200, 0..4), cut in any::<bool>()) {
            let make = || FilterChain::new(3, 2, Some(Stc::new(3, 2, 1000, cut)), Some(Trail::new(3, 2, 1000)));
            let whole = make().filter(ev.as_ref()).unwrap();
            let mut points: Vec<usize> = cuts.into_iter().map(|c| c.min(ev.len())).collect();
            points.push(0);
            points.push(ev.len());
            points.sort();
            let mut chain = make();
            let mut out = Events::default();
            for w in points.windows(2) {
                chain.filter_into(ev.slice(w[0]..w[1]), &mut out).unwrap();
            }
            prop_assert_eq!(out, whole);
        }
    }
}
