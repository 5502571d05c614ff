//! The batch loader: samples of one split built by background threads, in a fixed order, so
//! the trainer never waits on the CPU and a run is reproducible whatever the thread count.
//!
//! Every random draw of sample j of epoch e (crop, augmentation, perturbation) comes from its
//! own generator seeded by (seed, epoch, j); the order of an epoch is a seeded shuffle. Test
//! samples take their perturbations from the init-pose rows given for their sequence (§5.2)
//! and the centre crop (§4.8).

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use lear_depth::CropWindow;
use lear_geom::{Perturbation, PerturbationRange};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_pcg::Pcg64;

use crate::augment::{AugmentOptions, Augmentation, augment};
use crate::dataset::{Dataset, FrameRef};
use crate::error::{DataError, Result};
use crate::prepared::PreparedSequence;
use crate::rgb::jitter_frame;
use crate::sample::{ImageKind, Sample, SampleOptions, Targets, build_sample};

/// How the loader draws samples.
#[derive(Clone, Debug, PartialEq)]
pub enum Draw {
    /// Training: shuffled, random crop, augmentation, a fresh perturbation per sample.
    Train {
        /// The perturbation range (§5.1).
        perturbation: PerturbationRange,
        /// A curriculum: the range grows from a smaller one to `perturbation` over the first
        /// steps of the run (none: `perturbation` throughout, as the official loader).
        ramp: Option<PerturbationRamp>,
        /// The augmentation.
        augment: AugmentOptions,
    },
    /// Evaluation: dataset order, centre crop, the given perturbation per sequence and
    /// position (the rows of its init-pose CSV); a sequence without rows gets seeded draws.
    Eval {
        /// Perturbations per sequence name, in test-frame order.
        init_poses: HashMap<String, Vec<Perturbation>>,
        /// The range of the seeded draws for sequences without rows.
        fallback: PerturbationRange,
    },
}

/// A perturbation curriculum: batch g of the run (0-based, counted over epochs) draws from
/// the range `start + (end − start)·min(1, g / steps)`, each limit interpolated linearly.
///
/// Not in the official code (its range is fixed, §5.1): a network trained for a CPU budget
/// learns large corrections faster when it first learns small ones.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PerturbationRamp {
    /// The range of the first batch.
    pub start: PerturbationRange,
    /// Batches over which the range reaches the final one (0: no ramp).
    pub steps: u64,
}

impl PerturbationRamp {
    /// The range of run batch `batch` when the final range is `end`.
    pub fn range_at(&self, end: &PerturbationRange, batch: u64) -> PerturbationRange {
        if self.steps == 0 || batch >= self.steps {
            return *end;
        }
        let f = batch as f64 / self.steps as f64;
        let lerp = |a: f64, b: f64| a + (b - a) * f;
        PerturbationRange { max_r_deg: lerp(self.start.max_r_deg, end.max_r_deg), max_t: lerp(self.start.max_t, end.max_t) }
    }
}

/// Loader settings.
#[derive(Clone, Debug, PartialEq)]
pub struct LoaderConfig {
    /// Samples per batch (the last batch may be smaller).
    pub batch_size: usize,
    /// Base seed.
    pub seed: u64,
    /// Epoch number (changes the shuffle and every draw).
    pub epoch: u64,
    /// Background threads building batches.
    pub workers: usize,
    /// Batches each worker may have ready ahead of the consumer.
    pub prefetch: usize,
    /// Sample settings.
    pub sample: SampleOptions,
    /// GT or inputs only.
    pub targets: Targets,
    /// How samples are drawn.
    pub draw: Draw,
}

/// A generator for sample `j` of `epoch`, independent of thread scheduling.
pub fn sample_rng(seed: u64, epoch: u64, j: u64) -> Pcg64 {
    let mix = seed ^ epoch.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ j.wrapping_mul(0xD1B5_4A32_D192_ED03);
    Pcg64::seed_from_u64(mix)
}

/// Mixed into the seed of the colour jitter's draws (see [`Job::sample`]).
const JITTER_STREAM: u64 = 0x4A17_7E55_C010_0000;

struct Job {
    sequences: Vec<Arc<PreparedSequence>>,
    frames: Vec<FrameRef>,
    /// Row of each frame in its sequence's init-pose CSV (Eval; `usize::MAX` if not a test frame).
    positions: Vec<usize>,
    config: LoaderConfig,
}

impl Job {
    fn sample(&self, j: usize) -> Result<Sample> {
        let f = self.frames[j];
        let seq = &self.sequences[f.sequence];
        let mut frame = seq.frame(f.row)?;
        let mut rng = sample_rng(self.config.seed, self.config.epoch, j as u64);
        let o = &self.config.sample;
        let (w, h) = (frame.camera.width, frame.camera.height);
        let crop_err = |e: lear_depth::CropError| DataError::Sample { sequence: frame_name(seq), frame: seq.index[f.row], what: e.to_string() };
        let (perturbation, crop) = match &self.config.draw {
            Draw::Train { perturbation, ramp, augment: aug_opts } => {
                let crop = CropWindow::random_train(&mut rng, w, h, o.crop_width, o.crop_height).map_err(crop_err)?;
                let aug = Augmentation::sample(aug_opts, &mut rng);
                if o.image == ImageKind::Rgb {
                    // From a stream of its own: the crop, augmentation and perturbation draws
                    // are those of the same sample without the jitter (or of an event frame).
                    let mut jitter_rng = sample_rng(self.config.seed ^ JITTER_STREAM, self.config.epoch, j as u64);
                    jitter_frame(&mut frame.event_frame, &aug_opts.color_jitter.sample(&mut jitter_rng));
                }
                frame = augment(&frame, &aug, aug_opts.mirror_cx);
                let range = match ramp {
                    Some(r) => {
                        let batches = self.frames.len().div_ceil(self.config.batch_size) as u64;
                        r.range_at(perturbation, self.config.epoch * batches + (j / self.config.batch_size) as u64)
                    }
                    None => *perturbation,
                };
                (Perturbation::sample(&range, &mut rng), crop)
            }
            Draw::Eval { init_poses, fallback } => {
                let crop = CropWindow::centre_test(w, h, o.crop_width, o.crop_height).map_err(crop_err)?;
                let p = match init_poses.get(&seq.meta.sequence) {
                    Some(rows) => *rows.get(self.positions[j]).ok_or_else(|| DataError::Sample {
                        sequence: frame_name(seq),
                        frame: seq.index[f.row],
                        what: if self.positions[j] == usize::MAX {
                            "not a test frame, but its sequence has init-pose rows".into()
                        } else {
                            format!("the init-pose rows end at {}, this is test frame {}", rows.len(), self.positions[j])
                        },
                    })?,
                    None => Perturbation::sample(fallback, &mut rng),
                };
                (p, crop)
            }
        };
        build_sample(&frame, &perturbation, crop, o, self.config.targets)
    }
}

fn frame_name(seq: &PreparedSequence) -> String {
    format!("{} ({})", seq.meta.sequence, seq.meta.camera.name())
}

/// Batches of one split, built ahead by worker threads. Iterating yields batches in order.
pub struct Loader {
    receivers: Vec<Receiver<Result<Vec<Sample>>>>,
    handles: Vec<JoinHandle<()>>,
    next: usize,
    first: usize,
    batches: usize,
}

impl Loader {
    /// Starts the workers on `frames` of `dataset` (a split's frame list).
    pub fn new(dataset: &Dataset, frames: &[FrameRef], config: LoaderConfig) -> Result<Self> {
        Self::starting_at(dataset, frames, config, 0)
    }

    /// Like [`Loader::new`], but the first batch yielded is batch `first_batch` of the epoch
    /// (the same samples [`Loader::new`] would yield there): a resumed training run continues
    /// mid-epoch without building the batches it already trained on.
    pub fn starting_at(dataset: &Dataset, frames: &[FrameRef], config: LoaderConfig, first_batch: usize) -> Result<Self> {
        if config.batch_size == 0 || config.workers == 0 {
            return Err(DataError::Invalid { path: "loader".into(), what: "batch size and workers must be positive".into() });
        }
        let mut order: Vec<usize> = (0..frames.len()).collect();
        if matches!(config.draw, Draw::Train { .. }) {
            order.shuffle(&mut sample_rng(config.seed, config.epoch, u64::MAX));
        }
        // Position of each frame among its sequence's test frames: its row in the sequence's
        // init-pose CSV (§5.2), whatever subset of the split `frames` is.
        let mut row_of: HashMap<(usize, usize), usize> = HashMap::new();
        for (_, test) in dataset.test_frames_by_sequence() {
            for (k, f) in test.iter().enumerate() {
                row_of.insert((f.sequence, f.row), k);
            }
        }
        let positions_in_order: Vec<usize> = frames.iter().map(|f| row_of.get(&(f.sequence, f.row)).copied().unwrap_or(usize::MAX)).collect();
        let job = Arc::new(Job {
            sequences: dataset.sequences.clone(),
            frames: order.iter().map(|&i| frames[i]).collect(),
            positions: order.iter().map(|&i| positions_in_order[i]).collect(),
            config: config.clone(),
        });
        let batches = frames.len().div_ceil(config.batch_size);
        let first = first_batch.min(batches);
        let mut receivers = Vec::new();
        let mut handles = Vec::new();
        let stride = config.workers.min((batches - first).max(1));
        for w in 0..stride {
            let (tx, rx): (SyncSender<Result<Vec<Sample>>>, _) = sync_channel(config.prefetch.max(1));
            let job = Arc::clone(&job);
            handles.push(std::thread::spawn(move || {
                let b_size = job.config.batch_size;
                for b in (first + w..batches).step_by(stride) {
                    let range = b * b_size..((b + 1) * b_size).min(job.frames.len());
                    let batch: Result<Vec<Sample>> = range.map(|j| job.sample(j)).collect();
                    if tx.send(batch).is_err() {
                        return; // the loader was dropped
                    }
                }
            }));
            receivers.push(rx);
        }
        Ok(Loader { receivers, handles, next: first, first, batches })
    }

    /// Number of batches this loader yields (the epoch's, less those before the first batch).
    pub fn len(&self) -> usize {
        self.batches - self.first
    }

    /// Whether there is no batch to yield.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl Iterator for Loader {
    type Item = Result<Vec<Sample>>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.next >= self.batches {
            return None;
        }
        let rx = &self.receivers[(self.next - self.first) % self.receivers.len()];
        self.next += 1;
        Some(rx.recv().unwrap_or_else(|_| Err(DataError::Invalid { path: "loader".into(), what: "a worker thread died".into() })))
    }
}

impl Drop for Loader {
    fn drop(&mut self) {
        self.receivers.clear(); // unblocks workers waiting to send
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ramp_grows_linearly_to_the_final_range_and_stays_there() {
        let end = PerturbationRange { max_r_deg: 5.0, max_t: 0.5 };
        let ramp = PerturbationRamp { start: PerturbationRange { max_r_deg: 1.0, max_t: 0.1 }, steps: 100 };
        assert_eq!(ramp.range_at(&end, 0), ramp.start);
        let mid = ramp.range_at(&end, 50);
        assert!((mid.max_r_deg - 3.0).abs() < 1e-12 && (mid.max_t - 0.3).abs() < 1e-12, "{mid:?}");
        assert_eq!(ramp.range_at(&end, 100), end);
        assert_eq!(ramp.range_at(&end, 10_000), end);
        assert_eq!(PerturbationRamp { steps: 0, ..ramp }.range_at(&end, 0), end, "no ramp");
    }
}
