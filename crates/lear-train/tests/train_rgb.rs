//! The RGB peer end to end (issue 16): a simulated sequence's standard camera prepared as
//! `<seq>_rgb.h5` → I2D-Loc (EVLoc's network on ImageNet-normalised RGB frames) overfits two
//! samples, trains as a run and evaluates through `lear eval`'s job.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use burn::tensor::Device;
use lear_data::description::{DatasetDescription, SequenceEntry, SequenceSplit};
use lear_data::prepare::prepare_m3ed;
use lear_data::{Camera, EventFrameOptions, ImageKind, M3edFiles, MapRange, PrepareOptions};
use lear_net::BackboneEvent;
use lear_sim::{LidarConfig, M3edWriter, SimConfig, StandardCameraConfig, preset, simulate};
use lear_train::checkpoint::RunDir;
use lear_train::config::{Arch, NetSize, OptimizerConfig};
use lear_train::eval_run::run_eval;
use lear_train::train::{Trainer, open_dataset};
use lear_train::{TrainConfig, train};

const SEQ: &str = "sim_indoor_3";

#[path = "common/batches.rs"]
mod batches;
use batches::{first_batch, test_split_request};

/// One simulated indoor sequence (1.6 s, 192×144) with a 10 Hz standard camera, its RGB
/// camera prepared (96×72 frames), and a temporal-split description.
fn rgb_dataset(root: &Path) -> (PathBuf, PathBuf) {
    let (src, data) = (root.join("raw"), root.join("prepared"));
    std::fs::create_dir_all(&src).unwrap();
    let camera = StandardCameraConfig { rate_hz: 10.0, ..StandardCameraConfig::default() };
    let config = SimConfig { seconds: 1.6, width: 192, height: 144, seed: 3, lidar: LidarConfig { columns: 256, beams: 32, ..LidarConfig::default() }, standard_camera: camera, ..SimConfig::default() };
    let mut writer = M3edWriter::create(&src, SEQ, "lear-train test").unwrap().with_standard_camera(config.width, config.height);
    let seq = simulate(&preset("indoor", 3).unwrap(), &config, &mut writer, &mut |_| {}).unwrap();
    writer.finish(&seq).unwrap();
    let opts = PrepareOptions { camera: Camera::Rgb, range: MapRange::Indoor, events: EventFrameOptions::default(), threads: 2 };
    prepare_m3ed(&M3edFiles::in_dir(&src).unwrap(), &data, &opts, &|_, _| {}).unwrap();
    let description = DatasetDescription {
        name: "sim-rgb".into(),
        val_fraction: 0.2,
        sequences: vec![SequenceEntry { name: SEQ.into(), split: SequenceSplit::Temporal, margins: [0, 0], right_camera: false }],
    };
    let path = root.join("sim.toml");
    std::fs::write(&path, toml::to_string(&description).unwrap()).unwrap();
    (data, path)
}

#[test]
fn i2dloc_overfits_rgb_samples_trains_and_evaluates() {
    let root = tempfile::tempdir().unwrap();
    let (data, description) = rgb_dataset(root.path());
    let config = TrainConfig {
        arch: Arch::I2dloc,
        net: NetSize::Tiny,
        data: Some(data.clone()),
        description: Some(description.clone()),
        crop_width: 64,
        crop_height: 48,
        train_iters: 3,
        test_iters: 3,
        workers: 2,
        steps: 60,
        optimizer: OptimizerConfig { lr: 2e-3, ..OptimizerConfig::default() },
        ..TrainConfig::default()
    };
    config.validate(Path::new("test")).unwrap();
    let dataset = open_dataset(&config).unwrap();
    assert!(dataset.sequences.iter().all(|s| s.meta.camera == Camera::Rgb));
    let samples = first_batch(&config);
    assert!(samples.iter().all(|s| s.event_input.channels == 3));
    let device = Device::flex();
    let mut trainer = Trainer::<BackboneEvent>::new(&config, &device).unwrap();
    assert_eq!(trainer.model.config.image_input, lear_net::ImageInput::Rgb);
    let losses: Vec<f64> = (0..config.steps).map(|s| trainer.step(&samples, s, 0).unwrap().loss).collect();
    let (first, last) = (losses[0], losses[config.steps - 5..].iter().sum::<f64>() / 5.0);
    eprintln!("i2dloc overfit: loss {first:.3} → {last:.3} in {} steps", config.steps);
    assert!(last < first / 3.0, "loss {first} → {last}: expected a fall by 3×");

    // A run of a few steps, then `lear eval`'s job on its test frames (RGB, from the run's config).
    let run_config = TrainConfig { steps: 4, checkpoint_every: 2, val_every: 2, val_frames: 2, ..config.clone() };
    let run = RunDir::new(&root.path().join("run"));
    train(&run_config, &run, false, &device, &mut |_| ControlFlow::Continue(())).unwrap();
    let saved = lear_train::checkpoint::read_checkpoint_config(&run.checkpoint(4)).unwrap();
    assert_eq!((saved.arch, saved.image()), (Arch::I2dloc, ImageKind::Rgb));
    let out = root.path().join("eval");
    let request = test_split_request(&run.root, &out, 1, None);
    let result = run_eval(&request, &device, &mut |_, _, _| {}).unwrap();
    assert_eq!(result.frames.len(), dataset.test.len());
    assert!(result.frames.iter().all(|f| f.epe.is_finite()));
    assert!(out.join("summary.json").is_file());
}
