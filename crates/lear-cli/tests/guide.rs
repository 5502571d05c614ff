//! docs/guide.md run as written: every ```` ```bash ```` block in order, by `bash -euo pipefail`,
//! in a folder that stands for the root of a clone (the repository's top-level folders linked
//! into it) with `lear` on the `PATH` the binary under test. The guide's `data/` folders stand
//! for a user's downloads: before the first block that reads one, it is written in the
//! published layout (DSEC, MVSEC; the writers of lear-data's reader tests) or, for the authors'
//! `generated_PoseTracking` layout, from the sequence the guide simulated.

use std::path::{Path, PathBuf};
use std::process::Command;

#[allow(dead_code)]
#[path = "../../lear-data/tests/layouts/dsec.rs"]
mod dsec_layout;
#[allow(dead_code)]
#[path = "../../lear-data/tests/layouts/mvsec.rs"]
mod mvsec_layout;
#[allow(dead_code)]
#[path = "../../lear-data/tests/layouts/official.rs"]
mod official_layout;

/// The bodies of the ```` ```bash ```` blocks of a Markdown text, in order.
fn bash_blocks(markdown: &str) -> Vec<String> {
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for line in markdown.lines() {
        match &mut current {
            None if line.trim_end() == "```bash" => current = Some(String::new()),
            None => {}
            Some(_) if line.trim_end() == "```" => blocks.push(current.take().unwrap()),
            Some(body) => {
                body.push_str(line);
                body.push('\n');
            }
        }
    }
    assert!(current.is_none(), "an unclosed ```bash block");
    blocks
}

/// The repository root (this crate is `crates/lear-cli`).
fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

/// Writes the download a block reads, if it is one of the guide's `data/` folders and not there yet.
fn write_downloads_for(block: &str, root: &Path) {
    let data = root.join("data");
    if block.contains("data/dsec") && !data.join("dsec").exists() {
        dsec_layout::write_dsec(&data.join("dsec"), 4);
    }
    if block.contains("data/mvsec") && !data.join("mvsec").exists() {
        std::fs::create_dir_all(data.join("mvsec")).unwrap();
        mvsec_layout::write_mvsec(&data.join("mvsec"), &mvsec_layout::Faults::default());
    }
    if block.contains("data/generated_PoseTracking") && !data.join("generated_PoseTracking").exists() {
        let raw = root.join("runs/guide/raw/sim_indoor_3");
        let files = lear_data::M3edFiles::in_dir(&raw).unwrap();
        let sequence = lear_data::M3edSequence::open(files, lear_data::Camera::Left).unwrap();
        let frames = lear_data::M3edFrames::new(sequence, lear_data::MapRange::Indoor, lear_data::EventFrameOptions::default());
        official_layout::write_official_layout(&frames, &data.join("generated_PoseTracking"), "sim_indoor_3", official_layout::REPR);
    }
}

fn tail(text: &[u8], lines: usize) -> String {
    let text = String::from_utf8_lossy(text);
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].join("\n")
}

#[test]
fn bash_blocks_are_found_in_order_and_other_blocks_are_not() {
    let md = "text\n```bash\nlear a \\\n  --b\n```\n```sh\nnot run\n```\n```toml\nx = 1\n```\n```bash\nlear c\n```\n";
    assert_eq!(bash_blocks(md), vec!["lear a \\\n  --b\n".to_string(), "lear c\n".to_string()]);
}

#[test]
fn the_guide_runs_as_written() {
    let repo = repo();
    let guide = std::fs::read_to_string(repo.join("docs/guide.md")).unwrap();
    let blocks = bash_blocks(&guide);
    assert!(blocks.len() >= 15, "only {} bash blocks in docs/guide.md", blocks.len());

    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    for name in ["configs", "crates", "docs", "fixtures", "models", "scripts"] {
        std::os::unix::fs::symlink(repo.join(name), root.join(name)).unwrap();
    }
    let bin = root.join(".bin");
    std::fs::create_dir(&bin).unwrap();
    std::os::unix::fs::symlink(env!("CARGO_BIN_EXE_lear"), bin.join("lear")).unwrap();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());

    for (k, block) in blocks.iter().enumerate() {
        write_downloads_for(block, root);
        let start = std::time::Instant::now();
        let out = Command::new("bash")
            .args(["-euo", "pipefail", "-c", block])
            .current_dir(root)
            .env("PATH", &path)
            .env("RUST_BACKTRACE", "0")
            .env_remove("LEAR_DEFAULT_MODEL")
            .output()
            .unwrap();
        eprintln!("block {} of {} ({:.1} s):\n{block}", k + 1, blocks.len(), start.elapsed().as_secs_f64());
        assert!(
            out.status.success(),
            "docs/guide.md, bash block {} failed ({}):\n{block}\n--- stdout (tail):\n{}\n--- stderr (tail):\n{}",
            k + 1,
            out.status,
            tail(&out.stdout, 20),
            tail(&out.stderr, 20)
        );
    }

    // What the guide says the commands write.
    for file in [
        "runs/guide/prepared/sim_indoor_3_left.h5",
        "runs/guide/prepared/preview.png",
        "runs/guide/prepared-dsec/zurich_city_99_a_left.h5",
        "runs/guide/prepared-dsec/zurich_city_99_a_rgb.h5",
        "runs/guide/prepared-rgb/sim_indoor_3_rgb.h5",
        "runs/guide/i2dloc/best/model.bpk",
        "runs/guide/eval-rgb/summary.json",
        "runs/guide/model-rgb/model.bpk",
        "runs/guide/track-rgb/summary.json",
        "runs/guide/prepared-mvsec/indoor_flying9_left.h5",
        "runs/guide/prepared-official/sim_indoor_3_left.h5",
        "runs/guide/raw-darker/sim_darker_0_data.h5",
        "runs/guide/run/best/model.bpk",
        "runs/guide/eval/summary.json",
        "runs/guide/localize/refined.tum",
        "runs/guide/localize/errors.csv",
        "runs/guide/localize/trajectory.png",
        "runs/guide/track/summary.json",
        "runs/guide/model/model.toml",
        "runs/guide/imported/refined.tum",
        "runs/guide/frame.npy",
        "runs/guide/depth.npy",
    ] {
        assert!(root.join(file).is_file(), "the guide's commands did not write {file}");
    }
    // The resumed sitting finished the run: steps 1–6, one row each.
    let metrics = std::fs::read_to_string(root.join("runs/guide/run/metrics.csv")).unwrap();
    assert_eq!(metrics.lines().count(), 7, "{metrics}");
    // The CSV's two frames were localised.
    let refined = std::fs::read_to_string(root.join("runs/guide/localize/refined.tum")).unwrap();
    assert_eq!(refined.lines().filter(|l| !l.starts_with('#')).count(), 2, "{refined}");
}
