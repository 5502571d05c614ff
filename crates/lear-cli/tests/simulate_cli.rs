//! `lear simulate` killed with SIGKILL part-way and started again: it goes on from its last
//! checkpoint (or, when the kill tore the data file, starts over) and writes the files an
//! uninterrupted run writes.

mod common;

use std::path::Path;
use std::time::Duration;

use common::{kill_when, lear};

const ARGS: [&str; 10] = ["simulate", "--preset", "corridor", "--seed", "4", "--seconds", "1.5", "--width", "320", "--height"];

fn simulate(out: &str, extra: &[&str], dir: &Path) -> (bool, String, String) {
    let mut args = ARGS.to_vec();
    args.extend(["180", "--out", out, "--noise"]);
    args.extend(extra);
    lear(&args, dir)
}

/// The event columns and `ms_map_idx` of the data file, and the bytes of the pose file and map.
fn contents(dir: &Path) -> (Vec<u16>, Vec<u16>, Vec<i64>, Vec<i8>, Vec<u64>, Vec<u8>, Vec<u8>) {
    let name = "sim_corridor_4";
    let f = lear_h5::H5File::open(dir.join(format!("{name}_data.h5"))).unwrap();
    (
        f.read_1d("/prophesee/left/x").unwrap(),
        f.read_1d("/prophesee/left/y").unwrap(),
        f.read_1d("/prophesee/left/t").unwrap(),
        f.read_1d("/prophesee/left/p").unwrap(),
        f.read_1d("/prophesee/left/ms_map_idx").unwrap(),
        std::fs::read(dir.join(format!("{name}_pose_gt.h5"))).unwrap(),
        std::fs::read(dir.join(format!("{name}_global.pcd"))).unwrap(),
    )
}

#[test]
fn a_simulation_killed_with_sigkill_and_rerun_writes_the_files_of_an_uninterrupted_one() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let (ok, _, err) = simulate("whole", &[], d);
    assert!(ok, "{err}");

    let checkpoint = d.join("killed/sim_corridor_4_sim_checkpoint.h5");
    let mut args = ARGS.to_vec();
    args.extend(["180", "--out", "killed", "--noise", "--checkpoint-every-s", "0"]);
    // Killed once its third checkpoint is written (the file is replaced at each one).
    let seen = std::cell::RefCell::new(std::collections::HashSet::new());
    kill_when(&args, d, Duration::from_secs(120), || {
        if let Ok(modified) = std::fs::metadata(&checkpoint).and_then(|m| m.modified()) {
            seen.borrow_mut().insert(modified);
        }
        seen.borrow().len() >= 3
    });
    assert!(checkpoint.is_file(), "no checkpoint within 120 s");
    assert!(!d.join("killed/sim_corridor_4_data.h5").exists(), "the run finished before it was killed");

    let (ok, _, err) = simulate("killed", &[], d);
    assert!(ok, "{err}");
    assert!(!checkpoint.exists(), "a finished run leaves no checkpoint");
    assert!(contents(&d.join("whole")) == contents(&d.join("killed")), "the rerun's files differ from the uninterrupted run's; its log: {err}");
    let leftovers: Vec<String> = std::fs::read_dir(d.join("killed")).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).filter(|n| n.starts_with('.')).collect();
    assert!(leftovers.is_empty(), "part files left: {leftovers:?}");
}
