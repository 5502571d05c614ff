//! The event-count image (lear-reference.md §6.5's simplest representation): events per pixel,
//! channel 0 = ON (p > 0), channel 1 = OFF.

use crate::array::EventsRef;
use crate::frame::Frame;

/// Counts the events per pixel and polarity; events outside `width × height` are ignored.
pub fn count_image(events: EventsRef<'_>, width: usize, height: usize) -> Frame {
    let mut frame = Frame::zeros(2, height, width);
    let plane = width * height;
    for i in 0..events.len() {
        let (col, row) = (events.x[i] as usize, events.y[i] as usize);
        if col < width && row < height {
            let c = if events.p[i] > 0 { 0 } else { 1 };
            frame.data[c * plane + row * width + col] += 1.0;
        }
    }
    frame
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::array::Events;

    #[test]
    fn counts_per_polarity() {
        let mut e = Events::default();
        for (t, x, y, p) in [
            (0, 1, 0, 1),
            (1, 1, 0, 1),
            (2, 1, 0, 0),
            (3, 0, 1, 0),
            (4, 5, 5, 1),
        ] {
            e.push(t, x, y, p);
        }
        let f = count_image(e.as_ref(), 2, 2);
        assert_eq!(f.data, vec![0.0, 2.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0]);
    }
}
