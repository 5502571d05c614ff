//! `.npy` reading: float32 / float64 point arrays in row or column layout.

use std::path::Path;

use super::{PointMap, PointMapError, format_err, read_bytes};

/// Reads an `.npy` array of float32 or float64 points: shape (N, 3) or (N, 4) (one point per
/// row), or (3, N) / (4, N) with N not 3 or 4 (one point per column, the official loaders'
/// homogeneous 4×K layout, §7.2). The 4th coordinate is ignored. C or Fortran order.
pub fn read_npy(path: &Path) -> Result<PointMap, PointMapError> {
    let bytes = read_bytes(path)?;
    let io = |source: std::io::Error| PointMapError::Io {
        path: path.into(),
        source,
    };
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(io)?;
    let shape: Vec<usize> = npy.shape().iter().map(|&d| d as usize).collect();
    let fortran = npy.order() == npyz::Order::Fortran;
    let values: Vec<f64> = match npy.try_data::<f32>() {
        Ok(data) => data
            .map(|v| v.map(f64::from))
            .collect::<std::io::Result<_>>()
            .map_err(io)?,
        Err(npy) => match npy.try_data::<f64>() {
            Ok(data) => data.collect::<std::io::Result<_>>().map_err(io)?,
            Err(npy) => {
                return Err(format_err(
                    path,
                    format!("dtype {:?}: expected float32 or float64", npy.dtype()),
                ));
            }
        },
    };
    let [rows, cols] = shape[..] else {
        return Err(format_err(
            path,
            format!("shape {shape:?}: expected a 2-D array"),
        ));
    };
    // Points along rows (N×3, N×4) unless the array is 3×N / 4×N with N not 3 or 4.
    let points_are_rows = matches!(cols, 3 | 4);
    if !points_are_rows && !matches!(rows, 3 | 4) {
        return Err(format_err(
            path,
            format!("shape {shape:?}: expected (N, 3), (N, 4), (3, N) or (4, N)"),
        ));
    }
    let at = |r: usize, c: usize| {
        if fortran {
            values[c * rows + r]
        } else {
            values[r * cols + c]
        }
    };
    let n = if points_are_rows { rows } else { cols };
    let mut map = PointMap {
        points: Vec::with_capacity(n),
        skipped_non_finite: 0,
    };
    for i in 0..n {
        let v = |k: usize| if points_are_rows { at(i, k) } else { at(k, i) };
        map.push_checked(v(0), v(1), v(2));
    }
    Ok(map)
}
