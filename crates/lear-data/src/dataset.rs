//! A prepared dataset opened under its description: the frames of each split
//! (lear-reference.md §7.2), in dataset order (description order, then GT index).

use std::path::Path;
use std::sync::Arc;

use crate::description::{DatasetDescription, SequenceSplit};
use crate::error::{DataError, Result};
use crate::m3ed::Camera;
use crate::prepared::{PreparedSequence, file_name};
use crate::sample::ImageKind;

/// The three splits. Validation frames are the tails of training sequences, never test frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Training frames (with the right camera's, where the description asks).
    Train,
    /// Held out from training for choosing checkpoints.
    Val,
    /// The test frames (initial poses from CSVs).
    Test,
}

impl std::str::FromStr for Split {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "train" => Ok(Split::Train),
            "val" => Ok(Split::Val),
            "test" => Ok(Split::Test),
            other => Err(format!("split `{other}`: expected train, val or test")),
        }
    }
}

/// One frame of a split: which prepared file, which row of it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameRef {
    /// Index into [`Dataset::sequences`].
    pub sequence: usize,
    /// Row in that file's frame table.
    pub row: usize,
}

/// A prepared dataset and its splits.
pub struct Dataset {
    /// The description it was opened with.
    pub description: DatasetDescription,
    /// The opened prepared files, in description order (a right camera right after its left).
    pub sequences: Vec<Arc<PreparedSequence>>,
    /// Training frames.
    pub train: Vec<FrameRef>,
    /// Validation frames.
    pub val: Vec<FrameRef>,
    /// Test frames.
    pub test: Vec<FrameRef>,
}

/// The split of official frame `i` of a sequence with `n` poses, or `None` outside the margins.
pub fn split_of(split: SequenceSplit, [left, right]: [usize; 2], i: usize, n: usize) -> Option<SequenceSplit> {
    if i <= left || i + right >= n {
        return None;
    }
    Some(match split {
        SequenceSplit::Temporal => {
            let ratio = (i - left) as f64 / (n - left - right) as f64;
            if ratio > 0.7 { SequenceSplit::Test } else { SequenceSplit::Train }
        }
        s => s,
    })
}

impl Dataset {
    /// Opens the prepared event-camera files of `description` in `dir` and splits their
    /// frames. A missing file is an error naming it.
    pub fn open(dir: &Path, description: DatasetDescription) -> Result<Self> {
        Self::open_images(dir, description, ImageKind::Events)
    }

    /// [`Dataset::open`] for the frames of `image`: the left event camera's files
    /// (`<seq>_left.h5`, and `<seq>_right.h5` where the description adds the right camera), or
    /// the RGB camera's (`<seq>_rgb.h5`; no second camera), with the same splits.
    pub fn open_images(dir: &Path, description: DatasetDescription, image: ImageKind) -> Result<Self> {
        let main_camera = Camera::for_image(image);
        let mut sequences = Vec::new();
        let (mut train, mut val, mut test) = (Vec::new(), Vec::new(), Vec::new());
        for entry in &description.sequences {
            let open = |camera: Camera| -> Result<PreparedSequence> {
                let path = dir.join(file_name(&entry.name, camera));
                if !path.is_file() {
                    return Err(DataError::Missing { path, what: format!("the prepared sequence `{}` (run `lear prepare`)", entry.name) });
                }
                PreparedSequence::open(&path)
            };
            let seq = open(main_camera)?;
            let s = sequences.len();
            let mut train_rows = Vec::new();
            for (row, &n) in seq.index.iter().enumerate() {
                // Frame n is the official frame i = n − 1 (its events end at pose n, §6.2).
                let Some(i) = n.checked_sub(1) else { continue };
                match split_of(entry.split, entry.margins, i, seq.meta.pose_count) {
                    Some(SequenceSplit::Test) => test.push(FrameRef { sequence: s, row }),
                    Some(_) => train_rows.push(row),
                    None => {}
                }
            }
            let n_val = (train_rows.len() as f64 * description.val_fraction).round() as usize;
            let (t, v) = train_rows.split_at(train_rows.len() - n_val);
            train.extend(t.iter().map(|&row| FrameRef { sequence: s, row }));
            val.extend(v.iter().map(|&row| FrameRef { sequence: s, row }));
            sequences.push(Arc::new(seq));
            if entry.right_camera && image == ImageKind::Events {
                // The right camera's frames at the left camera's training poses only (never a
                // validation or test pose seen from the other eye). `keep` is ascending.
                let keep: Vec<usize> = t.iter().map(|&row| sequences[s].index[row]).collect();
                let right = open(Camera::Right)?;
                let rs = sequences.len();
                train.extend(
                    right.index.iter().enumerate().filter(|(_, n)| keep.binary_search(n).is_ok()).map(|(row, _)| FrameRef { sequence: rs, row }),
                );
                sequences.push(Arc::new(right));
            }
        }
        Ok(Dataset { description, sequences, train, val, test })
    }

    /// The frames of `split`.
    pub fn frames(&self, split: Split) -> &[FrameRef] {
        match split {
            Split::Train => &self.train,
            Split::Val => &self.val,
            Split::Test => &self.test,
        }
    }

    /// The test frames of each test sequence name, in dataset order (the rows of its init-pose CSV).
    pub fn test_frames_by_sequence(&self) -> Vec<(String, Vec<FrameRef>)> {
        let mut out: Vec<(String, Vec<FrameRef>)> = Vec::new();
        for f in &self.test {
            let name = &self.sequences[f.sequence].meta.sequence;
            match out.last_mut() {
                Some((n, v)) if n == name => v.push(*f),
                _ => out.push((name.clone(), vec![*f])),
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn margins_and_the_temporal_split_follow_the_official_rule() {
        // N = 200 poses, margins (70, 70): i in 71..=129 kept.
        let kept: Vec<usize> = (0..200).filter(|&i| split_of(SequenceSplit::Train, [70, 70], i, 200).is_some()).collect();
        assert_eq!((kept[0], *kept.last().unwrap(), kept.len()), (71, 129, 59));
        // Temporal: ratio = (i − 10)/(100 − 20) > 0.7 ⇔ i > 66.
        let first_test = (0..100).find(|&i| split_of(SequenceSplit::Temporal, [10, 10], i, 100) == Some(SequenceSplit::Test));
        assert_eq!(first_test, Some(67));
        assert_eq!(split_of(SequenceSplit::Temporal, [10, 10], 66, 100), Some(SequenceSplit::Train));
    }
}
