//! `lear events filter|frame` end to end on small files (CSV, npy, M3ED-layout .h5).

mod common;
use common::lear;

const GOLDEN: &str =
    "t,x,y,p\n0,5,5,1\n100,5,5,1\n200,5,5,1\n300,5,5,0\n400,5,5,0\n5000,5,5,0\n5100,5,5,0\n";

#[test]
fn filter_keeps_the_golden_events_through_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("a.csv"), GOLDEN).unwrap();
    let (ok, _, err) = lear(
        &[
            "events",
            "filter",
            "a.csv",
            "b.csv",
            "--stc-us",
            "1000",
            "--trail-us",
            "1000",
        ],
        d,
    );
    assert!(ok, "{err}");
    assert_eq!(
        std::fs::read_to_string(d.join("b.csv")).unwrap(),
        "t,x,y,p\n100,5,5,1\n400,5,5,0\n"
    );
    let (ok, _, err) = lear(
        &[
            "events",
            "filter",
            "a.csv",
            "k.csv",
            "--stc-us",
            "1000",
            "--keep-trail",
            "--no-trail",
        ],
        d,
    );
    assert!(ok, "{err}");
    assert_eq!(
        std::fs::read_to_string(d.join("k.csv")).unwrap(),
        "t,x,y,p\n100,5,5,1\n200,5,5,1\n400,5,5,0\n5100,5,5,0\n"
    );
    // CSV → npy → M3ED .h5 → .h5 (no filters) → csv keeps the events.
    assert!(
        lear(
            &[
                "events",
                "filter",
                "a.csv",
                "a.npy",
                "--no-stc",
                "--no-trail"
            ],
            d
        )
        .0
    );
    assert!(
        lear(
            &[
                "events",
                "filter",
                "a.npy",
                "a.h5",
                "--no-stc",
                "--no-trail"
            ],
            d
        )
        .0
    );
    let (ok, _, err) = lear(
        &[
            "events",
            "filter",
            "a.h5",
            "b.h5",
            "--stc-us",
            "1000",
            "--trail-us",
            "1000",
        ],
        d,
    );
    assert!(ok, "{err}");
    assert!(
        lear(
            &[
                "events",
                "filter",
                "b.h5",
                "b2.csv",
                "--no-stc",
                "--no-trail"
            ],
            d
        )
        .0
    );
    assert_eq!(
        std::fs::read_to_string(d.join("b2.csv")).unwrap(),
        "t,x,y,p\n100,5,5,1\n400,5,5,0\n"
    );
    assert!(
        lear(
            &[
                "events",
                "frame",
                "b.h5",
                "--at",
                "6000",
                "--window-us",
                "6000",
                "--repr",
                "count",
                "--exact-window",
                "--out",
                "c.npy"
            ],
            d
        )
        .0
    );
    // 2×720×1280 f32 plus the .npy header.
    let len = std::fs::metadata(d.join("c.npy")).unwrap().len();
    assert!(
        (2 * 720 * 1280 * 4..2 * 720 * 1280 * 4 + 256).contains(&len),
        "{len}"
    );
    assert!(!lear_io::part_path(&d.join("c.npy")).exists());
}

#[test]
fn frame_writes_npy_and_png_and_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("a.csv"), GOLDEN).unwrap();
    for repr in ["lear", "timesurface", "count", "voxel"] {
        let (ok, _, err) = lear(
            &[
                "events",
                "frame",
                "a.csv",
                "--at",
                "6000",
                "--window-us",
                "6000",
                "--repr",
                repr,
                "--half-res",
                "--out",
                "f.png",
            ],
            d,
        );
        assert!(ok, "{repr}: {err}");
        let (ok, _, err) = lear(
            &[
                "events",
                "frame",
                "a.csv",
                "--at",
                "6000",
                "--half-res",
                "--repr",
                repr,
                "--out",
                "f.npy",
            ],
            d,
        );
        assert!(ok, "{repr}: {err}");
    }
    std::fs::write(d.join("bad.csv"), "t,x,y,p\n0,1300,5,1\n").unwrap();
    let (ok, _, err) = lear(
        &["events", "frame", "bad.csv", "--at", "10", "--out", "g.npy"],
        d,
    );
    assert!(
        !ok && err.contains("bad.csv") && err.contains("outside the sensor"),
        "{err}"
    );
    std::fs::write(d.join("back.csv"), "t,x,y,p\n10,1,1,1\n5,1,1,1\n").unwrap();
    let (ok, _, err) = lear(&["events", "filter", "back.csv", "o.csv"], d);
    assert!(
        !ok && err.contains("back.csv") && err.contains("goes backwards"),
        "{err}"
    );
    assert!(!d.join("o.csv").exists(), "no partial output");
    let (ok, _, err) = lear(&["events", "filter", "nothing.h5", "o.h5"], d);
    assert!(!ok && err.contains("nothing.h5"), "{err}");
}
