//! Problem-level parity with PoseLib 2.0.5 (pnp.md §5 "acceptance checks"): on one anchor problem
//! our solver with LEAR's exact options must reproduce PoseLib's `poselib_lear_exact` row (same
//! sampler and loop ⇒ same iterations and inliers, pose equal to rounding).
//!
//! Reads the problem and PoseLib's recorded results from the repository's `fixtures/pnp-anchor/`
//! (its README says how they were made; `LEAR_PNP_ANCHOR_RESULTS` overrides the results folder).

use std::path::PathBuf;

use lear_pnp::anchor;
use lear_pnp::{Camera, PnpOptions, estimate_absolute_pose};

const PROBLEM: &str = "n500_o80_s3_004";

fn poselib_row() -> Vec<(String, String)> {
    let dir = std::env::var_os("LEAR_PNP_ANCHOR_RESULTS").map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/pnp-anchor/results"))
    });
    let path = dir.join("poselib_lear_exact.csv");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!("missing {} ({e}); set LEAR_PNP_ANCHOR_RESULTS to a folder holding poselib_lear_exact.csv", path.display())
    });
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().expect("header line").split(',').map(String::from).collect();
    let row = lines
        .map(|l| l.split(',').map(String::from).collect::<Vec<_>>())
        .find(|f| f.get(1).map(String::as_str) == Some(PROBLEM))
        .unwrap_or_else(|| panic!("{PROBLEM} not in {}", path.display()));
    header.into_iter().zip(row).collect()
}

fn field(row: &[(String, String)], name: &str) -> f64 {
    let (_, v) = row.iter().find(|(k, _)| k == name).unwrap_or_else(|| panic!("no column {name}"));
    v.parse().unwrap_or_else(|_| panic!("column {name}: {v:?}"))
}

#[test]
fn matches_poselib_on_an_anchor_problem() {
    let path = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/pnp-anchor/")).join(format!("{PROBLEM}.pnp"));
    let p = anchor::read_problem(&path).expect("fixture");
    let [f, _, cx, cy] = p.calib;
    let r = estimate_absolute_pose(&p.points2d, &p.points3d, &Camera::SimplePinhole { f, cx, cy }, &PnpOptions::lear_exact())
        .expect("pose");
    let row = poselib_row();
    assert_eq!(r.stats.iterations as f64, field(&row, "iterations"));
    assert_eq!(r.stats.num_inliers as f64, field(&row, "num_inliers"));
    assert_eq!(r.stats.refinements as f64, field(&row, "refinements"));
    let q = anchor::quaternion_wxyz(&r.cam_from_world);
    let t = r.cam_from_world.translation.vector;
    for (k, v) in ["qw", "qx", "qy", "qz"].iter().zip(q) {
        assert!((v - field(&row, k)).abs() < 1e-9, "{k}: {v} vs PoseLib {}", field(&row, k));
    }
    for (k, v) in ["tx", "ty", "tz"].iter().zip(t.iter()) {
        assert!((v - field(&row, k)).abs() < 1e-8, "{k}: {v} m vs PoseLib {} m", field(&row, k));
    }
    // And the answer is right: within the harness's success bounds.
    assert!(anchor::rotation_error_deg(&r.cam_from_world, &p.gt_cam_from_world) < 5.0);
    assert!(anchor::centre_error_cm(&r.cam_from_world, &p.gt_cam_from_world) < 5.0);
}
