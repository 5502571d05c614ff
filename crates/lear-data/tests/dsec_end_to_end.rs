//! A DSEC sequence written in the exact published layout (Blosc + zstd `events.h5` with
//! `ms_to_idx` and `t_offset`, `rectify_map.h5`, 16-bit disparity PNGs, `cam_to_cam.yaml`,
//! timestamp files) and read end to end: frames, the prepared file, samples.

use lear_data::dsec::{DsecFiles, DsecFrames, read_cam_to_cam};
use lear_data::{EventFrameOptions, FrameSource, PreparedSequence, SampleOptions, Targets, build_sample, prepare};
use lear_depth::CropWindow;
use lear_geom::Perturbation;

#[path = "layouts/dsec.rs"]
mod layout;
use layout::*;

#[test]
fn dsec_layout_reads_end_to_end() {
    let root = tempfile::tempdir().unwrap();
    let dir = write_dsec(root.path(), 4);
    let calib = read_cam_to_cam(&dir.join("calibration/cam_to_cam.yaml")).unwrap();
    assert_eq!((calib.event_camera.fx, calib.event_camera.width), (FX, W));
    assert_eq!(calib.rgb_camera.unwrap().width, 1440);

    let frames = DsecFrames::open(DsecFiles::in_dir(&dir).unwrap(), EventFrameOptions::default()).unwrap();
    assert_eq!(frames.frame_indices(), vec![1, 2, 3]);
    assert_eq!(frames.rgb_frames().unwrap().len(), 1);
    let (frame, stats) = frames.frame(2).unwrap();
    assert_eq!(frame.t_us, T_OFFSET + 200_000);
    assert!(stats.filtered_events > 0 && stats.filtered_events < stats.window_events, "{stats:?}");
    // Points: 3 of every 4 columns have a disparity; depths are the scene's (disparity was
    // rounded to 1/256 px).
    assert_eq!(frame.points.len(), W * H * 3 / 4);
    let centre = frame.points.iter().find(|p| p.x.abs() < 0.01 && p.y.abs() < 0.01 && p.z < 5.0).expect("a box point on the axis");
    assert!((centre.z - 4.0).abs() < 0.01, "{centre:?}");
    // Events landed 2 px right of the raw edge columns, at full resolution.
    let (ev, cols) = (&frame.event_frame, [252usize, 391]);
    assert_eq!((ev.width, ev.height), (W, H));
    for c in 0..W {
        let any = (0..H).any(|r| ev.at(0, r, c) > 0.0 || ev.at(1, r, c) > 0.0);
        assert_eq!(any, cols.contains(&c), "column {c}");
    }

    // Prepared and sampled like any sequence.
    let out = tempfile::tempdir().unwrap();
    let report = prepare(&frames, out.path(), 2, &|_, _| {}).unwrap();
    assert_eq!((report.frames, report.skipped.len()), (3, 0));
    let prepared = PreparedSequence::open(&report.out).unwrap();
    assert_eq!(prepared.frame(1).unwrap(), frame);
    let opts = SampleOptions { crop_width: 480, crop_height: 360, max_depth_m: 100.0, ..SampleOptions::default() };
    let crop = CropWindow::centre_test(W, H, 480, 360).unwrap();
    assert_eq!((crop.row_off, crop.col_off), (60, 80)); // lear-reference.md §7.3
    let p = Perturbation { tx: 0.1, ty: 0.05, tz: 0.02, rx: 0.01, ry: 0.02, rz: -0.01 };
    let s = build_sample(&frame, &p, crop, &opts, Targets::Training).unwrap();
    assert!(s.gt.unwrap().flow_owners > 10_000);
}

#[test]
fn bad_dsec_files_are_named() {
    let root = tempfile::tempdir().unwrap();
    let dir = write_dsec(root.path(), 2);
    std::fs::write(dir.join("disparity/timestamps.txt"), "1000000000\nabc\n").unwrap();
    let e = DsecFrames::open(DsecFiles::in_dir(&dir).unwrap(), EventFrameOptions::default()).err().unwrap().to_string();
    assert!(e.contains("timestamps.txt") && e.contains("line 2"), "{e}");
    std::fs::write(dir.join("calibration/cam_to_cam.yaml"), "intrinsics: {}\ndisparity_to_depth: {}\n").unwrap();
    let e = read_cam_to_cam(&dir.join("calibration/cam_to_cam.yaml")).unwrap_err().to_string();
    assert!(e.contains("cam_to_cam.yaml") && e.contains("camRect0"), "{e}");
    std::fs::remove_file(dir.join("events/left/rectify_map.h5")).unwrap();
    let e = DsecFiles::in_dir(&dir).unwrap_err().to_string();
    assert!(e.contains("rectify_map.h5"), "{e}");
}
