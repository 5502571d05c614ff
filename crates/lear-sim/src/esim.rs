//! ESIM-style event simulation on log intensity (data-formats.md §5.1–§5.3).
//!
//! Per pixel: a reference level `ref`, the previous log intensity, the time of the last event, and
//! ON/OFF contrast thresholds drawn once per pixel from N(C, σ) (v2e-style, clamped to ≥ 0.01).
//! Between two frames the log intensity is taken as linear in time; each crossing of
//! `ref ± C` gives an event at the linearly interpolated time (rounded to µs), unless it falls
//! within the refractory period of the pixel's last event; `ref` moves on every crossing, even a
//! dropped one (ESIM). Optional noise: Poisson shot noise (rate per pixel, half ON, half OFF) and
//! leak (the reference drifts down at `leak_hz · C_on` per second, giving slow spurious ON events).
//! Deterministic for a seed: the thresholds come from one seeded RNG, and the noise of frame k
//! from an RNG seeded by (seed, k).

use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal, Poisson};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Event-simulator parameters (data-formats.md §5.3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EsimConfig {
    /// Mean ON contrast threshold C+ (log-intensity units).
    pub contrast_on: f64,
    /// Mean OFF contrast threshold C− (log-intensity units).
    pub contrast_off: f64,
    /// Standard deviation of the per-pixel thresholds around their means.
    pub contrast_sigma: f64,
    /// Refractory period, µs (0 disables it).
    pub refractory_us: i64,
    /// ε of L = ln(ε + I).
    pub log_eps: f64,
    /// Shot-noise rate per pixel, Hz (0 disables it).
    pub shot_noise_hz: f64,
    /// Leak-noise rate per pixel, Hz (0 disables it).
    pub leak_noise_hz: f64,
}

impl Default for EsimConfig {
    fn default() -> Self {
        EsimConfig {
            contrast_on: 0.25,
            contrast_off: 0.25,
            contrast_sigma: 0.03,
            refractory_us: 100,
            log_eps: 1e-3,
            shot_noise_hz: 0.0,
            leak_noise_hz: 0.0,
        }
    }
}

/// The light of [`EsimConfig::low_light`] and of the standard camera's
/// ([`crate::StandardCameraConfig::low_light`]): a twentieth of the scene's.
pub const LOW_LIGHT: f64 = 0.05;

impl EsimConfig {
    /// The event camera in low light: the scene at [`LOW_LIGHT`] of its intensity, i.e.
    /// ln(ε + I·l) = ln(l) + ln(ε/l + I), the log floor ε raised by 1/l (dark surfaces lose
    /// their contrast and fire fewer events), and 5 Hz shot noise with v2e's 0.1 Hz leak per
    /// pixel (v2e's noisy preset: background activity rises in the dark).
    pub fn low_light(mut self) -> Self {
        self.log_eps /= LOW_LIGHT;
        self.shot_noise_hz = 5.0;
        self.leak_noise_hz = 0.1;
        self
    }

    /// The noisy variant (`lear simulate --noise`): 1 Hz shot noise and v2e's 0.1 Hz leak per
    /// pixel (v2e's "noisy" preset uses 5 Hz shot noise, which at 100 ms windows marks half of
    /// all pixels; 1 Hz is closer to an EVK4's background activity in daylight).
    pub fn with_noise(mut self) -> Self {
        self.shot_noise_hz = 1.0;
        self.leak_noise_hz = 0.1;
        self
    }
}

/// One simulated event; `on` is polarity 1 (M3ED's p = 1), otherwise p = 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct SimEvent {
    /// Timestamp, µs.
    pub t_us: i64,
    /// Row (y), pixels.
    pub y: u16,
    /// Column (x), pixels.
    pub x: u16,
    /// Polarity: true = ON (brighter).
    pub on: bool,
}

/// The simulator state for a `width × height` sensor.
#[derive(Clone, Debug)]
pub struct Esim {
    config: EsimConfig,
    width: usize,
    height: usize,
    seed: u64,
    frame_index: u64,
    c_on: Vec<f32>,
    c_off: Vec<f32>,
    reference: Vec<f32>,
    last_log: Vec<f32>,
    last_event_us: Vec<i64>,
    last_t_us: i64,
    initialised: bool,
}

/// What [`Esim`] remembers between two frames, besides the thresholds its seed draws: the state
/// a resumed simulation restores to continue exactly where a checkpoint left it.
#[derive(Clone, Debug, PartialEq)]
pub struct EsimState {
    /// Frames fed in after the first (seeds the shot noise of the next interval).
    pub frame_index: u64,
    /// Per-pixel reference log intensity (the level of the last event), row-major.
    pub reference: Vec<f32>,
    /// Per-pixel log intensity of the last frame.
    pub last_log: Vec<f32>,
    /// Per-pixel time of the last event, µs (`i64::MIN`: none yet; for the refractory period).
    pub last_event_us: Vec<i64>,
    /// Time of the last frame, µs.
    pub last_t_us: i64,
    /// Whether the first frame has been fed in.
    pub initialised: bool,
}

/// `L = ln(ε + I)` of a linear intensity frame.
pub fn log_frame(intensity: &[f32], log_eps: f64) -> Vec<f32> {
    let eps = log_eps as f32;
    intensity.par_iter().map(|&i| (eps + i).ln()).collect()
}

impl Esim {
    /// A simulator whose per-pixel thresholds are drawn from `seed`.
    pub fn new(config: EsimConfig, width: usize, height: usize, seed: u64) -> Esim {
        let n = width * height;
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let mut draw = |mean: f64| -> Vec<f32> {
            match Normal::new(mean, config.contrast_sigma.max(0.0)) {
                Ok(normal) if config.contrast_sigma > 0.0 => {
                    (0..n).map(|_| normal.sample(&mut rng).max(0.01) as f32).collect()
                }
                _ => vec![mean.max(0.01) as f32; n],
            }
        };
        let c_on = draw(config.contrast_on);
        let c_off = draw(config.contrast_off);
        Esim {
            config,
            width,
            height,
            seed,
            frame_index: 0,
            c_on,
            c_off,
            reference: vec![0.0; n],
            last_log: vec![0.0; n],
            last_event_us: vec![i64::MIN; n],
            last_t_us: 0,
            initialised: false,
        }
    }

    /// The state between frames (see [`EsimState`]).
    pub fn state(&self) -> EsimState {
        EsimState {
            frame_index: self.frame_index,
            reference: self.reference.clone(),
            last_log: self.last_log.clone(),
            last_event_us: self.last_event_us.clone(),
            last_t_us: self.last_t_us,
            initialised: self.initialised,
        }
    }

    /// Continues from `state`, taken by [`Esim::state`] of a simulator with the same sensor
    /// size, configuration and seed. Errors (naming the array) when a per-pixel array does not
    /// have one value per pixel.
    pub fn restore(&mut self, state: EsimState) -> Result<(), String> {
        let n = self.width * self.height;
        for (name, len) in [("reference", state.reference.len()), ("last_log", state.last_log.len()), ("last_event_us", state.last_event_us.len())] {
            if len != n {
                return Err(format!("{name} holds {len} values for a {}×{} sensor", self.width, self.height));
            }
        }
        self.frame_index = state.frame_index;
        self.reference = state.reference;
        self.last_log = state.last_log;
        self.last_event_us = state.last_event_us;
        self.last_t_us = state.last_t_us;
        self.initialised = state.initialised;
        Ok(())
    }

    /// The configuration.
    pub fn config(&self) -> &EsimConfig {
        &self.config
    }

    /// Time of the last frame fed in, µs.
    pub fn last_t_us(&self) -> i64 {
        self.last_t_us
    }

    /// The previous log-intensity frame (for adaptive sampling).
    pub fn last_log(&self) -> &[f32] {
        &self.last_log
    }

    /// Feeds the log-intensity frame `log` taken at `t_us` and returns the events since the previous
    /// frame, sorted by (t, y, x). The first frame only initialises `ref` and returns nothing.
    /// Frames must come in increasing time; a frame at or before the last one is ignored.
    pub fn step(&mut self, log: &[f32], t_us: i64) -> Vec<SimEvent> {
        assert_eq!(log.len(), self.width * self.height, "frame size does not match the sensor");
        if !self.initialised {
            self.reference.copy_from_slice(log);
            self.last_log.copy_from_slice(log);
            self.last_t_us = t_us;
            self.initialised = true;
            return Vec::new();
        }
        if t_us <= self.last_t_us {
            return Vec::new();
        }
        let (t0, t1) = (self.last_t_us, t_us);
        let dt_us = (t1 - t0) as f64;
        let w = self.width;
        let refractory = self.config.refractory_us;
        let leak = (self.config.leak_noise_hz * dt_us * 1e-6) as f32;
        let mut rows: Vec<Vec<SimEvent>> = self
            .reference
            .par_chunks_mut(w)
            .zip(self.last_log.par_chunks_mut(w))
            .zip(self.last_event_us.par_chunks_mut(w))
            .zip(self.c_on.par_chunks(w).zip(self.c_off.par_chunks(w)))
            .zip(log.par_chunks(w))
            .enumerate()
            .map(|(y, ((((refs, prev), last_ev), (c_on, c_off)), now))| {
                let mut out = Vec::new();
                for x in 0..w {
                    let (l0, l1) = (prev[x], now[x]);
                    let mut emit = |t: f64, on: bool, last: &mut i64| {
                        let t = t.round() as i64;
                        if *last == i64::MIN || t - *last >= refractory {
                            out.push(SimEvent { t_us: t, y: y as u16, x: x as u16, on });
                            *last = t;
                        }
                    };
                    if leak > 0.0 {
                        refs[x] -= leak * c_on[x];
                    }
                    let delta = l1 - l0;
                    if delta.abs() > 1e-6 {
                        let slope = dt_us / f64::from(delta);
                        if delta > 0.0 {
                            let c = c_on[x];
                            loop {
                                let level = refs[x] + c;
                                if !(level > l0 && level <= l1) {
                                    break;
                                }
                                emit(t0 as f64 + f64::from(level - l0) * slope, true, &mut last_ev[x]);
                                refs[x] = level;
                            }
                        } else {
                            let c = c_off[x];
                            loop {
                                let level = refs[x] - c;
                                if !(level < l0 && level >= l1) {
                                    break;
                                }
                                emit(t0 as f64 + f64::from(level - l0) * slope, false, &mut last_ev[x]);
                                refs[x] = level;
                            }
                        }
                    }
                    // Leak pushes the reference below the signal: spurious ON events at t1.
                    while leak > 0.0 && l1 - refs[x] >= c_on[x] {
                        emit(t1 as f64, true, &mut last_ev[x]);
                        refs[x] += c_on[x];
                    }
                    prev[x] = l1;
                }
                out
            })
            .collect();
        let mut events: Vec<SimEvent> = Vec::with_capacity(rows.iter().map(Vec::len).sum());
        for row in rows.iter_mut() {
            events.append(row);
        }
        if self.config.shot_noise_hz > 0.0 {
            self.add_shot_noise(&mut events, t0, t1);
        }
        events.sort_unstable();
        self.last_t_us = t1;
        self.frame_index += 1;
        events
    }

    /// Poisson shot noise over (t0, t1]: the count over the whole sensor is Poisson with mean
    /// rate · Δt · pixels, each event at a uniform pixel and time, ON or OFF with probability ½.
    fn add_shot_noise(&self, events: &mut Vec<SimEvent>, t0: i64, t1: i64) {
        let mut rng = Pcg64Mcg::seed_from_u64(self.seed ^ self.frame_index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let mean = self.config.shot_noise_hz * (t1 - t0) as f64 * 1e-6 * (self.width * self.height) as f64;
        let count = match Poisson::new(mean) {
            Ok(p) => p.sample(&mut rng) as usize,
            Err(_) => 0,
        };
        for _ in 0..count {
            events.push(SimEvent {
                t_us: rng.random_range(t0 + 1..=t1),
                y: rng.random_range(0..self.height) as u16,
                x: rng.random_range(0..self.width) as u16,
                on: rng.random_bool(0.5),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clean(c: f64) -> EsimConfig {
        EsimConfig { contrast_on: c, contrast_off: c, contrast_sigma: 0.0, refractory_us: 0, ..EsimConfig::default() }
    }

    /// Feeds a 1×1 sensor the signal `l(t)` sampled at `times`.
    fn run(config: EsimConfig, times: &[i64], l: impl Fn(i64) -> f32) -> Vec<SimEvent> {
        let mut sim = Esim::new(config, 1, 1, 0);
        times.iter().flat_map(|&t| sim.step(&[l(t)], t)).collect()
    }

    #[test]
    fn ramp_gives_n_events_at_the_expected_times() {
        // L rises by (n + ½)·C over T·(n + ½)/n: crossings at i·T/n for i = 1..n, no boundary case.
        let (c, n, period_us) = (0.2f32, 7, 700_000i64);
        let end = period_us * 15 / 14;
        let l = |t: i64| -2.0 + c * n as f32 * t as f32 / period_us as f32;
        for frames in [3, 10, 101] {
            let times: Vec<i64> = (0..=frames).map(|k| end * k / frames).collect();
            let events = run(clean(f64::from(c)), &times, l);
            assert_eq!(events.len(), n, "{frames} frames: {events:?}");
            for (i, e) in events.iter().enumerate() {
                let expected = period_us * (i as i64 + 1) / n as i64;
                assert!(e.on && (e.t_us - expected).abs() <= 1, "{frames} frames: event {i} at {} µs, expected {expected}", e.t_us);
            }
        }
    }

    #[test]
    fn low_light_flattens_dark_contrast_and_adds_background_noise() {
        // A dark surface doubling its intensity, 0.01 → 0.02: Δln = ln(0.021 / 0.011) = 0.65 in
        // daylight (two thresholds of 0.25), ln(0.04 / 0.03) = 0.29 at a twentieth of the light
        // (one); a bright one, 0.4 → 0.8, keeps its ln 2 either way.
        let (day, night) = (EsimConfig::default(), EsimConfig::default().low_light());
        let step = |c: &EsimConfig, a: f32, b: f32| {
            let l = log_frame(&[a, b], c.log_eps);
            l[1] - l[0]
        };
        assert!((step(&day, 0.01, 0.02) - 0.647).abs() < 1e-3 && (step(&night, 0.01, 0.02) - 0.288).abs() < 1e-3);
        assert!((step(&day, 0.4, 0.8) - step(&night, 0.4, 0.8)).abs() < 0.05);
        assert_eq!((night.shot_noise_hz, night.leak_noise_hz, day.shot_noise_hz), (5.0, 0.1, 0.0));
    }

    #[test]
    fn up_then_down_gives_on_then_off() {
        // Up by 1.0 over 0.5 s, then down by 1.0: C = 0.3 gives 3 ON events, then OFF events at
        // ref − C = 0.6, 0.3, 0.0 above the start (the turning point is not an event).
        let l = |t: i64| if t <= 500_000 { t as f32 / 500_000.0 } else { 2.0 - t as f32 / 500_000.0 };
        let times: Vec<i64> = (0..=22).map(|k| k * 50_000).collect();
        let events = run(clean(0.3), &times, l);
        let on: Vec<_> = events.iter().filter(|e| e.on).collect();
        let off: Vec<_> = events.iter().filter(|e| !e.on).collect();
        assert_eq!((on.len(), off.len()), (3, 3), "{events:?}");
        assert!(on.iter().all(|e| e.t_us < 500_000) && off.iter().all(|e| e.t_us > 500_000));
        // OFF at level 0.6 is reached 0.3 below the peak ref 0.9: t = 0.5 s + 0.4·0.5 s.
        assert!((off[0].t_us - 700_000).abs() <= 1, "{:?}", off[0]);
    }

    #[test]
    fn refractory_period_spaces_events() {
        let mut config = clean(0.05);
        config.refractory_us = 10_000;
        let times: Vec<i64> = (0..=100).map(|k| k * 1000).collect();
        let events = run(config, &times, |t| t as f32 / 100_000.0 * 3.0);
        assert!(events.len() > 3);
        for pair in events.windows(2) {
            assert!(pair[1].t_us - pair[0].t_us >= 10_000, "{pair:?}");
        }
        // Without the refractory period the same ramp gives one event per 0.05 step.
        let all = run(clean(0.05), &times, |t| t as f32 / 100_000.0 * 3.0);
        assert!(all.len() >= 59 && all.len() <= 60, "{}", all.len());
    }

    #[test]
    fn noise_is_deterministic_and_has_the_expected_rate() {
        let config = EsimConfig { shot_noise_hz: 50.0, ..clean(0.2) };
        let frame = vec![-1.0f32; 64 * 32];
        let go = |seed| {
            let mut sim = Esim::new(config.clone(), 64, 32, seed);
            (0..=10).flat_map(|k| sim.step(&frame, k * 100_000)).collect::<Vec<_>>()
        };
        let (a, b, other) = (go(3), go(3), go(4));
        assert_eq!(a, b);
        assert_ne!(a, other);
        // 50 Hz · 1 s · 2048 pixels = 102 400 expected; Poisson sd ≈ 320.
        assert!((a.len() as f64 - 102_400.0).abs() < 2_000.0, "{}", a.len());
        assert!(a.windows(2).all(|w| w[0] <= w[1]), "events are sorted");
    }

    #[test]
    fn leak_makes_on_events_in_a_static_scene() {
        let config = EsimConfig { leak_noise_hz: 1.0, ..clean(0.2) };
        let mut sim = Esim::new(config, 4, 4, 0);
        let frame = vec![-1.0f32; 16];
        let events: Vec<_> = (0..=35).flat_map(|k| sim.step(&frame, k * 100_000)).collect();
        // 1 Hz for 3.5 s per pixel: 3 ON events per pixel (at about 1, 2 and 3 s).
        assert_eq!(events.len(), 16 * 3, "{}", events.len());
        assert!(events.iter().all(|e| e.on));
    }
}
