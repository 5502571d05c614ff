//! New test init-pose CSVs the official way (lear-reference.md §5): one row per test frame of a
//! sequence, in dataset order, each a perturbation drawn by the official sampler, written as
//! `test_RT_seq_<seq>_<max_r:.2f>_<max_t:.2f>.csv`. The project cannot ship the authors' files,
//! so this is how a user makes the test set of their own data reproducible.

use std::path::{Path, PathBuf};

use std::collections::HashMap;

use lear_geom::{InitPoseRow, Perturbation, PerturbationRange, read_init_pose_csv, write_init_pose_csv};
use rand::SeedableRng;
use rand_pcg::Pcg64;

use crate::dataset::Dataset;
use crate::error::{DataError, Result};

/// The official file name for a sequence and range.
pub fn csv_name(sequence: &str, range: &PerturbationRange) -> String {
    format!("test_RT_seq_{sequence}_{:.2}_{:.2}.csv", range.max_r_deg, range.max_t)
}

/// `n` rows drawn from one generator seeded with `seed`, in order.
pub fn generate_rows(n: usize, range: &PerturbationRange, seed: u64) -> Vec<InitPoseRow> {
    let mut rng = Pcg64::seed_from_u64(seed);
    (0..n).map(|id| InitPoseRow { id, perturbation: Perturbation::sample(range, &mut rng) }).collect()
}

/// Writes one CSV per test sequence of `dataset` into `out_dir` (sequence k of the test list
/// uses seed `seed + k`); returns the files and their row counts.
pub fn write_test_csvs(dataset: &Dataset, range: &PerturbationRange, seed: u64, out_dir: &Path) -> Result<Vec<(PathBuf, usize)>> {
    let per_sequence = dataset.test_frames_by_sequence();
    if per_sequence.is_empty() {
        return Err(DataError::Invalid { path: out_dir.to_path_buf(), what: format!("dataset `{}` has no test frames", dataset.description.name) });
    }
    std::fs::create_dir_all(out_dir).map_err(crate::error::io_err("create the folder", out_dir))?;
    let mut written = Vec::new();
    for (k, (name, frames)) in per_sequence.iter().enumerate() {
        let rows = generate_rows(frames.len(), range, seed.wrapping_add(k as u64));
        let path = out_dir.join(csv_name(name, range));
        write_init_pose_csv(&path, &rows).map_err(|e| DataError::Invalid { path: path.clone(), what: e.to_string() })?;
        written.push((path, rows.len()));
    }
    Ok(written)
}

/// The init poses of every test sequence of `dataset` from `dir` (the official file names for
/// `range`), checked to have one row per test frame (§5.2: the official loader asserts it), as
/// the loader's [`crate::Draw::Eval`] takes them.
pub fn read_test_csvs(dataset: &Dataset, range: &PerturbationRange, dir: &Path) -> Result<HashMap<String, Vec<Perturbation>>> {
    let mut out = HashMap::new();
    for (name, frames) in dataset.test_frames_by_sequence() {
        let path = dir.join(csv_name(&name, range));
        let rows = read_init_pose_csv(&path).map_err(|e| DataError::Invalid { path: path.clone(), what: e.to_string() })?;
        if rows.len() != frames.len() {
            return Err(DataError::Invalid { path, what: format!("{} rows, but `{name}` has {} test frames", rows.len(), frames.len()) });
        }
        out.insert(name, rows.into_iter().map(|r| r.perturbation).collect());
    }
    Ok(out)
}
