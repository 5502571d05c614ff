//! A DSEC sequence written in the exact published layout (Blosc + zstd `events.h5` with
//! `ms_to_idx` and `t_offset`, `rectify_map.h5`, 16-bit disparity PNGs, `cam_to_cam.yaml`,
//! timestamp files) and read end to end: frames, the prepared file, samples.

use lear_data::dsec::{DsecFiles, DsecFrames, read_cam_to_cam};
use lear_data::{Camera, EventFrameOptions, FrameSource, ImageKind, PreparedSequence, SampleOptions, Targets, build_sample, prepare};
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
    assert_eq!(calib.rgb_camera.unwrap().width, RGB_W);

    let frames = DsecFrames::open(DsecFiles::in_dir(&dir).unwrap(), EventFrameOptions::default()).unwrap();
    assert_eq!(frames.frame_indices(), vec![1, 2, 3]);
    assert_eq!(frames.rgb_frames().unwrap().len(), 8);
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

/// `DatasetDSECRGB` (§7.3): the left RGB image at every second index (the one on the disparity
/// timestamp), half size with camRect1's intrinsics halved, the image-disparity cloud in the
/// RGB camera as the map; prepared as `<seq>_rgb.h5` and sampled ImageNet-normalised.
#[test]
fn the_dsec_rgb_camera_pairs_every_second_image_with_the_image_disparity() {
    let root = tempfile::tempdir().unwrap();
    let dir = write_dsec(root.path(), 4);
    let frames = DsecFrames::open_camera(DsecFiles::in_dir(&dir).unwrap(), EventFrameOptions::default(), Camera::Rgb).unwrap();
    assert_eq!((frames.camera_side(), frames.frame_indices()), (Camera::Rgb, vec![1, 2, 3]));
    let (frame, stats) = frames.frame(2).unwrap();
    assert_eq!((frame.t_us, stats.window_events), (T_OFFSET + 200_000, 0));
    let c = frame.camera;
    assert_eq!((c.width, c.height, c.fx, c.fy, c.cx, c.cy), (RGB_W / 2, RGB_H / 2, RGB_FX / 2.0, RGB_FX / 2.0, 80.4 / 2.0, 63.3 / 2.0));
    // Image 4 (frame 2 × 2): the wall's red is 40 + 4; half size keeps the uniform values.
    let ev = &frame.event_frame;
    assert_eq!((ev.channels, ev.width, ev.height), (3, RGB_W / 2, RGB_H / 2));
    assert_eq!(ev.at(0, 2, 2), 44.0 / 255.0);
    assert_eq!((ev.at(0, 30, 40), ev.at(1, 30, 40), ev.at(2, 30, 40)), (200.0 / 255.0, 180.0 / 255.0, 160.0 / 255.0));
    // The map: every camRect1 pixel's depth, the box at 4 m on the axis.
    assert_eq!(frame.points.len(), RGB_W * RGB_H);
    let centre = frame.points.iter().find(|p| p.x.abs() < 0.02 && p.y.abs() < 0.02).expect("a point on the axis");
    assert!((centre.z - 4.0).abs() < 0.01, "{centre:?}");

    let out = tempfile::tempdir().unwrap();
    let report = prepare(&frames, out.path(), 1, &|_, _| {}).unwrap();
    assert!(report.out.ends_with("zurich_city_99_a_rgb.h5"), "{}", report.out.display());
    let prepared = PreparedSequence::open(&report.out).unwrap();
    assert_eq!(prepared.frame(1).unwrap(), frame);
    let opts = SampleOptions { crop_width: 64, crop_height: 48, max_depth_m: 100.0, image: ImageKind::Rgb, ..SampleOptions::default() };
    let crop = CropWindow::centre_test(RGB_W / 2, RGB_H / 2, 64, 48).unwrap();
    let s = build_sample(&frame, &Perturbation { tx: 0.1, ty: 0.0, tz: 0.0, rx: 0.0, ry: 0.01, rz: 0.0 }, crop, &opts, Targets::Training).unwrap();
    assert!((s.event_input.at(2, 0, 0) - (frame.event_frame.at(2, crop.row_off, crop.col_off) - 0.406) / 0.225).abs() < 1e-6);
    assert!(s.gt.unwrap().edge_mask.data.iter().any(|&e| e), "the box's outline is an intensity edge");

    // Without the image disparity, the RGB camera is refused with the folder named.
    std::fs::remove_file(dir.join("disparity/image/000002.png")).unwrap();
    let e = DsecFrames::open_camera(DsecFiles::in_dir(&dir).unwrap(), EventFrameOptions::default(), Camera::Rgb).err().unwrap().to_string();
    assert!(e.contains("disparity/image") && e.contains("3 image-disparity maps for 4"), "{e}");
}
