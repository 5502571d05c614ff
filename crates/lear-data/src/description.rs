//! The dataset description: which prepared sequences a dataset has, their margins and splits
//! (lear-reference.md §7.2), as a TOML file instead of the official hard-coded lists.
//! `datasets/m3ed.toml` and `datasets/dsec.toml` are the paper's M3ED and DSEC descriptions,
//! `datasets/sim.toml` one for simulated sequences.
//!
//! ```toml
//! name = "m3ed"
//! val_fraction = 0.1            # tail of each training sequence held out for validation
//! [[sequence]]
//! name = "falcon_indoor_flight_1"
//! split = "train"               # train | test | temporal (first 70 % train, rest test)
//! margins = [70, 70]            # frames dropped at the start and the end
//! right_camera = true           # add the right camera's frames to training
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{DataError, Result, io_err};
use crate::m3ed::Camera;

/// How a sequence is split.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SequenceSplit {
    /// Every frame trains (its tail validates, see `val_fraction`).
    Train,
    /// Every frame tests.
    Test,
    /// The official temporal split: ratio = (i − left)/(N − left − right); test if > 0.7.
    Temporal,
}

/// One sequence of a dataset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequenceEntry {
    /// The sequence name (prepared files `<name>_left.h5`, `<name>_right.h5`, `<name>_rgb.h5`).
    pub name: String,
    /// Its split.
    pub split: SequenceSplit,
    /// (left, right) margins in frames: official frame i is kept if i > left and
    /// i + right < N (N GT poses; i = GT index − 1 for M3ED, §7.2).
    #[serde(default)]
    pub margins: [usize; 2],
    /// Add the right camera's frames to training (stereo augmentation).
    #[serde(default)]
    pub right_camera: bool,
}

/// A dataset: its sequences and how they split.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetDescription {
    /// A name for reports.
    pub name: String,
    /// Fraction of each training sequence (its last frames) held out as the validation split,
    /// never drawn from the test split.
    #[serde(default = "default_val_fraction")]
    pub val_fraction: f64,
    /// The sequences.
    #[serde(rename = "sequence")]
    pub sequences: Vec<SequenceEntry>,
}

fn default_val_fraction() -> f64 {
    0.1
}

impl DatasetDescription {
    /// Reads and checks a description file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(io_err("read", path))?;
        let d: DatasetDescription = toml::from_str(&text).map_err(|source| DataError::Toml { path: path.to_path_buf(), source })?;
        d.validate(path)?;
        Ok(d)
    }

    /// Checks the fields; errors name the file and the field.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let bad = |what: String| Err(DataError::Invalid { path: path.to_path_buf(), what });
        if !(0.0..1.0).contains(&self.val_fraction) {
            return bad(format!("`val_fraction` = {} must be in [0, 1)", self.val_fraction));
        }
        if self.sequences.is_empty() {
            return bad("no `[[sequence]]`".into());
        }
        let mut names: Vec<&str> = self.sequences.iter().map(|s| s.name.as_str()).collect();
        names.sort();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return bad(format!("sequence `{}` is listed twice", w[0]));
        }
        Ok(())
    }

    /// A description of every prepared left-camera sequence in `dir` with one split (no
    /// margins): what `lear dataset info` and `lear init-poses` use when no description is given.
    pub fn all_in(dir: &Path, split: SequenceSplit) -> Result<Self> {
        Self::all_in_camera(dir, split, Camera::Left)
    }

    /// [`DatasetDescription::all_in`] for the files of `camera` (`<seq>_<camera>.h5`).
    pub fn all_in_camera(dir: &Path, split: SequenceSplit, camera: Camera) -> Result<Self> {
        let suffix = format!("_{}.h5", camera.name());
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .map_err(io_err("list", dir))?
            .filter_map(|e| e.ok()?.file_name().to_str()?.strip_suffix(suffix.as_str()).map(str::to_owned))
            .collect();
        names.sort();
        if names.is_empty() {
            return Err(DataError::Missing { path: dir.to_path_buf(), what: format!("prepared sequences `<seq>{suffix}` (run `lear prepare`)") });
        }
        Ok(DatasetDescription {
            name: dir.display().to_string(),
            val_fraction: default_val_fraction(),
            sequences: names.into_iter().map(|name| SequenceEntry { name, split, margins: [0, 0], right_camera: false }).collect(),
        })
    }
}

/// The paper's M3ED description (shipped as `datasets/m3ed.toml`).
pub const M3ED_TOML: &str = include_str!("../datasets/m3ed.toml");

/// The paper's DSEC description (shipped as `datasets/dsec.toml`).
pub const DSEC_TOML: &str = include_str!("../datasets/dsec.toml");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_m3ed_description_parses_with_the_papers_splits() {
        let d: DatasetDescription = toml::from_str(M3ED_TOML).expect("m3ed.toml");
        d.validate(Path::new("m3ed.toml")).expect("valid");
        let find = |n: &str| d.sequences.iter().find(|s| s.name == n).unwrap_or_else(|| panic!("{n}"));
        assert_eq!(find("falcon_indoor_flight_3").split, SequenceSplit::Test);
        assert_eq!(find("falcon_indoor_flight_1").margins, [70, 70]);
        assert!(find("falcon_indoor_flight_1").right_camera);
        assert_eq!(find("spot_indoor_building_loop").split, SequenceSplit::Temporal);
        assert_eq!(find("falcon_forest_into_forest_1").margins, [440, 480]);
        // 11 test sequences, as the authors' test CSVs (lear-reference.md §5.2).
        let tested = d.sequences.iter().filter(|s| s.split != SequenceSplit::Train).count();
        assert_eq!(tested, 11);
    }

    #[test]
    fn the_shipped_dsec_description_tests_the_authors_15_sequences() {
        let d: DatasetDescription = toml::from_str(DSEC_TOML).expect("dsec.toml");
        d.validate(Path::new("dsec.toml")).expect("valid");
        let tests: Vec<&str> = d.sequences.iter().filter(|s| s.split == SequenceSplit::Test).map(|s| s.name.as_str()).collect();
        assert_eq!(tests.len(), 15);
        assert!(tests.contains(&"thun_00_a") && tests.contains(&"zurich_city_11_c"));
        assert!(d.sequences.iter().any(|s| s.name == "zurich_city_01_a" && s.split == SequenceSplit::Train));
    }

    #[test]
    fn bad_fields_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.toml");
        std::fs::write(&path, "name = \"x\"\nval_fraction = 1.5\n[[sequence]]\nname = \"a\"\nsplit = \"train\"\n").unwrap();
        let e = DatasetDescription::read(&path).unwrap_err().to_string();
        assert!(e.contains("d.toml") && e.contains("val_fraction"), "{e}");
        std::fs::write(&path, "name = \"x\"\n[[sequence]]\nname = \"a\"\nsplit = \"sideways\"\n").unwrap();
        let e = DatasetDescription::read(&path).unwrap_err().to_string();
        assert!(e.contains("d.toml") && e.contains("split"), "{e}");
    }
}
