//! Plain row-major images shared by the depth, ground-truth and densification code
//! (lear-reference.md §0: pixel (row, col) = (v, u), row-major storage).

use std::ops::{Index, IndexMut};

/// A row-major `height × width` image: pixel (row, col) is `data[row * width + col]`.
/// Invariant: `data.len() == width * height` (checked by the constructors; keep it when
/// writing the fields directly).
#[derive(Clone, Debug, PartialEq)]
pub struct Image<T> {
    /// Columns W.
    pub width: usize,
    /// Rows H.
    pub height: usize,
    /// Pixels, row-major.
    pub data: Vec<T>,
}

/// Depth image: camera Z in metres (or Z / max_depth where a function says so); 0 = empty.
pub type DepthImage = Image<f32>;

/// Point-index image: the index of the point that owns each pixel, [`NO_POINT`] (−1) where
/// none does (the official code's −1).
pub type IndexImage = Image<i32>;

/// Flow image: per pixel (Δu, Δv) = (column, row) displacement in pixels; (0, 0) = invalid
/// (lear-reference.md §4.5).
pub type FlowImage = Image<[f32; 2]>;

/// The index of "no point" in an [`IndexImage`].
pub const NO_POINT: i32 = -1;

/// The shape of a pixel buffer did not match `width × height`.
#[derive(Debug, thiserror::Error)]
#[error("image data has {len} pixels, expected {width}×{height} = {}", width * height)]
#[allow(missing_docs)]
pub struct ShapeError {
    pub width: usize,
    pub height: usize,
    pub len: usize,
}

impl<T: Clone> Image<T> {
    /// A `width × height` image filled with `value`.
    pub fn new(width: usize, height: usize, value: T) -> Self {
        Image {
            width,
            height,
            data: vec![value; width * height],
        }
    }
}

impl<T> Image<T> {
    /// Wraps row-major pixels; errors if `data.len() != width * height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<T>) -> Result<Self, ShapeError> {
        if data.len() != width * height {
            return Err(ShapeError {
                width,
                height,
                len: data.len(),
            });
        }
        Ok(Image {
            width,
            height,
            data,
        })
    }

    /// The pixel at (row, col), or `None` outside the image.
    pub fn get(&self, row: usize, col: usize) -> Option<&T> {
        (row < self.height && col < self.width).then(|| &self.data[row * self.width + col])
    }

    /// Mutable pixel at (row, col), or `None` outside the image.
    pub fn get_mut(&mut self, row: usize, col: usize) -> Option<&mut T> {
        if row < self.height && col < self.width {
            Some(&mut self.data[row * self.width + col])
        } else {
            None
        }
    }

    /// Row `row` as a slice (panics if `row >= height`: an invariant of the caller's loop).
    pub fn row(&self, row: usize) -> &[T] {
        &self.data[row * self.width..(row + 1) * self.width]
    }

    /// True for a 0-pixel image.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// A new image of the same size with `f` applied to every pixel.
    pub fn map<U>(&self, f: impl FnMut(&T) -> U) -> Image<U> {
        Image {
            width: self.width,
            height: self.height,
            data: self.data.iter().map(f).collect(),
        }
    }
}

impl<T> Index<(usize, usize)> for Image<T> {
    type Output = T;
    /// Pixel (row, col); panics outside the image (use [`Image::get`] for untrusted indices).
    fn index(&self, (row, col): (usize, usize)) -> &T {
        assert!(
            row < self.height && col < self.width,
            "pixel ({row}, {col}) outside {}×{}",
            self.width,
            self.height
        );
        &self.data[row * self.width + col]
    }
}

impl<T> IndexMut<(usize, usize)> for Image<T> {
    fn index_mut(&mut self, (row, col): (usize, usize)) -> &mut T {
        assert!(
            row < self.height && col < self.width,
            "pixel ({row}, {col}) outside {}×{}",
            self.width,
            self.height
        );
        &mut self.data[row * self.width + col]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_major_indexing() {
        let img = Image::from_vec(3, 2, vec![0, 1, 2, 3, 4, 5]).expect("shape");
        assert_eq!(img[(1, 0)], 3);
        assert_eq!(img.get(0, 2), Some(&2));
        assert_eq!(img.get(2, 0), None);
        assert_eq!(img.get(0, 3), None);
        assert_eq!(img.row(1), &[3, 4, 5]);
        assert!(Image::from_vec(3, 2, vec![0; 5]).is_err());
    }
}
