//! A simulated sequence with a standard camera, read back through the OVC RGB reader as a
//! recorded M3ED sequence would be.

use lear_data::m3ed_rgb::OvcRgb;
use lear_data::M3edFiles;
use lear_data::m3ed::PoseGt;
use lear_sim::{LidarConfig, M3edWriter, SimConfig, StandardCameraConfig, preset, simulate};

#[test]
fn simulated_frames_come_back_at_every_gt_time_with_their_calibration() {
    let dir = tempfile::tempdir().unwrap();
    // 20 Hz: every second frame falls on a 10 Hz GT time, as DSEC's RGB frames on its disparity.
    let camera = StandardCameraConfig { rate_hz: 20.0, ..StandardCameraConfig::default() };
    let config = SimConfig { seconds: 0.5, width: 96, height: 64, seed: 3, lidar: LidarConfig { columns: 128, beams: 16, ..LidarConfig::default() }, standard_camera: camera, ..SimConfig::default() };
    let mut writer = M3edWriter::create(dir.path(), "sim_rgb_3", "test").unwrap().with_standard_camera(config.width, config.height);
    let seq = simulate(&preset("indoor", 3).unwrap(), &config, &mut writer, &mut |_| {}).unwrap();
    writer.finish(&seq).unwrap();
    let files = M3edFiles::in_dir(dir.path()).unwrap();
    let rgb = OvcRgb::open(&files.data).unwrap().expect("the standard camera's frames");
    assert_eq!(rgb.len(), 11);
    assert_eq!(rgb.calib.resolution, (96, 64));
    assert_eq!(rgb.calib.left_from_cam.translation.vector.as_slice(), [0.06, 0.0, 0.0]);
    let gt = PoseGt::read(&files.pose_gt).unwrap();
    for &t in &gt.ts_us {
        let k = rgb.frame_at(t, 0).unwrap_or_else(|| panic!("no frame at the GT time {t} µs"));
        assert_eq!(k, (t / 50_000) as usize);
    }
    let frame = rgb.frame(4).unwrap();
    assert_eq!((frame.width, frame.height, frame.data.len()), (96, 64, 3 * 96 * 64));
    let (lo, hi) = frame.data.iter().fold((1.0f32, 0.0f32), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    assert!(lo >= 0.0 && hi <= 1.0 && hi - lo > 0.2, "a textured room: values {lo}..{hi}");
}

/// The RGB peer's sample: a frame whose image is the standard camera's (at the event camera's
/// place, so the local map is the same), ImageNet-normalised by the sample builder, which
/// refuses it as an event frame.
#[test]
fn an_rgb_frame_makes_an_imagenet_normalised_sample() {
    use lear_data::{Camera, EventFrameOptions, ImageKind, M3edFrames, M3edSequence, MapRange, SampleOptions, Targets, build_sample};
    use lear_depth::CropWindow;
    use lear_geom::Perturbation;
    let dir = tempfile::tempdir().unwrap();
    let camera = StandardCameraConfig { rate_hz: 20.0, baseline_m: 0.0, ..StandardCameraConfig::default() };
    let config = SimConfig { seconds: 0.5, width: 96, height: 64, seed: 5, lidar: LidarConfig { columns: 128, beams: 16, ..LidarConfig::default() }, standard_camera: camera, ..SimConfig::default() };
    let mut writer = M3edWriter::create(dir.path(), "sim_rgb_5", "test").unwrap().with_standard_camera(config.width, config.height);
    let seq = simulate(&preset("indoor", 5).unwrap(), &config, &mut writer, &mut |_| {}).unwrap();
    writer.finish(&seq).unwrap();
    let files = M3edFiles::in_dir(dir.path()).unwrap();
    let rgb = OvcRgb::open(&files.data).unwrap().unwrap();
    let full = EventFrameOptions { half_resolution: false, ..EventFrameOptions::default() };
    let frames = M3edFrames::new(M3edSequence::open(files, Camera::Left).unwrap(), MapRange::Indoor, full);
    let n = 2;
    let (mut frame, _) = frames.frame(n).unwrap();
    let image = rgb.frame(rgb.frame_at(frames.sequence.poses.ts_us[n], 0).unwrap()).unwrap();
    frame.event_frame = lear_events::Frame { channels: 3, height: image.height, width: image.width, data: image.data.clone() };
    let (w, h) = (frame.camera.width, frame.camera.height);
    let crop = CropWindow::centre_test(w, h, 64, 48).unwrap();
    let p = Perturbation { tx: 0.05, ty: 0.0, tz: 0.0, rx: 0.0, ry: 0.01, rz: 0.0 };
    let opts = SampleOptions { crop_width: 64, crop_height: 48, image: ImageKind::Rgb, ..SampleOptions::default() };
    let s = build_sample(&frame, &p, crop, &opts, Targets::Training).unwrap();
    assert_eq!((s.event_input.channels, s.event_input.height, s.event_input.width), (3, 48, 64));
    // Input pixel (row 5, col 7) of green is the image's at the crop offset plus that:
    // (v − 0.456) / 0.224.
    let (row, col) = (crop.row_off + 5, crop.col_off + 7);
    let v = image.data[w * h + row * w + col];
    assert!((s.event_input.data[48 * 64 + 5 * 64 + 7] - (v - 0.456) / 0.224).abs() < 1e-6);
    assert!(s.gt.is_some() && s.depth_input.data.iter().any(|&d| d > 0.0));
    let e = build_sample(&frame, &p, crop, &SampleOptions { image: ImageKind::Events, ..opts }, Targets::None).unwrap_err().to_string();
    assert!(e.contains("event frame is 3×64×96") && e.contains("expects 2×64×96"), "{e}");
}
