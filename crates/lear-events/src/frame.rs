//! [`Frame`], a C×H×W `f32` event image, and the dataset loaders' normalisation
//! (lear-reference.md §6.6).

/// A C×H×W `f32` image, channel-major (`data[(c·H + row)·W + col]`). The official tool saves
/// H×W×C `.npy` files: see [`Frame::to_hwc`].
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Channels (2 for the time surfaces and the count image: 0 = ON, 1 = OFF; B for a voxel grid).
    pub channels: usize,
    /// Rows, px.
    pub height: usize,
    /// Columns, px.
    pub width: usize,
    /// The values, channel-major.
    pub data: Vec<f32>,
}

impl Frame {
    /// An all-zero frame.
    pub fn zeros(channels: usize, height: usize, width: usize) -> Self {
        Self {
            channels,
            height,
            width,
            data: vec![0.0; channels * height * width],
        }
    }

    /// The value at (channel, row, col).
    pub fn at(&self, c: usize, row: usize, col: usize) -> f32 {
        self.data[(c * self.height + row) * self.width + col]
    }

    /// One channel, row-major.
    pub fn channel(&self, c: usize) -> &[f32] {
        let n = self.height * self.width;
        &self.data[c * n..(c + 1) * n]
    }

    /// The values in H×W×C order, as `event2frame` writes `event_frame_*.npy` (§6.1).
    pub fn to_hwc(&self) -> Vec<f32> {
        let n = self.height * self.width;
        let mut out = Vec::with_capacity(self.data.len());
        for i in 0..n {
            for c in 0..self.channels {
                out.push(self.data[c * n + i]);
            }
        }
        out
    }
}

/// Options of [`normalise`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NormaliseOptions {
    /// `--bin`: every value > 0 becomes 1 (applied first, so every event pixel survives the
    /// 8-bit quantisation).
    pub binarise: bool,
    /// Skip the 8-bit quantisation (the official loader always applies it).
    pub no_quantise: bool,
}

/// The loader's normalisation (lear-reference.md §6.6): negatives → 0, divide by the global
/// maximum over all channels, then quantise to 8 bits as the PIL "LA" round trip does,
/// ⌊255·v⌋ / 255. An all-zero (empty) frame stays zero instead of the official NaN. The
/// network's `2x − 1` is applied by the model, not here.
pub fn normalise(frame: &Frame, opts: NormaliseOptions) -> Frame {
    let mut data: Vec<f32> = frame
        .data
        .iter()
        .map(|&v| {
            let v = if v > 0.0 { v } else { 0.0 }; // also maps NaN to 0
            if opts.binarise && v > 0.0 { 1.0 } else { v }
        })
        .collect();
    let max = data.iter().copied().fold(0.0f32, f32::max);
    if max > 0.0 {
        for v in &mut data {
            let n = *v / max;
            *v = if opts.no_quantise {
                n
            } else {
                (255.0 * n).floor() / 255.0
            };
        }
    }
    Frame { data, ..*frame }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalise_divides_by_the_global_max_and_quantises() {
        let f = Frame {
            channels: 2,
            height: 1,
            width: 2,
            data: vec![-3.0, 1.0, 4.0, 2.0],
        };
        let n = normalise(&f, NormaliseOptions::default());
        assert_eq!(n.data, vec![0.0, 63.0 / 255.0, 1.0, 127.0 / 255.0]);
        let b = normalise(
            &f,
            NormaliseOptions {
                binarise: true,
                no_quantise: false,
            },
        );
        assert_eq!(b.data, vec![0.0, 1.0, 1.0, 1.0]);
        let raw = normalise(
            &f,
            NormaliseOptions {
                binarise: false,
                no_quantise: true,
            },
        );
        assert_eq!(raw.data, vec![0.0, 0.25, 1.0, 0.5]);
    }

    #[test]
    fn empty_frame_normalises_to_zeros_not_nan() {
        let n = normalise(&Frame::zeros(2, 3, 4), NormaliseOptions::default());
        assert!(n.data.iter().all(|&v| v == 0.0));
        let nan = Frame {
            channels: 1,
            height: 1,
            width: 2,
            data: vec![f32::NAN, 2.0],
        };
        assert_eq!(
            normalise(&nan, NormaliseOptions::default()).data,
            vec![0.0, 1.0]
        );
    }

    #[test]
    fn hwc_interleaves_channels() {
        let f = Frame {
            channels: 2,
            height: 1,
            width: 3,
            data: vec![1.0, 2.0, 3.0, 10.0, 20.0, 30.0],
        };
        assert_eq!(f.to_hwc(), vec![1.0, 10.0, 2.0, 20.0, 3.0, 30.0]);
        assert_eq!(f.at(1, 0, 2), 30.0);
        assert_eq!(f.channel(1), &[10.0, 20.0, 30.0]);
    }
}
