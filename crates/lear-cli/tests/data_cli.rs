//! `lear prepare`, `lear dataset info` and `lear init-poses generate` end to end on a simulated
//! sequence, including a `kill -9` in the middle of `prepare` and the rerun that finishes it.

use std::path::Path;
use std::time::Duration;

mod common;
use common::{kill_when, lear};

/// Finished frame parts (not the one being written, under lear-io's part name).
fn parts(dir: &Path) -> usize {
    std::fs::read_dir(dir.join("sim_indoor_3_left.parts"))
        .map(|d| d.flatten().filter(|e| e.file_name().to_string_lossy().ends_with(".h5") && !lear_io::is_part(&e.path())).count())
        .unwrap_or(0)
}

#[test]
fn prepare_survives_kill_and_feeds_info_and_init_poses() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let (ok, _, err) = lear(&["simulate", "--preset", "indoor", "--seed", "3", "--seconds", "1.5", "--width", "320", "--height", "180", "--out", "src/seq"], d);
    assert!(ok, "{err}");

    // An uninterrupted run, and one killed after its first finished frame, then rerun.
    let (ok, out, err) = lear(&["prepare", "m3ed", "src", "--out", "full", "--threads", "1"], d);
    assert!(ok, "{err}");
    assert!(out.contains("sim_indoor_3: 14 frames") && out.contains("frames/s"), "{out}");
    kill_when(&["prepare", "m3ed", "src", "--out", "killed", "--threads", "1"], d, Duration::from_secs(120), || parts(&d.join("killed")) >= 1);
    let done_before = parts(&d.join("killed"));
    assert!(!d.join("killed/sim_indoor_3_left.h5").exists(), "prepare finished before it was killed");
    assert!((1..14).contains(&done_before), "{done_before} frames done at the kill");
    let (ok, out, err) = lear(&["prepare", "m3ed", "src", "--out", "killed", "--threads", "2"], d);
    assert!(ok, "{err}");
    assert!(out.contains(&format!("({} built now", 14 - done_before)), "{out}");
    let a = std::fs::read(d.join("full/sim_indoor_3_left.h5")).unwrap();
    let b = std::fs::read(d.join("killed/sim_indoor_3_left.h5")).unwrap();
    assert!(a == b, "the resumed file differs from the uninterrupted one");
    // A third run finds the sequence done.
    let (ok, out, _) = lear(&["prepare", "m3ed", "src", "--out", "killed"], d);
    assert!(ok && out.contains("already prepared (14 frames)"), "{out}");

    // dataset info with a description: temporal split, margins (1, 1).
    std::fs::write(
        d.join("d.toml"),
        "name = \"sim\"\nval_fraction = 0.2\n[[sequence]]\nname = \"sim_indoor_3\"\nsplit = \"temporal\"\nmargins = [1, 1]\n",
    )
    .unwrap();
    std::fs::write(d.join("s.toml"), "crop_width = 128\ncrop_height = 80\n").unwrap();
    let (ok, out, err) = lear(&["dataset", "info", "full", "--description", "d.toml", "--sample-config", "s.toml"], d);
    assert!(ok, "{err}");
    // 16 poses, frames n = 1..=14 (official i = 0..=13), kept i in 2..=13; test: (i − 1)/14 > 0.7 ⇔ i ≥ 11.
    assert_eq!(out.lines().last().unwrap(), "frames: train 7, val 2, test 3", "{out}");
    let preview = image::open(d.join("full/preview.png")).unwrap();
    assert_eq!((preview.width(), preview.height()), (4 * 128 + 12, 3 * 80 + 8));

    // New test CSVs: one row per test frame; the same seed gives the same file.
    let (ok, out, err) = lear(&["init-poses", "generate", "--dataset", "full", "--description", "d.toml", "--seed", "4", "--out", "poses"], d);
    assert!(ok, "{err}");
    let csv = d.join("poses/test_RT_seq_sim_indoor_3_5.00_0.50.csv");
    assert!(out.contains("3 rows"), "{out}");
    let rows = lear_geom::read_init_pose_csv(&csv).unwrap();
    assert_eq!(rows.len(), 3);
    let (ok, _, err) = lear(&["init-poses", "generate", "--dataset", "full", "--description", "d.toml", "--seed", "4", "--out", "one.csv"], d);
    assert!(ok, "{err}");
    assert_eq!(std::fs::read(&csv).unwrap(), std::fs::read(d.join("one.csv")).unwrap());

    // A missing folder is named.
    let (ok, _, err) = lear(&["prepare", "m3ed", "nowhere", "--out", "x"], d);
    assert!(!ok && err.contains("nowhere"), "{err}");
}

#[test]
fn rgb_sequences_are_described_and_benchmarked_as_rgb() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let sim = ["simulate", "--preset", "indoor", "--seed", "3", "--seconds", "1.6", "--width", "192", "--height", "144", "--standard-camera-hz", "10", "--out", "src/sim_indoor_3"];
    let (ok, _, err) = lear(&sim, d);
    assert!(ok, "{err}");
    let (ok, _, err) = lear(&["prepare", "m3ed", "src", "--camera", "rgb", "--out", "prep", "--threads", "1"], d);
    assert!(ok, "{err}");
    let (ok, out, err) = lear(&["dataset", "info", "prep", "--image", "rgb", "--crop", "64x48", "--preview", "preview.png"], d);
    assert!(ok, "{err}");
    let line = out.lines().find(|l| l.contains("sim_indoor_3 (rgb)")).unwrap_or_else(|| panic!("{out}"));
    // An RGB file has no event window to report.
    assert!(line.contains("RGB frames") && !line.contains("window"), "{line}");
    let (ok, out, err) = lear(&["bench", "loader", "prep", "--image", "rgb", "--crop", "64x48", "--batch", "1", "--batches", "2"], d);
    assert!(ok, "{err}");
    assert!(out.contains("2 batches of 1 (64×48 rgb crops)"), "{out}");
    // The event camera's files are not there: asking for them names the folder.
    let (ok, _, err) = lear(&["bench", "loader", "prep", "--crop", "64x48", "--batch", "1", "--batches", "1"], d);
    assert!(!ok && err.contains("prep"), "{err}");
}
