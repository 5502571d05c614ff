//! Small event files: CSV and npy with the columns `t,x,y,p` (t µs, x and y px, p 0/1), and the
//! `.npy` writer of frames. Real recordings use [`crate::h5_layout`].

use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::Path;

use crate::array::{Events, EventsProblem};
use crate::error::EventsError;
use crate::frame::Frame;

const FIELDS: [&str; 4] = ["t", "x", "y", "p"];

/// Reads a CSV of events: one `t,x,y,p` per line, optionally after a header naming the four
/// columns in any order (`t,x,y,p` or `x,y,t,p` …). Blank lines and lines starting with `#` are
/// skipped. Timestamps must not decrease and polarities must be 0 or 1.
pub fn read_csv(path: &Path) -> Result<Events, EventsError> {
    let io = |source| EventsError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut events = Events::default();
    let mut order = [0usize, 1, 2, 3];
    let mut first = true;
    for (i, line) in BufReader::new(file).lines().enumerate() {
        let line = line.map_err(io)?;
        let lineno = i + 1;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cols: Vec<&str> = line.split(',').map(str::trim).collect();
        if std::mem::take(&mut first) && cols.iter().any(|c| FIELDS.contains(c)) {
            for (k, name) in FIELDS.iter().enumerate() {
                order[k] = cols.iter().position(|c| c == name).ok_or_else(|| EventsError::Format {
                    path: path.to_path_buf(),
                    detail: format!("line {lineno}: header {line:?} lacks column `{name}` (expected t,x,y,p)"),
                })?;
            }
            continue;
        }
        let need = order.iter().max().map_or(4, |m| m + 1);
        if cols.len() < need {
            return Err(EventsError::Format {
                path: path.to_path_buf(),
                detail: format!("line {lineno}: {} columns, expected t,x,y,p", cols.len()),
            });
        }
        let parse = |k: usize| -> Result<i64, EventsError> {
            let s = cols[order[k]];
            s.parse::<i64>().map_err(|_| EventsError::Parse {
                path: path.to_path_buf(),
                line: lineno,
                field: FIELDS[k],
                value: s.to_owned(),
            })
        };
        let (t, x, y, p) = (parse(0)?, parse(1)?, parse(2)?, parse(3)?);
        let narrow = |k: usize, v: i64| -> Result<u16, EventsError> {
            u16::try_from(v).map_err(|_| EventsError::Parse {
                path: path.to_path_buf(),
                line: lineno,
                field: FIELDS[k],
                value: v.to_string(),
            })
        };
        let (x, y) = (narrow(1, x)?, narrow(2, y)?);
        if p != 0 && p != 1 {
            return Err(EventsError::Parse {
                path: path.to_path_buf(),
                line: lineno,
                field: "p",
                value: format!("{p} (expected 0 or 1)"),
            });
        }
        if let Some(&prev) = events.t.last()
            && t < prev
        {
            return Err(EventsError::Format {
                path: path.to_path_buf(),
                detail: format!("line {lineno}: field `t` goes backwards ({prev} µs then {t} µs)"),
            });
        }
        events.push(t, x, y, p as u8);
    }
    Ok(events)
}

/// Writes a CSV with the header `t,x,y,p`.
pub fn write_csv(path: &Path, events: &Events) -> Result<(), EventsError> {
    let werr = |source| EventsError::Write {
        path: path.to_path_buf(),
        source,
    };
    lear_io::write_with_mapped(path, |part| write_csv_to(part, events).map_err(werr), werr)
}

fn write_csv_to(part: &Path, events: &Events) -> std::io::Result<()> {
    let mut w = BufWriter::new(std::fs::File::create(part)?);
    writeln!(w, "t,x,y,p")?;
    for i in 0..events.len() {
        writeln!(
            w,
            "{},{},{},{}",
            events.t[i], events.x[i], events.y[i], events.p[i]
        )?;
    }
    w.flush()
}

/// Reads an N×4 `.npy` array with columns `t,x,y,p`, of dtype `<i8`, `<i4`, `<f8` or `<f4`
/// (floats must hold whole numbers), C order.
pub fn read_npy(path: &Path) -> Result<Events, EventsError> {
    let fmt = |detail: String| EventsError::Format {
        path: path.to_path_buf(),
        detail,
    };
    let bytes = std::fs::read(path).map_err(|source| EventsError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(|e| fmt(format!("not a .npy file: {e}")))?;
    let shape = npy.shape().to_vec();
    if shape.len() != 2 || shape[1] != 4 {
        return Err(fmt(format!(
            "array of shape {shape:?}, expected (N, 4) with columns t,x,y,p"
        )));
    }
    if npy.order() != npyz::Order::C {
        return Err(fmt("Fortran-order array, expected C order".into()));
    }
    let dtype = match npy.dtype() {
        npyz::DType::Plain(ts) => ts.to_string(),
        other => {
            return Err(fmt(format!(
                "structured dtype {other:?}, expected a plain (N, 4) array"
            )));
        }
    };
    let read_err = |e: std::io::Error| fmt(format!("cannot read the {dtype} data: {e}"));
    let values: Vec<f64> = match dtype.as_str() {
        "<i8" => npy
            .into_vec::<i64>()
            .map_err(read_err)?
            .into_iter()
            .map(|v| v as f64)
            .collect(),
        "<i4" => npy
            .into_vec::<i32>()
            .map_err(read_err)?
            .into_iter()
            .map(f64::from)
            .collect(),
        "<f8" => npy.into_vec::<f64>().map_err(read_err)?,
        "<f4" => npy
            .into_vec::<f32>()
            .map_err(read_err)?
            .into_iter()
            .map(f64::from)
            .collect(),
        other => return Err(fmt(format!("dtype {other}, expected <i8, <i4, <f8 or <f4"))),
    };
    let mut events = Events::with_capacity(values.len() / 4);
    for (row, v) in values.chunks_exact(4).enumerate() {
        let bad = |k: usize| EventsError::Parse {
            path: path.to_path_buf(),
            line: row,
            field: FIELDS[k],
            value: v[k].to_string(),
        };
        for (k, &value) in v.iter().enumerate() {
            if !value.is_finite() || value.fract() != 0.0 {
                return Err(bad(k));
            }
        }
        let t = v[0] as i64;
        let x = u16::try_from(v[1] as i64).map_err(|_| bad(1))?;
        let y = u16::try_from(v[2] as i64).map_err(|_| bad(2))?;
        let p = match v[3] as i64 {
            0 => 0,
            1 => 1,
            _ => return Err(bad(3)),
        };
        if let Some(&prev) = events.t.last()
            && t < prev
        {
            return Err(EventsError::Invalid {
                path: path.to_path_buf(),
                problem: EventsProblem::Unsorted {
                    index: row,
                    prev_us: prev,
                    t_us: t,
                },
            });
        }
        events.push(t, x, y, p);
    }
    Ok(events)
}

/// Writes an N×4 `<i8` `.npy` array with columns `t,x,y,p`.
pub fn write_npy(path: &Path, events: &Events) -> Result<(), EventsError> {
    let rows = (0..events.len()).flat_map(|i| {
        [
            events.t[i],
            i64::from(events.x[i]),
            i64::from(events.y[i]),
            i64::from(events.p[i]),
        ]
    });
    write_npy_array(path, &[events.len() as u64, 4], rows)
}

/// Writes a frame as an `<f4` `.npy` array of shape (H, W, C), the layout of the official
/// `event_frame_*.npy` files (lear-reference.md §6.1).
pub fn write_frame_npy(path: &Path, frame: &Frame) -> Result<(), EventsError> {
    let shape = [
        frame.height as u64,
        frame.width as u64,
        frame.channels as u64,
    ];
    write_npy_array(path, &shape, frame.to_hwc())
}

/// Writes `values` (C order) as a `.npy` array of `shape` with `T`'s default dtype.
fn write_npy_array<T: npyz::Serialize + npyz::AutoSerialize>(
    path: &Path,
    shape: &[u64],
    values: impl IntoIterator<Item = T>,
) -> Result<(), EventsError> {
    let werr = |source| EventsError::Write {
        path: path.to_path_buf(),
        source,
    };
    lear_io::write_with_mapped(
        path,
        |part| -> Result<(), EventsError> {
            let file = BufWriter::new(std::fs::File::create(part).map_err(werr)?);
            use npyz::WriterBuilder;
            let mut w = npyz::WriteOptions::new()
                .default_dtype()
                .shape(shape)
                .writer(file)
                .begin_nd()
                .map_err(werr)?;
            w.extend(values).map_err(werr)?;
            w.finish().map_err(werr)
        },
        werr,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample() -> Events {
        let mut e = Events::default();
        e.push(-5, 0, 0, 0);
        e.push(10, 1279, 719, 1);
        e.push(10, 3, 4, 0);
        e
    }

    #[test]
    fn csv_and_npy_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let (c, n) = (dir.path().join("e.csv"), dir.path().join("e.npy"));
        write_csv(&c, &sample()).unwrap();
        assert_eq!(read_csv(&c).unwrap(), sample());
        write_npy(&n, &sample()).unwrap();
        assert_eq!(read_npy(&n).unwrap(), sample());
    }

    #[test]
    fn csv_header_in_another_order_and_comments() {
        let dir = tempfile::tempdir().unwrap();
        let c = dir.path().join("e.csv");
        std::fs::write(&c, "# events\nx,y,t,p\n3,4,100,1\n\n5,6,200,0\n").unwrap();
        let e = read_csv(&c).unwrap();
        assert_eq!(
            (e.t, e.x, e.y, e.p),
            (vec![100, 200], vec![3, 5], vec![4, 6], vec![1, 0])
        );
    }

    #[test]
    fn csv_errors_name_file_line_and_field() {
        let dir = tempfile::tempdir().unwrap();
        let c = dir.path().join("bad.csv");
        for (text, want) in [
            (
                "t,x,y,p\n10,1,1,1\n5,1,1,1\n",
                "bad.csv: line 3: field `t` goes backwards (10 µs then 5 µs)",
            ),
            ("1,2,3,7\n", "bad.csv:1: field `p`"),
            ("1,70000,3,1\n", "bad.csv:1: field `x`"),
            ("1,2,zz,1\n", "bad.csv:1: field `y`: cannot parse \"zz\""),
            ("1,2\n", "line 1: 2 columns"),
            ("t,x,q,p\n", "lacks column `y`"),
        ] {
            std::fs::write(&c, text).unwrap();
            let e = read_csv(&c).unwrap_err().to_string();
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }

    #[test]
    fn npy_rejects_wrong_shapes_and_values() {
        let dir = tempfile::tempdir().unwrap();
        let n = dir.path().join("bad.npy");
        npyz::to_file_1d(&n, vec![1i64, 2, 3]).unwrap();
        assert!(read_npy(&n).unwrap_err().to_string().contains("shape [3]"));
        std::fs::write(&n, b"junk").unwrap();
        assert!(
            read_npy(&n)
                .unwrap_err()
                .to_string()
                .contains("bad.npy: not a .npy")
        );
    }

    #[test]
    fn frame_npy_is_hwc_f32() {
        let dir = tempfile::tempdir().unwrap();
        let n = dir.path().join("f.npy");
        let f = Frame {
            channels: 2,
            height: 1,
            width: 2,
            data: vec![1.0, 2.0, 3.0, 4.0],
        };
        write_frame_npy(&n, &f).unwrap();
        let bytes = std::fs::read(&n).unwrap();
        let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
        assert_eq!(npy.shape(), &[1, 2, 2]);
        assert_eq!(npy.into_vec::<f32>().unwrap(), vec![1.0, 3.0, 2.0, 4.0]);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn csv_reader_never_panics(text in "[0-9tpxy,\\-\\n #]{0,200}") {
            let dir = tempfile::tempdir().unwrap();
            let c = dir.path().join("ev.csv");
            std::fs::write(&c, &text).unwrap();
            if let Err(e) = read_csv(&c) {
                prop_assert!(e.to_string().contains("ev.csv"), "error does not name the file: {}", e);
            }
        }
    }
}
