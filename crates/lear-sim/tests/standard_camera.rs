//! The standard camera beside the event camera: its frames agree with the event stream, and
//! the M3ED writer stores them as M3ED's OVC RGB camera (`/ovc/rgb`).

use lear_h5::{Compression, DType, H5File};
use lear_sim::sequence::SamplingConfig;
use lear_sim::{EsimConfig, EventSink, M3edWriter, SimConfig, SimEvent, StandardCameraConfig, log_frame, preset, simulate};
use nalgebra::Isometry3;

mod common;

fn tiny(standard_camera: StandardCameraConfig) -> SimConfig {
    SimConfig { standard_camera, ..common::tiny() }
}

/// The events and the standard camera's frames.
#[derive(Default)]
struct Both {
    events: Vec<SimEvent>,
    frames: Vec<(i64, Vec<u8>)>,
}
impl EventSink for Both {
    fn push(&mut self, events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        self.events.extend_from_slice(events);
        Ok(())
    }
    fn push_standard_frame(&mut self, t_us: i64, rgb: &[u8]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        self.frames.push((t_us, rgb.to_vec()));
        Ok(())
    }
}

/// ESIM keeps every pixel's log intensity within one contrast threshold C of its reference, and
/// each event moves the reference by C; so between two frames of a camera at the event camera's
/// place, without noise, blur or refractory period, and with renders every millisecond, the
/// change of log intensity and C times the events' polarity sum differ by less than 2C (plus the
/// frames' 8-bit rounding), and by much less on average.
#[test]
fn log_intensity_changes_between_frames_match_the_events_polarity_sums() {
    let c = 0.25;
    let camera = StandardCameraConfig { rate_hz: 25.0, exposure_us: 1, exposure_samples: 1, full_well_photons: 0.0, read_noise: 0.0, baseline_m: 0.0, ..StandardCameraConfig::default() };
    // Renders every millisecond, so ESIM's linear interpolation between renders stays close to
    // the intensity the standard camera sees at its own times.
    let sampling = SamplingConfig { min_rate_hz: 1000.0, max_rate_hz: 1000.0, ..SamplingConfig::default() };
    let config = SimConfig { esim: EsimConfig { contrast_on: c, contrast_off: c, contrast_sigma: 0.0, refractory_us: 0, ..EsimConfig::default() }, sampling, ..tiny(camera) };
    let mut sink = Both::default();
    let seq = simulate(&preset("indoor", 4).unwrap(), &config, &mut sink, &mut |_| {}).unwrap();
    assert_eq!(seq.rig.left_from_standard, Some(Isometry3::identity()));
    let times: Vec<i64> = sink.frames.iter().map(|f| f.0).collect();
    assert_eq!(times, [0, 40_000, 80_000, 120_000, 160_000, 200_000, 240_000, 280_000, 320_000, 360_000, 400_000]);
    let (w, h) = (config.width, config.height);
    let grey = |rgb: &[u8]| -> Vec<f32> { rgb.chunks(3).map(|p| f32::from(p[0]) / 255.0).collect() };
    let (mut checked, mut moving, mut total_error) = (0usize, 0usize, 0.0f64);
    for pair in sink.frames.windows(2) {
        let ((t1, f1), (t2, f2)) = (&pair[0], &pair[1]);
        let (i1, i2) = (grey(f1), grey(f2));
        assert!(f1.chunks(3).all(|p| p[0] == p[1] && p[1] == p[2]), "grey scene, equal channels");
        let (l1, l2) = (log_frame(&i1, config.esim.log_eps), log_frame(&i2, config.esim.log_eps));
        let mut net = vec![0.0f64; w * h];
        for e in sink.events.iter().filter(|e| e.t_us > *t1 && e.t_us <= *t2) {
            net[e.y as usize * w + e.x as usize] += if e.on { c } else { -c };
        }
        for p in 0..w * h {
            // 8-bit rounding moves ln(I) by at most 0.5/255/I: 0.014 per frame above I = 0.15.
            if i1[p] < 0.15 || i2[p] < 0.15 {
                continue;
            }
            let error = (f64::from(l2[p] - l1[p]) - net[p]).abs();
            assert!(error < 2.0 * c + 0.03, "pixel {p} between {t1} and {t2} µs: Δlog {} vs events {}", l2[p] - l1[p], net[p]);
            checked += 1;
            moving += usize::from(net[p].abs() >= 2.0 * c);
            total_error += error;
        }
    }
    assert!(checked > 50_000 && moving > 2_000, "{checked} pixels checked, {moving} with two or more net events");
    let mean = total_error / checked as f64;
    println!("{checked} pixels, {moving} with two or more net events, mean |Δlog − C·Σp| = {mean:.4}");
    assert!(mean < 0.4 * c, "mean |Δlog − C·Σp| = {mean}");
}

#[test]
fn the_writer_stores_the_frames_as_m3eds_ovc_rgb_camera() {
    let camera = StandardCameraConfig { rate_hz: 25.0, baseline_m: 0.05, ..StandardCameraConfig::default() };
    let config = tiny(camera);
    let scene = preset("indoor", 2).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut writer = M3edWriter::create(dir.path(), "sim_rgb", "test").unwrap().with_standard_camera(config.width, config.height);
    let seq = simulate(&scene, &config, &mut writer, &mut |_| {}).unwrap();
    let paths = writer.finish(&seq).unwrap();
    let mut sink = Both::default();
    simulate(&scene, &config, &mut sink, &mut |_| {}).unwrap();

    let f = H5File::open(&paths.data).unwrap();
    let (w, h, m) = (config.width, config.height, sink.frames.len());
    assert_eq!(m, 11);
    assert_eq!(f.shape("/ovc/rgb/data").unwrap(), [m, h, w, 3]);
    assert_eq!(f.dtype("/ovc/rgb/data").unwrap(), DType::UInt(1));
    assert_eq!(f.chunk_shape("/ovc/rgb/data").unwrap(), Some(vec![1, h, w, 3]));
    assert_eq!(f.compression("/ovc/rgb/data").unwrap(), [Compression::Lzf]);
    let stored: Vec<u8> = f.read_rows("/ovc/rgb/data", 3, 4).unwrap();
    assert_eq!(stored, sink.frames[3].1, "the frames pushed, byte for byte");
    let ts: Vec<i64> = f.read_1d("/ovc/ts").unwrap();
    assert_eq!(ts, sink.frames.iter().map(|f| f.0).collect::<Vec<_>>());
    // The first left event at or after each frame time (searchsorted left on `t`).
    let t: Vec<i64> = f.read_1d("/prophesee/left/t").unwrap();
    let index: Vec<u64> = f.read_1d("/ovc/ts_map_prophesee_left_t").unwrap();
    assert_eq!(index, ts.iter().map(|&s| t.partition_point(|&e| e < s) as u64).collect::<Vec<_>>());
    assert!(index.windows(2).all(|p| p[0] < p[1]) && *index.last().unwrap() as usize <= t.len());
    let to_left: Vec<f64> = f.read_nd_shape("/ovc/rgb/calib/T_to_prophesee_left", &[4, 4]).unwrap();
    assert_eq!((to_left[3], to_left[7], to_left[11]), (0.05, 0.0, 0.0));
    let left: Vec<f64> = f.read_1d("/prophesee/left/calib/intrinsics").unwrap();
    assert_eq!(f.read_1d::<f64>("/ovc/rgb/calib/intrinsics").unwrap(), left);
    assert_eq!(f.read_1d::<i64>("/ovc/rgb/calib/resolution").unwrap(), [w as i64, h as i64]);
    // Consecutive frames differ (the camera moves, and each has its own noise).
    assert_ne!(sink.frames[1].1, sink.frames[2].1);
}

#[test]
fn a_sink_without_frames_refuses_a_standard_camera_run() {
    struct EventsOnly;
    impl EventSink for EventsOnly {
        fn push(&mut self, _events: &[SimEvent]) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
            Ok(())
        }
    }
    let config = SimConfig { seconds: 0.1, ..tiny(StandardCameraConfig { rate_hz: 25.0, ..StandardCameraConfig::default() }) };
    let e = simulate(&preset("indoor", 1).unwrap(), &config, &mut EventsOnly, &mut |_| {}).unwrap_err();
    let chain = format!("{e}: {}", std::error::Error::source(&e).map(|s| s.to_string()).unwrap_or_default());
    assert!(chain.contains("no standard-camera frames"), "{chain}");
    let bad = SimConfig { standard_camera: StandardCameraConfig { rate_hz: 25.0, exposure_us: 100_000, ..StandardCameraConfig::default() }, ..config };
    let e = simulate(&preset("indoor", 1).unwrap(), &bad, &mut EventsOnly, &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("standard_camera.exposure_us"), "{e}");
}
