//! Time surfaces: LEAR/EVLoc's "deblurred" time surface (lear-reference.md §6.4) with the
//! official f32 arithmetic, and the plain time surface of §6.5.
//!
//! Channel 0 holds ON events (p > 0), channel 1 the others (§6.1). Events are given at the
//! image's resolution (apply [`crate::half_resolution`] first for LEAR's `_half`); events whose
//! pixel lies outside `width × height` are ignored (validate the stream first to reject them).

use crate::array::EventsRef;
use crate::frame::Frame;

/// Patch radius of the deblurring update: a 13×13 patch (§6.4).
pub const DEBLUR_RADIUS: usize = 6;
/// Divisor of the decay `v − (t − v)/15` (§6.4).
pub const DEBLUR_DIVISOR: f64 = 15.0;

#[inline]
fn channel_of(p: u8) -> usize {
    if p > 0 { 0 } else { 1 }
}

/// The deblurred time surface of lear-reference.md §6.4, bit-exact with the official numpy code:
/// the image is `f32` holding absolute µs; for each event at (row, col) in channel c, every
/// positive value v of the 13×13 patch around it (clipped at the borders) becomes
/// `f32(f64(v) − (f64(t) − f64(v)) / 15)`, negatives become 0, then the centre is set to `f32(t)`.
/// At the end, if there were events, the first event's timestamp is subtracted from every
/// positive value (again in f64, stored as f32) and negatives become 0.
pub fn deblurred(events: EventsRef<'_>, width: usize, height: usize) -> Frame {
    let mut frame = Frame::zeros(2, height, width);
    let plane = width * height;
    let mut first_t = None;
    for i in 0..events.len() {
        let (t, col, row) = (events.t[i], events.x[i] as usize, events.y[i] as usize);
        if col >= width || row >= height {
            continue;
        }
        first_t.get_or_insert(t);
        let img = &mut frame.data[channel_of(events.p[i]) * plane..][..plane];
        let tf = t as f64;
        let (r0, r1) = (
            row.saturating_sub(DEBLUR_RADIUS),
            (row + DEBLUR_RADIUS + 1).min(height),
        );
        let (c0, c1) = (
            col.saturating_sub(DEBLUR_RADIUS),
            (col + DEBLUR_RADIUS + 1).min(width),
        );
        for r in r0..r1 {
            // Branch-free (selects), so the compiler vectorises the exact f64 division.
            for v in &mut img[r * width + c0..r * width + c1] {
                let vf = f64::from(*v);
                let new = (vf - (tf - vf) / DEBLUR_DIVISOR) as f32;
                let new = if new < 0.0 { 0.0 } else { new };
                *v = if *v > 0.0 { new } else { *v };
            }
        }
        img[row * width + col] = t as f32;
    }
    if let Some(t0) = first_t {
        subtract_positive(&mut frame.data, t0);
    }
    frame
}

/// `v > 0 → f32(f64(v) − t0)`, then negatives → 0 (the official final step).
fn subtract_positive(data: &mut [f32], t0_us: i64) {
    let t0 = t0_us as f64;
    for v in data {
        if *v > 0.0 {
            let new = (f64::from(*v) - t0) as f32;
            *v = if new < 0.0 { 0.0 } else { new };
        }
    }
}

/// The plain time surface of §6.5 (`timesurface`): the last timestamp per pixel and polarity,
/// stored as `f32` µs like the official image, minus `t_start_us` (the window start); pixels
/// without events and values not after the start are 0.
pub fn plain(events: EventsRef<'_>, width: usize, height: usize, t_start_us: i64) -> Frame {
    let mut frame = Frame::zeros(2, height, width);
    let plane = width * height;
    for i in 0..events.len() {
        let (col, row) = (events.x[i] as usize, events.y[i] as usize);
        if col < width && row < height {
            frame.data[channel_of(events.p[i]) * plane + row * width + col] = events.t[i] as f32;
        }
    }
    subtract_positive(&mut frame.data, t_start_us);
    frame
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::array::Events;

    fn events(list: &[(i64, u16, u16, u8)]) -> Events {
        list.iter().copied().collect()
    }

    #[test]
    #[allow(clippy::filter_map_bool_then)] // reads as the list of non-zero pixels
    fn deblurred_hand_computed_three_events_with_border_clipping() {
        // 10×8 image. Event A at the top-left corner (x 1, y 0), ON, t = 1000.
        // Event B, ON, t = 1300 at (x 5, y 3): its patch covers rows 0..8 (clipped at the top
        // at 0 and at the bottom at 8) and cols 0..10 (clipped at the left by max(0, ·) and at
        // the right naturally), so A decays: 1000 − (1300 − 1000)/15 = 980.
        // Event C, ON, t = 20000 at (x 9, y 7), the bottom-right corner: its patch is rows 1..8,
        // cols 3..10. A (row 0, col 1) is outside it and keeps 980. B decays to
        // 1300 − (20000 − 1300)/15 = 53.333…, then the OFF event D changes nothing in channel 0.
        // D, OFF, t = 20100 at (x 0, y 7): channel 1, alone.
        // Final: subtract the first timestamp (1000): A 980 − 1000 < 0 → 0;
        // B f32(53.333…) − 1000 < 0 → 0; C 19000; D 19100.
        let ev = events(&[
            (1000, 1, 0, 1),
            (1300, 5, 3, 1),
            (20000, 9, 7, 1),
            (20100, 0, 7, 0),
        ]);
        let f = deblurred(ev.as_ref(), 10, 8);
        let nonzero: Vec<(usize, usize, usize, f32)> = (0..2)
            .flat_map(|c| (0..8).flat_map(move |r| (0..10).map(move |col| (c, r, col))))
            .filter_map(|(c, r, col)| {
                (f.at(c, r, col) != 0.0).then(|| (c, r, col, f.at(c, r, col)))
            })
            .collect();
        assert_eq!(nonzero, vec![(0, 7, 9, 19000.0), (1, 7, 0, 19100.0)]);

        // Without the final step's clamping effect: start later so the decayed values survive.
        // A at t 1000 (x 0, y 0), B at t 1150 (x 6, y 6): B's patch rows 0..8, cols 0..10 → A
        // becomes 1000 − 150/15 = 990. C at t 1450 (x 7, y 7): patch rows 1..8, cols 1..10 →
        // A (0,0) is outside (clipped by max(0, 7 − 6) = 1) and keeps 990; B becomes
        // 1150 − 300/15 = 1130. After subtracting 1000: A → 0 (990 − 1000 < 0), B 130, C 450.
        let ev = events(&[(1000, 0, 0, 1), (1150, 6, 6, 1), (1450, 7, 7, 1)]);
        let f = deblurred(ev.as_ref(), 10, 8);
        assert_eq!(f.at(0, 0, 0), 0.0);
        assert_eq!(f.at(0, 6, 6), 130.0);
        assert_eq!(f.at(0, 7, 7), 450.0);
        assert_eq!(f.data.iter().filter(|&&v| v != 0.0).count(), 2);
        // The patch edge: an earlier OFF event sets t0 = 500 so decayed values survive.
        // Centre col 6 → patch cols 0..13: A at col 0 decays to 1000 − 100/15 = 993.33.
        let ev = events(&[(500, 9, 7, 0), (1000, 0, 3, 1), (1100, 6, 3, 1)]);
        let f = deblurred(ev.as_ref(), 10, 8);
        assert_eq!(f.at(0, 3, 6), 600.0);
        assert_eq!(
            f.at(0, 3, 0),
            ((1000.0f64 - 100.0 / 15.0) as f32 as f64 - 500.0) as f32
        );
        // Centre col 7 → patch cols 1..14, clipped: A at col 0 is outside and keeps 1000.
        let ev = events(&[(500, 9, 7, 0), (1000, 0, 3, 1), (1100, 7, 3, 1)]);
        let f = deblurred(ev.as_ref(), 10, 8);
        assert_eq!(f.at(0, 3, 0), 500.0);
    }

    #[test]
    fn deblurred_matches_the_f64_update_stored_as_f32() {
        // Large absolute timestamps (f32 spacing 64 µs near 1e9): the value chain must follow
        // f32 storage exactly.
        let t0 = 1_000_000_007i64;
        let ev = events(&[(t0, 3, 3, 1), (t0 + 77, 4, 3, 1), (t0 + 5000, 3, 4, 1)]);
        let f = deblurred(ev.as_ref(), 8, 8);
        let a0 = t0 as f32;
        let a1 = (f64::from(a0) - ((t0 + 77) as f64 - f64::from(a0)) / 15.0) as f32;
        let b0 = (t0 + 77) as f32;
        let a2 = (f64::from(a1) - ((t0 + 5000) as f64 - f64::from(a1)) / 15.0) as f32;
        let b1 = (f64::from(b0) - ((t0 + 5000) as f64 - f64::from(b0)) / 15.0) as f32;
        let c0 = (t0 + 5000) as f32;
        let fin = |v: f32| {
            let d = (f64::from(v) - t0 as f64) as f32;
            if d < 0.0 { 0.0 } else { d }
        };
        assert_eq!(f.at(0, 3, 3), fin(a2));
        assert_eq!(f.at(0, 3, 4), fin(b1));
        assert_eq!(f.at(0, 4, 3), fin(c0));
    }

    #[test]
    fn empty_window_gives_zeros() {
        let f = deblurred(Events::default().as_ref(), 4, 3);
        assert!(f.data.iter().all(|&v| v == 0.0));
        assert_eq!((f.channels, f.height, f.width), (2, 3, 4));
    }

    #[test]
    fn plain_keeps_the_last_timestamp_per_polarity() {
        let ev = events(&[
            (100, 1, 1, 1),
            (150, 1, 1, 0),
            (180, 1, 1, 1),
            (190, 9, 9, 1),
        ]);
        let f = plain(ev.as_ref(), 3, 2, 90);
        assert_eq!(f.at(0, 1, 1), 90.0);
        assert_eq!(f.at(1, 1, 1), 60.0);
        assert_eq!(f.data.iter().filter(|&&v| v != 0.0).count(), 2);
    }
}
