//! A seeded synthetic event stream with a realistic pixel distribution, for benchmarks and
//! tests: edges sweeping across the sensor emit short same-polarity bursts at each pixel they
//! cross (the structure STC and Trail act on), plus uniformly scattered background noise.

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

use crate::array::Events;

/// `n` events on a `width × height` sensor over about `duration_us`, from `seed`: 90 % from 24
/// straight edges moving at 0.2–2 px/ms (each crossing fires a burst of 1–4 events within ~60 µs,
/// ON for a bright leading edge, OFF for a dark one), 10 % uniform noise. Sorted by t.
///
/// The stream spans much longer than `duration_us`: the steps inside each burst advance the
/// clock as well, so 10 M events asked over 2 s span 96.5 s (about 0.1 M events/s, each pixel's
/// bursts still far apart next to the 10 ms filter thresholds). Kept as is so that the
/// benchmark figures in docs/benchmarks.md stay comparable.
pub fn edge_stream(n: usize, width: u32, height: u32, duration_us: i64, seed: u64) -> Events {
    let mut rng = Pcg64::seed_from_u64(seed);
    struct Edge {
        vertical: bool,
        pos0: f64,
        speed_px_per_us: f64,
        polarity: u8,
    }
    let (w, h) = (f64::from(width), f64::from(height));
    let edges: Vec<Edge> = (0..24)
        .map(|_| {
            let vertical = rng.random::<bool>();
            let extent = if vertical { w } else { h };
            Edge {
                vertical,
                pos0: rng.random::<f64>() * extent,
                speed_px_per_us: (0.2 + 1.8 * rng.random::<f64>()) / 1000.0
                    * if rng.random::<bool>() { 1.0 } else { -1.0 },
                polarity: rng.random_range(0..2u8),
            }
        })
        .collect();
    let mut events = Events::with_capacity(n + 4);
    let dt_mean = duration_us as f64 / n as f64;
    let mut t = 0.0f64;
    while events.len() < n {
        t += dt_mean * 2.0 * rng.random::<f64>();
        if rng.random::<f64>() < 0.1 {
            let x = rng.random_range(0..width) as u16;
            let y = rng.random_range(0..height) as u16;
            events.push(t as i64, x, y, rng.random_range(0..2u8));
            continue;
        }
        let e = &edges[rng.random_range(0..edges.len())];
        let extent = if e.vertical { w } else { h };
        let pos = (e.pos0 + e.speed_px_per_us * t).rem_euclid(extent);
        let along = rng.random::<f64>() * if e.vertical { h } else { w };
        let (x, y) = if e.vertical {
            (pos, along)
        } else {
            (along, pos)
        };
        let (x, y) = (
            (x as u32).min(width - 1) as u16,
            (y as u32).min(height - 1) as u16,
        );
        // A burst at one pixel: the first event now, each next one 0–20 µs later (monotonic).
        let burst = rng.random_range(1..5usize);
        let mut tb = t;
        for _ in 0..burst {
            events.push(tb as i64, x, y, e.polarity);
            tb += rng.random::<f64>() * 20.0;
        }
        t = tb;
    }
    events.t.truncate(n);
    events.x.truncate(n);
    events.y.truncate(n);
    events.p.truncate(n);
    events
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stream_is_sorted_in_bounds_and_deterministic() {
        let a = edge_stream(20_000, 1280, 720, 10_000, 7);
        assert_eq!(a.len(), 20_000);
        assert_eq!(a.validate(1280, 720), Ok(()));
        assert_eq!(a, edge_stream(20_000, 1280, 720, 10_000, 7));
        assert_ne!(a, edge_stream(20_000, 1280, 720, 10_000, 8));
    }
}
