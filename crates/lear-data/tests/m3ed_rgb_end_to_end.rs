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

/// The RGB camera as a frame source of its own (`lear prepare m3ed --camera rgb`): its frames
/// are the standard camera's at the GT times, at half size with the intrinsics halved, its
/// local maps in its own frame; prepared, opened as a dataset and loaded with the colour jitter.
#[test]
fn the_rgb_camera_prepares_and_loads_as_its_own_dataset() {
    use lear_data::augment::AugmentOptions;
    use lear_data::{
        Camera, Dataset, DatasetDescription, Draw, EventFrameOptions, ImageKind, Loader, LoaderConfig, M3edFrames, M3edSequence, MapRange,
        PrepareOptions, PreparedSequence, SampleOptions, SequenceSplit, Split, Targets, build_sample, prepare_m3ed,
    };
    use lear_depth::CropWindow;
    use lear_geom::{Perturbation, PerturbationRange};
    let dir = tempfile::tempdir().unwrap();
    let camera = StandardCameraConfig { rate_hz: 10.0, ..StandardCameraConfig::default() };
    let config = SimConfig { seconds: 0.6, width: 96, height: 64, seed: 4, lidar: LidarConfig { columns: 128, beams: 16, ..LidarConfig::default() }, standard_camera: camera, ..SimConfig::default() };
    let mut writer = M3edWriter::create(dir.path(), "sim_rgb_4", "test").unwrap().with_standard_camera(config.width, config.height);
    let seq = simulate(&preset("indoor", 4).unwrap(), &config, &mut writer, &mut |_| {}).unwrap();
    writer.finish(&seq).unwrap();
    let files = M3edFiles::in_dir(dir.path()).unwrap();
    let open = |camera| M3edFrames::new(M3edSequence::open(files.clone(), camera).unwrap(), MapRange::Indoor, EventFrameOptions::default());
    let (left, rgb_frames) = (open(Camera::Left), open(Camera::Rgb));
    let ovc = OvcRgb::open(&files.data).unwrap().unwrap();
    let [fx, fy, cx, cy] = ovc.calib.intrinsics;
    let n = 3;
    let (frame, stats) = lear_data::FrameSource::frame(&rgb_frames, n).unwrap();
    assert_eq!((stats.window_events, stats.filtered_events), (0, 0));
    // Half size, intrinsics halved (§7.3).
    let c = frame.camera;
    assert_eq!((c.width, c.height, c.fx, c.fy, c.cx, c.cy), (48, 32, fx / 2.0, fy / 2.0, cx / 2.0, cy / 2.0));
    assert_eq!((frame.event_frame.channels, frame.event_frame.height, frame.event_frame.width), (3, 32, 48));
    // Pixel (row 5, col 7) of blue is the mean of the 2×2 block of bytes at (10..12, 14..16).
    let bytes: Vec<u8> = {
        let f = lear_h5::H5File::open(&files.data).unwrap();
        f.read_rows("/ovc/rgb/data", n, n + 1).unwrap()
    };
    let byte = |r: usize, col: usize, ch: usize| f32::from(bytes[(r * 96 + col) * 3 + ch]) / 255.0;
    let want = (byte(10, 14, 2) + byte(10, 15, 2) + byte(11, 14, 2) + byte(11, 15, 2)) * 0.25;
    assert!((frame.event_frame.data[2 * 32 * 48 + 5 * 48 + 7] - want).abs() < 1e-6);
    // The same map points as the left camera's, moved into the RGB camera 6 cm to its right.
    let (left_frame, _) = left.frame(n).unwrap();
    assert_eq!(frame.points.len(), left_frame.points.len());
    for (p_rgb, p_left) in frame.points.iter().zip(&left_frame.points) {
        assert!((p_rgb.x - (p_left.x - 0.06)).abs() < 1e-5 && (p_rgb.y - p_left.y).abs() < 1e-5 && (p_rgb.z - p_left.z).abs() < 1e-5);
    }
    // The sample: ImageNet-normalised, the crop's principal point.
    let crop = CropWindow::centre_test(48, 32, 40, 24).unwrap();
    let opts = SampleOptions { crop_width: 40, crop_height: 24, image: ImageKind::Rgb, ..SampleOptions::default() };
    let s = build_sample(&frame, &Perturbation { tx: 0.05, ty: 0.0, tz: 0.0, rx: 0.0, ry: 0.01, rz: 0.0 }, crop, &opts, Targets::Training).unwrap();
    let (row, col) = (crop.row_off + 5, crop.col_off + 7);
    assert!((s.event_input.data[2 * 24 * 40 + 5 * 40 + 7] - (frame.event_frame.data[2 * 32 * 48 + row * 48 + col] - 0.406) / 0.225).abs() < 1e-6);
    assert_eq!((s.camera.cx, s.camera.cy), (cx / 2.0 - crop.col_off as f64, cy / 2.0 - crop.row_off as f64));
    // LEAR's GT edges on RGB are gated by the intensity edges, which mark some pixels, not all.
    let intensity = lear_data::rgb::intensity_edge_mask(&frame.event_frame.data, 48, 32);
    let marked = intensity.data.iter().filter(|&&e| e).count();
    assert!(marked > 48 && marked < 32 * 48 * 9 / 10, "{marked} intensity-edge pixels of {}", 32 * 48);
    let edges = s.gt.as_ref().unwrap().edge_mask.data.iter().filter(|&&e| e).count();
    assert!(edges > 0 && edges < 24 * 40, "{edges} GT edge pixels");

    // Prepared as `<seq>_rgb.h5`, read back as built.
    let out = dir.path().join("prepared");
    let popts = PrepareOptions { camera: Camera::Rgb, range: MapRange::Indoor, events: EventFrameOptions::default(), threads: 1 };
    prepare_m3ed(&files, &out, &popts, &|_, _| {}).unwrap();
    let prepared = PreparedSequence::open(&out.join("sim_rgb_4_rgb.h5")).unwrap();
    assert_eq!((prepared.meta.camera, prepared.meta.window_us, prepared.len()), (Camera::Rgb, 0, 5));
    let k = prepared.index.iter().position(|&i| i == n).unwrap();
    assert_eq!(prepared.frame(k).unwrap(), frame);

    // A dataset of RGB frames; training samples are jittered (brightness, contrast, saturation).
    let description = DatasetDescription::all_in_camera(&out, SequenceSplit::Train, Camera::Rgb).unwrap();
    let dataset = Dataset::open_images(&out, description, ImageKind::Rgb).unwrap();
    let load = |augment: AugmentOptions| -> Vec<_> {
        let draw = Draw::Train { perturbation: PerturbationRange::default(), ramp: None, augment };
        let config = LoaderConfig { batch_size: 2, seed: 1, epoch: 0, workers: 1, prefetch: 1, sample: opts, targets: Targets::None, draw };
        Loader::new(&dataset, dataset.frames(Split::Train), config).unwrap().flat_map(|b| b.unwrap()).collect()
    };
    let no_jitter = AugmentOptions { color_jitter: lear_data::rgb::ColorJitter { brightness: 0.0, contrast: 0.0, saturation: 0.0 }, ..AugmentOptions::default() };
    let (jittered, plain) = (load(AugmentOptions::default()), load(no_jitter));
    assert_eq!(jittered.len(), dataset.frames(Split::Train).len());
    for (a, b) in jittered.iter().zip(&plain) {
        assert_eq!((a.event_input.channels, a.perturbation), (3, b.perturbation), "the jitter leaves the geometric draws alone");
        assert_ne!(a.event_input.data, b.event_input.data);
    }
    // The event camera's dataset in the same folder is missing: named.
    let e = Dataset::open(&out, DatasetDescription::all_in_camera(&out, SequenceSplit::Train, Camera::Rgb).unwrap()).err().unwrap().to_string();
    assert!(e.contains("sim_rgb_4_left.h5"), "{e}");
    // A sequence without an RGB camera is refused with its file named.
    let plain_dir = tempfile::tempdir().unwrap();
    let no_camera = SimConfig { standard_camera: StandardCameraConfig::default(), ..config.clone() };
    let mut writer = M3edWriter::create(plain_dir.path(), "sim_plain", "test").unwrap();
    let seq = simulate(&preset("indoor", 4).unwrap(), &no_camera, &mut writer, &mut |_| {}).unwrap();
    writer.finish(&seq).unwrap();
    let e = M3edSequence::open(M3edFiles::in_dir(plain_dir.path()).unwrap(), Camera::Rgb).err().unwrap().to_string();
    assert!(e.contains("sim_plain_data.h5") && e.contains("/ovc/rgb/data"), "{e}");
}
