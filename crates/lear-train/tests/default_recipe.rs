//! The default model's recipe (configs/default-model, scripts/train-default.sh) is consistent:
//! every run configuration reads and validates, each stage 2 continues its warm-up, the dataset
//! descriptions name exactly the sequences the script simulates, and the test sequences are
//! never trained on.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use lear_data::{DatasetDescription, SequenceSplit};
use lear_train::TrainConfig;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn configs() -> PathBuf {
    repo().join("configs/default-model")
}

/// The `preset:seed` list assigned to `var` in scripts/train-default.sh, as sequence names.
fn script_sequences(var: &str) -> BTreeSet<String> {
    let script = std::fs::read_to_string(repo().join("scripts/train-default.sh")).unwrap();
    let line = script.lines().find(|l| l.starts_with(&format!("{var}=\""))).unwrap_or_else(|| panic!("no {var}= in the script"));
    let list = line.split('"').nth(1).unwrap();
    list.split_whitespace()
        .map(|entry| {
            let (preset, seed) = entry.split_once(':').unwrap_or_else(|| panic!("{var}: {entry:?} is not preset:seed"));
            format!("sim_{preset}_{seed}")
        })
        .collect()
}

fn names(d: &DatasetDescription, keep: impl Fn(SequenceSplit) -> bool) -> BTreeSet<String> {
    d.sequences.iter().filter(|s| keep(s.split)).map(|s| s.name.clone()).collect()
}

#[test]
fn every_run_configuration_reads_and_stage_two_continues_its_warm_up() {
    for arch in ["lear", "evloc", "i2dloc"] {
        let warmup = TrainConfig::read(&configs().join(format!("{arch}-warmup.toml"))).unwrap();
        let stage2 = TrainConfig::read(&configs().join(format!("{arch}.toml"))).unwrap();
        assert_eq!(warmup.arch.name(), arch);
        // Stage 2 starts from the warm-up's weights: the same network and input.
        assert_eq!((stage2.arch, stage2.net, stage2.crop_width, stage2.crop_height), (warmup.arch, warmup.net, warmup.crop_width, warmup.crop_height), "{arch}");
        // Its perturbation ramp starts where the warm-up trained.
        let ramp = stage2.perturbation.ramp().unwrap_or_else(|| panic!("{arch}.toml has no ramp"));
        assert_eq!((ramp.start.max_r_deg, ramp.start.max_t), (warmup.perturbation.range().max_r_deg, warmup.perturbation.range().max_t), "{arch}");
    }
    // The three networks are compared at one budget.
    let steps: Vec<usize> = ["lear", "evloc", "i2dloc"].iter().map(|a| TrainConfig::read(&configs().join(format!("{a}.toml"))).unwrap().steps).collect();
    assert!(steps.windows(2).all(|w| w[0] == w[1]), "stage-2 steps differ: {steps:?}");
}

#[test]
fn the_descriptions_name_the_sequences_the_script_simulates() {
    let all = DatasetDescription::read(&configs().join("dataset.toml")).unwrap();
    let test_only = DatasetDescription::read(&configs().join("dataset-test.toml")).unwrap();
    let (train, test) = (script_sequences("train_sequences"), script_sequences("test_sequences"));
    assert_eq!(names(&all, |s| s == SequenceSplit::Train), train);
    assert_eq!(names(&all, |s| s == SequenceSplit::Test), test);
    assert_eq!(names(&test_only, |_| true), test);
    assert!(names(&test_only, |s| s != SequenceSplit::Test).is_empty());
    assert!(train.is_disjoint(&test));
}
