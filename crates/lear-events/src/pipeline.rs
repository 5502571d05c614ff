//! STC then Trail, as LEAR's `event2frame` applies them (lear-reference.md §6.3), streaming over
//! chunks with the per-pixel state carried from one chunk to the next.

use crate::array::{Events, EventsProblem, EventsRef};
use crate::filter_pass::{StcThenTrail, pass_inside, run};
use crate::pixel_state::{MAX_ABS_T_US, PixelStates, ThresholdError, merge};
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

/// Which filters run, each with its per-pixel state.
#[derive(Clone, Debug)]
enum Stages {
    None,
    Stc(Stc),
    Trail(Trail),
    Both {
        rule: StcThenTrail,
        states: PixelStates<u64>,
    },
}

/// An optional STC followed by an optional Trail filter on one sensor.
#[derive(Clone, Debug)]
pub struct FilterChain {
    width: u32,
    height: u32,
    stages: Stages,
    last_t_us: i64,
    seen: u64,
    stats: FilterStats,
}

impl FilterChain {
    /// A chain on a `width × height` sensor; each filter is optional and brings its current
    /// per-pixel state (STC and Trail together are merged into one table, exactly: see
    /// [`crate::pixel_state`]; the chain's events must then come after those the filters saw).
    /// LEAR: `Some(Stc::new(1280, 720, 10_000, true)?)`, `Some(Trail::new(1280, 720, 10_000)?)`.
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
        let stages = match (stc, trail) {
            (Some(s), Some(t)) => Stages::Both {
                rule: StcThenTrail {
                    stc: s.rule,
                    trail: t.rule,
                },
                states: merge(&s.states, &t.states),
            },
            (Some(s), None) => Stages::Stc(s),
            (None, Some(t)) => Stages::Trail(t),
            (None, None) => Stages::None,
        };
        Self {
            width,
            height,
            stages,
            last_t_us: i64::MIN,
            seen: 0,
            stats: FilterStats::default(),
        }
    }

    /// LEAR's chain: STC (cut-trail) and Trail, both at `threshold_us` (10 000 µs in LEAR).
    pub fn lear(width: u32, height: u32, threshold_us: i64) -> Result<Self, ThresholdError> {
        Ok(Self::new(
            width,
            height,
            Some(Stc::new(width, height, threshold_us, true)?),
            Some(Trail::new(width, height, threshold_us)?),
        ))
    }

    /// The counts so far.
    pub fn stats(&self) -> FilterStats {
        self.stats
    }

    /// Forgets the per-pixel state, the time order and the counts.
    pub fn reset(&mut self) {
        match &mut self.stages {
            Stages::None => {}
            Stages::Stc(s) => s.reset(),
            Stages::Trail(t) => t.reset(),
            Stages::Both { states, .. } => states.reset(),
        }
        self.last_t_us = i64::MIN;
        self.seen = 0;
        self.stats = FilterStats::default();
    }

    /// Filters the next chunk, appending the passed events to `out`. Timestamps must not
    /// decrease, within the chunk and from the previous one, and must satisfy
    /// `|t| ≤` [`crate::pixel_state::MAX_ABS_T_US`]: otherwise the error gives the event's
    /// index in the whole stream, and the events before it have been filtered and appended.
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
        let (w, h) = (self.width as usize, self.height as usize);
        let stats = &mut self.stats;
        match &mut self.stages {
            Stages::None => pass_inside(w, h, part, out, stats),
            Stages::Stc(s) => run(s.rule, &mut s.states, w, h, part, out, stats),
            Stages::Trail(t) => run(t.rule, &mut t.states, w, h, part, out, stats),
            Stages::Both { rule, states } => run(*rule, states, w, h, part, out, stats),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pixel_state::MAX_THRESHOLD_US;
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
                    Some(Stc::new(2, 1, 1000, !keep_trail).unwrap()),
                    Some(Trail::new(2, 1, 1000).unwrap()),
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
        let out = FilterChain::lear(1, 1, 1000)
            .unwrap()
            .filter(ev.as_ref())
            .unwrap();
        assert_eq!(out.t, vec![100, 400]);
        assert_eq!(out.p, vec![1, 0]);
    }

    #[test]
    fn unsorted_input_is_an_error_with_the_global_index() {
        let ev = events(&[(0, 0, 0, 1), (10, 0, 0, 1), (20, 0, 0, 1)]);
        let mut chain = FilterChain::lear(1, 1, 1000).unwrap();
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
        let mut chain = FilterChain::new(2, 2, None, Some(Trail::new(2, 2, 1000).unwrap()));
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

    /// data-formats.md §4.1–4.2 written out plainly, with i64 times and `Option`s per pixel:
    /// the model that the packed, rebased, fused loop must match. `stc` = (threshold, cut-trail,
    /// SDK initial state), `trail` = threshold.
    fn reference(
        ev: &Events,
        (w, h): (usize, usize),
        stc: Option<(i64, bool, bool)>,
        trail: Option<i64>,
    ) -> Events {
        #[derive(Clone, Copy)]
        struct StcPixel {
            last_t: Option<i64>,
            last_p: Option<u8>,
            armed: bool,
        }
        let (_, cut, sdk) = stc.unwrap_or((0, true, true));
        let fresh = StcPixel {
            last_t: None,
            last_p: sdk.then_some(0),
            armed: sdk && !cut,
        };
        let mut stc_px = vec![fresh; w * h];
        let mut trail_px: Vec<(Option<i64>, u8)> = vec![(None, 0); w * h];
        let mut out = Events::default();
        for i in 0..ev.len() {
            let (t, x, y, p) = (ev.t[i], ev.x[i] as usize, ev.y[i] as usize, ev.p[i]);
            if x >= w || y >= h {
                continue;
            }
            let mut keep = true;
            if let Some((thr, cut, _)) = stc {
                let s = &mut stc_px[y * w + x];
                if s.last_p == Some(p) {
                    keep = s.armed && s.last_t.is_some_and(|l| t - l <= thr);
                    if keep && cut {
                        s.armed = false;
                    }
                } else {
                    s.armed = true;
                    s.last_p = Some(p);
                    keep = false;
                }
                s.last_t = Some(t);
            }
            if let (true, Some(thr)) = (keep, trail) {
                let (last_t, last_p) = &mut trail_px[y * w + x];
                keep = p != *last_p || last_t.is_none_or(|l| t - l >= thr);
                if keep {
                    *last_p = p;
                }
                *last_t = Some(t);
            }
            if keep {
                out.push(t, x as u16, y as u16, p);
            }
        }
        out
    }

    /// Streams on a 3×2 sensor with pixels off it (x = 3, y = 2), mostly short gaps and some of
    /// up to 2^31 µs (so the relative times rebase, often by more than their 2^29 µs span).
    fn arb_gappy_stream() -> impl Strategy<Value = Events> {
        let gap = prop_oneof![8 => 0i64..1500, 1 => 0i64..(1 << 31)];
        (
            -(1i64 << 40)..(1 << 40),
            prop::collection::vec((gap, 0u16..4, 0u16..3, 0u8..2), 0..300),
        )
            .prop_map(|(t0, v)| {
                let mut t = t0;
                let mut e = Events::default();
                for (dt, x, y, p) in v {
                    t += dt;
                    e.push(t, x, y, p);
                }
                e
            })
    }

    fn arb_threshold() -> impl Strategy<Value = i64> {
        prop_oneof![4 => 0i64..2000, 1 => MAX_THRESHOLD_US - 3..=MAX_THRESHOLD_US]
    }

    proptest! {
        #[test]
        fn every_chain_matches_the_plain_model(
            ev in arb_gappy_stream(),
            stc in prop::option::of((arb_threshold(), any::<bool>(), any::<bool>())),
            trail in prop::option::of(arb_threshold()),
            cut_at in 0usize..300,
        ) {
            let make = || FilterChain::new(
                3, 2,
                stc.map(|(thr, cut, sdk)| Stc::new(3, 2, thr, cut).unwrap().with_sdk_initial_state(sdk)),
                trail.map(|thr| Trail::new(3, 2, thr).unwrap()),
            );
            let want = reference(&ev, (3, 2), stc, trail);
            prop_assert_eq!(&make().filter(ev.as_ref()).unwrap(), &want);
            // Two chunks give the same.
            let cut_at = cut_at.min(ev.len());
            let mut chain = make();
            let mut out = Events::default();
            chain.filter_into(ev.slice(0..cut_at), &mut out).unwrap();
            chain.filter_into(ev.slice(cut_at..ev.len()), &mut out).unwrap();
            prop_assert_eq!(&out, &want);
        }

        #[test]
        fn a_chain_continues_from_filters_that_saw_events(
            ev in arb_gappy_stream(),
            stc_thr in arb_threshold(),
            trail_thr in arb_threshold(),
            cut in any::<bool>(),
            cut_at in 0usize..300,
        ) {
            // Events before `cut_at` go through the filters one by one (Trail sees what STC
            // passes), the rest through a chain made from them: its table is the two merged.
            let mut stc = Stc::new(3, 2, stc_thr, cut).unwrap();
            let mut trail = Trail::new(3, 2, trail_thr).unwrap();
            let cut_at = cut_at.min(ev.len());
            let mut out = Events::default();
            for i in 0..cut_at {
                let (t, x, y, p) = (ev.t[i], ev.x[i], ev.y[i], ev.p[i]);
                if x < 3 && y < 2 {
                    let idx = y as usize * 3 + x as usize;
                    if stc.accept(idx, t, p) && trail.accept(idx, t, p) {
                        out.push(t, x, y, p);
                    }
                }
            }
            let mut chain = FilterChain::new(3, 2, Some(stc), Some(trail));
            chain.filter_into(ev.slice(cut_at..ev.len()), &mut out).unwrap();
            prop_assert_eq!(out, reference(&ev, (3, 2), Some((stc_thr, cut, true)), Some(trail_thr)));
        }

        #[test]
        fn output_is_a_subsequence(ev in arb_stream(), cut in any::<bool>(), stc in any::<bool>(), trail in any::<bool>(), sdk in any::<bool>()) {
            let mut chain = FilterChain::new(
                3, 2,
                stc.then(|| Stc::new(3, 2, 1000, cut).unwrap().with_sdk_initial_state(sdk)),
                trail.then(|| Trail::new(3, 2, 1000).unwrap()),
            );
            let out = chain.filter(ev.as_ref()).unwrap();
            prop_assert!(is_subsequence(&out, &ev));
            prop_assert_eq!(chain.stats().output, out.len() as u64);
        }

        #[test]
        #[allow(clippy::needless_range_loop)] // indexes four parallel columns
        fn cut_trail_passes_at_most_one_event_per_polarity_run(ev in arb_stream(), sdk in any::<bool>()) {
            let mut chain = FilterChain::new(3, 2, Some(Stc::new(3, 2, 1000, true).unwrap().with_sdk_initial_state(sdk)), None);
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
            let make = || FilterChain::new(3, 2, Some(Stc::new(3, 2, 1000, cut).unwrap()), Some(Trail::new(3, 2, 1000).unwrap()));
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
