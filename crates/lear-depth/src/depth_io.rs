//! Writing depth images for people and for numpy: a colour-mapped PNG and a float32 `.npy`.
//! Both are written atomically (temp file + rename).

use std::path::{Path, PathBuf};

use crate::image::DepthImage;
use crate::pointmap::write_atomically;

/// Errors of the depth writers; each names the file.
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)] // fields are described by the messages
pub enum DepthIoError {
    #[error("cannot encode {path}")]
    Encode {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    #[error("cannot encode {path}")]
    Npy {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: colour scale maximum must be a positive depth, got {max_depth} m")]
    Scale { path: PathBuf, max_depth: f32 },
}

/// The largest depth of an image (metres), or `None` if every pixel is empty (0).
pub fn max_depth_of(depth: &DepthImage) -> Option<f32> {
    depth
        .data
        .iter()
        .copied()
        .filter(|d| d.is_finite() && *d > 0.0)
        .reduce(f32::max)
}

/// The RGB colour of one pixel: empty (0 or not finite) is black; otherwise the turbo colour
/// map (colorous) at 1 − d / max_depth, so near is red and far is blue; beyond `max_depth` the
/// far end is used.
pub fn depth_colour(d: f32, max_depth: f32) -> [u8; 3] {
    if !(d.is_finite() && d > 0.0) {
        return [0, 0, 0];
    }
    let t = (1.0 - d / max_depth).clamp(0.0, 1.0);
    let c = colorous::TURBO.eval_continuous(t as f64);
    [c.r, c.g, c.b]
}

/// Writes `depth` as an RGB PNG through [`depth_colour`], scaled to `max_depth` metres
/// (`None`: the image's own maximum; an empty image is all black).
pub fn write_depth_png(
    path: &Path,
    depth: &DepthImage,
    max_depth: Option<f32>,
) -> Result<(), DepthIoError> {
    let max_depth = match max_depth {
        Some(m) if !(m.is_finite() && m > 0.0) => {
            return Err(DepthIoError::Scale {
                path: path.into(),
                max_depth: m,
            });
        }
        Some(m) => m,
        None => max_depth_of(depth).unwrap_or(1.0),
    };
    let rgb: Vec<u8> = depth
        .data
        .iter()
        .flat_map(|&d| depth_colour(d, max_depth))
        .collect();
    let img = image::RgbImage::from_raw(depth.width as u32, depth.height as u32, rgb)
        .expect("invariant: the RGB buffer holds width × height × 3 bytes");
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|source| DepthIoError::Encode {
            path: path.into(),
            source,
        })?;
    write_atomically(path, &png).map_err(|source| DepthIoError::Write {
        path: path.into(),
        source,
    })
}

/// Writes `depth` as a float32 `.npy` array of shape (H, W), C order, metres (0 = empty).
pub fn write_depth_npy(path: &Path, depth: &DepthImage) -> Result<(), DepthIoError> {
    use npyz::WriterBuilder;
    let npy_err = |source: std::io::Error| DepthIoError::Npy {
        path: path.into(),
        source,
    };
    let mut bytes = Vec::new();
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[depth.height as u64, depth.width as u64])
        .writer(&mut bytes)
        .begin_nd()
        .map_err(npy_err)?;
    writer.extend(depth.data.iter().copied()).map_err(npy_err)?;
    writer.finish().map_err(npy_err)?;
    write_atomically(path, &bytes).map_err(|source| DepthIoError::Write {
        path: path.into(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_and_npy_round_trip() {
        let dir = tempfile::tempdir().expect("temp dir");
        let depth = DepthImage::from_vec(3, 2, vec![0.0, 1.0, 2.0, 4.0, 0.0, 8.0]).expect("shape");
        let png = dir.path().join("d.png");
        write_depth_png(&png, &depth, None).expect("png");
        let img = image::open(&png).expect("decode").to_rgb8();
        assert_eq!(img.dimensions(), (3, 2));
        assert_eq!(img.get_pixel(0, 0).0, [0, 0, 0], "empty pixel is black");
        assert_ne!(img.get_pixel(1, 0).0, [0, 0, 0]);
        assert_ne!(
            img.get_pixel(1, 0).0,
            img.get_pixel(2, 1).0,
            "near and far differ"
        );
        assert!(write_depth_png(&png, &depth, Some(0.0)).is_err());

        let npy = dir.path().join("d.npy");
        write_depth_npy(&npy, &depth).expect("npy");
        let bytes = std::fs::read(&npy).expect("read");
        let file = npyz::NpyFile::new(&bytes[..]).expect("header");
        assert_eq!(file.shape(), &[2, 3]);
        let back: Vec<f32> = file.into_vec().expect("data");
        assert_eq!(back, depth.data);
    }

    #[test]
    fn empty_image_is_black() {
        let dir = tempfile::tempdir().expect("temp dir");
        let png = dir.path().join("e.png");
        write_depth_png(&png, &DepthImage::new(4, 4, 0.0), None).expect("png");
        let img = image::open(&png).expect("decode").to_rgb8();
        assert!(img.pixels().all(|p| p.0 == [0, 0, 0]));
    }
}
