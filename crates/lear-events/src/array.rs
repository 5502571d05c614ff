//! Event arrays as a struct of arrays (t µs, x, y, p) and borrowed views of them
//! (lear-reference.md §6; data-formats.md §1.2, §2.2).

use std::ops::Range;

/// A polarity: 0 = OFF, 1 = ON (the Prophesee CD decoder's values; data-formats.md §1.2).
pub type Polarity = u8;

/// Events in time order, struct-of-arrays: `t[i]` µs, pixel (`x[i]`, `y[i]`) = (column, row) at
/// the sensor's full resolution, polarity `p[i]` (0 or 1). All four vectors have the same length.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Events {
    /// Timestamps, µs, non-decreasing.
    pub t: Vec<i64>,
    /// Columns, px.
    pub x: Vec<u16>,
    /// Rows, px.
    pub y: Vec<u16>,
    /// Polarities, 0 or 1.
    pub p: Vec<Polarity>,
}

/// Collects `(t µs, x, y, p)` tuples, in the order given (no sorting: [`Events::validate`]
/// checks the order where it matters).
impl FromIterator<(i64, u16, u16, Polarity)> for Events {
    fn from_iter<I: IntoIterator<Item = (i64, u16, u16, Polarity)>>(iter: I) -> Self {
        let mut events = Events::default();
        for (t_us, x, y, p) in iter {
            events.push(t_us, x, y, p);
        }
        events
    }
}

/// A borrowed run of events (same layout as [`Events`]).
#[derive(Clone, Copy, Debug)]
pub struct EventsRef<'a> {
    /// Timestamps, µs.
    pub t: &'a [i64],
    /// Columns, px.
    pub x: &'a [u16],
    /// Rows, px.
    pub y: &'a [u16],
    /// Polarities, 0 or 1.
    pub p: &'a [Polarity],
}

/// Why a set of events is not a valid stream (the caller adds the file name).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum EventsProblem {
    /// The columns have different lengths.
    Lengths {
        /// Lengths of t, x, y, p.
        lens: [usize; 4],
    },
    /// `t[index] < t[index - 1]`.
    Unsorted {
        /// Index of the offending event.
        index: usize,
        /// Previous timestamp, µs.
        prev_us: i64,
        /// This timestamp, µs.
        t_us: i64,
    },
    /// A pixel outside the declared sensor size.
    OutOfBounds {
        /// Index of the event.
        index: usize,
        /// Column, px.
        x: u16,
        /// Row, px.
        y: u16,
    },
    /// A timestamp beyond the filters' range (|t| > 2^59 µs).
    TimeRange {
        /// Index of the event.
        index: usize,
        /// The timestamp, µs.
        t_us: i64,
    },
    /// A polarity other than 0 or 1.
    Polarity {
        /// Index of the event.
        index: usize,
        /// The value found.
        p: i64,
    },
}

impl std::fmt::Display for EventsProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EventsProblem::Lengths { lens } => {
                write!(f, "columns t, x, y, p have different lengths {lens:?}")
            }
            EventsProblem::Unsorted {
                index,
                prev_us,
                t_us,
            } => {
                write!(
                    f,
                    "event {index}: field `t` goes backwards ({prev_us} µs then {t_us} µs)"
                )
            }
            EventsProblem::OutOfBounds { index, x, y } => write!(
                f,
                "event {index}: pixel (x {x}, y {y}) px is outside the sensor"
            ),
            EventsProblem::TimeRange { index, t_us } => {
                write!(f, "event {index}: field `t` = {t_us} µs is beyond ±2^59 µs")
            }
            EventsProblem::Polarity { index, p } => {
                write!(f, "event {index}: field `p` is {p}, expected 0 or 1")
            }
        }
    }
}

impl Events {
    /// An empty array with room for `n` events.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            t: Vec::with_capacity(n),
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            p: Vec::with_capacity(n),
        }
    }

    /// Number of events.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are no events.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Appends one event.
    #[inline]
    pub fn push(&mut self, t_us: i64, x: u16, y: u16, p: Polarity) {
        self.t.push(t_us);
        self.x.push(x);
        self.y.push(y);
        self.p.push(p);
    }

    /// Appends all events of `other`.
    pub fn extend_from(&mut self, other: EventsRef<'_>) {
        self.t.extend_from_slice(other.t);
        self.x.extend_from_slice(other.x);
        self.y.extend_from_slice(other.y);
        self.p.extend_from_slice(other.p);
    }

    /// Removes every event.
    pub fn clear(&mut self) {
        self.t.clear();
        self.x.clear();
        self.y.clear();
        self.p.clear();
    }

    /// A view of all events.
    pub fn as_ref(&self) -> EventsRef<'_> {
        EventsRef {
            t: &self.t,
            x: &self.x,
            y: &self.y,
            p: &self.p,
        }
    }

    /// A view of events `range` (panics if out of bounds, like slice indexing).
    pub fn slice(&self, range: Range<usize>) -> EventsRef<'_> {
        self.as_ref().slice(range)
    }

    /// Checks equal lengths, time order, pixels inside `width × height` and polarities 0/1.
    pub fn validate(&self, width: u32, height: u32) -> Result<(), EventsProblem> {
        self.as_ref().validate(width, height)
    }
}

impl<'a> EventsRef<'a> {
    /// Number of events.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are no events.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// A sub-view (panics if out of bounds, like slice indexing).
    pub fn slice(&self, range: Range<usize>) -> EventsRef<'a> {
        EventsRef {
            t: &self.t[range.clone()],
            x: &self.x[range.clone()],
            y: &self.y[range.clone()],
            p: &self.p[range],
        }
    }

    /// An owned copy.
    pub fn to_owned(&self) -> Events {
        Events {
            t: self.t.to_vec(),
            x: self.x.to_vec(),
            y: self.y.to_vec(),
            p: self.p.to_vec(),
        }
    }

    /// Checks equal lengths, time order, pixels inside `width × height` and polarities 0/1;
    /// the first problem found is returned.
    pub fn validate(&self, width: u32, height: u32) -> Result<(), EventsProblem> {
        let lens = [self.t.len(), self.x.len(), self.y.len(), self.p.len()];
        if lens.iter().any(|&l| l != lens[0]) {
            return Err(EventsProblem::Lengths { lens });
        }
        if let Some(i) = self.t.windows(2).position(|w| w[1] < w[0]) {
            return Err(EventsProblem::Unsorted {
                index: i + 1,
                prev_us: self.t[i],
                t_us: self.t[i + 1],
            });
        }
        for i in 0..self.len() {
            if u32::from(self.x[i]) >= width || u32::from(self.y[i]) >= height {
                return Err(EventsProblem::OutOfBounds {
                    index: i,
                    x: self.x[i],
                    y: self.y[i],
                });
            }
            if self.p[i] > 1 {
                return Err(EventsProblem::Polarity {
                    index: i,
                    p: i64::from(self.p[i]),
                });
            }
        }
        Ok(())
    }
}

/// Half-resolution binning of `--half_resolution` (lear-reference.md §6.1): integer division of
/// the coordinates by 2, so 1280×720 becomes 640×360.
pub fn half_resolution(events: EventsRef<'_>) -> Events {
    Events {
        t: events.t.to_vec(),
        x: events.x.iter().map(|&x| x / 2).collect(),
        y: events.y.iter().map(|&y| y / 2).collect(),
        p: events.p.to_vec(),
    }
}

/// The image size after [`half_resolution`]: ⌈w/2⌉ × ⌈h/2⌉ (640×360 for the EVK4).
pub fn half_size(width: u32, height: u32) -> (u32, u32) {
    (width.div_ceil(2), height.div_ceil(2))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Events {
        let mut e = Events::default();
        e.push(0, 1, 2, 1);
        e.push(5, 1279, 719, 0);
        e.push(5, 3, 3, 1);
        e
    }

    #[test]
    fn validate_accepts_good_and_names_each_problem() {
        let mut e = sample();
        assert_eq!(e.validate(1280, 720), Ok(()));
        assert_eq!(
            e.validate(1279, 720),
            Err(EventsProblem::OutOfBounds {
                index: 1,
                x: 1279,
                y: 719
            })
        );
        e.t[2] = 4;
        let err = e.validate(1280, 720).unwrap_err();
        assert_eq!(
            err,
            EventsProblem::Unsorted {
                index: 2,
                prev_us: 5,
                t_us: 4
            }
        );
        assert!(err.to_string().contains("goes backwards (5 µs then 4 µs)"));
        e.t[2] = 6;
        e.p[0] = 2;
        assert_eq!(
            e.validate(1280, 720),
            Err(EventsProblem::Polarity { index: 0, p: 2 })
        );
        e.p.pop();
        assert!(matches!(
            e.validate(1280, 720),
            Err(EventsProblem::Lengths { .. })
        ));
    }

    #[test]
    fn half_resolution_divides_coordinates() {
        let h = half_resolution(sample().as_ref());
        assert_eq!(h.x, vec![0, 639, 1]);
        assert_eq!(h.y, vec![1, 359, 1]);
        assert_eq!(half_size(1280, 720), (640, 360));
        assert_eq!(half_size(641, 3), (321, 2));
        assert_eq!(h.validate(640, 360), Ok(()));
    }
}
