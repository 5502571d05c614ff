//! The init-pose CSV of the official test split (lear-reference.md §5.2): header
//! `id,tx,ty,tz,rx,ry,rz`, one row per test sample in dataset order, metres and radians.
//! Each row is the perturbation H_s of §5.1 ([`Perturbation`]).

use std::path::{Path, PathBuf};

use crate::perturbation::Perturbation;

/// The header of the official files.
pub const HEADER: [&str; 7] = ["id", "tx", "ty", "tz", "rx", "ry", "rz"];

/// One row: the test sample's index and its perturbation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InitPoseRow {
    /// Test-sample index (row i belongs to sample i, lear-reference.md §5.2).
    pub id: usize,
    /// The perturbation H_s, metres and radians.
    pub perturbation: Perturbation,
}

/// Errors of the init-pose CSV reader and writer; `line` is the 1-based line in the file.
#[derive(Debug, thiserror::Error)]
#[allow(missing_docs)] // fields are described by the messages
pub enum InitPoseCsvError {
    #[error("cannot read init poses from {path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write init poses to {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}:{line}: malformed CSV")]
    Csv {
        path: PathBuf,
        line: u64,
        #[source]
        source: csv::Error,
    },
    #[error("{path}: header is {found:?}, expected `id,tx,ty,tz,rx,ry,rz`")]
    Header { path: PathBuf, found: Vec<String> },
    #[error("{path}:{line}: expected 7 fields (id,tx,ty,tz,rx,ry,rz), found {found}")]
    FieldCount {
        path: PathBuf,
        line: u64,
        found: usize,
    },
    #[error("{path}:{line}: field `{field}`: cannot parse {value:?} as a finite number")]
    Parse {
        path: PathBuf,
        line: u64,
        field: &'static str,
        value: String,
    },
    #[error("{path}:{line}: field `id`: {id} already has a row")]
    DuplicateId { path: PathBuf, line: u64, id: usize },
    #[error(
        "{path}:{line}: field `id` is {found}, expected {expected} (rows must be in sample order)"
    )]
    IdOrder {
        path: PathBuf,
        line: u64,
        found: usize,
        expected: usize,
    },
}

/// Reads an init-pose CSV. Errors name the file, the line and the field. Ids must be 0, 1, 2, …
/// in order, as the official loader indexes rows by sample position.
pub fn read_init_pose_csv(path: &Path) -> Result<Vec<InitPoseRow>, InitPoseCsvError> {
    read_rows(path, true)
}

/// Reads an init-pose CSV whose `id` names a GT pose (`lear localize`): any ids, each at most
/// once, in any order; the rows come back in file order. Errors name the file, the line and
/// the field.
pub fn read_init_pose_csv_by_id(path: &Path) -> Result<Vec<InitPoseRow>, InitPoseCsvError> {
    read_rows(path, false)
}

fn read_rows(path: &Path, sample_order: bool) -> Result<Vec<InitPoseRow>, InitPoseCsvError> {
    let mut seen = std::collections::HashSet::new();
    let file = std::fs::File::open(path).map_err(|source| InitPoseCsvError::Io {
        path: path.into(),
        source,
    })?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .from_reader(file);
    let csv_err = |source: csv::Error| {
        let line = source.position().map_or(1, |p| p.line());
        InitPoseCsvError::Csv {
            path: path.into(),
            line,
            source,
        }
    };
    let headers = reader.headers().map_err(csv_err)?.clone();
    if headers.iter().map(str::trim).ne(HEADER) {
        return Err(InitPoseCsvError::Header {
            path: path.into(),
            found: headers.iter().map(String::from).collect(),
        });
    }
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(csv_err)?;
        let line = record.position().map_or(0, |p| p.line());
        if record.len() != HEADER.len() {
            return Err(InitPoseCsvError::FieldCount {
                path: path.into(),
                line,
                found: record.len(),
            });
        }
        let parse_err = |field: &'static str, value: &str| InitPoseCsvError::Parse {
            path: path.into(),
            line,
            field,
            value: value.into(),
        };
        let id_text = record[0].trim();
        let id: usize = id_text.parse().map_err(|_| parse_err("id", id_text))?;
        let mut values = [0.0f64; 6];
        for (k, value) in values.iter_mut().enumerate() {
            let text = record[k + 1].trim();
            *value = text
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| parse_err(HEADER[k + 1], text))?;
        }
        if !sample_order && !seen.insert(id) {
            return Err(InitPoseCsvError::DuplicateId { path: path.into(), line, id });
        }
        if sample_order && id != rows.len() {
            return Err(InitPoseCsvError::IdOrder {
                path: path.into(),
                line,
                found: id,
                expected: rows.len(),
            });
        }
        let [tx, ty, tz, rx, ry, rz] = values;
        rows.push(InitPoseRow {
            id,
            perturbation: Perturbation {
                tx,
                ty,
                tz,
                rx,
                ry,
                rz,
            },
        });
    }
    Ok(rows)
}

/// Writes an init-pose CSV atomically (lear-io: a part file in the same folder, then a
/// rename). Numbers are written in Rust's shortest round-trip form, so reading gives the same
/// bits back.
pub fn write_init_pose_csv(path: &Path, rows: &[InitPoseRow]) -> Result<(), InitPoseCsvError> {
    use std::fmt::Write as _;
    let mut text = HEADER.join(",");
    text.push('\n');
    for row in rows {
        let p = &row.perturbation;
        let _ = writeln!(text, "{},{:?},{:?},{:?},{:?},{:?},{:?}", row.id, p.tx, p.ty, p.tz, p.rx, p.ry, p.rz);
    }
    lear_io::write_bytes(path, text.as_bytes()).map_err(|source| InitPoseCsvError::Write { path: path.into(), source })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::perturbation::{Perturbation, PerturbationRange};
    use rand::SeedableRng;
    use std::path::Path;

    /// The authors' CSVs (`test_set_init_pose/{M3ED,DSEC,MVSEC}`): `$LEAR_INIT_POSE_DIR`, else
    /// `../shared/data/test_set_init_pose` beside the clone. They are not the project's to ship,
    /// so a test that needs them prints one line and is skipped where neither folder exists.
    pub(crate) fn authors_dir(test: &str) -> Option<PathBuf> {
        let dir = std::env::var_os("LEAR_INIT_POSE_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| {
                PathBuf::from(concat!(
                    env!("CARGO_MANIFEST_DIR"),
                    "/../../../shared/data/test_set_init_pose"
                ))
            });
        if dir.is_dir() {
            Some(dir)
        } else {
            // Straight to the stream, not `println!`: libtest captures the macros of passing
            // tests, and a skip must be seen in the run's output.
            use std::io::Write as _;
            let _ = writeln!(
                std::io::stderr(),
                "skipped {test}: the authors' init-pose CSVs are not at {} (set LEAR_INIT_POSE_DIR)",
                dir.display()
            );
            None
        }
    }

    /// `n` rows sampled the official way (§5.1) at `range`, written as the authors' files are:
    /// CRLF line ends, the official header.
    pub(crate) fn write_generated_csv(
        path: &Path,
        n: usize,
        range: &PerturbationRange,
        seed: u64,
    ) -> Vec<InitPoseRow> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let rows: Vec<InitPoseRow> = (0..n)
            .map(|id| InitPoseRow {
                id,
                perturbation: Perturbation::sample(range, &mut rng),
            })
            .collect();
        write_init_pose_csv(path, &rows).expect("write");
        let lf = std::fs::read_to_string(path).expect("read back");
        assert!(!lf.contains('\r'));
        std::fs::write(path, lf.replace('\n', "\r\n")).expect("rewrite with CRLF");
        rows
    }

    /// Every row inside the sampler's ranges (|t_xy| ≤ max_t, |tz| ≤ 0.1 m, |r| ≤ max_r).
    fn assert_in_sampler_range(path: &Path, rows: &[InitPoseRow], max_t: f64, max_r_deg: f64) {
        let max_r = max_r_deg * crate::perturbation::LEGACY_PI / 180.0 + 1e-12;
        for row in rows {
            let p = row.perturbation;
            assert!(
                p.tx.abs() <= max_t && p.ty.abs() <= max_t && p.tz.abs() <= 0.1,
                "{path:?} {row:?}"
            );
            assert!(
                p.rx.abs() <= max_r && p.ry.abs() <= max_r && p.rz.abs() <= max_r,
                "{path:?} {row:?}"
            );
        }
    }

    #[test]
    fn round_trip_is_exact() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let rows: Vec<InitPoseRow> = (0..50)
            .map(|id| InitPoseRow {
                id,
                perturbation: Perturbation::sample(&PerturbationRange::default(), &mut rng),
            })
            .collect();
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("test_RT_seq_x_5.00_0.50.csv");
        write_init_pose_csv(&path, &rows).expect("write");
        assert_eq!(read_init_pose_csv(&path).expect("read"), rows);
    }

    /// By GT id: sparse ids in any order are kept in file order; a repeated id is refused.
    #[test]
    fn rows_by_gt_id_may_skip_but_not_repeat() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("by_id.csv");
        std::fs::write(&path, "id,tx,ty,tz,rx,ry,rz\n7,0.1,0,0,0,0,0\n3,0.2,0,0,0,0,0\n").expect("write");
        let rows = read_init_pose_csv_by_id(&path).expect("read");
        assert_eq!(rows.iter().map(|r| r.id).collect::<Vec<_>>(), vec![7, 3]);
        assert!(read_init_pose_csv(&path).is_err());
        std::fs::write(&path, "id,tx,ty,tz,rx,ry,rz\n7,0.1,0,0,0,0,0\n7,0.2,0,0,0,0,0\n").expect("write");
        let msg = read_init_pose_csv_by_id(&path).expect_err("repeated").to_string();
        assert!(msg.contains("by_id.csv:3") && msg.contains("7 already"), "{msg}");
    }

    #[test]
    fn malformed_row_names_file_and_line() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("bad.csv");
        std::fs::write(
            &path,
            "id,tx,ty,tz,rx,ry,rz\n0,0.1,0.2,0.0,0.01,0.02,0.03\n1,0.1,abc,0.0,0.0,0.0,0.0\n",
        )
        .expect("write");
        let msg = read_init_pose_csv(&path)
            .expect_err("malformed")
            .to_string();
        assert!(
            msg.contains("bad.csv:3") && msg.contains("`ty`") && msg.contains("abc"),
            "{msg}"
        );

        std::fs::write(&path, "id,tx,ty,tz,rx,ry,rz\n0,0.1,0.2\n").expect("write");
        let msg = read_init_pose_csv(&path)
            .expect_err("short row")
            .to_string();
        assert!(
            msg.contains("bad.csv:2") && msg.contains("found 3"),
            "{msg}"
        );

        std::fs::write(
            &path,
            "id,tx,ty,tz,rx,ry,rz\n0,0,0,0,0,0,0\n2,0,0,0,0,0,0\n",
        )
        .expect("write");
        let msg = read_init_pose_csv(&path).expect_err("id gap").to_string();
        assert!(
            msg.contains("bad.csv:3") && msg.contains("expected 1"),
            "{msg}"
        );

        std::fs::write(&path, "id,tx,ty,tz,rx,ry,rz\n0,nan,0,0,0,0,0\n").expect("write");
        let msg = read_init_pose_csv(&path).expect_err("nan").to_string();
        assert!(msg.contains("bad.csv:2") && msg.contains("`tx`"), "{msg}");

        std::fs::write(&path, "x,y\n").expect("write");
        assert!(
            read_init_pose_csv(&path)
                .expect_err("header")
                .to_string()
                .contains("header")
        );

        let missing = dir.path().join("missing.csv");
        assert!(
            read_init_pose_csv(&missing)
                .expect_err("missing")
                .to_string()
                .contains("missing.csv")
        );
    }

    /// Files in the authors' form (CRLF line ends, official header) parse to exactly the rows
    /// written, and the official sampler keeps every value inside its ranges, at both of the
    /// authors' translation ranges.
    #[test]
    fn reads_generated_csvs_in_the_authors_form() {
        let dir = tempfile::tempdir().expect("temp dir");
        for (max_t, n, seed) in [(0.5, 420, 1), (2.0, 119, 2)] {
            let range = PerturbationRange {
                max_r_deg: 5.0,
                max_t,
            };
            let path = dir.path().join(format!("test_RT_seq_sim_5.00_{max_t:.2}.csv"));
            let written = write_generated_csv(&path, n, &range, seed);
            let text = std::fs::read_to_string(&path).expect("read");
            assert_eq!(text.matches("\r\n").count(), n + 1);
            let rows = read_init_pose_csv(&path).expect("CRLF CSV parses");
            assert_eq!(rows.len(), n);
            for (r, w) in rows.iter().zip(&written) {
                assert_eq!(r.id, w.id);
                let (a, b) = (r.perturbation, w.perturbation);
                for (x, y) in [(a.tx, b.tx), (a.ty, b.ty), (a.tz, b.tz), (a.rx, b.rx), (a.ry, b.ry), (a.rz, b.rz)] {
                    assert!((x - y).abs() <= 1e-15 * y.abs().max(1.0), "{x} vs {y}");
                }
            }
            assert_in_sampler_range(&path, &rows, max_t, 5.0);
        }
    }

    /// Every one of the authors' files parses (CRLF line ends), with the row counts of
    /// lear-reference.md §5.2 and values inside the sampler's ranges.
    #[test]
    fn reads_the_authors_csvs() {
        let Some(dir) = authors_dir("reads_the_authors_csvs") else {
            return;
        };
        let expected_rows = [
            ("M3ED/test_RT_seq_falcon_indoor_flight_3_5.00_0.50.csv", 420),
            (
                "M3ED/test_RT_seq_car_forest_into_ponds_short_5.00_0.50.csv",
                1852,
            ),
            ("DSEC/test_RT_seq_thun_00_a_5.00_2.00.csv", 119),
            ("MVSEC/test_RT_seq_indoor_flying3_5.00_0.50.csv", 610),
        ];
        for (name, n) in expected_rows {
            assert_eq!(
                read_init_pose_csv(&dir.join(name)).expect(name).len(),
                n,
                "{name}"
            );
        }
        let mut files = 0;
        for sub in ["M3ED", "DSEC", "MVSEC"] {
            for entry in std::fs::read_dir(dir.join(sub)).expect("dataset folder") {
                let path = entry.expect("dir entry").path();
                let rows = read_init_pose_csv(&path).expect("authors' CSV parses");
                let max_t = if path.to_string_lossy().ends_with("_2.00.csv") {
                    2.0
                } else {
                    0.5
                };
                assert_in_sampler_range(&path, &rows, max_t, 5.0);
                files += 1;
            }
        }
        assert_eq!(files, 28);
    }
}
