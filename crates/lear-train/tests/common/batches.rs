//! What the end-to-end training tests ask of a run's data: its first training batch, and the
//! evaluation request of its test split. Shared by `train_run.rs` and `train_rgb.rs`
//! (`#[path]`-included).

use std::path::{Path, PathBuf};

use lear_data::{Draw, Loader, LoaderConfig, Split, Targets};
use lear_train::TrainConfig;
use lear_train::eval_run::EvalRequest;
use lear_train::train::open_dataset;

/// The first training batch (two samples, loader seed 1, no curriculum) of `config`'s dataset.
pub fn first_batch(config: &TrainConfig) -> Vec<lear_data::Sample> {
    let dataset = open_dataset(config).unwrap();
    let loader = LoaderConfig {
        batch_size: 2,
        seed: 1,
        epoch: 0,
        workers: 1,
        prefetch: 1,
        sample: config.sample_options(),
        targets: Targets::Training,
        draw: Draw::Train { perturbation: config.perturbation.range(), ramp: None, augment: config.augment },
    };
    Loader::new(&dataset, dataset.frames(Split::Train), loader).unwrap().next().unwrap().unwrap()
}

/// `lear eval`'s job on the test split of the run `checkpoint` (its own data), seeded draws,
/// one figure, into `out`.
pub fn test_split_request(checkpoint: &Path, out: &Path, seed: u64, iters: Option<usize>) -> EvalRequest {
    EvalRequest {
        checkpoint: PathBuf::from(checkpoint),
        data: None,
        description: None,
        split: Split::Test,
        init_poses: None,
        seed,
        iters,
        max_frames: 0,
        figure_frames: 1,
        out: out.to_path_buf(),
        workers: 1,
        flow_match: Default::default(),
        flow_source: Default::default(),
    }
}
