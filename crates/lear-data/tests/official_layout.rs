//! The official tools' `generated_PoseTracking` layout (float16 `PC` local maps, H×W×2 float32
//! `event_frame_*.npy`, the copied pose file), written from a simulated sequence and read back
//! as frames: the same frames as the M3ED reader builds, to float16 precision.

use lear_data::official::OfficialFrames;
use lear_data::{Camera, EventFrameOptions, FrameSource, M3edFiles, M3edFrames, M3edSequence, MapRange, prepare};
use lear_sim::{LidarConfig, M3edWriter, SimConfig, preset, simulate};

#[path = "layouts/official.rs"]
mod layout;
use layout::{REPR, write_official_layout};

#[test]
fn official_layout_reads_as_the_same_frames() {
    let src = tempfile::tempdir().unwrap();
    let scene = preset("indoor", 2).unwrap();
    let config = SimConfig { seconds: 0.5, width: 192, height: 144, seed: 2, lidar: LidarConfig { columns: 256, beams: 32, ..LidarConfig::default() }, ..SimConfig::default() };
    let mut writer = M3edWriter::create(src.path(), "sim_indoor_2", "test").unwrap();
    let seq = simulate(&scene, &config, &mut writer, &mut |_| {}).unwrap();
    writer.finish(&seq).unwrap();
    let m3ed = M3edFrames::new(M3edSequence::open(M3edFiles::in_dir(src.path()).unwrap(), Camera::Left).unwrap(), MapRange::Indoor, EventFrameOptions::default());

    // Write the official layout: maps 0..N−2, event frames 0..N−3 (frame i ends at pose i + 1).
    let root = tempfile::tempdir().unwrap();
    write_official_layout(&m3ed, root.path(), "sim_indoor_2", REPR);
    let (repr, dir, n_poses) = (REPR, root.path().join("sim_indoor_2"), m3ed.len());

    let official = OfficialFrames::open(root.path(), "sim_indoor_2", repr, Camera::Left, m3ed.camera(), nalgebra::Isometry3::identity()).unwrap();
    assert_eq!(official.frame_indices(), (1..n_poses - 1).collect::<Vec<_>>());
    assert_eq!(official.event_options().window_us, 100_000);
    for n in official.frame_indices() {
        let (a, _) = official.frame(n).unwrap();
        let (b, _) = m3ed.frame(n).unwrap();
        assert_eq!(a.event_frame, b.event_frame, "frame {n}");
        assert_eq!((a.index, a.camera, a.points.len()), (b.index, b.camera, b.points.len()), "frame {n}");
        // The official layout keeps no events: its frame time is the GT time, the M3ED reader's
        // the first event at or after it.
        assert!((0..1000).contains(&(b.t_us - a.t_us)), "frame {n}: {} vs {} µs", a.t_us, b.t_us);
        for (p, q) in a.points.iter().zip(&b.points) {
            // float16 keeps 11 significant bits: 2⁻¹¹ relative, at most 8 mm at 16 m.
            assert!((p - q).norm() <= 2e-3 * q.coords.norm().max(1.0), "frame {n}: {p:?} vs {q:?}");
        }
    }
    // Prepared like any other source.
    let out = tempfile::tempdir().unwrap();
    let r = prepare(&official, out.path(), 1, &|_, _| {}).unwrap();
    assert_eq!(r.frames, n_poses - 2);

    // Missing pieces are named.
    std::fs::remove_file(dir.join("local_maps/point_cloud_00002.h5")).unwrap();
    assert!(!official.frame_indices().contains(&2));
    let e = OfficialFrames::open(root.path(), "sim_indoor_2", "timesurface_pre_100000", Camera::Left, m3ed.camera(), nalgebra::Isometry3::identity()).err().unwrap().to_string();
    assert!(e.contains("event_frames_timesurface_pre_100000"), "{e}");
}
