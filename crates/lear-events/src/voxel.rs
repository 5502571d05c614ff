//! The voxel grid of lear-reference.md §6.5 (`bins`, `events_to_voxel_timesync_torch`): B
//! temporal bins with bilinear weights in time, polarity as ±1, summed per pixel.

use crate::array::EventsRef;
use crate::frame::Frame;
use crate::prefetch::prefetch;

/// A `bins × height × width` voxel grid over `[t_start_us, t_end_us]`: each event's time maps
/// to `τ = (B − 1)(t − t_start)/(t_end − t_start)` (the product in f64, then stored as f32); it
/// adds `±(1 − (τ − ⌊τ⌋))` to bin ⌊τ⌋ and `±(τ − ⌊τ⌋)` to bin ⌊τ⌋ + 1 (those inside 0..B), + for
/// ON, − for OFF. With `t_end ≤ t_start` every event goes to bin 0. Events outside the image are
/// ignored.
///
/// How it runs fast with the same sums: for events in time order τ never decreases, so they
/// come in runs of equal ⌊τ⌋ = k (at most B + 1 runs), and a run adds only to bins k and k + 1.
/// A run accumulates in a buffer holding those two bins of each pixel side by side (8 bytes per
/// pixel: one cache line per event instead of one in each of two planes), loaded from the planes
/// when the run starts and stored back when it ends. Every sum still adds its events in stream
/// order, so the result is bit-identical to adding straight into the planes; that is what the
/// rest of an unsorted stream does once it has switched runs `MAX_RUNS` times.
pub fn voxel_grid(
    events: EventsRef<'_>,
    width: usize,
    height: usize,
    bins: usize,
    t_start_us: i64,
    t_end_us: i64,
) -> Frame {
    let mut frame = Frame::zeros(bins, height, width);
    if bins == 0 {
        return frame;
    }
    let span = (t_end_us - t_start_us) as f64;
    let scale = if span > 0.0 {
        (bins - 1) as f64 / span
    } else {
        0.0
    };
    let bins_of = TimeBins {
        t_start_us,
        scale,
        width,
        height,
        bins: bins as i64,
    };
    let n = events.len();
    let (t, x, y, p) = (
        &events.t[..n],
        &events.x[..n],
        &events.y[..n],
        &events.p[..n],
    );
    let mut runs = RunBuffer::new(width * height);
    let mut switches = 0;
    let mut i = 0;
    while i < n {
        if i + PREFETCH_AHEAD < n {
            let j = i + PREFETCH_AHEAD;
            prefetch(&runs.pairs, y[j] as usize * width + x[j] as usize);
        }
        if let Some((px, left, [w_left, w_right])) = bins_of.weights(t[i], x[i], y[i], p[i]) {
            if runs.bin != Some(left) {
                if switches == MAX_RUNS {
                    // Not in time order: add the rest straight into the planes.
                    break;
                }
                switches += 1;
                runs.switch(&mut frame, left);
            }
            let pair = &mut runs.pairs[px];
            pair[0] += w_left;
            pair[1] += w_right;
        }
        i += 1;
    }
    runs.store(&mut frame);
    let plane = width * height;
    for i in i..n {
        if let Some((px, left, [w_left, w_right])) = bins_of.weights(t[i], x[i], y[i], p[i]) {
            if left >= 0 {
                frame.data[left as usize * plane + px] += w_left;
            }
            if left + 1 < bins as i64 {
                frame.data[(left + 1) as usize * plane + px] += w_right;
            }
        }
    }
    frame
}

/// Runs of equal ⌊τ⌋ before the voxel grid gives up its run buffer: events in time order have
/// at most B + 1 (⌊τ⌋ = −1..B − 1); this allows a few out-of-order ones at the window's edges.
const MAX_RUNS: usize = 64;

/// An event's time → its two bins and weights (the formula of [`voxel_grid`]).
struct TimeBins {
    t_start_us: i64,
    scale: f64,
    width: usize,
    height: usize,
    bins: i64,
}

impl TimeBins {
    /// (pixel, ⌊τ⌋, [weight on ⌊τ⌋, weight on ⌊τ⌋ + 1]), or None if the event adds nothing.
    #[inline(always)]
    fn weights(&self, t_us: i64, x: u16, y: u16, p: u8) -> Option<(usize, i64, [f32; 2])> {
        let (col, row) = (x as usize, y as usize);
        let tau = ((t_us - self.t_start_us) as f64 * self.scale) as f32;
        let left = floor(tau);
        let frac = tau - left;
        let pol = if p > 0 { 1.0f32 } else { -1.0 };
        // `as i64` saturates like the official cast, so a huge τ is simply out of range.
        let left = left as i64;
        let adds = col < self.width && row < self.height && left >= -1 && left < self.bins;
        // frac = 0 gives a weight of ±0 on the right bin, which changes no sum (a sum that
        // starts at +0 never becomes −0), just as the formula adds nothing there.
        adds.then(|| {
            (
                row * self.width + col,
                left,
                [pol * (1.0 - frac), pol * frac],
            )
        })
    }
}

/// How many events ahead the run buffer is prefetched.
const PREFETCH_AHEAD: usize = 16;

/// The two bins (k, k + 1) of every pixel during a run of events with ⌊τ⌋ = k; bins outside
/// 0..B (k = −1, or k + 1 = B) are scratch and never stored.
struct RunBuffer {
    pairs: Vec<[f32; 2]>,
    /// k of the current run, if one is open.
    bin: Option<i64>,
}

impl RunBuffer {
    fn new(pixels: usize) -> Self {
        Self {
            pairs: vec![[0.0; 2]; pixels],
            bin: None,
        }
    }

    /// Stores the open run and loads bins (`bin`, `bin` + 1) from the planes.
    #[cold]
    #[inline(never)]
    fn switch(&mut self, frame: &mut Frame, bin: i64) {
        self.store(frame);
        let plane = frame.height * frame.width;
        for (side, b) in [bin, bin + 1].into_iter().enumerate() {
            if (0..frame.channels as i64).contains(&b) {
                let src = &frame.data[b as usize * plane..][..plane];
                for (pair, &v) in self.pairs.iter_mut().zip(src) {
                    pair[side] = v;
                }
            } else {
                self.pairs.iter_mut().for_each(|pair| pair[side] = 0.0);
            }
        }
        self.bin = Some(bin);
    }

    /// Writes the open run's bins that lie in 0..B back to the planes.
    fn store(&mut self, frame: &mut Frame) {
        let Some(bin) = self.bin.take() else { return };
        let plane = frame.height * frame.width;
        for (side, b) in [bin, bin + 1].into_iter().enumerate() {
            if (0..frame.channels as i64).contains(&b) {
                let dst = &mut frame.data[b as usize * plane..][..plane];
                for (v, pair) in dst.iter_mut().zip(&self.pairs) {
                    *v = pair[side];
                }
            }
        }
    }
}

/// `x.floor()` without a libm call (x86-64's baseline has no rounding instruction for it),
/// exact for every f32: below 2^23 in magnitude, truncate and step down for negative
/// non-integers; from 2^23 on every f32 is an integer (NaN stays NaN).
#[inline(always)]
fn floor(x: f32) -> f32 {
    if x.abs() < 8_388_608.0 {
        // copysign keeps −0.0 (and the zero of (−1, 0) before its step down) signed as std does.
        let i = (x as i32 as f32).copysign(x);
        if i > x { i - 1.0 } else { i }
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::array::Events;

    #[test]
    fn bilinear_in_time_signed_by_polarity() {
        let mut e = Events::default();
        e.push(0, 0, 0, 1); // τ = 0 → bin 0 gets 1
        e.push(25, 1, 0, 0); // τ = 0.75 → bin 0 −0.25, bin 1 −0.75
        e.push(100, 0, 0, 1); // τ = 3 → bin 3 gets 1
        let f = voxel_grid(e.as_ref(), 2, 1, 4, 0, 100);
        assert_eq!(f.data, vec![1.0, -0.25, 0.0, -0.75, 0.0, 0.0, 1.0, 0.0]);
        let total: f32 = f.data.iter().map(|v| v.abs()).sum();
        assert!((total - 3.0).abs() < 1e-6);
        let degenerate = voxel_grid(e.as_ref(), 2, 1, 4, 50, 50);
        assert_eq!(degenerate.channel(0), &[2.0, -1.0]);
        // Out of time order (the path without run buffers): the same sums here.
        let reversed: Events = (0..e.len())
            .rev()
            .map(|i| (e.t[i], e.x[i], e.y[i], e.p[i]))
            .collect();
        assert_eq!(voxel_grid(reversed.as_ref(), 2, 1, 4, 0, 100).data, f.data);
    }

    #[test]
    fn floor_matches_std_on_edge_values() {
        for x in [
            0.0f32,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.999_999_8,
            -2.999_999_8,
            8_388_607.5,
            -8_388_607.5,
            8_388_608.0,
            1e30,
            -1e30,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MIN_POSITIVE,
            -f32::MIN_POSITIVE,
        ] {
            assert_eq!(floor(x).to_bits(), x.floor().to_bits(), "{x}");
        }
        assert!(floor(f32::NAN).is_nan());
    }

    /// Straight into the planes, as the formula reads (std's floor, explicit range tests): the
    /// run-buffered sums of sorted input must equal it, bit for bit.
    fn voxel_grid_plain(e: &Events, w: usize, h: usize, bins: usize, t0: i64, t1: i64) -> Vec<f32> {
        let mut data = vec![0f32; bins * w * h];
        if bins == 0 {
            return data;
        }
        let span = (t1 - t0) as f64;
        let scale = if span > 0.0 {
            (bins - 1) as f64 / span
        } else {
            0.0
        };
        for i in 0..e.len() {
            let (col, row) = (e.x[i] as usize, e.y[i] as usize);
            if col >= w || row >= h {
                continue;
            }
            let tau = ((e.t[i] - t0) as f64 * scale) as f32;
            let left = tau.floor();
            let frac = tau - left;
            let pol = if e.p[i] > 0 { 1.0f32 } else { -1.0 };
            let left = left as i64;
            let px = row * w + col;
            if left >= 0 && (left as usize) < bins {
                data[left as usize * w * h + px] += pol * (1.0 - frac);
            }
            let right = left + 1;
            if right >= 0 && (right as usize) < bins && frac > 0.0 {
                data[right as usize * w * h + px] += pol * frac;
            }
        }
        data
    }

    proptest::proptest! {
        #[test]
        fn run_buffers_give_the_sums_of_the_plain_planes(
            ev in proptest::collection::vec((-300i64..1300, 0u16..4, 0u16..3, 0u8..2), 0..200),
            bins in 0usize..6,
            t0 in -100i64..100,
            len in -10i64..1200,
            sorted in proptest::bool::weighted(0.8),
        ) {
            let mut ev = ev;
            if sorted {
                ev.sort();
            }
            let e: Events = ev.into_iter().collect();
            let f = voxel_grid(e.as_ref(), 3, 2, bins, t0, t0 + len);
            proptest::prop_assert_eq!(f.data, voxel_grid_plain(&e, 3, 2, bins, t0, t0 + len));
        }
    }
}
