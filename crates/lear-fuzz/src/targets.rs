//! The readers under test: for each, a valid seed written by the harness itself (through the
//! project's own writers where it has them), the file of it that is mutated, and the call that
//! reads it as the tools do. A reader passes an input by returning (`Ok` or a clean `Err`); it
//! fails by panicking, crashing the process or hanging.

use std::path::{Path, PathBuf};

use anyhow::Context;
use burn::tensor::Device;
use nalgebra::Point3;

/// One reader and its seed.
pub struct Target {
    /// The name used on the command line and in the report.
    pub name: &'static str,
    /// What is read (the report's wording).
    pub reader: &'static str,
    /// Text formats also get line and token mutations.
    pub text: bool,
    /// Inputs of this target per unit of the campaign's budget (slow readers get fewer).
    pub weight: u32,
    /// Left out of a campaign (with a note) when its seed cannot be made here: the `.pth`
    /// seed is a fixture beside the project, not something the harness can write.
    pub optional: bool,
    /// An HDF5 file: every second input is a structure-aware mutation ([`crate::structure`]).
    pub hdf5: bool,
    /// Writes a valid seed into the (empty) folder; returns the file to mutate.
    pub seed: fn(&Path) -> anyhow::Result<PathBuf>,
    /// Reads the seed folder as the tools would. `Err` is a clean rejection.
    pub read: fn(&Path) -> Result<(), String>,
}

fn ok<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<(), String> {
    r.map(|_| ()).map_err(|e| e.to_string())
}

fn points(n: usize) -> Vec<Point3<f32>> {
    (0..n).map(|i| Point3::new(0.1 * i as f32, (i % 7) as f32 - 3.0, 2.0 + (i % 5) as f32)).collect()
}

fn seed_pcd_ascii(dir: &Path) -> anyhow::Result<PathBuf> {
    let p = points(40);
    let mut text = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA ascii\n",
        n = p.len()
    );
    for (i, q) in p.iter().enumerate() {
        text.push_str(&format!("{} {} {} {}\n", q.x, q.y, q.z, i % 256));
    }
    let path = dir.join("map.pcd");
    std::fs::write(&path, text)?;
    Ok(path)
}

fn seed_pcd_binary(dir: &Path) -> anyhow::Result<PathBuf> {
    let path = dir.join("map.pcd");
    lear_depth::pointmap::write_pcd_binary(&path, &points(40), lear_depth::pointmap::PcdFields::Xyz)?;
    Ok(path)
}

/// `DATA binary_compressed`: fields stored column by column, LZF-compressed (here as literal
/// runs only, which is valid LZF).
fn seed_pcd_compressed(dir: &Path) -> anyhow::Result<PathBuf> {
    let p = points(40);
    let mut raw = Vec::new();
    for c in 0..3 {
        for q in &p {
            raw.extend_from_slice(&q[c].to_le_bytes());
        }
    }
    let mut lzf = Vec::new();
    for run in raw.chunks(32) {
        lzf.push((run.len() - 1) as u8);
        lzf.extend_from_slice(run);
    }
    let header = format!(
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary_compressed\n",
        n = p.len()
    );
    let mut bytes = header.into_bytes();
    bytes.extend_from_slice(&(lzf.len() as u32).to_le_bytes());
    bytes.extend_from_slice(&(raw.len() as u32).to_le_bytes());
    bytes.extend_from_slice(&lzf);
    let path = dir.join("map.pcd");
    std::fs::write(&path, bytes)?;
    Ok(path)
}

fn seed_ply_ascii(dir: &Path) -> anyhow::Result<PathBuf> {
    let p = points(30);
    let mut text = format!("ply\nformat ascii 1.0\ncomment lear-fuzz\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nend_header\n", p.len());
    for q in &p {
        text.push_str(&format!("{} {} {}\n", q.x, q.y, q.z));
    }
    let path = dir.join("map.ply");
    std::fs::write(&path, text)?;
    Ok(path)
}

fn seed_ply_binary(dir: &Path) -> anyhow::Result<PathBuf> {
    let p = points(30);
    let mut bytes = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar intensity\nend_header\n",
        p.len()
    )
    .into_bytes();
    for (i, q) in p.iter().enumerate() {
        for c in 0..3 {
            bytes.extend_from_slice(&q[c].to_le_bytes());
        }
        bytes.push(i as u8);
    }
    let path = dir.join("map.ply");
    std::fs::write(&path, bytes)?;
    Ok(path)
}

/// An (N, 3) float32 `.npy` in C order, written to the format's version 1.0 by hand.
fn seed_npy_points(dir: &Path) -> anyhow::Result<PathBuf> {
    let p = points(30);
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, 3), }}", p.len());
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for q in &p {
        for c in 0..3 {
            bytes.extend_from_slice(&q[c].to_le_bytes());
        }
    }
    let path = dir.join("map.npy");
    std::fs::write(&path, bytes)?;
    Ok(path)
}

fn events() -> lear_events::Events {
    let mut e = lear_events::Events::default();
    for i in 0..200i64 {
        e.push(1_000 + 37 * i, (i * 13 % 640) as u16, (i * 7 % 480) as u16, (i % 2) as u8);
    }
    e
}

fn seed_events_csv(dir: &Path) -> anyhow::Result<PathBuf> {
    let path = dir.join("events.csv");
    lear_events::text_io::write_csv(&path, &events())?;
    Ok(path)
}

fn seed_events_npy(dir: &Path) -> anyhow::Result<PathBuf> {
    let path = dir.join("events.npy");
    lear_events::text_io::write_npy(&path, &events())?;
    Ok(path)
}

fn seed_init_pose_csv(dir: &Path) -> anyhow::Result<PathBuf> {
    use rand::SeedableRng;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    let range = lear_geom::PerturbationRange::default();
    let rows: Vec<lear_geom::InitPoseRow> =
        (1..20).map(|id| lear_geom::InitPoseRow { id, perturbation: lear_geom::Perturbation::sample(&range, &mut rng) }).collect();
    let path = dir.join("init.csv");
    lear_geom::write_init_pose_csv(&path, &rows)?;
    Ok(path)
}

/// A PnP anchor problem (`lear pnp`'s `.pnp` format, lear-pnp's anchor README): the 184-byte
/// header, n 2D and 3D points and the inlier mask.
fn seed_pnp(dir: &Path) -> anyhow::Result<PathBuf> {
    let n = 20u32;
    let mut b = lear_pnp::anchor::MAGIC.to_vec();
    b.extend_from_slice(&1u32.to_le_bytes());
    b.extend_from_slice(&n.to_le_bytes());
    b.extend_from_slice(&7u64.to_le_bytes());
    let mut f64s = vec![640.0, 480.0, 500.0, 500.0, 320.0, 240.0, 0.5, 0.1];
    f64s.extend_from_slice(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.1, -0.2, 0.3]);
    for i in 0..n {
        f64s.extend_from_slice(&[100.0 + 10.0 * f64::from(i), 50.0 + 7.0 * f64::from(i)]);
    }
    for i in 0..n {
        f64s.extend_from_slice(&[0.1 * f64::from(i), -0.05 * f64::from(i), 4.0 + 0.1 * f64::from(i)]);
    }
    for v in f64s {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend((0..n).map(|i| u8::from(i % 5 != 0)));
    let path = dir.join("problem.pnp");
    std::fs::write(&path, b)?;
    Ok(path)
}

fn seed_scene_toml(dir: &Path) -> anyhow::Result<PathBuf> {
    let path = dir.join("scene.toml");
    std::fs::write(&path, lear_sim::preset("indoor", 1)?.to_toml())?;
    Ok(path)
}

fn seed_run_toml(dir: &Path) -> anyhow::Result<PathBuf> {
    let path = dir.join("run.toml");
    std::fs::write(&path, lear_train::TrainConfig::default().to_toml())?;
    Ok(path)
}

fn seed_dataset_toml(dir: &Path) -> anyhow::Result<PathBuf> {
    use lear_data::description::{DatasetDescription, SequenceEntry, SequenceSplit};
    let d = DatasetDescription {
        name: "fuzz".into(),
        val_fraction: 0.1,
        sequences: vec![
            SequenceEntry { name: "a".into(), split: SequenceSplit::Train, margins: [4, 4], right_camera: true },
            SequenceEntry { name: "b".into(), split: SequenceSplit::Temporal, margins: [0, 0], right_camera: false },
        ],
    };
    let path = dir.join("dataset.toml");
    std::fs::write(&path, toml::to_string(&d)?)?;
    Ok(path)
}

fn seed_model_card(dir: &Path) -> anyhow::Result<PathBuf> {
    let path = dir.join("model.toml");
    std::fs::write(&path, toml::to_string(&lear_localize::ModelCard::default())?)?;
    Ok(path)
}

fn seed_bpk(dir: &Path) -> anyhow::Result<PathBuf> {
    let device = Device::flex();
    let net = lear_net::BackboneEvent::new(&lear_net::NetConfig::tiny(), &device)?;
    let path = dir.join("model.bpk");
    lear_net::save_evloc(&net, &path)?;
    Ok(path)
}

/// A small simulated M3ED-layout sequence (what `lear simulate` writes), with both event
/// cameras and a standard camera (`/ovc/rgb`, 10 Hz).
fn seed_m3ed(dir: &Path) -> anyhow::Result<lear_data::M3edFiles> {
    let config = lear_sim::SimConfig {
        seconds: 0.35,
        width: 96,
        height: 72,
        seed: 2,
        lidar: lear_sim::LidarConfig { columns: 128, beams: 16, ..lear_sim::LidarConfig::default() },
        right_baseline_m: 0.12,
        standard_camera: lear_sim::StandardCameraConfig { rate_hz: 10.0, ..lear_sim::StandardCameraConfig::default() },
        ..lear_sim::SimConfig::default()
    };
    let mut writer = lear_sim::M3edWriter::create(dir, "sim_fuzz", "lear-fuzz seed")?.with_right_camera()?.with_standard_camera(96, 72);
    let seq = lear_sim::simulate(&lear_sim::preset("indoor", 2)?, &config, &mut writer, &mut |_| {})?;
    writer.finish(&seq)?;
    Ok(lear_data::M3edFiles::named(dir, "sim_fuzz")?)
}

/// Two frames of each event camera, as `lear prepare m3ed --camera left|right` builds them,
/// two of the standard camera as read, and two as `--camera rgb` builds them.
fn read_m3ed(dir: &Path) -> Result<(), String> {
    use lear_data::FrameSource;
    let files = lear_data::M3edFiles::named(dir, "sim_fuzz").map_err(|e| e.to_string())?;
    if let Some(rgb) = lear_data::m3ed_rgb::OvcRgb::open(&files.data).map_err(|e| e.to_string())? {
        for k in 0..rgb.len().min(2) {
            ok(rgb.frame(k))?;
        }
    }
    for camera in [lear_data::Camera::Left, lear_data::Camera::Right, lear_data::Camera::Rgb] {
        let sequence = lear_data::M3edSequence::open(files.clone(), camera).map_err(|e| e.to_string())?;
        let frames = lear_data::M3edFrames::new(sequence, lear_data::MapRange::Indoor, lear_data::EventFrameOptions::default());
        for n in frames.frame_indices().into_iter().take(2) {
            ok(frames.frame(n))?;
        }
    }
    Ok(())
}

/// A prepared sequence (`lear prepare`'s format, lear-data's `prepared` module) of the M3ED
/// seed sequence, and its dataset description.
fn seed_prepared(dir: &Path) -> anyhow::Result<PathBuf> {
    let raw = dir.join("raw");
    let files = seed_m3ed(&raw)?;
    let opts = lear_data::PrepareOptions {
        camera: lear_data::Camera::Left,
        range: lear_data::MapRange::Indoor,
        events: lear_data::EventFrameOptions::default(),
        threads: 1,
    };
    let report = lear_data::prepare_m3ed(&files, dir, &opts, &|_, _| {})?;
    std::fs::remove_dir_all(&raw)?;
    Ok(report.out)
}

/// Opens the prepared seed as a dataset (one sequence, 70/30 temporal split), as training and
/// evaluation do, and builds a training and an evaluation sample from its first frames.
fn read_prepared(dir: &Path) -> Result<(), String> {
    use lear_data::description::{DatasetDescription, SequenceEntry, SequenceSplit};
    let description = DatasetDescription {
        name: "fuzz".into(),
        val_fraction: 0.0,
        sequences: vec![SequenceEntry { name: "sim_fuzz".into(), split: SequenceSplit::Temporal, margins: [0, 0], right_camera: false }],
    };
    let dataset = lear_data::Dataset::open(dir, description).map_err(|e| e.to_string())?;
    let options = lear_data::SampleOptions { crop_width: 32, crop_height: 24, ..lear_data::SampleOptions::default() };
    let h_s = lear_geom::Perturbation { tx: 0.05, rz: 0.02, ..lear_geom::Perturbation::IDENTITY };
    for (split, targets) in [(lear_data::Split::Train, lear_data::Targets::Training), (lear_data::Split::Test, lear_data::Targets::None)] {
        for r in dataset.frames(split).iter().take(2) {
            let frame = dataset.sequences[r.sequence].frame(r.row).map_err(|e| e.to_string())?;
            let crop = lear_depth::CropWindow::centre_test(frame.camera.width, frame.camera.height, 32, 24).map_err(|e| e.to_string())?;
            ok(lear_data::build_sample(&frame, &h_s, crop, &options, targets))?;
        }
    }
    Ok(())
}

fn read_dsec(dir: &Path) -> Result<(), String> {
    use lear_data::FrameSource;
    let files = lear_data::dsec::DsecFiles::in_dir(&dir.join("zurich_city_99_a")).map_err(|e| e.to_string())?;
    let frames = lear_data::dsec::DsecFrames::open(files, lear_data::EventFrameOptions::default()).map_err(|e| e.to_string())?;
    for n in frames.frame_indices().into_iter().take(2) {
        ok(frames.frame(n))?;
    }
    ok(frames.rgb_frames())?;
    let files = lear_data::dsec::DsecFiles::in_dir(&dir.join("zurich_city_99_a")).map_err(|e| e.to_string())?;
    let rgb = lear_data::dsec::DsecFrames::open_camera(files, lear_data::EventFrameOptions::default(), lear_data::Camera::Rgb).map_err(|e| e.to_string())?;
    for n in rgb.frame_indices().into_iter().take(2) {
        ok(rgb.frame(n))?;
    }
    Ok(())
}

fn read_mvsec(dir: &Path) -> Result<(), String> {
    use lear_data::FrameSource;
    use lear_data::mvsec::{MvsecCalib, MvsecFiles, MvsecFrames};
    let files = MvsecFiles::in_dir(dir).map_err(|e| e.to_string())?;
    let frames = MvsecFrames::open(files, MvsecCalib::indoor_flying(), lear_data::EventFrameOptions::default()).map_err(|e| e.to_string())?;
    for n in frames.frame_indices().into_iter().take(2) {
        ok(frames.frame(n))?;
    }
    Ok(())
}

#[allow(dead_code, clippy::all)]
#[path = "../../lear-data/tests/layouts/dsec.rs"]
mod dsec_layout;
#[allow(dead_code, clippy::all)]
#[path = "../../lear-data/tests/layouts/mvsec.rs"]
mod mvsec_layout;

fn dsec_seed(dir: &Path, file: &str) -> anyhow::Result<PathBuf> {
    let seq = dsec_layout::write_dsec(dir, 3);
    let path = seq.join(file);
    anyhow::ensure!(path.is_file(), "the DSEC layout has no {}", path.display());
    Ok(path)
}

fn mvsec_seed(dir: &Path, file: &str) -> anyhow::Result<PathBuf> {
    mvsec_layout::write_mvsec(dir, &mvsec_layout::Faults::default());
    let path = dir.join(file);
    anyhow::ensure!(path.is_file(), "the MVSEC layout has no {}", path.display());
    Ok(path)
}

/// The `.pth` seed: the authors' EVLoc checkpoint format, from the parity fixtures beside the
/// project (`LEAR_FUZZ_PTH` names another); without it the target is left out.
fn seed_pth(dir: &Path) -> anyhow::Result<PathBuf> {
    let source = std::env::var_os("LEAR_FUZZ_PTH")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/fixtures/parity/evloc_formula.pth"));
    let path = dir.join("model.pth");
    std::fs::copy(&source, &path).with_context(|| format!("copying the .pth seed {}", source.display()))?;
    Ok(path)
}

fn point_map(dir: &Path, name: &str) -> Result<(), String> {
    ok(lear_depth::pointmap::read_point_map(&dir.join(name)))
}

/// The harness's own check (`LEAR_FUZZ_SELF_TEST=1` adds it): a "reader" of a 4-byte file
/// that panics when byte 0 is 0x00, aborts the process (a crash) when it is 0x01, and sleeps
/// past any limit (a hang) when it is 0x02; any other byte is a clean rejection or acceptance.
fn self_test() -> Target {
    Target {
        name: "self-test",
        reader: "the harness's own check",
        text: false,
        weight: 1, optional: false, hdf5: false,
        seed: |d| {
            let path = d.join("x.bin");
            std::fs::write(&path, [0x03u8, 1, 2, 3])?;
            Ok(path)
        },
        read: |d| {
            let b = std::fs::read(d.join("x.bin")).map_err(|e| e.to_string())?;
            match b.first() {
                Some(0x00) => panic!("self-test panic"),
                Some(0x01) => std::process::abort(),
                Some(0x02) => {
                    std::thread::sleep(std::time::Duration::from_secs(3600));
                    Ok(())
                }
                Some(x) if x % 2 == 0 => Err("rejected".into()),
                _ => Ok(()),
            }
        },
    }
}

/// Every target.
pub fn all() -> Vec<Target> {
    let mut targets = readers();
    if std::env::var_os("LEAR_FUZZ_SELF_TEST").is_some() {
        targets.push(self_test());
    }
    targets
}

/// The project's readers.
fn readers() -> Vec<Target> {
    vec![
        Target { name: "pcd-ascii", reader: "PCD, DATA ascii", text: true, weight: 40, optional: false, hdf5: false, seed: seed_pcd_ascii, read: |d| point_map(d, "map.pcd") },
        Target { name: "pcd-binary", reader: "PCD, DATA binary", text: false, weight: 40, optional: false, hdf5: false, seed: seed_pcd_binary, read: |d| point_map(d, "map.pcd") },
        Target {
            name: "pcd-binary-compressed",
            reader: "PCD, DATA binary_compressed (LZF)",
            text: false,
            weight: 40, optional: false, hdf5: false,
            seed: seed_pcd_compressed,
            read: |d| point_map(d, "map.pcd"),
        },
        Target { name: "ply-ascii", reader: "PLY, ascii", text: true, weight: 30, optional: false, hdf5: false, seed: seed_ply_ascii, read: |d| point_map(d, "map.ply") },
        Target { name: "ply-binary", reader: "PLY, binary_little_endian", text: false, weight: 30, optional: false, hdf5: false, seed: seed_ply_binary, read: |d| point_map(d, "map.ply") },
        Target { name: "npy-points", reader: "point map .npy", text: false, weight: 30, optional: false, hdf5: false, seed: seed_npy_points, read: |d| point_map(d, "map.npy") },
        Target { name: "events-csv", reader: "event CSV", text: true, weight: 40, optional: false, hdf5: false, seed: seed_events_csv, read: |d| ok(lear_events::text_io::read_csv(&d.join("events.csv"))) },
        Target { name: "events-npy", reader: "event .npy", text: false, weight: 30, optional: false, hdf5: false, seed: seed_events_npy, read: |d| ok(lear_events::text_io::read_npy(&d.join("events.npy"))) },
        Target {
            name: "pnp-problem",
            reader: "PnP anchor problem (.pnp)",
            text: false,
            weight: 30,
            optional: false, hdf5: false,
            seed: seed_pnp,
            read: |d| ok(lear_pnp::anchor::read_problem(&d.join("problem.pnp"))),
        },
        Target { name: "init-pose-csv", reader: "init-pose CSV", text: true, weight: 40, optional: false, hdf5: false, seed: seed_init_pose_csv, read: |d| ok(lear_geom::read_init_pose_csv_by_id(&d.join("init.csv"))) },
        Target {
            name: "scene-toml",
            reader: "simulator scene TOML",
            text: true,
            weight: 30, optional: false, hdf5: false,
            seed: seed_scene_toml,
            read: |d| {
                let path = d.join("scene.toml");
                let text = std::fs::read_to_string(&path).map_err(|e| e.to_string())?;
                ok(lear_sim::Scene::from_toml(&text, &path))
            },
        },
        Target { name: "run-toml", reader: "training run TOML", text: true, weight: 30, optional: false, hdf5: false, seed: seed_run_toml, read: |d| ok(lear_train::TrainConfig::read(&d.join("run.toml"))) },
        Target {
            name: "dataset-toml",
            reader: "dataset description TOML",
            text: true,
            weight: 20, optional: false, hdf5: false,
            seed: seed_dataset_toml,
            read: |d| ok(lear_data::description::DatasetDescription::read(&d.join("dataset.toml"))),
        },
        Target { name: "model-card", reader: "model card TOML", text: true, weight: 20, optional: false, hdf5: false, seed: seed_model_card, read: |d| ok(lear_localize::ModelCard::read(&d.join("model.toml"))) },
        Target {
            name: "bpk",
            reader: ".bpk model file (EVLoc)",
            text: false,
            weight: 20, optional: false, hdf5: false,
            seed: seed_bpk,
            read: |d| ok(lear_net::load_evloc(&d.join("model.bpk"), &Device::flex())),
        },
        Target {
            name: "m3ed-data-h5",
            reader: "M3ED <seq>_data.h5 (both cameras' events, calibration, ms_map_idx, OVC RGB) + frames",
            text: false,
            weight: 4, optional: false, hdf5: true,
            seed: |d| Ok(seed_m3ed(d)?.data),
            read: read_m3ed,
        },
        Target { name: "m3ed-pose-h5", reader: "M3ED <seq>_pose_gt.h5", text: false, weight: 4, optional: false, hdf5: true, seed: |d| Ok(seed_m3ed(d)?.pose_gt), read: read_m3ed },
        Target { name: "m3ed-global-pcd", reader: "M3ED <seq>_global.pcd", text: false, weight: 4, optional: false, hdf5: false, seed: |d| Ok(seed_m3ed(d)?.global_map), read: read_m3ed },
        Target { name: "dsec-events-h5", reader: "DSEC events.h5 (Blosc)", text: false, weight: 4, optional: false, hdf5: true, seed: |d| dsec_seed(d, "events/left/events.h5"), read: read_dsec },
        Target { name: "dsec-rectify-h5", reader: "DSEC rectify_map.h5", text: false, weight: 4, optional: false, hdf5: true, seed: |d| dsec_seed(d, "events/left/rectify_map.h5"), read: read_dsec },
        Target { name: "dsec-calibration", reader: "DSEC cam_to_cam.yaml", text: true, weight: 20, optional: false, hdf5: false, seed: |d| dsec_seed(d, "calibration/cam_to_cam.yaml"), read: read_dsec },
        Target { name: "dsec-timestamps", reader: "DSEC disparity timestamps", text: true, weight: 20, optional: false, hdf5: false, seed: |d| dsec_seed(d, "disparity/timestamps.txt"), read: read_dsec },
        Target {
            name: "dsec-disparity-png",
            reader: "DSEC 16-bit disparity PNG",
            text: false,
            weight: 4, optional: false, hdf5: false,
            seed: |d| dsec_seed(d, "disparity/event/000002.png"),
            read: read_dsec,
        },
        Target {
            name: "prepared-h5",
            reader: "prepared sequence <seq>_left.h5 (`lear prepare`) + dataset + samples",
            text: false,
            weight: 4,
            optional: false,
            hdf5: true,
            seed: seed_prepared,
            read: read_prepared,
        },
        Target { name: "mvsec-data-h5", reader: "MVSEC <seq>_data.hdf5", text: false, weight: 4, optional: false, hdf5: true, seed: |d| mvsec_seed(d, "indoor_flying9_data.hdf5"), read: read_mvsec },
        Target { name: "mvsec-gt-h5", reader: "MVSEC <seq>_gt.hdf5", text: false, weight: 4, optional: false, hdf5: true, seed: |d| mvsec_seed(d, "indoor_flying9_gt.hdf5"), read: read_mvsec },
        Target {
            name: "pth",
            reader: "official .pth checkpoint import (EVLoc)",
            text: false,
            weight: 1, optional: true, hdf5: false,
            seed: seed_pth,
            read: |d| ok(lear_net::import::import_evloc(&d.join("model.pth"), &Device::flex())),
        },
    ]
}
