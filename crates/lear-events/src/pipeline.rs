//! STC then Trail, as LEAR's `event2frame` applies them (lear-reference.md §6.3), streaming over
//! chunks with the per-pixel state carried from one chunk to the next.

use crate::array::{Events, EventsProblem, EventsRef};
use crate::stc::Stc;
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
    /// decrease, within the chunk and from the previous one: otherwise the error gives the
    /// event's index in the whole stream, and the events before it have been appended.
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
        let (w, h) = (self.width as usize, self.height as usize);
        let mut last = self.last_t_us;
        let mut result = Ok(());
        for i in 0..events.t.len() {
            let (t, x, y, p) = (
                events.t[i],
                events.x[i] as usize,
                events.y[i] as usize,
                events.p[i],
            );
            if t < last {
                result = Err(EventsProblem::Unsorted {
                    index: self.seen as usize + i,
                    prev_us: last,
                    t_us: t,
                });
                self.stats.input += i as u64;
                self.seen += i as u64;
                self.last_t_us = last;
                return result;
            }
            last = t;
            if x >= w || y >= h {
                self.stats.out_of_range += 1;
                continue;
            }
            let idx = y * w + x;
            if let Some(stc) = &mut self.stc {
                if !stc.accept(idx, t, p) {
                    continue;
                }
            }
            if let Some(trail) = &mut self.trail {
                if !trail.accept(idx, t, p) {
                    continue;
                }
            }
            out.push(t, x as u16, y as u16, p);
            self.stats.output += 1;
        }
        self.stats.input += events.t.len() as u64;
        self.seen += events.t.len() as u64;
        self.last_t_us = last;
        result
    }

    /// Filters a whole array from a fresh state (the official tool's per-frame use).
    pub fn filter(&mut self, events: EventsRef<'_>) -> Result<Events, EventsProblem> {
        self.reset();
        let mut out = Events::with_capacity(events.len() / 4);
        self.filter_into(events, &mut out)?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn events(list: &[(i64, u16, u16, u8)]) -> Events {
        let mut e = Events::default();
        for &(t, x, y, p) in list {
            e.push(t, x, y, p);
        }
        e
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
