//! The train (random) and test (centre) crops of lear-reference.md §4.8 (§12 item 13), applied
//! alike to the event frame, the depth channels, the flow and the masks, and the principal-point
//! shift the crop implies for PnP (§8.2).

use lear_geom::PinholeCamera;
use rand::{Rng, RngExt};

use crate::image::Image;

/// A crop window: top-left corner (`row_off`, `col_off`) and size `width × height`, pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CropWindow {
    /// First row of the crop.
    pub row_off: usize,
    /// First column of the crop.
    pub col_off: usize,
    /// Crop width, columns.
    pub width: usize,
    /// Crop height, rows.
    pub height: usize,
}

/// Errors of the crop helpers.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[allow(missing_docs)] // fields are described by the messages
pub enum CropError {
    #[error("crop {width}×{height} does not fit in the {full_width}×{full_height} image")]
    TooLarge {
        width: usize,
        height: usize,
        full_width: usize,
        full_height: usize,
    },
    #[error(
        "random crop {width}×{height} of a {full_width}×{full_height} image: the official sampler \
         (`randint(0, H − h)`) needs the image larger than the crop in both directions"
    )]
    NoRoom {
        width: usize,
        height: usize,
        full_width: usize,
        full_height: usize,
    },
    #[error(
        "image is {found_width}×{found_height}, the crop window was made for {full_width}×{full_height}"
    )]
    ImageSize {
        found_width: usize,
        found_height: usize,
        full_width: usize,
        full_height: usize,
    },
}

impl CropWindow {
    /// The training crop: row offset ∈ U{0, …, H − h − 1} and column offset ∈ U{0, …, W − w − 1},
    /// drawn row first (the official `np.random.randint(0, H − h)` with its exclusive bound).
    /// Errors when the image is not larger than the crop in both directions (numpy raises there).
    pub fn random_train<R: Rng + ?Sized>(
        rng: &mut R,
        full_width: usize,
        full_height: usize,
        width: usize,
        height: usize,
    ) -> Result<Self, CropError> {
        if full_height <= height || full_width <= width {
            return Err(CropError::NoRoom {
                width,
                height,
                full_width,
                full_height,
            });
        }
        let row_off = rng.random_range(0..full_height - height);
        let col_off = rng.random_range(0..full_width - width);
        Ok(CropWindow {
            row_off,
            col_off,
            width,
            height,
        })
    }

    /// The test crop: the centre ((H − h) / 2, (W − w) / 2) with integer division; (36, 64) for
    /// M3ED's 288×512 crop of 360×640.
    pub fn centre_test(
        full_width: usize,
        full_height: usize,
        width: usize,
        height: usize,
    ) -> Result<Self, CropError> {
        if full_height < height || full_width < width {
            return Err(CropError::TooLarge {
                width,
                height,
                full_width,
                full_height,
            });
        }
        Ok(CropWindow {
            row_off: (full_height - height) / 2,
            col_off: (full_width - width) / 2,
            width,
            height,
        })
    }

    /// Cuts the window out of `image`. Errors if the window does not fit in it.
    pub fn apply<T: Clone>(&self, image: &Image<T>) -> Result<Image<T>, CropError> {
        if self.row_off + self.height > image.height || self.col_off + self.width > image.width {
            return Err(CropError::ImageSize {
                found_width: image.width,
                found_height: image.height,
                full_width: self.col_off + self.width,
                full_height: self.row_off + self.height,
            });
        }
        let mut data = Vec::with_capacity(self.width * self.height);
        for row in self.row_off..self.row_off + self.height {
            data.extend_from_slice(&image.row(row)[self.col_off..self.col_off + self.width]);
        }
        Ok(Image {
            width: self.width,
            height: self.height,
            data,
        })
    }

    /// The camera of the cropped image: principal point (cx − col_off, cy − row_off), size
    /// `width × height` (§8.2). The GT itself is computed before cropping and does not change.
    pub fn camera(&self, full: &PinholeCamera) -> PinholeCamera {
        full.cropped(self.row_off, self.col_off, self.width, self.height)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn m3ed_centre_crop() {
        let c = CropWindow::centre_test(640, 360, 512, 288).expect("fits");
        assert_eq!((c.row_off, c.col_off), (36, 64));
        let full = PinholeCamera::new(517.0, 517.0, 318.0, 182.0, 640, 360);
        let cam = c.camera(&full);
        assert_eq!(
            (cam.cx, cam.cy, cam.width, cam.height),
            (254.0, 146.0, 512, 288)
        );
        assert!(CropWindow::centre_test(640, 360, 700, 288).is_err());
    }

    #[test]
    fn random_crop_covers_its_exclusive_range() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(2);
        let (mut max_r, mut max_c, mut min_r, mut min_c) = (0, 0, usize::MAX, usize::MAX);
        for _ in 0..4000 {
            let c = CropWindow::random_train(&mut rng, 640, 360, 512, 288).expect("room");
            max_r = max_r.max(c.row_off);
            max_c = max_c.max(c.col_off);
            min_r = min_r.min(c.row_off);
            min_c = min_c.min(c.col_off);
        }
        // randint(0, 72) and randint(0, 128): 0..=71 and 0..=127, never the upper bound.
        assert_eq!((min_r, max_r, min_c, max_c), (0, 71, 0, 127));
        let a =
            CropWindow::random_train(&mut rand_pcg::Pcg64::seed_from_u64(9), 640, 360, 512, 288);
        let b =
            CropWindow::random_train(&mut rand_pcg::Pcg64::seed_from_u64(9), 640, 360, 512, 288);
        assert_eq!(a, b);
        assert!(matches!(
            CropWindow::random_train(&mut rng, 512, 288, 512, 288),
            Err(CropError::NoRoom { .. })
        ));
    }

    #[test]
    fn apply_cuts_the_window() {
        let img = Image::from_vec(4, 3, (0..12).collect::<Vec<i32>>()).expect("shape");
        let c = CropWindow {
            row_off: 1,
            col_off: 1,
            width: 2,
            height: 2,
        };
        assert_eq!(c.apply(&img).expect("fits").data, vec![5, 6, 9, 10]);
        let too_big = CropWindow {
            row_off: 2,
            col_off: 0,
            width: 4,
            height: 2,
        };
        assert!(too_big.apply(&img).is_err());
    }
}
