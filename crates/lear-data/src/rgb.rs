//! A standard camera's frame as the RGB peer (I2D-Loc, and LEAR on RGB) takes it:
//! lear-reference.md §7.3, `DatasetDSECRGB`. The frame is read as RGB in [0, 1], brought to half
//! size with the camera's intrinsics halved, jittered in colour in training
//! (`ColorJitter(0.1, 0.1, 0.1)`), and normalised with ImageNet's mean and standard deviation,
//! which the network then uses as given (`lear_net::ImageInput::Rgb`).

use std::path::Path;

use lear_geom::PinholeCamera;
use rand::{Rng, RngExt};
use rand::seq::SliceRandom;

use crate::error::{DataError, Result};

/// ImageNet's per-channel mean (R, G, B), as torchvision's `Normalize` in the official loader.
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
/// ImageNet's per-channel standard deviation (R, G, B).
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

/// An RGB image, channel-major (`data[c·H·W + row·W + col]`, c = R, G, B), values in [0, 1]
/// until [`RgbImage::imagenet_normalised`].
#[derive(Clone, Debug, PartialEq)]
pub struct RgbImage {
    /// Columns, px.
    pub width: usize,
    /// Rows, px.
    pub height: usize,
    /// 3·H·W values.
    pub data: Vec<f32>,
}

impl RgbImage {
    /// Reads a PNG (8 or 16 bit; grey, grey + alpha, RGB or RGBA, alpha dropped) as RGB in
    /// [0, 1]. Errors name the file.
    pub fn read_png(path: &Path) -> Result<Self> {
        let img = image::open(path).map_err(|e| DataError::Invalid { path: path.to_path_buf(), what: format!("cannot read the image: {e}") })?;
        let (width, height) = (img.width() as usize, img.height() as usize);
        // v / 255 in f32, as torchvision's `ToTensor` (16-bit files: v / 65535).
        Ok(if img.color().bits_per_pixel() / u16::from(img.color().channel_count()) > 8 {
            RgbImage::from_interleaved(width, height, img.to_rgb16().as_raw(), 65535.0)
        } else {
            RgbImage::from_interleaved(width, height, img.to_rgb8().as_raw(), 255.0)
        })
    }

    /// The image of row-major interleaved R, G, B samples (`H × W × 3`, as PNG and M3ED's
    /// `/ovc/rgb/data` store them), each divided by `full_scale` in f32.
    pub fn from_interleaved<T: Copy + Into<f32>>(width: usize, height: usize, samples: &[T], full_scale: f32) -> RgbImage {
        let plane = width * height;
        let mut data = vec![0.0f32; 3 * plane];
        for (i, px) in samples.chunks_exact(3).take(plane).enumerate() {
            for c in 0..3 {
                data[c * plane + i] = px[c].into() / full_scale;
            }
        }
        RgbImage { width, height, data }
    }

    /// The image at half size (⌊W/2⌋ × ⌊H/2⌋): the mean of each 2×2 block. This is what
    /// OpenCV's `INTER_LINEAR` and PyTorch's bilinear `interpolate` (align_corners = False, no
    /// antialias) compute at a scale of exactly ½; PIL's bilinear resize, antialiased, would
    /// weigh a 4×4 neighbourhood instead. Which the official loader calls is not recorded in
    /// lear-reference.md §7.3 ("resized to half size").
    pub fn half_size(&self) -> RgbImage {
        let (w, h) = (self.width / 2, self.height / 2);
        let (plane, half_plane) = (self.width * self.height, w * h);
        let mut data = vec![0.0; 3 * half_plane];
        for c in 0..3 {
            let src = &self.data[c * plane..][..plane];
            for row in 0..h {
                for col in 0..w {
                    let at = |r: usize, k: usize| src[(2 * row + r) * self.width + 2 * col + k];
                    data[c * half_plane + row * w + col] = (at(0, 0) + at(0, 1) + at(1, 0) + at(1, 1)) * 0.25;
                }
            }
        }
        RgbImage { width: w, height: h, data }
    }

    /// The grey value of every pixel, torchvision's `rgb_to_grayscale` (0.2989 R + 0.587 G +
    /// 0.114 B).
    pub fn grey(&self) -> Vec<f32> {
        grey_planes(&self.data, self.width * self.height)
    }

    /// The image as a 3×H×W frame (a [`crate::Frame`]'s image for the RGB camera).
    pub fn into_frame(self) -> lear_events::Frame {
        lear_events::Frame { channels: 3, height: self.height, width: self.width, data: self.data }
    }

    /// The network input: `(v − mean[c]) / std[c]` per channel ([`IMAGENET_MEAN`],
    /// [`IMAGENET_STD`]), as the official loader's `Normalize`.
    pub fn imagenet_normalised(&self) -> Vec<f32> {
        imagenet_normalise(&self.data, self.width * self.height)
    }
}

/// [`RgbImage::grey`] of channel-major R, G, B planes of `plane` pixels each.
fn grey_planes(data: &[f32], plane: usize) -> Vec<f32> {
    (0..plane).map(|i| 0.2989 * data[i] + 0.587 * data[plane + i] + 0.114 * data[2 * plane + i]).collect()
}

/// [`RgbImage::imagenet_normalised`] of channel-major R, G, B planes of `plane` pixels each.
pub fn imagenet_normalise(data: &[f32], plane: usize) -> Vec<f32> {
    data.chunks(plane.max(1))
        .zip(IMAGENET_MEAN.iter().zip(&IMAGENET_STD))
        .flat_map(|(channel, (mean, std))| channel.iter().map(move |v| (v - mean) / std))
        .collect()
}

/// The intrinsics of the half-size frame: fx, fy, cx, cy divided by 2 (§7.3: "RGB intrinsics
/// / 2"), at ⌊W/2⌋ × ⌊H/2⌋.
pub fn half_size_camera(camera: &PinholeCamera) -> PinholeCamera {
    PinholeCamera::new(camera.fx / 2.0, camera.fy / 2.0, camera.cx / 2.0, camera.cy / 2.0, camera.width / 2, camera.height / 2)
}

/// One colour adjustment of [`ColorJitter`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Adjustment {
    /// `clamp(b·v)`.
    Brightness(f32),
    /// `clamp(c·v + (1 − c)·m)`, m the mean grey value of the image.
    Contrast(f32),
    /// `clamp(s·v + (1 − s)·g)`, g the pixel's grey value.
    Saturation(f32),
}

/// torchvision's `ColorJitter(brightness, contrast, saturation)` on float images in [0, 1]: each
/// factor drawn uniformly from [1 − x, 1 + x], the three adjustments applied in a random order,
/// each clamped to [0, 1]. The official loader jitters the 8-bit PIL image, which also rounds to
/// 8 bits after each step; here the values stay in f32.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ColorJitter {
    /// Brightness range (official 0.1).
    pub brightness: f32,
    /// Contrast range (official 0.1).
    pub contrast: f32,
    /// Saturation range (official 0.1).
    pub saturation: f32,
}

impl Default for ColorJitter {
    fn default() -> Self {
        ColorJitter { brightness: 0.1, contrast: 0.1, saturation: 0.1 }
    }
}

impl ColorJitter {
    /// Draws the three factors and their order.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> [Adjustment; 3] {
        let mut factor = |x: f32| if x > 0.0 { rng.random_range(1.0 - x..1.0 + x) } else { 1.0 };
        let mut steps = [Adjustment::Brightness(factor(self.brightness)), Adjustment::Contrast(factor(self.contrast)), Adjustment::Saturation(factor(self.saturation))];
        steps.shuffle(rng);
        steps
    }
}

/// Applies `steps` in order to `image`.
pub fn apply_jitter(image: &mut RgbImage, steps: &[Adjustment]) {
    let plane = image.width * image.height;
    let blend = |v: f32, factor: f32, other: f32| (factor * v + (1.0 - factor) * other).clamp(0.0, 1.0);
    for step in steps {
        match *step {
            Adjustment::Brightness(b) => image.data.iter_mut().for_each(|v| *v = blend(*v, b, 0.0)),
            Adjustment::Contrast(c) => {
                let mean = image.grey().iter().map(|&g| f64::from(g)).sum::<f64>() / plane.max(1) as f64;
                image.data.iter_mut().for_each(|v| *v = blend(*v, c, mean as f32));
            }
            Adjustment::Saturation(s) => {
                let grey = image.grey();
                for (i, v) in image.data.iter_mut().enumerate() {
                    *v = blend(*v, s, grey[i % plane]);
                }
            }
        }
    }
}

/// The smallest change of log intensity between neighbouring pixels that
/// [`intensity_edge_mask`] counts as an edge: one contrast threshold of an event camera (the
/// simulator's default C = 0.25), so that the edge fires at least once when it moves a pixel.
pub const INTENSITY_EDGE_LOG_STEP: f32 = 0.25;

/// The RGB counterpart of the event-activity mask (lear-reference.md §4.6 step 2), which gates
/// LEAR's GT edge mask: the pixels where the grey image's log intensity, ln(g + 1/255), changes
/// by at least [`INTENSITY_EDGE_LOG_STEP`] to the next pixel right or below, both pixels of
/// each such pair marked. An event camera fires where the log intensity moves past its
/// contrast threshold, i.e. on such edges under motion; the official code has no RGB edge
/// branch, so this definition is the project's. Exact black in all three channels, the fill of
/// the training roll (lear-reference.md §7.2 step 4), makes no edge. `data` is channel-major
/// R, G, B in [0, 1].
pub fn intensity_edge_mask(data: &[f32], width: usize, height: usize) -> lear_depth::Mask {
    let plane = width * height;
    let log_grey: Vec<f32> = grey_planes(data, plane).into_iter().map(|g| (g + 1.0 / 255.0).ln()).collect();
    let filled = |i: usize| data[i] == 0.0 && data[plane + i] == 0.0 && data[2 * plane + i] == 0.0;
    let mut mask = vec![false; plane];
    for row in 0..height {
        for col in 0..width {
            let i = row * width + col;
            for j in [(col + 1 < width).then_some(i + 1), (row + 1 < height).then_some(i + width)].into_iter().flatten() {
                if !filled(i) && !filled(j) && (log_grey[i] - log_grey[j]).abs() >= INTENSITY_EDGE_LOG_STEP {
                    mask[i] = true;
                    mask[j] = true;
                }
            }
        }
    }
    lear_depth::Mask { width, height, data: mask }
}

/// [`apply_jitter`] on a 3×H×W frame of R, G, B planes in [0, 1] (a [`crate::Frame`]'s RGB
/// image, before the normalisation).
pub fn jitter_frame(frame: &mut lear_events::Frame, steps: &[Adjustment]) {
    let mut image = RgbImage { width: frame.width, height: frame.height, data: std::mem::take(&mut frame.data) };
    apply_jitter(&mut image, steps);
    frame.data = image.data;
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn image(width: usize, height: usize, data: &[f32]) -> RgbImage {
        RgbImage { width, height, data: data.to_vec() }
    }

    #[test]
    fn png_reads_as_rgb_in_the_unit_range() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.png");
        let px = [[255u8, 0, 51], [102, 204, 0]];
        image::RgbImage::from_fn(2, 1, |x, _| image::Rgb(px[x as usize])).save(&path).unwrap();
        let img = RgbImage::read_png(&path).unwrap();
        assert_eq!((img.width, img.height), (2, 1));
        // R of both pixels, then G, then B.
        assert_eq!(img.data, [1.0, 0.4, 0.0, 0.8, 0.2, 0.0]);
        let grey = dir.path().join("g.png");
        image::GrayImage::from_pixel(1, 1, image::Luma([51])).save(&grey).unwrap();
        assert_eq!(RgbImage::read_png(&grey).unwrap().data, [0.2, 0.2, 0.2]);
        let deep = dir.path().join("d.png");
        image::ImageBuffer::<image::Rgb<u16>, _>::from_pixel(1, 1, image::Rgb([65535u16, 0, 13107])).save(&deep).unwrap();
        assert_eq!(RgbImage::read_png(&deep).unwrap().data, [1.0, 0.0, 0.2]);
        let e = RgbImage::read_png(&dir.path().join("missing.png")).unwrap_err().to_string();
        assert!(e.contains("missing.png"), "{e}");
    }

    #[test]
    fn half_size_averages_blocks_and_halves_the_intrinsics() {
        // 5×2 (odd width: the last column is dropped), one channel shown; G and B are 0.
        let r = [0.0, 0.2, 0.4, 0.6, 0.9, 1.0, 0.6, 0.0, 0.2, 0.9];
        let mut data = r.to_vec();
        data.extend([0.0; 20]);
        let half = image(5, 2, &data).half_size();
        assert_eq!((half.width, half.height), (2, 1));
        assert_eq!(&half.data[..2], &[(0.0 + 0.2 + 1.0 + 0.6) / 4.0, (0.4 + 0.6 + 0.0 + 0.2) / 4.0]);
        // DSEC's interlaken RGB camera (§7.3).
        let cam = half_size_camera(&PinholeCamera::new(1164.62, 1164.62, 713.58, 570.93, 1440, 1080));
        assert_eq!((cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height), (582.31, 582.31, 356.79, 285.465, 720, 540));
    }

    #[test]
    fn imagenet_normalisation_by_hand() {
        let img = image(1, 1, &[0.485 + 0.229, 0.456, 0.406 - 2.0 * 0.225]);
        let n = img.imagenet_normalised();
        for (got, want) in n.iter().zip([1.0, 0.0, -2.0]) {
            assert!((got - want).abs() < 1e-6, "{n:?}");
        }
    }

    #[test]
    fn jitter_by_hand_and_its_draws() {
        // Two pixels: (0.5, 0.25, 1.0) and (0.0, 0.75, 0.5); grey 0.5·0.2989 + 0.25·0.587 +
        // 0.114 = 0.410200…, and 0.75·0.587 + 0.5·0.114 = 0.49725.
        let base = image(2, 1, &[0.5, 0.0, 0.25, 0.75, 1.0, 0.5]);
        let mut b = base.clone();
        apply_jitter(&mut b, &[Adjustment::Brightness(1.1)]);
        // 1.0 · 1.1 is clamped to 1.
        let want = [0.55, 0.0, 0.275, 0.825, 1.0, 0.55];
        b.data.iter().zip(want).for_each(|(g, w)| assert!((g - w).abs() < 1e-6, "{:?}", b.data));
        let mut c = base.clone();
        apply_jitter(&mut c, &[Adjustment::Contrast(0.9)]);
        let mean = (0.4102f32 + 0.49725) / 2.0;
        assert!((c.data[0] - (0.9 * 0.5 + 0.1 * mean)).abs() < 1e-6);
        let mut s = base.clone();
        apply_jitter(&mut s, &[Adjustment::Saturation(0.9)]);
        assert!((s.data[3] - (0.9 * 0.75 + 0.1 * 0.49725)).abs() < 1e-6);
        // Order matters: brightness then contrast differs from contrast then brightness.
        let (mut bc, mut cb) = (base.clone(), base.clone());
        apply_jitter(&mut bc, &[Adjustment::Brightness(1.1), Adjustment::Contrast(0.9)]);
        apply_jitter(&mut cb, &[Adjustment::Contrast(0.9), Adjustment::Brightness(1.1)]);
        assert_ne!(bc, cb);
        // Draws: the factors in [0.9, 1.1), each adjustment once, reproducible from the seed.
        let jitter = ColorJitter::default();
        let draw = |seed| jitter.sample(&mut rand_pcg::Pcg64::seed_from_u64(seed));
        let steps = draw(3);
        assert_eq!(steps, draw(3));
        let mut kinds: Vec<u8> = steps
            .iter()
            .map(|s| match *s {
                Adjustment::Brightness(f) | Adjustment::Contrast(f) | Adjustment::Saturation(f) => {
                    assert!((0.9..1.1).contains(&f), "{steps:?}");
                    match s {
                        Adjustment::Brightness(_) => 0,
                        Adjustment::Contrast(_) => 1,
                        Adjustment::Saturation(_) => 2,
                    }
                }
            })
            .collect();
        kinds.sort();
        assert_eq!(kinds, [0, 1, 2]);
        assert!((0..20).map(draw).any(|s| !matches!(s[0], Adjustment::Brightness(_))), "the order is drawn");
        let off = ColorJitter { brightness: 0.0, contrast: 0.0, saturation: 0.0 };
        assert!(off.sample(&mut rand_pcg::Pcg64::seed_from_u64(1)).iter().all(|s| matches!(*s, Adjustment::Brightness(f) | Adjustment::Contrast(f) | Adjustment::Saturation(f) if f == 1.0)));
    }

    #[test]
    fn intensity_edges_mark_both_sides_of_a_log_step() {
        // Grey 0.5 | 0.5 | 0.7 on row 0, 0.5 | 0.52 | 0.7 on row 1; all three channels equal,
        // so grey is the value itself.
        let grey = [0.5f32, 0.5, 0.7, 0.5, 0.52, 0.7];
        let data: Vec<f32> = (0..3).flat_map(|_| grey).collect();
        let m = intensity_edge_mask(&data, 3, 2);
        // Pairs at or above 0.25: (0,1)-(0,2) ln(0.7039/0.5039) = 0.334; (1,1)-(1,2)
        // ln(0.7039/0.5239) = 0.295; vertical pairs differ by at most 0.039.
        assert_eq!(m.data, [false, true, true, false, true, true]);
        let flat = intensity_edge_mask(&vec![0.3; 3 * 6], 3, 2);
        assert!(flat.data.iter().all(|&e| !e));
        // The roll's black fill beside a bright pixel is no edge; a dark grey one is.
        let mut filled: Vec<f32> = (0..3).flat_map(|_| [0.0f32, 0.8, 0.8, 0.8, 0.8, 0.8]).collect();
        assert!(intensity_edge_mask(&filled, 3, 2).data.iter().all(|&e| !e));
        filled[0] = 0.01;
        assert_eq!(intensity_edge_mask(&filled, 3, 2).data[..2], [true, true]);
    }
}
