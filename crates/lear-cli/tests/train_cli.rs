//! `lear train` killed with SIGKILL in the middle of a run and continued with `--resume`: the
//! finished run equals an uninterrupted one (weights, optimiser state and metrics), as a user
//! whose session ended would see it.

use std::path::Path;
use std::time::Duration;

use burn::tensor::Device;
use lear_net::BackboneEvent;
use lear_train::checkpoint::load_checkpoint_model;

mod common;
use common::{kill_when, lear};
#[path = "../../lear-train/tests/common/run_compare.rs"]
mod run_compare;
use run_compare::{metrics_without_times, weights};

/// Completed checkpoints of a run folder (`step-N`, not the `step-N.tmp` being written).
fn checkpoints(run: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(run.join("checkpoints"))
        .map(|d| d.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).filter(|n| n.starts_with("step-") && !n.ends_with(".tmp")).collect())
        .unwrap_or_default();
    names.sort();
    names
}

#[test]
fn a_run_killed_with_sigkill_and_resumed_equals_an_uninterrupted_one() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let (ok, _, err) = lear(&["simulate", "--preset", "indoor", "--seed", "3", "--seconds", "1.5", "--width", "320", "--height", "180", "--out", "raw/seq"], d);
    assert!(ok, "{err}");
    let (ok, _, err) = lear(&["prepare", "m3ed", "raw", "--out", "prepared", "--threads", "1"], d);
    assert!(ok, "{err}");
    let steps = 40;
    std::fs::write(
        d.join("run.toml"),
        format!("arch = \"evloc\"\nnet = \"tiny\"\ncrop_width = 64\ncrop_height = 48\nsteps = {steps}\ntrain_iters = 2\ntest_iters = 2\nval_every = 10\nval_frames = 2\ncheckpoint_every = 4\nkeep_checkpoints = 3\nworkers = 1\ndata = \"prepared\"\n"),
    )
    .unwrap();

    let (ok, _, err) = lear(&["train", "--config", "run.toml", "--out", "whole"], d);
    assert!(ok, "{err}");

    // Killed as soon as its first checkpoint is complete, wherever the run is then.
    kill_when(&["train", "--config", "run.toml", "--out", "killed"], d, Duration::from_secs(300), || !checkpoints(&d.join("killed")).is_empty());
    let at_kill = checkpoints(&d.join("killed"));
    assert!(!at_kill.is_empty(), "no checkpoint within 300 s");
    assert!(!at_kill.contains(&format!("step-{steps:08}")), "the run finished before it was killed: {at_kill:?}");

    let (ok, out, err) = lear(&["train", "--config", "run.toml", "--out", "killed", "--resume"], d);
    assert!(ok, "{err}");
    assert!(out.contains(&format!("trained {steps} steps")), "{out}");

    // Weights by value: a burnpack file's bytes differ between identical runs (parameter ids).
    let last = |run: &str| d.join(run).join(format!("checkpoints/step-{steps:08}"));
    let load = |run: &str| weights(&load_checkpoint_model::<BackboneEvent>(&last(run), &Device::flex()).unwrap().0);
    assert!(load("whole") == load("killed"), "the resumed run's weights differ from the uninterrupted run's (killed at {at_kill:?})");
    let state = |run: &str| std::fs::read_to_string(last(run).join("state.toml")).unwrap();
    assert_eq!(state("whole"), state("killed"));
    assert_eq!(metrics_without_times(&d.join("whole/metrics.csv")), metrics_without_times(&d.join("killed/metrics.csv")), "killed at {at_kill:?}");
    assert_eq!(std::fs::read_to_string(d.join("whole/val.csv")).unwrap(), std::fs::read_to_string(d.join("killed/val.csv")).unwrap());
    assert_eq!(std::fs::read_to_string(d.join("whole/metrics.csv")).unwrap().lines().count(), steps + 1);
}
