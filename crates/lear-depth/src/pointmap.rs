//! Point maps: xyz points read from PCD (ascii / binary), PLY (ascii / binary) and npy files,
//! and binary PCD writing (the layout of M3ED's global map, data-formats.md).
//!
//! Readers keep x, y, z only, as float32 (the official loaders work in float32, §7.2). Points
//! with a NaN or infinite coordinate are skipped and counted, never passed on.

use std::io::Write;
use std::path::{Path, PathBuf};

use nalgebra::Point3;

mod lzf;
mod npy;
mod ply;

pub use npy::read_npy;
pub use ply::read_ply;

/// Points read from a file, plus what was dropped.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointMap {
    /// The finite points, in file order, in the file's frame (metres).
    pub points: Vec<Point3<f32>>,
    /// Points skipped because a coordinate was NaN or infinite.
    pub skipped_non_finite: usize,
}

impl PointMap {
    /// Adds a point unless one of its coordinates is not finite (then counts it).
    fn push_checked(&mut self, x: f64, y: f64, z: f64) {
        let p = Point3::new(x as f32, y as f32, z as f32);
        if p.iter().all(|c| c.is_finite()) {
            self.points.push(p);
        } else {
            self.skipped_non_finite += 1;
        }
    }
}

/// Errors of the point-map readers and writers. Each names the file; content errors name the
/// field or header line.
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)] // fields are described by the messages
pub enum PointMapError {
    #[error("cannot read point map {path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write point map {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {what}")]
    Format { path: PathBuf, what: String },
    #[error("{path}: truncated: {what}")]
    Truncated { path: PathBuf, what: String },
    #[error("{path}: unsupported point-map format (expected .pcd, .ply or .npy)")]
    UnknownExtension { path: PathBuf },
}

fn format_err(path: &Path, what: impl Into<String>) -> PointMapError {
    PointMapError::Format {
        path: path.into(),
        what: what.into(),
    }
}

/// Reads a point map, choosing the reader by extension: `.pcd`, `.ply` or `.npy`.
pub fn read_point_map(path: &Path) -> Result<PointMap, PointMapError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("pcd") => read_pcd(path),
        Some("ply") => read_ply(path),
        Some("npy") => read_npy(path),
        _ => Err(PointMapError::UnknownExtension { path: path.into() }),
    }
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, PointMapError> {
    std::fs::read(path).map_err(|source| PointMapError::Io {
        path: path.into(),
        source,
    })
}

/// A scalar type of a PCD or PLY property.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Scalar {
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::I64 | Scalar::U64 | Scalar::F64 => 8,
        }
    }

    /// Decodes one value from exactly `self.size()` bytes.
    fn decode(self, b: &[u8], little_endian: bool) -> f64 {
        macro_rules! num {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                (if little_endian {
                    <$t>::from_le_bytes(a)
                } else {
                    <$t>::from_be_bytes(a)
                }) as f64
            }};
        }
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => num!(i16, 2),
            Scalar::U16 => num!(u16, 2),
            Scalar::I32 => num!(i32, 4),
            Scalar::U32 => num!(u32, 4),
            Scalar::I64 => num!(i64, 8),
            Scalar::U64 => num!(u64, 8),
            Scalar::F32 => num!(f32, 4),
            Scalar::F64 => num!(f64, 8),
        }
    }

    /// PCD TYPE letter + SIZE.
    fn from_pcd(kind: &str, size: usize) -> Option<Scalar> {
        Some(match (kind, size) {
            ("I", 1) => Scalar::I8,
            ("U", 1) => Scalar::U8,
            ("I", 2) => Scalar::I16,
            ("U", 2) => Scalar::U16,
            ("I", 4) => Scalar::I32,
            ("U", 4) => Scalar::U32,
            ("I", 8) => Scalar::I64,
            ("U", 8) => Scalar::U64,
            ("F", 4) => Scalar::F32,
            ("F", 8) => Scalar::F64,
            _ => return None,
        })
    }

    /// PLY type name.
    fn from_ply(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
}

/// Splits off the header lines of a PCD/PLY file up to and including the line for which
/// `is_last` holds. Returns the lines and the byte offset where the data starts.
fn header_lines<'a>(
    path: &Path,
    bytes: &'a [u8],
    is_last: impl Fn(&str) -> bool,
) -> Result<(Vec<&'a str>, usize), PointMapError> {
    let mut lines = Vec::new();
    let mut pos = 0;
    while pos < bytes.len() {
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |i| pos + i);
        let line = std::str::from_utf8(&bytes[pos..end])
            .map_err(|_| format_err(path, format!("header line {} is not text", lines.len() + 1)))?
            .trim();
        pos = (end + 1).min(bytes.len());
        lines.push(line);
        if is_last(line) {
            return Ok((lines, pos));
        }
    }
    Err(PointMapError::Truncated {
        path: path.into(),
        what: "the header has no end".into(),
    })
}

// ---------------------------------------------------------------------------------------------
// PCD

/// Reads a PCD file (`DATA ascii`, `binary` or `binary_compressed`, PCL's LZF-compressed
/// column-major layout; v0.5–0.7 headers; any field set that holds `x`, `y`, `z`). Counts in
/// the header are checked against the file's size before anything is allocated.
pub fn read_pcd(path: &Path) -> Result<PointMap, PointMapError> {
    let bytes = read_bytes(path)?;
    let (lines, data_start) = header_lines(path, &bytes, |l| l.starts_with("DATA"))?;
    let mut fields: Vec<String> = Vec::new();
    let mut sizes: Vec<usize> = Vec::new();
    let mut types: Vec<String> = Vec::new();
    let mut counts: Vec<usize> = Vec::new();
    let mut points: Option<usize> = None;
    let mut width_height = (None, None);
    let mut data = "";
    for line in &lines {
        let mut parts = line.split_whitespace();
        let Some(key) = parts.next() else { continue };
        let rest: Vec<&str> = parts.collect();
        let parse_usize = |v: &str, key: &str| {
            v.parse::<usize>()
                .map_err(|_| format_err(path, format!("header `{key}`: cannot parse {v:?}")))
        };
        match key {
            k if k.starts_with('#') => {}
            "FIELDS" | "COLUMNS" => fields = rest.iter().map(|s| s.to_string()).collect(),
            "SIZE" => {
                sizes = rest
                    .iter()
                    .map(|v| parse_usize(v, "SIZE"))
                    .collect::<Result<_, _>>()?
            }
            "TYPE" => types = rest.iter().map(|s| s.to_string()).collect(),
            "COUNT" => {
                counts = rest
                    .iter()
                    .map(|v| parse_usize(v, "COUNT"))
                    .collect::<Result<_, _>>()?
            }
            "POINTS" => points = Some(parse_usize(rest.first().copied().unwrap_or(""), "POINTS")?),
            "WIDTH" => {
                width_height.0 = Some(parse_usize(rest.first().copied().unwrap_or(""), "WIDTH")?)
            }
            "HEIGHT" => {
                width_height.1 = Some(parse_usize(rest.first().copied().unwrap_or(""), "HEIGHT")?)
            }
            "DATA" => data = rest.first().copied().unwrap_or(""),
            _ => {} // VERSION, VIEWPOINT and unknown keys do not affect the points
        }
    }
    if counts.is_empty() {
        counts = vec![1; fields.len()];
    }
    if sizes.len() != fields.len() || types.len() != fields.len() || counts.len() != fields.len() {
        return Err(format_err(
            path,
            format!(
                "header: FIELDS has {} entries but SIZE {}, TYPE {}, COUNT {}",
                fields.len(),
                sizes.len(),
                types.len(),
                counts.len()
            ),
        ));
    }
    let n = match (points, width_height) {
        (Some(n), _) => n,
        (None, (Some(w), Some(h))) => w.checked_mul(h).ok_or_else(|| format_err(path, format!("header: WIDTH {w} × HEIGHT {h} overflows")))?,
        _ => {
            return Err(format_err(
                path,
                "header: no `POINTS` (or WIDTH and HEIGHT)",
            ));
        }
    };
    let mut scalars = Vec::with_capacity(fields.len());
    for k in 0..fields.len() {
        let s = Scalar::from_pcd(&types[k], sizes[k]).ok_or_else(|| {
            format_err(
                path,
                format!(
                    "field `{}`: unsupported TYPE {} SIZE {}",
                    fields[k], types[k], sizes[k]
                ),
            )
        })?;
        scalars.push(s);
    }
    // Position of x, y, z: (field index, value index within a record, byte offset).
    let mut value_index = Vec::with_capacity(fields.len());
    let mut byte_offset = Vec::with_capacity(fields.len());
    let (mut vi, mut bo) = (0usize, 0usize);
    let too_big = || format_err(path, "header: COUNT × SIZE overflows");
    for k in 0..fields.len() {
        value_index.push(vi);
        byte_offset.push(bo);
        vi = vi.checked_add(counts[k]).ok_or_else(too_big)?;
        bo = counts[k].checked_mul(sizes[k]).and_then(|b| bo.checked_add(b)).ok_or_else(too_big)?;
    }
    let (values_per_point, record_size) = (vi, bo);
    let find = |name: &str| {
        fields.iter().position(|f| f == name).ok_or_else(|| {
            format_err(
                path,
                format!("header: no field `{name}` (FIELDS {})", fields.join(" ")),
            )
        })
    };
    let xyz = [find("x")?, find("y")?, find("z")?];
    if let Some(&k) = xyz.iter().find(|&&k| counts[k] == 0) {
        return Err(format_err(path, format!("header: field `{}` has COUNT 0; a coordinate needs one value", fields[k])));
    }
    let body = &bytes[data_start..];
    // No allocation sized by the header alone: at most one point per byte that could hold one.
    let mut map = PointMap {
        points: Vec::with_capacity(n.min(body.len() / record_size.max(1)).min(body.len())),
        skipped_non_finite: 0,
    };
    let data_bytes = n.checked_mul(record_size).ok_or_else(|| format_err(path, format!("header: {n} points of {record_size} bytes overflow")))?;
    match data {
        "binary_compressed" => {
            let word = |o: usize| body.get(o..o + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
            let (Some(compressed), Some(raw)) = (word(0), word(4)) else {
                return Err(PointMapError::Truncated { path: path.into(), what: "binary_compressed data without its two size words".into() });
            };
            if raw != data_bytes {
                return Err(format_err(path, format!("binary_compressed: {raw} uncompressed bytes stated, {n} points of {record_size} bytes are {data_bytes}")));
            }
            let stream = body.get(8..8 + compressed).ok_or_else(|| PointMapError::Truncated {
                path: path.into(),
                what: format!("binary_compressed: {compressed} compressed bytes stated, {} present", body.len().saturating_sub(8)),
            })?;
            // LZF expands at most about 90× (a 3-byte reference writes 264 bytes).
            if raw > 100 * compressed + 64 {
                return Err(format_err(path, format!("binary_compressed: {raw} bytes cannot come from {compressed} compressed bytes")));
            }
            let columns = lzf::decompress(stream, raw).map_err(|e| format_err(path, format!("binary_compressed: {e}")))?;
            // Column-major: field k's n values (COUNT × SIZE bytes each) start at n · offset(k).
            for i in 0..n {
                let v = xyz.map(|k| {
                    let width = counts[k] * sizes[k];
                    scalars[k].decode(&columns[n * byte_offset[k] + i * width..], true)
                });
                map.push_checked(v[0], v[1], v[2]);
            }
        }
        "binary" => {
            if body.len() < data_bytes {
                return Err(PointMapError::Truncated {
                    path: path.into(),
                    what: format!(
                        "{n} points of {record_size} bytes need {data_bytes} bytes, found {}",
                        body.len()
                    ),
                });
            }
            for rec in body.chunks_exact(record_size.max(1)).take(n) {
                let v = xyz.map(|k| scalars[k].decode(&rec[byte_offset[k]..], true));
                map.push_checked(v[0], v[1], v[2]);
            }
        }
        "ascii" => {
            let body = std::str::from_utf8(&bytes[data_start..])
                .map_err(|_| format_err(path, "ascii data is not text"))?;
            let mut rows = body
                .lines()
                .enumerate()
                .filter(|(_, l)| !l.trim().is_empty());
            for p in 0..n {
                let (line_no, line) = rows.next().ok_or_else(|| PointMapError::Truncated {
                    path: path.into(),
                    what: format!("header says {n} points, data has {p}"),
                })?;
                let line_no = line_no + lines.len() + 1;
                let vals: Vec<&str> = line.split_whitespace().collect();
                if vals.len() < values_per_point {
                    return Err(format_err(
                        path,
                        format!(
                            "line {line_no}: {} values, expected {values_per_point}",
                            vals.len()
                        ),
                    ));
                }
                let mut v = [0.0f64; 3];
                for (slot, &k) in v.iter_mut().zip(&xyz) {
                    let text = vals[value_index[k]];
                    // `nan` is a legal PCD value (organised clouds); it is skipped below.
                    *slot = text.parse::<f64>().map_err(|_| {
                        format_err(
                            path,
                            format!(
                                "line {line_no}: field `{}`: cannot parse {text:?}",
                                fields[k]
                            ),
                        )
                    })?;
                }
                map.push_checked(v[0], v[1], v[2]);
            }
        }
        other => {
            return Err(format_err(
                path,
                format!("header: DATA {other:?} is not supported (ascii, binary or binary_compressed)"),
            ));
        }
    }
    Ok(map)
}

/// Per-point attributes of M3ED's global map besides x, y, z (all float32).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PcdAttributes {
    /// LiDAR return intensity.
    pub intensity: Vec<f32>,
    /// Unit surface normal (normal_x, normal_y, normal_z).
    pub normals: Vec<[f32; 3]>,
    /// Surface curvature.
    pub curvature: Vec<f32>,
}

/// The field set of a written PCD file.
#[derive(Clone, Copy, Debug)]
pub enum PcdFields<'a> {
    /// `x y z`, F4.
    Xyz,
    /// M3ED's global-map layout: `x y z intensity normal_x normal_y normal_z curvature`, all F4.
    M3edGlobalMap(&'a PcdAttributes),
}

/// Writes a `DATA binary` PCD v0.7 file atomically (temp file + rename): an unorganised cloud
/// (WIDTH = N, HEIGHT = 1), little endian, with the chosen field set. Attribute vectors must
/// have one entry per point.
pub fn write_pcd_binary(
    path: &Path,
    points: &[Point3<f32>],
    fields: PcdFields<'_>,
) -> Result<(), PointMapError> {
    let n = points.len();
    if let PcdFields::M3edGlobalMap(a) = fields {
        for (name, len) in [
            ("intensity", a.intensity.len()),
            ("normals", a.normals.len()),
            ("curvature", a.curvature.len()),
        ] {
            if len != n {
                return Err(format_err(
                    path,
                    format!("attribute `{name}` has {len} entries for {n} points"),
                ));
            }
        }
    }
    let names: &[&str] = match fields {
        PcdFields::Xyz => &["x", "y", "z"],
        PcdFields::M3edGlobalMap(_) => &[
            "x",
            "y",
            "z",
            "intensity",
            "normal_x",
            "normal_y",
            "normal_z",
            "curvature",
        ],
    };
    let k = names.len();
    let mut buf = Vec::with_capacity(256 + n * k * 4);
    let join = |v: &str| vec![v; k].join(" ");
    write!(
        buf,
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {}\nSIZE {}\nTYPE {}\nCOUNT {}\n\
         WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n",
        names.join(" "),
        join("4"),
        join("F"),
        join("1"),
    )
    .map_err(|source| PointMapError::Write { path: path.into(), source })?;
    for (i, p) in points.iter().enumerate() {
        for c in [p.x, p.y, p.z] {
            buf.extend_from_slice(&c.to_le_bytes());
        }
        if let PcdFields::M3edGlobalMap(a) = fields {
            let nrm = a.normals[i];
            for c in [a.intensity[i], nrm[0], nrm[1], nrm[2], a.curvature[i]] {
                buf.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    write_atomically(path, &buf).map_err(|source| PointMapError::Write {
        path: path.into(),
        source,
    })
}

/// Writes `bytes` to `path` atomically (lear-io), so a killed run never leaves a half-written
/// file.
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    lear_io::write_bytes(path, bytes)
}

#[cfg(test)]
mod tests;
