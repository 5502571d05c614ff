//! The harness finds what it should (its self-test target's panic, crash and hang, each saved
//! and counted once), a short campaign over the fast readers finds nothing, and every input
//! saved in `regressions/` (a crash an earlier campaign found, since fixed) is read cleanly.

use std::path::Path;
use std::process::Command;

fn lear_fuzz() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lear-fuzz"))
}

#[test]
fn the_harness_counts_and_saves_panics_crashes_and_hangs() {
    let out = tempfile::tempdir().unwrap();
    let status = lear_fuzz()
        .env("LEAR_FUZZ_SELF_TEST", "1")
        .args(["run", "--targets", "self-test", "--inputs", "400", "--timeout-ms", "600", "--out"])
        .arg(out.path())
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(1), "findings make the exit status 1");
    let report = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    let row = report.lines().find(|l| l.contains("`self-test`")).unwrap().to_string();
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    // | reader | target | inputs | structural | accepted | rejected | panics | crashes | hangs | slowest |
    assert_eq!(cells[3], "400", "{row}");
    let count = |kind: &str| std::fs::read_dir(out.path().join("findings/self-test")).unwrap().filter(|e| {
        let name = e.as_ref().unwrap().file_name().to_string_lossy().into_owned();
        name.starts_with(kind) && name.ends_with(".bin")
    }).count();
    for (cell, kind) in [(7, "panic"), (8, "crash"), (9, "hang")] {
        let n: usize = cells[cell].parse().unwrap();
        assert!(n > 0, "no {kind} in {row}");
        assert_eq!(n, count(kind), "{kind}: the table and the saved inputs disagree: {row}");
    }
    // Each saved input reproduces: its first byte is what the self-test reacts to.
    for entry in std::fs::read_dir(out.path().join("findings/self-test")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "bin") {
            let first = std::fs::read(&path).unwrap()[0];
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            let expected = if name.starts_with("panic") { 0 } else if name.starts_with("crash") { 1 } else { 2 };
            assert_eq!(first, expected, "{name}");
        }
    }
}

#[test]
fn a_short_campaign_over_the_fast_readers_finds_nothing() {
    let out = tempfile::tempdir().unwrap();
    let targets = "pcd-ascii,pcd-binary,pcd-binary-compressed,ply-ascii,ply-binary,npy-points,events-csv,events-npy,pnp-problem,init-pose-csv,scene-toml,run-toml,dataset-toml,model-card";
    let output = lear_fuzz().args(["run", "--targets", targets, "--inputs", "2600", "--out"]).arg(out.path()).output().unwrap();
    let report = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{report}\n{}", String::from_utf8_lossy(&output.stderr));
    assert!(report.contains("| **2600** |"), "{report}");
}

#[test]
fn a_short_structural_campaign_over_hdf5_readers_finds_nothing() {
    let out = tempfile::tempdir().unwrap();
    let output = lear_fuzz().args(["run", "--targets", "m3ed-pose-h5,prepared-h5", "--inputs", "240", "--seed", "5", "--out"]).arg(out.path()).output().unwrap();
    let report = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{report}\n{}", String::from_utf8_lossy(&output.stderr));
    for target in ["`m3ed-pose-h5`", "`prepared-h5`"] {
        let row = report.lines().find(|l| l.contains(target)).unwrap_or_else(|| panic!("no {target} row: {report}"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let (inputs, structural): (u64, u64) = (cells[3].parse().unwrap(), cells[4].parse().unwrap());
        // Every second input is structural, less those HDF5 would not write.
        assert!(inputs > 0 && structural * 3 >= inputs && structural * 2 <= inputs, "{row}");
    }
}

#[test]
fn saved_regression_inputs_are_read_cleanly() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("regressions");
    let Ok(targets) = std::fs::read_dir(&root) else { return };
    let out = tempfile::tempdir().unwrap();
    let mut replayed = 0;
    for target in targets {
        let target = target.unwrap();
        let name = target.file_name().to_string_lossy().into_owned();
        for input in std::fs::read_dir(target.path()).unwrap() {
            let input = input.unwrap().path();
            if input.extension().is_some_and(|e| e == "txt" || e == "md") {
                continue;
            }
            let output = lear_fuzz().args(["replay", "--target", &name, "--input"]).arg(&input).arg("--out").arg(out.path()).output().unwrap();
            assert!(output.status.success(), "{}: {}", input.display(), String::from_utf8_lossy(&output.stderr));
            replayed += 1;
        }
    }
    eprintln!("{replayed} regression inputs replayed");
}
