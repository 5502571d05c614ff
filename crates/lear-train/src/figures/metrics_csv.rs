//! Reading a run's training curves from its CSV logs (`metrics.csv`, `val.csv`), columns
//! looked up by name.

use std::path::Path;

use csv::{ReaderBuilder, StringRecord, Trim};

use super::FigureError;
use super::curves::TrainingCurves;

/// The columns [`read_training_curves`] needs in `metrics.csv`.
pub const METRICS_COLUMNS: [&str; 5] = ["step", "loss", "epe", "edge_loss", "lr"];
/// The columns [`read_training_curves`] needs in `val.csv`.
pub const VAL_COLUMNS: [&str; 4] = ["step", "epe_median", "median_trans_cm", "median_rot_deg"];

/// Reads the training curves of a run: `metrics_csv` (one row per logged training step, at
/// least the columns [`METRICS_COLUMNS`]: `step,loss,epe,edge_loss,lr`) and, if given, `val_csv`
/// (one row per validation, at least [`VAL_COLUMNS`]: `step,epe_median,median_trans_cm,median_rot_deg`;
/// `epe_median` becomes [`TrainingCurves::val_epe`]). Without `val_csv` the validation columns
/// are empty.
///
/// Both files have a header row; columns are found by name (surrounding spaces ignored, the
/// first of duplicate names used), in any order, and other columns are ignored. An empty cell
/// reads as NaN; `nan` and `inf` are accepted. A step is a non-negative integer (`1200` or
/// `1200.0`).
///
/// Errors name the file: a missing file or ragged row ([`FigureError::Csv`]), a missing column
/// ([`FigureError::MissingColumn`]), a cell that is not a number or a step that is not an
/// integer ([`FigureError::Parse`], with the line and column).
pub fn read_training_curves(metrics_csv: &Path, val_csv: Option<&Path>) -> Result<TrainingCurves, FigureError> {
    let [step, loss, epe, edge_loss, lr] = read_columns(metrics_csv, &METRICS_COLUMNS)?;
    let mut curves = TrainingCurves {
        step: steps(&step)?,
        loss: values(&loss)?,
        epe: values(&epe)?,
        edge_loss: values(&edge_loss)?,
        lr: values(&lr)?,
        ..TrainingCurves::default()
    };
    if let Some(val_csv) = val_csv {
        let [step, epe, trans, rot] = read_columns(val_csv, &VAL_COLUMNS)?;
        curves.val_step = steps(&step)?;
        curves.val_epe = values(&epe)?;
        curves.val_median_trans_cm = values(&trans)?;
        curves.val_median_rot_deg = values(&rot)?;
    }
    Ok(curves)
}

fn steps(cells: &[Cell<'_>]) -> Result<Vec<u64>, FigureError> {
    cells.iter().map(Cell::step).collect()
}

fn values(cells: &[Cell<'_>]) -> Result<Vec<f64>, FigureError> {
    cells.iter().map(Cell::value).collect()
}

/// One CSV cell with where it came from, for the error message.
struct Cell<'a> {
    path: &'a Path,
    line: u64,
    column: &'static str,
    text: String,
}

impl Cell<'_> {
    fn error(&self, expected: &'static str) -> FigureError {
        FigureError::Parse { path: self.path.to_path_buf(), line: self.line, column: self.column.to_string(), value: self.text.clone(), expected }
    }

    /// A number; empty → NaN.
    fn value(&self) -> Result<f64, FigureError> {
        if self.text.is_empty() {
            return Ok(f64::NAN);
        }
        self.text.parse().map_err(|_| self.error("a number"))
    }

    /// A non-negative integer, written as such or as an integral float.
    fn step(&self) -> Result<u64, FigureError> {
        const EXPECTED: &str = "a step number (a non-negative integer)";
        if let Ok(step) = self.text.parse::<u64>() {
            return Ok(step);
        }
        match self.text.parse::<f64>() {
            Ok(v) if v >= 0.0 && v.fract() == 0.0 && v < u64::MAX as f64 => Ok(v as u64),
            _ => Err(self.error(EXPECTED)),
        }
    }
}

/// The cells of the columns `names` (in that order) of every row of the CSV file at `path`.
fn read_columns<'a, const N: usize>(path: &'a Path, names: &[&'static str; N]) -> Result<[Vec<Cell<'a>>; N], FigureError> {
    let csv_error = |source| FigureError::Csv { path: path.to_path_buf(), source };
    let mut reader = ReaderBuilder::new().has_headers(true).trim(Trim::All).from_path(path).map_err(csv_error)?;
    let header = reader.headers().map_err(csv_error)?.clone();
    // The first header cell may carry a UTF-8 byte-order mark (files written by Excel).
    let find = |name: &str| header.iter().position(|h| h.trim_start_matches('\u{feff}') == name);
    let indices = names
        .iter()
        .map(|&name| find(name).ok_or_else(|| FigureError::MissingColumn { path: path.to_path_buf(), column: name.to_string() }))
        .collect::<Result<Vec<_>, _>>()?;
    let mut columns: [Vec<Cell<'a>>; N] = std::array::from_fn(|_| Vec::new());
    let mut record = StringRecord::new();
    while reader.read_record(&mut record).map_err(csv_error)? {
        let line = record.position().map_or(0, |p| p.line());
        for ((column, &index), &name) in columns.iter_mut().zip(&indices).zip(names) {
            // Rows have the header's length (the reader is not flexible), so the cell exists.
            let text = record.get(index).unwrap_or("").to_string();
            column.push(Cell { path, line, column: name, text });
        }
    }
    Ok(columns)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn reads_columns_by_name_ignoring_extras() {
        let dir = tempfile::tempdir().unwrap();
        let metrics = write(dir.path(), "metrics.csv", "lr, step,extra,loss,epe,edge_loss\n1e-4,0,x,5.5,3.0,\n2e-4, 10 ,y,4.5,2.5,nan\n3e-4,20.0,z,4.0,,0.25\n");
        let val = write(dir.path(), "val.csv", "step,median_rot_deg,median_trans_cm,epe_median,mean_trans_cm\n10,2.5,30,1.5,40\n20,1.5,,1.0,35\n");
        let curves = read_training_curves(&metrics, Some(&val)).unwrap();
        assert_eq!(curves.step, [0, 10, 20]);
        assert_eq!(curves.loss, [5.5, 4.5, 4.0]);
        assert_eq!(curves.lr, [1e-4, 2e-4, 3e-4]);
        assert_eq!(&curves.epe[..2], [3.0, 2.5]);
        assert!(curves.epe[2].is_nan());
        assert!(curves.edge_loss[0].is_nan() && curves.edge_loss[1].is_nan());
        assert_eq!(curves.edge_loss[2], 0.25);
        assert_eq!(curves.val_step, [10, 20]);
        assert_eq!(curves.val_epe, [1.5, 1.0]);
        assert_eq!(curves.val_median_rot_deg, [2.5, 1.5]);
        assert_eq!(curves.val_median_trans_cm[0], 30.0);
        assert!(curves.val_median_trans_cm[1].is_nan());
        curves.check_lengths().unwrap();

        let without_val = read_training_curves(&metrics, None).unwrap();
        assert!(without_val.val_step.is_empty() && without_val.val_epe.is_empty());
        assert_eq!(without_val.step, curves.step);
    }

    #[test]
    fn a_header_only_file_gives_empty_curves() {
        let dir = tempfile::tempdir().unwrap();
        let metrics = write(dir.path(), "metrics.csv", "step,loss,epe,edge_loss,lr\n");
        let curves = read_training_curves(&metrics, None).unwrap();
        assert_eq!(curves, TrainingCurves::default());
    }

    #[test]
    fn a_missing_column_names_the_file_and_the_column() {
        let dir = tempfile::tempdir().unwrap();
        let metrics = write(dir.path(), "metrics.csv", "step,loss,epe,lr\n0,1,1,1\n");
        let err = read_training_curves(&metrics, None).unwrap_err();
        assert!(matches!(&err, FigureError::MissingColumn { column, .. } if column == "edge_loss"), "{err}");
        assert!(err.to_string().contains("metrics.csv") && err.to_string().contains("edge_loss"), "{err}");

        let metrics = write(dir.path(), "metrics_ok.csv", "step,loss,epe,edge_loss,lr\n0,1,1,1,1\n");
        let val = write(dir.path(), "val.csv", "step,epe_median,median_trans_cm\n0,1,1\n");
        let err = read_training_curves(&metrics, Some(&val)).unwrap_err();
        assert!(err.to_string().contains("val.csv") && err.to_string().contains("median_rot_deg"), "{err}");
    }

    #[test]
    fn bad_cells_and_missing_files_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let metrics = write(dir.path(), "metrics.csv", "step,loss,epe,edge_loss,lr\n0,1,1,1,1\n10,abc,1,1,1\n");
        let err = read_training_curves(&metrics, None).unwrap_err();
        assert!(matches!(&err, FigureError::Parse { line: 3, column, .. } if column == "loss"), "{err}");
        assert!(err.to_string().contains("`abc`"), "{err}");

        let metrics = write(dir.path(), "steps.csv", "step,loss,epe,edge_loss,lr\n-1,1,1,1,1\n");
        assert!(matches!(read_training_curves(&metrics, None).unwrap_err(), FigureError::Parse { .. }));
        let metrics = write(dir.path(), "empty_step.csv", "step,loss,epe,edge_loss,lr\n,1,1,1,1\n");
        assert!(matches!(read_training_curves(&metrics, None).unwrap_err(), FigureError::Parse { .. }));

        let ragged = write(dir.path(), "ragged.csv", "step,loss,epe,edge_loss,lr\n0,1,1\n");
        let err = read_training_curves(&ragged, None).unwrap_err();
        assert!(matches!(err, FigureError::Csv { .. }) && err.to_string().contains("ragged.csv"), "{err}");

        let err = read_training_curves(&dir.path().join("absent.csv"), None).unwrap_err();
        assert!(err.to_string().contains("absent.csv"), "{err}");
    }
}
