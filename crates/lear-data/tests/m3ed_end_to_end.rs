//! End to end on a sequence from the simulator, through the same readers as real M3ED files:
//! simulate → prepare → open the dataset → load → sample, and the failure cases of bad input.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use lear_data::description::{DatasetDescription, SequenceEntry, SequenceSplit};
use lear_data::prepare::prepare_m3ed;
use lear_data::prepared::write_part;
use lear_data::{
    Camera, Dataset, Draw, EventFrameOptions, Loader, LoaderConfig, M3edFiles, M3edFrames, M3edSequence, MapRange, PrepareOptions, PreparedSequence,
    SampleOptions, Split, Targets, build_sample,
};
use lear_depth::CropWindow;
use lear_geom::{Perturbation, PerturbationRange};
use lear_sim::{LidarConfig, M3edWriter, SimConfig, preset, simulate};

const SEQ: &str = "sim_indoor_7";

fn config() -> SimConfig {
    SimConfig {
        seconds: 0.6,
        width: 192,
        height: 144,
        seed: 7,
        lidar: LidarConfig { columns: 256, beams: 32, ..LidarConfig::default() },
        ..SimConfig::default()
    }
}

/// Writes the test sequence into `dir` (M3ED layout).
fn simulate_into(dir: &Path) -> M3edFiles {
    let scene = preset("indoor", 7).expect("preset");
    let mut writer = M3edWriter::create(dir, SEQ, "lear-data test").expect("writer");
    let seq = simulate(&scene, &config(), &mut writer, &mut |_| {}).expect("simulate");
    writer.finish(&seq).expect("finish");
    M3edFiles::in_dir(dir).expect("files")
}

fn opts() -> PrepareOptions {
    PrepareOptions { camera: Camera::Left, range: MapRange::Indoor, events: EventFrameOptions::default(), threads: 2 }
}

fn sample_opts() -> SampleOptions {
    SampleOptions { crop_width: 80, crop_height: 64, ..SampleOptions::default() }
}

/// The GT flow moves every flow pixel of the perturbed (initial-view) projection onto the GT
/// projection of a point that lands there: for each pixel with a flow, some local-map point
/// projects to exactly that initial-view pixel and to exactly the pixel the flow points at in
/// the GT view (tolerance 0 px: the official flow is an integer pixel difference, §4.5), and
/// most of the depth input carries a flow.
#[test]
fn gt_flow_moves_depth_pixels_onto_the_gt_projection() {
    let dir = tempfile::tempdir().unwrap();
    let files = simulate_into(dir.path());
    let frames = M3edFrames::new(M3edSequence::open(files, Camera::Left).unwrap(), MapRange::Indoor, EventFrameOptions::default());
    let (frame, stats) = frames.frame(3).expect("frame 3");
    assert!(stats.filtered_events > 0 && frame.points.len() > 100, "{stats:?}, {} points", frame.points.len());
    let p = Perturbation { tx: 0.12, ty: -0.08, tz: 0.03, rx: 0.02, ry: -0.03, rz: 0.04 };
    let (w, h) = (frame.camera.width, frame.camera.height);
    let crop = CropWindow::centre_test(w, h, w, h).unwrap(); // uncropped, to compare whole images
    let s = build_sample(&frame, &p, crop, &sample_opts(), Targets::Training).expect("sample");
    let gt = s.gt.as_ref().unwrap();

    let init_from_gt = p.init_from_gt();
    let mut targets: HashMap<(usize, usize), Vec<(usize, usize)>> = HashMap::new();
    for q in &frame.points {
        let q = q.cast::<f64>();
        if let (Some((a, _)), Some((b, _))) = (frame.camera.project_to_pixel(&(init_from_gt * q)), frame.camera.project_to_pixel(&q)) {
            targets.entry((a.row, a.col)).or_default().push((b.row, b.col));
        }
    }
    let mut with_flow = 0;
    for row in 0..h {
        for col in 0..w {
            let [du, dv] = gt.flow[(row, col)];
            if du == 0.0 && dv == 0.0 {
                continue;
            }
            with_flow += 1;
            let to = ((row as f32 + dv) as usize, (col as f32 + du) as usize);
            let hits = targets.get(&(row, col)).expect("a point projects to every flow pixel");
            assert!(hits.contains(&to), "pixel ({row}, {col}): flow to {to:?}, points go to {hits:?}");
            assert!(s.depth_input[(row, col)] > 0.0, "flow at ({row}, {col}) without depth input");
        }
    }
    let depth_pixels = s.depth_input.data.iter().filter(|&&d| d > 0.0).count();
    assert_eq!(with_flow, gt.flow_owners);
    assert!(with_flow as f64 > 0.5 * depth_pixels as f64, "{with_flow} flow pixels of {depth_pixels} depth pixels");
    assert!(gt.edge_mask.data.iter().any(|&e| e), "no GT edge pixel");

    // NaN or ∞ is stopped where it enters, with the sequence and the frame named.
    let named = |e: lear_data::DataError, what: &str| {
        let e = e.to_string();
        assert!(e.contains(SEQ) && e.contains("frame 3") && e.contains(what), "{e}");
    };
    let mut bad = frame.clone();
    bad.event_frame.data[10] = f32::INFINITY;
    named(build_sample(&bad, &p, crop, &sample_opts(), Targets::Training).unwrap_err(), "event frame has 1 values that are not finite");
    let mut bad = frame.clone();
    bad.points[5].y = f32::NAN;
    named(build_sample(&bad, &p, crop, &sample_opts(), Targets::None).unwrap_err(), "point 5 is not finite");
    let nan_pose = Perturbation { rx: f64::NAN, ..p };
    named(build_sample(&frame, &nan_pose, crop, &sample_opts(), Targets::None).unwrap_err(), "perturbation");
}

/// prepare → dataset → loader: the prepared frames equal freshly built ones, splits follow the
/// description, batches come in order and are the same with one or two workers.
#[test]
fn prepare_load_and_sample() {
    let src = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let files = simulate_into(src.path());
    let report = prepare_m3ed(&files, out.path(), &opts(), &|_, _| {}).expect("prepare");
    assert_eq!(report.frames + report.skipped.len(), 5, "{report:?}"); // GT poses 1..=N−2, N = 7
    assert!(report.skipped.is_empty(), "{:?}", report.skipped);
    let prepared = PreparedSequence::open(&report.out).unwrap();
    assert_eq!(prepared.index, vec![1, 2, 3, 4, 5]);
    let frames = M3edFrames::new(M3edSequence::open(files.clone(), Camera::Left).unwrap(), MapRange::Indoor, EventFrameOptions::default());
    assert_eq!(prepared.frame(2).unwrap(), frames.frame(3).unwrap().0);

    // Rerun: the file is complete, nothing is rebuilt.
    let again = prepare_m3ed(&files, out.path(), &opts(), &|_, _| {}).unwrap();
    assert!(again.already_done && again.built == 0);

    let description = DatasetDescription {
        name: "t".into(),
        val_fraction: 0.0,
        sequences: vec![SequenceEntry { name: SEQ.into(), split: SequenceSplit::Temporal, margins: [0, 2], right_camera: false }],
    };
    let dataset = Dataset::open(out.path(), description).unwrap();
    // 7 poses, official frames i = 0..=4 (frame n = i + 1), margins (0, 2): i in 1..=4 kept;
    // temporal: i / (7 − 2) > 0.7 ⇔ i = 4 tests.
    assert_eq!((dataset.train.len(), dataset.val.len(), dataset.test.len()), (3, 0, 1));
    let with_val = DatasetDescription { val_fraction: 0.34, ..dataset.description.clone() };
    let d2 = Dataset::open(out.path(), with_val).unwrap();
    assert_eq!((d2.train.len(), d2.val.len(), d2.test.len()), (2, 1, 1));
    assert!(d2.val.iter().all(|v| !d2.test.contains(v) && !d2.train.contains(v)));
    let load = |workers: usize| -> Vec<Vec<lear_data::Sample>> {
        let config = LoaderConfig {
            batch_size: 2,
            seed: 3,
            epoch: 1,
            workers,
            prefetch: 2,
            sample: sample_opts(),
            targets: Targets::Training,
            draw: Draw::Train { perturbation: PerturbationRange::default(), ramp: None, augment: Default::default() },
        };
        Loader::new(&dataset, dataset.frames(Split::Train), config).unwrap().map(|b| b.unwrap()).collect()
    };
    // Test samples take the rows of the sequence's init-pose CSV, in order, and the centre crop.
    let range = PerturbationRange::default();
    let csvs = tempfile::tempdir().unwrap();
    let written = lear_data::init_poses::write_test_csvs(&dataset, &range, 9, csvs.path()).unwrap();
    assert_eq!(written.len(), 1);
    let init_poses = lear_data::init_poses::read_test_csvs(&dataset, &range, csvs.path()).unwrap();
    let eval_config = || LoaderConfig {
        batch_size: 4,
        seed: 0,
        epoch: 0,
        workers: 1,
        prefetch: 1,
        sample: sample_opts(),
        targets: Targets::None,
        draw: Draw::Eval { init_poses: init_poses.clone(), fallback: PerturbationRange::default() },
    };
    let eval = eval_config();
    let test: Vec<_> = Loader::new(&dataset, dataset.frames(Split::Test), eval).unwrap().flat_map(|b| b.unwrap()).collect();
    assert_eq!(test.len(), 1);
    assert_eq!(test[0].perturbation, init_poses[SEQ][0]);
    assert!(test[0].gt.is_none());
    let (cw, ch) = (test[0].full_camera.width, test[0].full_camera.height);
    assert_eq!((test[0].crop.row_off, test[0].crop.col_off), ((ch - 64) / 2, (cw - 80) / 2));
    // A subset of a test split still takes each frame's own CSV row.
    let all_test = DatasetDescription {
        sequences: vec![SequenceEntry { name: SEQ.into(), split: SequenceSplit::Test, margins: [0, 0], right_camera: false }],
        ..dataset.description.clone()
    };
    let d3 = Dataset::open(out.path(), all_test).unwrap();
    assert_eq!(d3.test.len(), 4);
    let csv3 = tempfile::tempdir().unwrap();
    lear_data::init_poses::write_test_csvs(&d3, &range, 5, csv3.path()).unwrap();
    let rows3 = lear_data::init_poses::read_test_csvs(&d3, &range, csv3.path()).unwrap();
    let subset = [d3.test[2]];
    let eval3 = LoaderConfig { draw: Draw::Eval { init_poses: rows3.clone(), fallback: range }, ..eval_config() };
    let got: Vec<_> = Loader::new(&d3, &subset, eval3).unwrap().flat_map(|b| b.unwrap()).collect();
    assert_eq!(got[0].perturbation, rows3[SEQ][2]);
    let one = load(1);
    assert_eq!(one.iter().map(Vec::len).collect::<Vec<_>>(), vec![2, 1]);
    assert_eq!(one, load(2), "batches depend on the worker count");
    // A loader started at batch 1 yields exactly the epoch's batches from there on.
    let train_config = LoaderConfig {
        batch_size: 2,
        seed: 3,
        epoch: 1,
        workers: 2,
        prefetch: 2,
        sample: sample_opts(),
        targets: Targets::Training,
        draw: Draw::Train { perturbation: PerturbationRange::default(), ramp: None, augment: Default::default() },
    };
    // A ramp from zero: the first batch of epoch 0 is unperturbed; past the ramp (epoch 1,
    // batches 2 and 3 of the run) the draws are the rampless loader's.
    let ramp = Some(lear_data::PerturbationRamp { start: PerturbationRange { max_r_deg: 0.0, max_t: 0.0 }, steps: 2 });
    let ramped = |epoch: u64| -> Vec<lear_data::Sample> {
        let draw = Draw::Train { perturbation: PerturbationRange::default(), ramp, augment: Default::default() };
        Loader::new(&dataset, dataset.frames(Split::Train), LoaderConfig { epoch, draw, ..train_config.clone() }).unwrap().flat_map(|b| b.unwrap()).collect()
    };
    let first = ramped(0);
    assert!(first[..2].iter().all(|s| s.perturbation == lear_geom::Perturbation { tx: 0.0, ty: 0.0, tz: 0.0, rx: 0.0, ry: 0.0, rz: 0.0 }), "{:?}", first[0].perturbation);
    assert!(first[2].perturbation.rx != 0.0, "batch 1 draws from half the range");
    assert_eq!(ramped(1), one.iter().flatten().cloned().collect::<Vec<_>>(), "past the ramp the draws are unchanged");
    let tail = Loader::starting_at(&dataset, dataset.frames(Split::Train), train_config, 1).unwrap();
    assert_eq!(tail.len(), 1);
    assert_eq!(tail.map(|b| b.unwrap()).collect::<Vec<_>>(), one[1..].to_vec());
    for s in one.iter().flatten() {
        assert_eq!((s.event_input.width, s.event_input.height, s.depth_input.width), (80, 64, 80));
        assert!(s.event_input.data.iter().all(|v| (0.0..=1.0).contains(v)));
    }
}

/// A rerun after an interrupted one (finished frame files, a half-written temporary left behind)
/// builds only the rest and packs a file byte-identical to an uninterrupted run's.
#[test]
fn resumed_prepare_gives_the_same_file() {
    let src = tempfile::tempdir().unwrap();
    let files = simulate_into(src.path());
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let full = prepare_m3ed(&files, a.path(), &opts(), &|_, _| {}).unwrap();

    let parts = b.path().join(format!("{SEQ}_left.parts"));
    std::fs::create_dir_all(&parts).unwrap();
    let frames = M3edFrames::new(M3edSequence::open(files.clone(), Camera::Left).unwrap(), MapRange::Indoor, EventFrameOptions::default());
    for n in [2, 5] {
        let (f, st) = frames.frame(n).unwrap();
        write_part(&parts.join(format!("frame_{n:05}.h5")), &f, st.window_events, st.filtered_events).unwrap();
    }
    // What a kill in the middle of writing frame 3 leaves (lear-io's part name).
    std::fs::write(lear_io::part_path(&parts.join("frame_00003.h5")), b"half a file").unwrap();
    let resumed = prepare_m3ed(&files, b.path(), &opts(), &|_, _| {}).unwrap();
    assert_eq!(resumed.built, 3);
    assert!(std::fs::read_dir(b.path()).unwrap().all(|e| !lear_io::is_part(&e.unwrap().path())), "a part is left");
    assert!(!parts.exists(), "the parts folder is removed after packing");
    let bytes = |p: &PathBuf| std::fs::read(p).unwrap();
    assert_eq!(bytes(&full.out), bytes(&resumed.out), "resumed file differs from the uninterrupted one");
}

/// Bad input: a clear message naming the file (and the frame), never a panic.
#[test]
fn bad_input_is_named() {
    let src = tempfile::tempdir().unwrap();
    let files = simulate_into(src.path());

    // A pose file longer than the event stream: those frames are skipped and listed, the
    // others are prepared.
    {
        let f = lear_h5::H5File::open(&files.pose_gt).unwrap();
        let mut ts: Vec<i64> = f.read_1d("/ts").unwrap();
        let mut idx: Vec<u64> = f.read_1d("/ts_map_prophesee_left").unwrap();
        let mut ln: Vec<f64> = f.read_nd_shape("/Ln_T_L0", &[ts.len(), 4, 4]).unwrap();
        let mut cn: Vec<f64> = f.read_nd_shape("/Cn_T_C0", &[ts.len(), 4, 4]).unwrap();
        drop(f);
        let n_events = lear_events::h5_layout::H5EventReader::open(&files.data, None).unwrap().len() as u64;
        for extra in 1..=3i64 {
            ts.push(ts.last().unwrap() + 100_000 * extra);
            idx.push(n_events);
            ln.extend_from_within(ln.len() - 16..);
            cn.extend_from_within(cn.len() - 16..);
        }
        let k = ts.len();
        std::fs::remove_file(&files.pose_gt).unwrap();
        let f = lear_h5::H5File::create(&files.pose_gt).unwrap();
        let none = lear_h5::DatasetOptions::default();
        f.write_1d("/ts", &ts, &none).unwrap();
        f.write_1d("/ts_map_prophesee_left", &idx, &none).unwrap();
        f.write_nd("/Ln_T_L0", &[k, 4, 4], &ln, &none).unwrap();
        f.write_nd("/Cn_T_C0", &[k, 4, 4], &cn, &none).unwrap();
        f.close().unwrap();
        let out = tempfile::tempdir().unwrap();
        let r = prepare_m3ed(&files, out.path(), &opts(), &|_, _| {}).unwrap();
        // Pose 6 (t = 0.6 s, the simulation's end) has no event at or after it either.
        assert_eq!(r.skipped.iter().map(|s| s.0).collect::<Vec<_>>(), vec![6, 7, 8], "{:?}", r.skipped);
        assert!(r.skipped[0].1.contains("pose_gt.h5") && r.skipped[0].1.contains("longer than the event stream"), "{}", r.skipped[0].1);
        assert_eq!(r.frames, 5);
        assert_eq!(PreparedSequence::open(&r.out).unwrap().skipped.len(), 3);
    }

    // A frame whose window holds no events (GT pose 0: nothing happens before t = 0).
    let frames = M3edFrames::new(M3edSequence::open(files.clone(), Camera::Left).unwrap(), MapRange::Indoor, EventFrameOptions::default());
    let e = frames.frame(0).unwrap_err().to_string();
    assert!(e.contains("data.h5") && e.contains("frame 0") && e.contains("no events"), "{e}");

    // A missing pose file.
    let moved = files.pose_gt.with_extension("moved");
    std::fs::rename(&files.pose_gt, &moved).unwrap();
    let e = M3edFiles::named(src.path(), SEQ).unwrap_err().to_string();
    assert!(e.contains("pose_gt.h5") && e.contains("missing"), "{e}");
    std::fs::rename(&moved, &files.pose_gt).unwrap();

    // A truncated data file.
    let bytes = std::fs::read(&files.data).unwrap();
    let truncated = src.path().join("trunc");
    std::fs::create_dir_all(&truncated).unwrap();
    for (from, name) in [(&files.pose_gt, "pose_gt.h5"), (&files.global_map, "global.pcd")] {
        std::fs::copy(from, truncated.join(format!("{SEQ}_{name}"))).unwrap();
    }
    std::fs::write(truncated.join(format!("{SEQ}_data.h5")), &bytes[..bytes.len() / 3]).unwrap();
    let t = M3edFiles::in_dir(&truncated).unwrap();
    let e = M3edSequence::open(t, Camera::Left).err().expect("truncated file fails").to_string();
    assert!(e.contains("data.h5"), "{e}");

    // A map of NaNs only: named; a map with some NaNs: they are dropped and counted.
    let text = "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\nnan 0 0\n1 nan 2\n";
    let nan_dir = src.path().join("nan");
    std::fs::create_dir_all(&nan_dir).unwrap();
    std::fs::copy(&files.data, nan_dir.join(format!("{SEQ}_data.h5"))).unwrap();
    std::fs::copy(&files.pose_gt, nan_dir.join(format!("{SEQ}_pose_gt.h5"))).unwrap();
    std::fs::write(nan_dir.join(format!("{SEQ}_global.pcd")), text).unwrap();
    let e = M3edSequence::open(M3edFiles::in_dir(&nan_dir).unwrap(), Camera::Left).err().expect("NaN map fails").to_string();
    assert!(e.contains("global.pcd") && e.contains("no finite point"), "{e}");
}

/// The map cropped around an initial pose: the identity gives the GT crop exactly; a shifted
/// initial pose keeps the points whose initial-LiDAR coordinates fall in the box, and returns
/// them in the GT camera.
#[test]
fn local_map_around_an_initial_pose_crops_in_the_initial_lidar_frame() {
    let dir = tempfile::tempdir().unwrap();
    let files = simulate_into(dir.path());
    let frames = M3edFrames::new(M3edSequence::open(files, Camera::Left).unwrap(), MapRange::Indoor, EventFrameOptions::default());
    let n = 3;
    assert_eq!(frames.local_map_around(n, &nalgebra::Isometry3::identity()), frames.local_map(n));

    // An initial pose 2 m off along the optical axis and turned: a different crop of the map.
    let p = Perturbation { tx: 0.0, ty: 0.0, tz: -2.0, rx: 0.0, ry: 0.0, rz: 0.1 };
    let init_from_gt = p.init_from_gt();
    let around = frames.local_map_around(n, &init_from_gt);
    let seq = &frames.sequence;
    let lidar_from_cam = seq.cam_from_lidar().inverse();
    let (x0, x1, y1) = MapRange::Indoor.bounds();
    let inside = |p_init: nalgebra::Point3<f64>| {
        let l = lidar_from_cam * p_init;
        l.x > x0 && l.x < x1 && l.y > -y1 && l.y < y1
    };
    let expected: Vec<_> = frames
        .map()
        .iter()
        .map(|x| seq.cam_from_lidar() * seq.poses.lidar_from_map[n] * x.cast::<f64>())
        .filter(|p_gt| inside(init_from_gt * p_gt))
        .collect();
    assert!(!expected.is_empty());
    assert_eq!(around.len(), expected.len());
    for (a, e) in around.iter().zip(&expected) {
        assert!((a.cast::<f64>() - e).norm() < 1e-3, "{a} vs {e}");
    }
    assert_ne!(around.len(), frames.local_map(n).len());
}

/// M3ED's right camera end to end, on a stereo sequence from the simulator: its frames see the
/// map through `T_to_prophesee_left` (each right-camera point is a left-camera point moved by
/// the baseline), its event frames are its own, `prepare --camera right` packs them, and a
/// dataset with `right_camera = true` trains on both cameras' frames at the left training poses.
#[test]
fn the_right_camera_reads_prepares_and_trains_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let baseline = 0.12;
    let scene = preset("indoor", 7).expect("preset");
    let mut writer = M3edWriter::create(dir.path(), SEQ, "lear-data stereo test").unwrap().with_right_camera().unwrap();
    let seq = simulate(&scene, &SimConfig { right_baseline_m: baseline, ..config() }, &mut writer, &mut |_| {}).unwrap();
    writer.finish(&seq).unwrap();
    let files = M3edFiles::in_dir(dir.path()).unwrap();

    let open = |camera| M3edFrames::new(M3edSequence::open(files.clone(), camera).unwrap(), MapRange::Indoor, EventFrameOptions::default());
    let (left, right) = (open(Camera::Left), open(Camera::Right));
    let (fl, _) = left.frame(3).unwrap();
    let (fr, stats) = right.frame(3).unwrap();
    assert!(stats.filtered_events > 0, "{stats:?}");
    assert_ne!(fl.event_frame.data, fr.event_frame.data, "the right camera's events are the left camera's");
    assert_eq!((fr.camera_side, fr.t_us), (Camera::Right, fl.t_us), "a frame's time is the left camera's");
    // X_right = X_left − (b, 0, 0): every right-camera point, moved back, is a left-camera point
    // (up to the crop's boundary, which the shift moves).
    let key = |x: f32, y: f32, z: f32| [(x * 1e3).round() as i64, (y * 1e3).round() as i64, (z * 1e3).round() as i64];
    let in_left: std::collections::HashSet<_> = fl.points.iter().map(|p| key(p.x, p.y, p.z)).collect();
    let matched = fr.points.iter().filter(|p| in_left.contains(&key(p.x + baseline as f32, p.y, p.z))).count();
    assert!(matched as f64 > 0.95 * fr.points.len() as f64 && fr.points.len() > 100, "{matched} of {} right points are shifted left points", fr.points.len());

    let out = tempfile::tempdir().unwrap();
    for camera in [Camera::Left, Camera::Right] {
        prepare_m3ed(&files, out.path(), &PrepareOptions { camera, ..opts() }, &|_, _| {}).unwrap();
    }
    let description = |right_camera| DatasetDescription {
        name: "t".into(),
        val_fraction: 0.0,
        sequences: vec![SequenceEntry { name: SEQ.into(), split: SequenceSplit::Temporal, margins: [0, 2], right_camera }],
    };
    let mono = Dataset::open(out.path(), description(false)).unwrap();
    let stereo = Dataset::open(out.path(), description(true)).unwrap();
    assert_eq!(stereo.train.len(), 2 * mono.train.len());
    assert_eq!((stereo.val.len(), stereo.test.len()), (mono.val.len(), mono.test.len()), "right-camera frames are for training only");
    let right_rows: Vec<_> = stereo.train.iter().filter(|r| stereo.sequences[r.sequence].meta.camera == Camera::Right).collect();
    assert_eq!(right_rows.len(), mono.train.len());
    let frame = stereo.sequences[right_rows[0].sequence].frame(right_rows[0].row).unwrap();
    let crop = CropWindow::centre_test(frame.camera.width, frame.camera.height, 80, 64).unwrap();
    let sample = build_sample(&frame, &Perturbation { tx: 0.05, ..Perturbation::IDENTITY }, crop, &sample_opts(), Targets::Training).unwrap();
    assert!(sample.gt.is_some_and(|gt| gt.flow_owners > 0));
}
