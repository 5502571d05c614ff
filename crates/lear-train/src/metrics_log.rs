//! The run's CSV logs (`metrics.csv`, `val.csv`): a header, then one row per step or
//! validation, appended and flushed as they come so a killed run keeps every finished row.
//! On resume the rows after the checkpoint's step are dropped, since the run repeats them.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::checkpoint::write_file;
use crate::error::{Result, TrainError, io_err};

/// An append-only CSV log whose first column is the step.
pub struct CsvLog {
    path: PathBuf,
    file: File,
    columns: usize,
}

impl CsvLog {
    /// Opens `path` with `header` (first column `step`), keeping the rows of steps ≤ `keep_up_to`
    /// (none when `None`: a new run). An existing file with another header is an error.
    pub fn open(path: &Path, header: &[&str], keep_up_to: Option<usize>) -> Result<Self> {
        assert_eq!(header.first(), Some(&"step"), "the first column is the step");
        let head = header.join(",");
        let mut text = format!("{head}\n");
        if let (Some(limit), true) = (keep_up_to, path.is_file()) {
            let old = std::fs::read_to_string(path).map_err(io_err("read", path))?;
            let mut lines = old.lines();
            match lines.next() {
                Some(h) if h == head => {}
                Some(h) => {
                    return Err(TrainError::Invalid { path: path.to_path_buf(), what: format!("header `{h}` differs from this version's `{head}`") });
                }
                None => {}
            }
            for line in lines {
                // A row cut short by a kill has too few fields (or an unparsable step): dropped.
                let fields = line.split(',').count();
                let step = line.split(',').next().and_then(|s| s.parse::<usize>().ok());
                if fields == header.len() && step.is_some_and(|s| s <= limit) {
                    text.push_str(line);
                    text.push('\n');
                }
            }
        }
        write_file(path, text.as_bytes())?;
        let file = OpenOptions::new().append(true).open(path).map_err(io_err("open", path))?;
        Ok(CsvLog { path: path.to_path_buf(), file, columns: header.len() })
    }

    /// Appends one row (its values already formatted) and flushes it.
    pub fn row(&mut self, values: &[String]) -> Result<()> {
        assert_eq!(values.len(), self.columns, "one value per column");
        let line = values.join(",") + "\n";
        self.file.write_all(line.as_bytes()).and_then(|_| self.file.flush()).map_err(io_err("append to", &self.path))
    }
}

/// A float for a CSV cell: empty when not finite (read back as NaN).
pub fn cell(v: f64) -> String {
    if v.is_finite() { format!("{v}") } else { String::new() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resume_keeps_rows_up_to_the_checkpoint_and_drops_torn_rows() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.csv");
        let mut log = CsvLog::open(&path, &["step", "loss"], None).unwrap();
        for s in 1..=5 {
            log.row(&[s.to_string(), cell(0.5 * s as f64)]).unwrap();
        }
        drop(log);
        std::fs::OpenOptions::new().append(true).open(&path).unwrap().write_all(b"6").unwrap();
        let mut log = CsvLog::open(&path, &["step", "loss"], Some(3)).unwrap();
        log.row(&["4".into(), cell(f64::NAN)]).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "step,loss\n1,0.5\n2,1\n3,1.5\n4,\n");
        let e = CsvLog::open(&path, &["step", "epe"], Some(3)).err().unwrap().to_string();
        assert!(e.contains("m.csv") && e.contains("header"), "{e}");
    }
}
