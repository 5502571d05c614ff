//! Throughput of the event hot paths (the `lear bench events` benchmark, docs/benchmarks.md
//! "Events"): STC, Trail, both, the deblurred and plain time surfaces, the count image and the
//! voxel grid, single-threaded, on a [`crate::synthetic::edge_stream`].

use std::time::Instant;

use crate::array::{Events, half_resolution, half_size};
use crate::frame::Frame;
use crate::pipeline::FilterChain;
use crate::stc::Stc;
use crate::trail::Trail;
use crate::{count, time_surface, voxel};

/// One measured stage.
#[derive(Clone, Debug)]
pub struct StageTiming {
    /// What was measured.
    pub name: &'static str,
    /// Best wall time over the repetitions, s.
    pub best_s: f64,
    /// Events processed per second (input events / best time).
    pub events_per_s: f64,
    /// Size of the output (events passed, or non-zero pixels), to keep the work observable.
    pub output: usize,
}

fn best_of(
    repeat: usize,
    n: usize,
    name: &'static str,
    mut f: impl FnMut() -> usize,
) -> StageTiming {
    let mut best = f64::INFINITY;
    let mut output = 0;
    for _ in 0..repeat.max(1) {
        let t0 = Instant::now();
        output = std::hint::black_box(f());
        best = best.min(t0.elapsed().as_secs_f64());
    }
    StageTiming {
        name,
        best_s: best,
        events_per_s: n as f64 / best,
        output,
    }
}

/// Times every stage on `events` from a 1280×720 sensor (thresholds 10 000 µs, as LEAR; the
/// deblurred surface at half resolution, as LEAR; the voxel grid with 5 bins, as evlib's
/// default), best of `repeat`.
pub fn measure(events: &Events, repeat: usize) -> Vec<StageTiming> {
    let (w, h) = (1280u32, 720u32);
    let n = events.len();
    let chain = |stc: bool, trail: bool, cut: bool| {
        let mut c = FilterChain::new(
            w,
            h,
            stc.then(|| Stc::new(w, h, 10_000, cut).expect("10 ms is a valid threshold")),
            trail.then(|| Trail::new(w, h, 10_000).expect("10 ms is a valid threshold")),
        );
        c.filter(events.as_ref()).map(|e| e.len()).unwrap_or(0)
    };
    let nonzero = |f: Frame| f.data.iter().filter(|v| **v != 0.0).count();
    let half = half_resolution(events.as_ref());
    let (hw, hh) = half_size(w, h);
    let t_end = events.t.last().copied().unwrap_or(0);
    let (wu, hu) = (w as usize, h as usize);
    vec![
        best_of(repeat, n, "STC (cut-trail)", || chain(true, false, true)),
        best_of(repeat, n, "STC (keep-trail)", || chain(true, false, false)),
        best_of(repeat, n, "Trail", || chain(false, true, true)),
        best_of(repeat, n, "STC + Trail (LEAR)", || chain(true, true, true)),
        best_of(repeat, n, "deblurred time surface", || {
            nonzero(time_surface::deblurred(
                half.as_ref(),
                hw as usize,
                hh as usize,
            ))
        }),
        best_of(repeat, n, "plain time surface", || {
            nonzero(time_surface::plain(events.as_ref(), wu, hu, 0))
        }),
        best_of(repeat, n, "count image", || {
            nonzero(count::count_image(events.as_ref(), wu, hu))
        }),
        best_of(repeat, n, "voxel grid (5 bins)", || {
            nonzero(voxel::voxel_grid(events.as_ref(), wu, hu, 5, 0, t_end))
        }),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measures_every_stage() {
        let ev = crate::synthetic::edge_stream(5_000, 1280, 720, 1_000, 3);
        let rows = measure(&ev, 1);
        assert_eq!(rows.len(), 8);
        assert!(
            rows.iter()
                .all(|r| r.best_s > 0.0 && r.events_per_s.is_finite())
        );
        assert!(rows[0].output > 0 && rows[0].output < ev.len());
    }
}
