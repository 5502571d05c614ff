//! End to end on a simulated sequence, through the same readers as real M3ED files:
//! simulate → prepare → train (overfitting two samples; a run stopped and resumed equal to an
//! uninterrupted one) → evaluate.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use burn::tensor::Device;
use lear_data::description::{DatasetDescription, SequenceEntry, SequenceSplit};
use lear_data::prepare::prepare_m3ed;
use lear_data::{Camera, EventFrameOptions, M3edFiles, MapRange, PrepareOptions, Split};
use lear_net::BackboneEvent;
use lear_sim::{LidarConfig, M3edWriter, SimConfig, preset, simulate};
use lear_train::checkpoint::RunDir;
use lear_train::config::{Arch, NetSize, OptimizerConfig, PerturbationConfig};
use lear_train::eval_run::run_eval;
use lear_train::train::{Trainer, open_dataset};
use lear_train::{Event, TrainConfig, train};

const SEQ: &str = "sim_indoor_3";

/// A prepared dataset of one simulated indoor sequence (1.6 s, 192×144 events → 96×72 frames)
/// and its description: temporal split, a fifth of the training frames validate.
/// The tests of this file run one at a time: a network's initial weights come from the device's
/// random generator, which is shared by the whole process, so a test building a network between
/// another's `seed` and `build` would change that test's weights (the resume test failed so,
/// once in several runs, beside the other two).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

fn dataset(root: &Path) -> (PathBuf, PathBuf) {
    let src = root.join("raw");
    let data = root.join("prepared");
    std::fs::create_dir_all(&src).unwrap();
    let scene = preset("indoor", 3).expect("preset");
    let config = SimConfig { seconds: 1.6, width: 192, height: 144, seed: 3, lidar: LidarConfig { columns: 256, beams: 32, ..LidarConfig::default() }, ..SimConfig::default() };
    let mut writer = M3edWriter::create(&src, SEQ, "lear-train test").expect("writer");
    let seq = simulate(&scene, &config, &mut writer, &mut |_| {}).expect("simulate");
    writer.finish(&seq).expect("finish");
    let files = M3edFiles::in_dir(&src).expect("files");
    let opts = PrepareOptions { camera: Camera::Left, range: MapRange::Indoor, events: EventFrameOptions::default(), threads: 2 };
    prepare_m3ed(&files, &data, &opts, &|_, _| {}).expect("prepare");
    let description = DatasetDescription {
        name: "sim".into(),
        val_fraction: 0.2,
        sequences: vec![SequenceEntry { name: SEQ.into(), split: SequenceSplit::Temporal, margins: [0, 0], right_camera: false }],
    };
    let path = root.join("sim.toml");
    std::fs::write(&path, toml::to_string(&description).unwrap()).unwrap();
    (data, path)
}

fn tiny_config(data: &Path, description: &Path) -> TrainConfig {
    TrainConfig {
        arch: Arch::Evloc,
        net: NetSize::Tiny,
        data: Some(data.to_path_buf()),
        description: Some(description.to_path_buf()),
        crop_width: 64,
        crop_height: 48,
        train_iters: 3,
        test_iters: 3,
        workers: 2,
        ..TrainConfig::default()
    }
}

#[path = "common/batches.rs"]
mod batches;
use batches::{first_batch, test_split_request};

#[path = "common/run_compare.rs"]
mod run_compare;
use run_compare::{metrics_without_times, weights};

#[test]
fn a_tiny_evloc_overfits_two_samples() {
    let _serial = serial();
    let root = tempfile::tempdir().unwrap();
    let (data, description) = dataset(root.path());
    let steps = 60;
    let config = TrainConfig { steps, optimizer: OptimizerConfig { lr: 2e-3, ..OptimizerConfig::default() }, ..tiny_config(&data, &description) };
    let samples = first_batch(&config);
    assert_eq!(samples.len(), 2);
    let mut trainer = Trainer::<BackboneEvent>::new(&config, &Device::flex()).unwrap();
    let mut losses = Vec::new();
    for s in 0..steps {
        let stats = trainer.step(&samples, s, 0).unwrap();
        assert!(stats.loss.is_finite() && stats.grad_norm.is_finite(), "step {s}: {stats:?}");
        losses.push(stats.loss);
    }
    let first = losses[0];
    let last = losses[steps - 5..].iter().sum::<f64>() / 5.0;
    eprintln!("overfit: loss {first:.3} → {last:.3} in {steps} steps");
    // Measured 24.4 → 5.3 (4.6×); the bound leaves room for other CPUs’ rounding.
    assert!(last < first / 3.0, "loss {first} → {last}: expected a fall by 3× in {steps} steps");
}

/// A step whose loss is not finite (here: a NaN in the event input, which no sample the
/// builder makes holds) leaves every weight as it was and says why; the next clean step trains.
#[test]
fn a_nonfinite_step_leaves_the_weights_alone() {
    let _serial = serial();
    let root = tempfile::tempdir().unwrap();
    let (data, description) = dataset(root.path());
    let config = TrainConfig { steps: 4, ..tiny_config(&data, &description) };
    let clean = first_batch(&config);
    let mut poisoned = clean.clone();
    poisoned[1].event_input.data[7] = f32::NAN;
    let mut trainer = Trainer::<BackboneEvent>::new(&config, &Device::flex()).unwrap();
    let before = weights(&trainer.model);
    let stats = trainer.step(&poisoned, 0, 0).unwrap();
    assert!(stats.nonfinite.as_deref().is_some_and(|why| why.contains("loss is NaN")), "{stats:?}");
    assert_eq!(weights(&trainer.model), before, "a non-finite step must not update the weights");
    let stats = trainer.step(&clean, 1, 0).unwrap();
    assert!(stats.nonfinite.is_none() && stats.loss.is_finite(), "{stats:?}");
    assert_ne!(weights(&trainer.model), before);
}

#[test]
fn a_stopped_and_resumed_run_equals_an_uninterrupted_one_and_evaluates() {
    let _serial = serial();
    let root = tempfile::tempdir().unwrap();
    let (data, description) = dataset(root.path());
    // With a perturbation ramp over the first four steps: a resumed run draws the same ranges.
    let ramp = PerturbationConfig { ramp_steps: 4, start_r_deg: 1.0, start_t: 0.1, ..PerturbationConfig::default() };
    let config = TrainConfig { steps: 6, checkpoint_every: 2, val_every: 3, val_frames: 2, keep_checkpoints: 5, perturbation: ramp, ..tiny_config(&data, &description) };
    let device = Device::flex();

    let whole = RunDir::new(&root.path().join("whole"));
    let outcome = train(&config, &whole, false, &device, &mut |_| ControlFlow::Continue(())).unwrap();
    assert_eq!((outcome.steps, outcome.ran), (6, 6));
    assert!(outcome.best.is_some());

    // Stopped after step 3 (checkpoint 2 written, step 3 logged): the resume repeats step 3.
    let split = RunDir::new(&root.path().join("split"));
    let stopped = train(&config, &split, false, &device, &mut |e| match e {
        Event::Step(s) if s.step == 3 => ControlFlow::Break(()),
        _ => ControlFlow::Continue(()),
    })
    .unwrap();
    assert_eq!(stopped.steps, 3);
    assert_eq!(split.latest().unwrap().unwrap().0, 2);
    let refused = train(&config, &split, false, &device, &mut |_| ControlFlow::Continue(())).unwrap_err().to_string();
    assert!(refused.contains("--resume"), "{refused}");
    let other = TrainConfig { train_iters: 4, ..config.clone() };
    let mismatch = train(&other, &split, true, &device, &mut |_| ControlFlow::Continue(())).unwrap_err().to_string();
    assert!(mismatch.contains("config.toml"), "{mismatch}");
    let resumed = train(&config, &split, true, &device, &mut |_| ControlFlow::Continue(())).unwrap();
    assert_eq!((resumed.steps, resumed.ran), (6, 4));
    assert_eq!(resumed.best, outcome.best);

    let load = |run: &RunDir| lear_train::checkpoint::load_checkpoint_model::<BackboneEvent>(&run.checkpoint(6), &device).unwrap().0;
    let (a, b) = (weights(&load(&whole)), weights(&load(&split)));
    let differing: Vec<(usize, usize, f32)> = a.iter().zip(&b).enumerate().filter(|(_, (x, y))| x != y).map(|(i, (x, y))| (i, x.len(), x.iter().zip(y.iter()).map(|(p, q)| (p - q).abs()).fold(0.0, f32::max))).collect();
    assert!(differing.is_empty(), "resumed weights differ: {} of {} tensors (index, len, max |diff|): {differing:?}", differing.len(), a.len());
    assert_eq!(metrics_without_times(&whole.metrics()), metrics_without_times(&split.metrics()));
    assert_eq!(std::fs::read_to_string(whole.val()).unwrap(), std::fs::read_to_string(split.val()).unwrap());
    assert_eq!(std::fs::read_to_string(whole.metrics()).unwrap().lines().count(), 7);

    // A run started from the finished run's weights (`init_weights`) begins where it ended: one
    // step at a negligible rate leaves its convolution and linear weights as they were (the
    // tensors longer than a channel vector; BatchNorm's running statistics do move in a step).
    let warm_config = TrainConfig {
        steps: 1,
        checkpoint_every: 1,
        val_every: 1,
        init_weights: Some(whole.checkpoint(6)),
        optimizer: OptimizerConfig { lr: 1e-12, ..config.optimizer },
        perturbation: PerturbationConfig::default(),
        ..config.clone()
    };
    let warm = RunDir::new(&root.path().join("warm"));
    train(&warm_config, &warm, false, &device, &mut |_| ControlFlow::Continue(())).unwrap();
    let kernel_diff = |x: &[Vec<f32>], y: &[Vec<f32>]| {
        x.iter().zip(y).filter(|(p, _)| p.len() > 64).flat_map(|(p, q)| p.iter().zip(q.iter()).map(|(u, v)| (u - v).abs())).fold(0.0, f32::max)
    };
    let started = weights(&lear_train::checkpoint::load_checkpoint_model::<BackboneEvent>(&warm.checkpoint(1), &device).unwrap().0);
    let moved = kernel_diff(&a, &started);
    assert!(moved < 1e-6, "warm start moved the weights by {moved}");
    let earlier = weights(&lear_train::checkpoint::load_checkpoint_model::<BackboneEvent>(&whole.checkpoint(2), &device).unwrap().0);
    assert!(kernel_diff(&a, &earlier) > 1e-4, "the check can fail: training moves the weights");
    let other_arch = TrainConfig { arch: Arch::Lear, ..warm_config.clone() };
    let e = train(&other_arch, &RunDir::new(&root.path().join("warm-lear")), false, &device, &mut |_| ControlFlow::Continue(())).unwrap_err().to_string();
    assert!(e.contains("init_weights") && e.contains("`evloc`") && e.contains("`lear`"), "{e}");

    // Evaluation of the run's best checkpoint on the test split.
    let out = root.path().join("eval");
    let request = test_split_request(&whole.root, &out, 0, Some(3));
    let result = run_eval(&request, &device, &mut |_, _, _| {}).unwrap();
    let test_frames = open_dataset(&config).unwrap().test.len();
    assert!(test_frames > 0);
    assert_eq!(result.frames.len(), test_frames);
    assert_eq!(result.checkpoint, whole.best());
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in ["frames", "failures", "init_median_trans_cm", "init_median_rot_deg", "median_trans_cm", "median_rot_deg", "mean_trans_cm", "mean_rot_deg", "epe_median"] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}: {summary}");
    }
    assert_eq!(summary["frames"], test_frames);
    let rows = std::fs::read_to_string(out.join("frames.csv")).unwrap().lines().count();
    assert_eq!(rows, test_frames + 1);
    assert!(result.table.contains(SEQ), "{}", result.table);
}

/// `lear ablation`'s job on two architectures with a two-step budget: both train, evaluate and
/// appear in the table; a rerun resumes the finished runs instead of training again.
#[test]
fn an_ablation_trains_and_tabulates_each_architecture() {
    let _serial = serial();
    let root = tempfile::tempdir().unwrap();
    let (data, description) = dataset(root.path());
    let base = TrainConfig { steps: 2, checkpoint_every: 2, val_every: 2, val_frames: 1, ..tiny_config(&data, &description) };
    let config = lear_train::ablation::AblationConfig {
        archs: vec![Arch::Evloc, Arch::Cff],
        out: root.path().join("ablation"),
        split: Split::Test,
        init_poses: None,
        max_frames: 2,
        base,
    };
    let mut trained = Vec::new();
    let rows = lear_train::ablation::run_ablation(&config, &Device::flex(), &mut |arch, e| {
        if let Event::Step(s) = e {
            trained.push((arch, s.step));
        }
        ControlFlow::Continue(())
    })
    .unwrap();
    assert_eq!(trained, vec![(Arch::Evloc, 1), (Arch::Evloc, 2), (Arch::Cff, 1), (Arch::Cff, 2)]);
    assert_eq!(rows.iter().map(|r| (r.arch, r.summary.frames)).collect::<Vec<_>>(), vec![(Arch::Evloc, 2), (Arch::Cff, 2)]);
    let table = std::fs::read_to_string(config.out.join("ablation.md")).unwrap();
    assert!(table.contains("| evloc |") && table.contains("| cff |"), "{table}");
    assert!(config.out.join("cff/eval/summary.json").is_file());
    let mut again = 0;
    lear_train::ablation::run_ablation(&config, &Device::flex(), &mut |_, e| {
        again += usize::from(matches!(e, Event::Step(_)));
        ControlFlow::Continue(())
    })
    .unwrap();
    assert_eq!(again, 0, "finished runs are not trained again");
}
