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
