//! The voxel grid of lear-reference.md §6.5 (`bins`, `events_to_voxel_timesync_torch`): B
//! temporal bins with bilinear weights in time, polarity as ±1, summed per pixel.

use crate::array::EventsRef;
use crate::frame::Frame;

/// A `bins × height × width` voxel grid over `[t_start_us, t_end_us]`: each event's time maps
/// to `τ = (B − 1)(t − t_start)/(t_end − t_start)`; it adds `±(1 − (τ − ⌊τ⌋))` to bin ⌊τ⌋ and
/// `±(τ − ⌊τ⌋)` to bin ⌊τ⌋ + 1 (those inside 0..B), + for ON, − for OFF. With
/// `t_end ≤ t_start` every event goes to bin 0. Events outside the image are ignored.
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
    let plane = width * height;
    let span = (t_end_us - t_start_us) as f64;
    let scale = if span > 0.0 {
        (bins - 1) as f64 / span
    } else {
        0.0
    };
    for i in 0..events.len() {
        let (col, row) = (events.x[i] as usize, events.y[i] as usize);
        if col >= width || row >= height {
            continue;
        }
        let tau = ((events.t[i] - t_start_us) as f64 * scale) as f32;
        let left = tau.floor();
        let frac = tau - left;
        let pol = if events.p[i] > 0 { 1.0f32 } else { -1.0 };
        let px = row * width + col;
        let left = left as i64;
        if left >= 0 && (left as usize) < bins {
            frame.data[left as usize * plane + px] += pol * (1.0 - frac);
        }
        let right = left + 1;
        if right >= 0 && (right as usize) < bins && frac > 0.0 {
            frame.data[right as usize * plane + px] += pol * frac;
        }
    }
    frame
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
    }
}
