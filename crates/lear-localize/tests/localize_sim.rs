//! `lear localize`'s job end to end on a simulated sequence read through the M3ED reader, with
//! a small untrained network: the initial-pose semantics, the files and their contents, closed-loop
//! tracking's loss of lock, and the bad inputs that must fail cleanly without writing anything.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use burn::tensor::Device;
use lear_data::Camera;
use lear_geom::{Perturbation, PerturbationRange};
use lear_localize::report::{summarise, write_outputs};
use lear_localize::tum::read_tum;
use lear_localize::{FrameInput, FrameStatus, InitPoses, LocalizeRequest, LockOptions, Model, ModelCard, ModelSource, RefineOptions, localize, open_sequence, refine_frame};
use lear_net::{BackboneEdgeFF, BackboneEvent, LearConfig, NetConfig};
use nalgebra::{Isometry3, Vector3};
use lear_sim::{LidarConfig, M3edWriter, SimConfig, preset, simulate};

const SEQ: &str = "sim_indoor_3";

/// A short 192×144 sequence (event frames 96×72).
fn simulate_into(dir: &Path) {
    let config = SimConfig { seconds: 0.7, width: 192, height: 144, seed: 3, lidar: LidarConfig { columns: 256, beams: 32, ..LidarConfig::default() }, ..SimConfig::default() };
    let mut writer = M3edWriter::create(dir, SEQ, "lear-localize test").unwrap();
    let seq = simulate(&preset("indoor", 3).unwrap(), &config, &mut writer, &mut |_| {}).unwrap();
    writer.finish(&seq).unwrap();
}

fn card() -> ModelCard {
    ModelCard { crop_width: 64, crop_height: 48, iters: 2, ..ModelCard::default() }
}

/// A model folder holding a tiny untrained LEAR.
fn lear_folder(dir: &Path, device: &Device) -> PathBuf {
    let folder = dir.join("model");
    std::fs::create_dir_all(&folder).unwrap();
    let net = BackboneEdgeFF::new(&LearConfig::tiny(), device).unwrap();
    lear_net::save_lear(&net, &folder.join("model.bpk")).unwrap();
    std::fs::write(folder.join("model.toml"), toml::to_string(&card()).unwrap()).unwrap();
    folder
}

fn request(seq_dir: &Path, init: InitPoses) -> LocalizeRequest {
    LocalizeRequest {
        sequence: seq_dir.to_path_buf(),
        name: None,
        camera: Camera::Left,
        init,
        refine: RefineOptions { gt_flow: true, ..RefineOptions::default() },
        keep_iterations_of: vec![2],
    }
}

#[test]
fn rows_give_the_official_initial_poses_and_every_file() {
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let seq_dir = dir.path().join("seq");
    simulate_into(&seq_dir);
    let model = Model::load(&ModelSource::Path(lear_folder(dir.path(), &device)), &device).unwrap();
    assert_eq!(model.card, card());
    let p2 = Perturbation { tx: 0.2, ty: -0.1, tz: 0.05, rx: 0.03, ry: -0.02, rz: 0.04 };
    let p4 = Perturbation { tx: -0.3, ty: 0.0, tz: 0.0, rx: 0.0, ry: 0.05, rz: 0.0 };
    // Frame 3 has no row: skipped. Rows in any order.
    let req = request(&seq_dir, InitPoses::Rows(vec![(4, p4), (2, p2)]));
    let frames = open_sequence(&req, &model).unwrap();
    let output = localize(&model, &frames, &req, Path::new("rows.csv"), &device, &mut |_, _, _| ControlFlow::Continue(())).unwrap();
    assert_eq!(output.frames.iter().map(|f| f.refined.result.index).collect::<Vec<_>>(), vec![4, 2]);
    assert_eq!(output.size, (64, 48));

    for (f, p) in output.frames.iter().zip([p4, p2]) {
        let r = &f.refined.result;
        // The initial camera is H_s⁻¹ · the GT camera, and its error is the perturbation's own.
        let expected = p.init_from_gt() * frames.cam_from_cam0(r.index);
        assert!((r.init_from_cam0.to_homogeneous() - expected.to_homogeneous()).abs().max() < 1e-9);
        assert!((r.initial.translation_cm - 100.0 * p.translation().norm()).abs() < 1e-6);
        assert!((r.initial.rotation_deg - p.gt_from_init().rotation.angle().to_degrees()).abs() < 1e-6);
        assert!(r.gt_pixels > 0 && r.epe.is_finite(), "the GT flow was asked for");
        match &f.status {
            FrameStatus::Refined => assert_eq!(f.pose, r.refined_from_cam0),
            FrameStatus::Failed(_) => assert!(f.pose.is_none()),
            other => panic!("{other:?} without tracking"),
        }
    }

    let out = dir.path().join("out");
    let summary = summarise(&output, "m", "lear", false);
    let files = write_outputs(&out, &output, &summary).unwrap();
    for name in ["refined.tum", "initial.tum", "gt.tum", "errors.csv", "summary.json", "trajectory.png", "iterations_00002.png", "gt_flow_00002.png"] {
        assert!(files.contains(&out.join(name)), "{name} not written: {files:?}");
    }
    // TUM files are sorted by time and hold the poses given and found.
    let gt = read_tum(&out.join("gt.tum")).unwrap();
    assert_eq!(gt.len(), 2);
    assert!(gt[0].t_s < gt[1].t_s);
    assert!((gt[0].cam_from_cam0.to_homogeneous() - frames.cam_from_cam0(2).to_homogeneous()).abs().max() < 1e-8);
    let initial = read_tum(&out.join("initial.tum")).unwrap();
    let expected = p2.init_from_gt() * frames.cam_from_cam0(2);
    assert!((initial[0].cam_from_cam0.to_homogeneous() - expected.to_homogeneous()).abs().max() < 1e-8);
    let refined = read_tum(&out.join("refined.tum")).unwrap();
    assert_eq!(refined.len(), output.frames.iter().filter(|f| f.pose.is_some()).count());
    let csv = std::fs::read_to_string(out.join("errors.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3);
    assert!(csv.lines().nth(1).unwrap().starts_with("2,"));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["frames"], 2);
    assert_eq!(json["mode"], "rows");
    assert!(json["init_median_trans_cm"].as_f64().unwrap() > 0.0);
    // No temporary file is left behind.
    assert!(std::fs::read_dir(&out).unwrap().all(|e| !lear_io::is_part(&e.unwrap().path())));
}

/// An untrained network cannot hold a track: the monitor reports the loss of lock instead of
/// drifting on, and the output says where.
#[test]
fn tracking_with_an_untrained_network_reports_the_loss_of_lock() {
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let seq_dir = dir.path().join("seq");
    simulate_into(&seq_dir);
    let model = Model::load(&ModelSource::Path(lear_folder(dir.path(), &device)), &device).unwrap();
    // A strict monitor: no untrained correction is believed.
    let lock = LockOptions { max_correction_deg: 0.01, max_correction_m: 0.001, lost_after: 2, probe_every: 0, ..LockOptions::default() };
    let init = InitPoses::Track { start: None, range: PerturbationRange::default(), seed: 1, lock };
    let mut req = request(&seq_dir, init);
    req.refine.gt_flow = false;
    let frames = open_sequence(&req, &model).unwrap();
    let output = localize(&model, &frames, &req, Path::new("--track"), &device, &mut |_, _, _| ControlFlow::Continue(())).unwrap();
    let statuses: Vec<&str> = output.frames.iter().map(|f| f.status.word()).collect();
    assert_eq!(statuses, vec!["coasting", "lost"], "{:?}", output.frames.iter().map(|f| &f.status).collect::<Vec<_>>());
    assert_eq!(output.lost_at, Some(2));
    // Coasting keeps the prediction: with one pose seen, the prediction is the first frame's
    // initial pose, repeated (to rounding: the result's copy went through the Euler angles).
    let close = |a: &nalgebra::Isometry3<f64>, b: &nalgebra::Isometry3<f64>| (a.to_homogeneous() - b.to_homogeneous()).abs().max() < 1e-12;
    let first_init = output.frames[0].refined.result.init_from_cam0;
    assert!(close(&output.frames[0].pose.unwrap(), &first_init));
    assert!(close(&output.frames[1].refined.result.init_from_cam0, &first_init));
    assert!(close(&output.frames[1].pose.unwrap(), &first_init));
    let summary = summarise(&output, "m", "lear", true);
    assert_eq!((summary.locked, summary.lost_at), (Some(false), Some(2)));
}

/// What the refinement reports about itself can pass a network that does not localise; the
/// convergence probe cannot be fooled so: with every other criterion switched off, a
/// refinement that leaves its starts where they are is reported lost.
#[test]
fn the_convergence_probe_loses_the_lock_of_a_network_that_does_not_localise() {
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let seq_dir = dir.path().join("seq");
    simulate_into(&seq_dir);
    let model = Model::load(&ModelSource::Path(lear_folder(dir.path(), &device)), &device).unwrap();
    let lock = LockOptions { min_inliers: 0, min_inlier_ratio: 0.0, max_correction_deg: 180.0, max_correction_m: 1e6, lost_after: 2, ..LockOptions::default() };
    let init = InitPoses::Track { start: None, range: PerturbationRange::default(), seed: 1, lock };
    let mut req = request(&seq_dir, init);
    // The zero flow is the network that does not localise at all (an untrained one's
    // output depends on its random initialisation); sub-pixel Flow2Pose then gives back each
    // start (the official matching drops pixels that do not move).
    req.refine.flow_source = lear_train::eval::FlowSource::Zero;
    req.refine.flow_match = lear_pnp::FlowMatchMode::SubPixel;
    req.refine.gt_flow = false;
    let frames = open_sequence(&req, &model).unwrap();
    let output = localize(&model, &frames, &req, Path::new("--track"), &device, &mut |_, _, _| ControlFlow::Continue(())).unwrap();
    let reasons: Vec<&str> = output.frames.iter().map(|f| f.status.reason()).collect();
    assert_eq!(output.frames.len(), 2, "{reasons:?}");
    assert!(reasons.iter().all(|r| r.contains("does not converge")), "{reasons:?}");
    for f in &output.frames {
        let c = f.convergence.unwrap();
        assert!((c.rotation_ratio - 1.0).abs() < 0.1 && (c.translation_ratio - 1.0).abs() < 0.1, "{c:?}");
    }
    assert_eq!(output.lost_at, Some(2));
    assert!(output.frames.iter().all(|f| f.probe_ms > 0.0));
    let summary = summarise(&output, "m", "lear", true);
    assert!(summary.median_contraction.is_some_and(|c| c > lock.max_contraction), "{:?}", summary.median_contraction);
    assert_eq!(summary.lock, Some(lock));
}

/// The probe does not reject a refinement that localises: with the GT flow (Flow2Pose's upper
/// bound), both starts refine to one pose and the track holds over the whole sequence.
#[test]
fn a_track_on_the_gt_flow_converges_and_stays_locked() {
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let seq_dir = dir.path().join("seq");
    simulate_into(&seq_dir);
    let model = Model::load(&ModelSource::Path(lear_folder(dir.path(), &device)), &device).unwrap();
    // The whole 96×72 event frame as input: a pixel spans about a degree here, so the GT
    // flow, whole pixels, pins a pose to a few tenths of a degree (the truncation floor,
    // lear-reference §8.1), and the probe's offset is made a few pixels.
    let lock = LockOptions { probe_deg: 3.0, probe_m: 0.3, ..LockOptions::default() };
    let init = InitPoses::Track { start: None, range: PerturbationRange::default(), seed: 1, lock };
    let mut req = request(&seq_dir, init);
    req.refine.flow_source = lear_train::eval::FlowSource::GroundTruth;
    req.refine.size = Some((96, 72));
    let frames = open_sequence(&req, &model).unwrap();
    let output = localize(&model, &frames, &req, Path::new("--track"), &device, &mut |_, _, _| ControlFlow::Continue(())).unwrap();
    let statuses: Vec<String> = output.frames.iter().map(|f| format!("{} {}", f.status.word(), f.status.reason())).collect();
    assert_eq!(output.lost_at, None, "{statuses:?}");
    assert_eq!(output.frames.len(), frames.len() - 2);
    for f in &output.frames {
        assert_eq!(f.status, FrameStatus::Locked, "{statuses:?}");
        let c = f.convergence.expect("every frame is probed");
        assert!(c.worst() < 0.3, "frame {}: {c:?}", f.refined.result.index);
    }
    let summary = summarise(&output, "m", "lear", true);
    assert_eq!(summary.locked, Some(true));
    // The bound the track held, from a first draw of up to 5° / 0.5 m.
    assert!(summary.max_trans_cm < 5.0 && summary.max_rot_deg < 1.0, "{summary:?}");
}

/// Several passes: each starts where the one before ended, the result is scored against the
/// first pass's initial pose. (The GT flow cannot show a second pass
/// gaining: started within a pixel of the truth, its whole-pixel flow is zero almost everywhere
/// and Flow2Pose matches only the few pixels that still move; the pose stays close, not closer.)
#[test]
fn passes_refine_from_the_previous_pose_and_score_against_the_first_start() {
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let seq_dir = dir.path().join("seq");
    simulate_into(&seq_dir);
    let model = Model::load(&ModelSource::Path(lear_folder(dir.path(), &device)), &device).unwrap();
    let p = Perturbation { tx: 0.2, ty: -0.15, tz: 0.05, rx: 0.03, ry: -0.02, rz: 0.04 };
    let run = |passes: usize| {
        let mut req = request(&seq_dir, InitPoses::Rows(vec![(2, p), (3, p)]));
        req.refine.flow_source = lear_train::eval::FlowSource::GroundTruth;
        req.refine.size = Some((96, 72));
        req.refine.passes = passes;
        let frames = open_sequence(&req, &model).unwrap();
        localize(&model, &frames, &req, Path::new("rows"), &device, &mut |_, _, _| ControlFlow::Continue(())).unwrap()
    };
    let (one, two) = (run(1), run(2));
    for (a, b) in one.frames.iter().zip(&two.frames) {
        let (ra, rb) = (&a.refined.result, &b.refined.result);
        assert_eq!(ra.init_from_cam0, rb.init_from_cam0, "both are scored from the given start");
        assert_eq!(ra.initial.translation_cm, rb.initial.translation_cm);
        let (ea, eb) = (ra.refined.as_ref().unwrap(), rb.refined.as_ref().unwrap());
        assert!(ea.translation_cm < 3.0 && ea.rotation_deg < 1.0, "{ea:?}");
        assert!(eb.translation_cm < 5.0 && eb.rotation_deg < 1.5, "{ea:?} → {eb:?}");
        assert_ne!(ra.refined_from_cam0, rb.refined_from_cam0, "the second pass moved the pose");
    }
    let zero = RefineOptions { passes: 0, ..RefineOptions::default() };
    let mut req = request(&seq_dir, InitPoses::Rows(vec![(2, p)]));
    req.refine = zero;
    let frames = open_sequence(&req, &model).unwrap();
    let err = localize(&model, &frames, &req, Path::new("rows"), &device, &mut |_, _, _| ControlFlow::Continue(())).unwrap_err().to_string();
    assert!(err.contains("passes"), "{err}");
}

#[test]
fn bad_inputs_fail_with_the_file_named_and_nothing_written() {
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let seq_dir = dir.path().join("seq");
    simulate_into(&seq_dir);
    let folder = lear_folder(dir.path(), &device);
    let model = Model::load(&ModelSource::Path(folder.clone()), &device).unwrap();

    // Ids beyond the sequence.
    let req = request(&seq_dir, InitPoses::Rows(vec![(2, Perturbation::IDENTITY), (999, Perturbation::IDENTITY)]));
    let frames = open_sequence(&req, &model).unwrap();
    let err = localize(&model, &frames, &req, Path::new("init.csv"), &device, &mut |_, _, _| panic!("no frame may run")).unwrap_err().to_string();
    assert!(err.contains("init.csv") && err.contains("999") && err.contains("not a frame"), "{err}");

    // A network input larger than the event frames.
    let mut req = request(&seq_dir, InitPoses::Rows(vec![(2, Perturbation::IDENTITY)]));
    req.refine.size = Some((512, 288));
    let err = localize(&model, &frames, &req, Path::new("x"), &device, &mut |_, _, _| ControlFlow::Continue(())).unwrap_err().to_string();
    assert!(err.contains("512×288") && err.contains("96×72"), "{err}");

    // A model file whose header names one architecture and whose tensors are another's.
    let liar = dir.path().join("liar.bpk");
    let evloc = BackboneEvent::new(&NetConfig::tiny(), &device).unwrap();
    lear_net::weights::save_model(&evloc, lear_net::LEAR_ARCH, &burn::config::config_to_json(&LearConfig::tiny()), &liar).unwrap();
    let err = Model::load(&ModelSource::Path(liar), &device).unwrap_err().to_string();
    assert!(err.contains("liar.bpk"), "{err}");

    // A sequence folder with a file missing.
    std::fs::remove_file(seq_dir.join(format!("{SEQ}_global.pcd"))).unwrap();
    let err = open_sequence(&req, &model).err().expect("a missing map").to_string();
    assert!(err.contains(&format!("{SEQ}_global.pcd")), "{err}");
}

#[test]
fn an_in_memory_frame_with_zero_flow_keeps_its_initial_pose() {
    // Zero flow with sub-pixel matching observes every depth pixel where it is: the correction
    // is the identity, and the result must be the initial pose (a result composed the wrong
    // way round, or left in the initial camera's frame, is not); a map moved into the wrong
    // frame leaves too few points in view for the matches asserted.
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let seq_dir = dir.path().join("seq");
    simulate_into(&seq_dir);
    let model = Model::load(&ModelSource::Path(lear_folder(dir.path(), &device)), &device).unwrap();
    let req = request(&seq_dir, InitPoses::Rows(vec![]));
    let frames = open_sequence(&req, &model).unwrap();
    let n = 3;
    let (_, event_frame, _) = frames.event_frame(n).unwrap();
    let cam_from_cam0 = frames.cam_from_cam0(n);
    // The map in the world frame (the first GT camera C0).
    let map_world: Vec<_> = frames.local_map(n).iter().map(|p| (cam_from_cam0.inverse() * p.cast::<f64>()).cast::<f32>()).collect();
    let init = Isometry3::new(Vector3::new(0.05, -0.02, 0.03), Vector3::new(0.01, -0.02, 0.015)) * cam_from_cam0;
    let input = FrameInput { camera: frames.camera(), event_frame, map_world: &map_world, init_cam_from_world: init, t_us: 7 };
    let options = RefineOptions {
        flow_source: lear_train::eval::FlowSource::Zero,
        flow_match: lear_pnp::FlowMatchMode::SubPixel,
        size: Some((64, 48)),
        ..RefineOptions::default()
    };
    let refined = refine_frame(&model, &options, &input, &device).unwrap();
    let pose = refined.result.refined_from_cam0.expect("a pose");
    let moved = pose * init.inverse();
    // Not to rounding: the official PnP camera is SIMPLE_PINHOLE with fx for both axes
    // (lear-reference.md §8.2), the simulated camera has fy = fx + 0.2 px, a 0.04 % bias in y.
    assert!(moved.translation.vector.norm() < 1e-3 && moved.rotation.angle() < 1e-4, "moved {moved:?}");
    assert!(refined.result.refined.unwrap().translation_cm < 0.1);
    assert!(refined.result.matches > 20 && refined.result.inliers == refined.result.matches);
    assert_eq!(refined.ts_us, 7);

    // A GT flow needs a ground truth; a map without points gives a failed frame, not an error.
    let gt = RefineOptions { gt_flow: true, ..options.clone() };
    assert!(refine_frame(&model, &gt, &input, &device).unwrap_err().to_string().contains("no ground truth"));
    let empty = FrameInput { map_world: &[], ..input.clone() };
    let failed = refine_frame(&model, &options, &empty, &device).unwrap();
    assert!(failed.result.refined_from_cam0.is_none() && failed.result.failure.is_some());
}

#[test]
fn a_stopped_job_returns_an_error_after_the_frame_it_stopped_at() {
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let seq_dir = dir.path().join("seq");
    simulate_into(&seq_dir);
    let model = Model::load(&ModelSource::Path(lear_folder(dir.path(), &device)), &device).unwrap();
    let p = Perturbation { tx: 0.1, ty: 0.0, tz: 0.0, rx: 0.0, ry: 0.0, rz: 0.0 };
    let req = request(&seq_dir, InitPoses::Rows(vec![(2, p), (3, p), (4, p)]));
    let frames = open_sequence(&req, &model).unwrap();
    let mut seen = 0;
    let err = localize(&model, &frames, &req, Path::new("rows"), &device, &mut |done, _, _| {
        seen = done;
        if done == 2 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
    })
    .unwrap_err();
    assert_eq!(seen, 2);
    assert!(matches!(err, lear_localize::LocalizeError::Stopped { done: 2, total: 3 }), "{err}");
}
