//! `lear localize --input rgb`: a model on RGB frames (I2D-Loc, issue 16) localises the
//! frames of a simulated sequence's standard camera, read through the M3ED reader's `/ovc/rgb`;
//! a model of the other input is refused with the weights named.

use std::ops::ControlFlow;
use std::path::Path;

use burn::tensor::Device;
use lear_data::{Camera, ImageKind};
use lear_geom::Perturbation;
use lear_localize::{InitPoses, LocalizeRequest, Model, ModelCard, ModelSource, RefineOptions, localize, open_sequence};
use lear_net::{BackboneEvent, ImageInput, NetConfig};
use lear_sim::{LidarConfig, M3edWriter, SimConfig, StandardCameraConfig, preset, simulate};
use lear_train::Arch;

#[test]
fn an_rgb_model_localises_the_rgb_camera_and_refuses_events() {
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let seq_dir = dir.path().join("seq");
    // 10 Hz: a frame on every GT pose.
    let camera = StandardCameraConfig { rate_hz: 10.0, ..StandardCameraConfig::default() };
    let config = SimConfig { seconds: 0.6, width: 192, height: 144, seed: 3, lidar: LidarConfig { columns: 256, beams: 32, ..LidarConfig::default() }, standard_camera: camera, ..SimConfig::default() };
    let mut writer = M3edWriter::create(&seq_dir, "sim_rgb", "test").unwrap().with_standard_camera(config.width, config.height);
    let seq = simulate(&preset("indoor", 3).unwrap(), &config, &mut writer, &mut |_| {}).unwrap();
    writer.finish(&seq).unwrap();

    let folder = dir.path().join("model");
    std::fs::create_dir_all(&folder).unwrap();
    let net = BackboneEvent::new(&NetConfig::tiny().with_image_input(ImageInput::Rgb), &device).unwrap();
    lear_net::save_evloc(&net, &folder.join("model.bpk")).unwrap();
    let card = ModelCard { crop_width: 64, crop_height: 48, iters: 2, ..ModelCard::default() };
    std::fs::write(folder.join("model.toml"), toml::to_string(&card).unwrap()).unwrap();
    let model = Model::load(&ModelSource::Path(folder.clone()), &device).unwrap();
    assert_eq!((model.arch, model.image(), model.sample_options().image), (Arch::I2dloc, ImageKind::Rgb, ImageKind::Rgb));

    let p = Perturbation { tx: 0.2, ty: -0.1, tz: 0.05, rx: 0.03, ry: -0.02, rz: 0.04 };
    let mut request = LocalizeRequest {
        sequence: seq_dir.clone(),
        name: None,
        camera: Camera::Left,
        init: InitPoses::Rows(vec![(2, p), (3, p)]),
        refine: RefineOptions { gt_flow: true, size: Some((96, 72)), ..RefineOptions::default() },
        keep_iterations_of: vec![],
    };
    let e = open_sequence(&request, &model).err().unwrap().to_string();
    assert!(e.contains("model.bpk") && e.contains("reads RGB frames") && e.contains("left camera's event frames") && e.contains("--input rgb"), "{e}");

    request.camera = Camera::Rgb;
    let frames = open_sequence(&request, &model).unwrap();
    // The network on the standard camera's frames, then Flow2Pose on the GT flow of the RGB
    // camera's own map and intrinsics: the chain of the RGB camera pins the pose.
    let output = localize(&model, &frames, &request, Path::new("rows"), &device, &mut |_, _, _| ControlFlow::Continue(())).unwrap();
    assert_eq!(output.frames.len(), 2);
    for f in &output.frames {
        let r = &f.refined.result;
        assert!(r.gt_pixels > 0 && r.epe.is_finite(), "frame {}: {r:?}", r.index);
    }
    request.refine.flow_source = lear_train::eval::FlowSource::GroundTruth;
    let output = localize(&model, &frames, &request, Path::new("rows"), &device, &mut |_, _, _| ControlFlow::Continue(())).unwrap();
    for f in &output.frames {
        let r = &f.refined.result;
        let e = r.refined.as_ref().expect("a pose from the GT flow");
        assert!(e.translation_cm < 3.0 && e.rotation_deg < 0.5, "frame {}: {e:?}", r.index);
        // The GT flow against itself: gain and correlation 1.
        assert!((r.flow_gain - 1.0).abs() < 1e-9 && (r.flow_correlation - 1.0).abs() < 1e-9, "{r:?}");
    }
    // A zero flow: gain 0, correlation 0 (no direction), its EPE the GT flow's length.
    request.refine.flow_source = lear_train::eval::FlowSource::Zero;
    let output = localize(&model, &frames, &request, Path::new("rows"), &device, &mut |_, _, _| ControlFlow::Continue(())).unwrap();
    for f in &output.frames {
        let r = &f.refined.result;
        assert_eq!((r.flow_gain, r.flow_correlation, r.epe), (0.0, 0.0, r.zero_flow_epe), "{r:?}");
    }

    // An event model is refused on the RGB camera.
    let event_folder = dir.path().join("event-model");
    std::fs::create_dir_all(&event_folder).unwrap();
    lear_net::save_evloc(&BackboneEvent::new(&NetConfig::tiny(), &device).unwrap(), &event_folder.join("model.bpk")).unwrap();
    std::fs::write(event_folder.join("model.toml"), toml::to_string(&card).unwrap()).unwrap();
    let event_model = Model::load(&ModelSource::Path(event_folder), &device).unwrap();
    assert_eq!(event_model.arch, Arch::Evloc);
    let e = open_sequence(&request, &event_model).err().unwrap().to_string();
    assert!(e.contains("reads event frames") && e.contains("rgb camera's RGB frames") && e.contains("--input events"), "{e}");
}
