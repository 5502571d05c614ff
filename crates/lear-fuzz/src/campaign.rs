//! The campaign: seeds written once per target, inputs mutated from them and read in worker
//! processes, so that a crash of a C library (HDF5, Blosc) kills a worker, not the campaign.
//! A worker records the input it is on before reading it; when it dies by a signal, the
//! campaign saves that input as a crash and starts a new worker after it. A watchdog in the
//! worker ends it when one input takes longer than the limit (a hang). Panics are caught in the
//! worker, counted and saved with their message.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

use crate::mutate::{Mutation, mutate};
use crate::structure::Tree;
use crate::targets::Target;

/// What happened to the inputs of one target.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Tally {
    /// Inputs read.
    pub inputs: u64,
    /// Read without error (the mutation left the file valid, or touched nothing read).
    pub accepted: u64,
    /// Rejected with an error (what a reader should do with a bad file).
    pub rejected: u64,
    /// Panics (each saved).
    pub panics: u64,
    /// Worker processes killed by a signal (each input saved).
    pub crashes: u64,
    /// Inputs that ran past the time limit (each saved).
    pub hangs: u64,
    /// The slowest input, ms.
    pub slowest_ms: f64,
    /// Of the inputs, those made by a structure-aware mutation (HDF5 targets).
    #[serde(default)]
    pub structural: u64,
}

/// Exit status of a worker that stopped on a hang.
const HANG_EXIT: i32 = 86;

/// Writes the seed of `target` under `root/seeds/<name>/`, or reuses one already there; returns
/// the seed folder and the mutated file relative to it.
pub fn seed(target: &Target, root: &Path) -> anyhow::Result<(PathBuf, PathBuf)> {
    let dir = root.join("seeds").join(target.name);
    let marker = dir.join(".lear-fuzz-seed");
    if let Ok(rel) = std::fs::read_to_string(&marker) {
        return Ok((dir, PathBuf::from(rel.trim())));
    }
    if dir.exists() {
        std::fs::remove_dir_all(&dir).with_context(|| format!("clearing {}", dir.display()))?;
    }
    std::fs::create_dir_all(&dir)?;
    let file = (target.seed)(&dir).with_context(|| format!("writing the seed of {}", target.name))?;
    let rel = file.strip_prefix(&dir).with_context(|| format!("{}: the seed file is outside its folder", target.name))?.to_path_buf();
    (target.read)(&dir).map_err(|e| anyhow::anyhow!("{}: the seed itself is rejected: {e}", target.name))?;
    lear_io::write_bytes(&marker, rel.to_string_lossy().as_bytes())?;
    Ok((dir, rel))
}

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for entry in std::fs::read_dir(from)? {
        let entry = entry?;
        let dest = to.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            copy_dir(&entry.path(), &dest)?;
        } else {
            std::fs::copy(entry.path(), dest)?;
        }
    }
    Ok(())
}

/// Where a finding is saved: `root/findings/<target>/<kind>-<index>.<ext>`.
fn finding_path(root: &Path, target: &Target, rel: &Path, kind: &str, index: u64) -> PathBuf {
    let ext = rel.extension().map(|e| format!(".{}", e.to_string_lossy())).unwrap_or_default();
    root.join("findings").join(target.name).join(format!("{kind}-{index:07}{ext}"))
}

/// What a worker has done: the tally of the inputs before `next`, and the operators of
/// input `next` (the one being read, when a worker dies).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct State {
    next: u64,
    ops: String,
    tally: Tally,
}

fn state_path(root: &Path, target: &Target) -> PathBuf {
    root.join("work").join(format!("{}.state", target.name))
}

fn hang_marker(root: &Path, target: &Target) -> PathBuf {
    root.join("work").join(format!("{}.hang", target.name))
}

fn read_state(path: &Path) -> Option<State> {
    std::fs::read_to_string(path).ok().and_then(|t| toml::from_str(&t).ok())
}

fn write_state(path: &Path, state: &State) -> anyhow::Result<()> {
    Ok(lear_io::write_bytes(path, toml::to_string(state)?.as_bytes())?)
}

/// Where the inputs of a target come from: byte-level mutations of the seed file, and for an
/// HDF5 target every second input a structure-aware one of its tree ([`crate::structure`]).
struct Inputs {
    original: Vec<u8>,
    tree: Option<Tree>,
    text: bool,
    seed: u64,
}

impl Inputs {
    fn new(target: &Target, seed_file: &Path, seed: u64) -> anyhow::Result<Inputs> {
        let original = std::fs::read(seed_file).with_context(|| format!("reading the seed {}", seed_file.display()))?;
        let tree = if target.hdf5 { Some(Tree::read(seed_file).with_context(|| format!("{}: modelling the seed", target.name))?) } else { None };
        Ok(Inputs { original, tree, text: target.text, seed })
    }

    /// Writes input `index` to `path`: its bytes, what was done, and whether it is structural.
    /// A structural mutation that HDF5 will not write (an attribute past the header limit,
    /// say) gives way to a byte-level one.
    fn write(&self, index: u64, path: &Path) -> anyhow::Result<(Vec<u8>, Mutation, bool)> {
        if let Some(tree) = self.tree.as_ref().filter(|_| index % 2 == 1) {
            let (mutated, mutation) = tree.mutated(self.seed, index);
            if mutated.write(path).is_ok() {
                return Ok((std::fs::read(path)?, mutation, true));
            }
        }
        let (bytes, mutation) = mutate(&self.original, self.seed, index, self.text);
        std::fs::write(path, &bytes)?;
        Ok((bytes, mutation, false))
    }
}

fn save_finding(root: &Path, target: &Target, rel: &Path, kind: &str, index: u64, bytes: &[u8], note: &str) -> anyhow::Result<()> {
    let saved = finding_path(root, target, rel, kind, index);
    std::fs::create_dir_all(saved.parent().expect("has a parent"))?;
    std::fs::write(&saved, bytes)?;
    std::fs::write(saved.with_extension("txt"), note)?;
    Ok(())
}

/// The worker: reads inputs `from..to` of `target` (campaign `seed`) in `root/work/<target>`,
/// recording before each read the tally so far and the input it is on (`<target>.state`),
/// continuing the tally found there.
pub fn work(target: &Target, root: &Path, seed: u64, from: u64, to: u64, limit: Duration) -> anyhow::Result<()> {
    let (seed_dir, rel) = self::seed(target, root)?;
    let inputs = Inputs::new(target, &seed_dir.join(&rel), seed)?;
    let original = &inputs.original;
    let work = root.join("work").join(target.name);
    if work.exists() {
        std::fs::remove_dir_all(&work)?;
    }
    copy_dir(&seed_dir, &work)?;
    if let Some(tree) = &inputs.tree {
        // The tree rewritten unchanged must read as the seed does, or the structural inputs
        // would test the rewrite instead of the reader.
        tree.write(&work.join(&rel))?;
        (target.read)(&work).map_err(|e| anyhow::anyhow!("{}: the seed rewritten from its tree is rejected: {e}", target.name))?;
    }
    let state_file = state_path(root, target);
    let mut tally = read_state(&state_file).map(|s| s.tally).unwrap_or_default();

    // The watchdog: the current input and when it started (ms since the worker began). It
    // leaves a marker before it ends the worker, since the exit itself may crash a C library
    // that the hung reader is inside.
    let began = Instant::now();
    let current = Arc::new((AtomicU64::new(u64::MAX), AtomicU64::new(0)));
    {
        let current = current.clone();
        let limit_ms = limit.as_millis() as u64;
        let marker = hang_marker(root, target);
        std::thread::spawn(move || {
            loop {
                std::thread::sleep(Duration::from_millis(50));
                let (index, started) = (current.0.load(Ordering::SeqCst), current.1.load(Ordering::SeqCst));
                if index != u64::MAX && (began.elapsed().as_millis() as u64).saturating_sub(started) > limit_ms {
                    let _ = std::fs::write(&marker, index.to_string());
                    std::process::exit(HANG_EXIT);
                }
            }
        });
    }
    let message = Arc::new(Mutex::new(String::new()));
    {
        let message = message.clone();
        std::panic::set_hook(Box::new(move |info| {
            *message.lock().unwrap_or_else(|p| p.into_inner()) = info.to_string();
        }));
    }
    for index in from..to {
        // Recorded before the input is made too: a crash inside the HDF5 writer of a
        // structural input is this input's, not the previous one's.
        write_state(&state_file, &State { next: index, ops: "(making the input)".into(), tally: tally.clone() })?;
        let (bytes, mutation, structural) = inputs.write(index, &work.join(&rel))?;
        let ops = mutation.ops.join(" ");
        tally.structural += u64::from(structural);
        write_state(&state_file, &State { next: index, ops: ops.clone(), tally: tally.clone() })?;
        current.1.store(began.elapsed().as_millis() as u64, Ordering::SeqCst);
        current.0.store(index, Ordering::SeqCst);
        let t0 = Instant::now();
        let outcome = std::panic::catch_unwind(|| (target.read)(&work));
        current.0.store(u64::MAX, Ordering::SeqCst);
        tally.slowest_ms = tally.slowest_ms.max(t0.elapsed().as_secs_f64() * 1e3);
        tally.inputs += 1;
        match outcome {
            Ok(Ok(())) => tally.accepted += 1,
            Ok(Err(_)) => tally.rejected += 1,
            Err(_) => {
                tally.panics += 1;
                let why = message.lock().unwrap_or_else(|p| p.into_inner()).clone();
                save_finding(root, target, &rel, "panic", index, &bytes, &format!("{ops}\n{why}\n"))?;
            }
        }
        // The seed again, for the files the next input does not touch.
        std::fs::write(work.join(&rel), original)?;
    }
    write_state(&state_file, &State { next: to, ops: String::new(), tally })?;
    Ok(())
}

/// Runs `inputs` inputs of `target` (campaign `seed`) in worker processes of this executable
/// (`exe worker …`), a new one after each crash or hang; `progress` sees the tally after each
/// worker. Returns the tally.
pub fn run_target(exe: &Path, target: &Target, root: &Path, seed: u64, inputs: u64, limit: Duration, progress: &mut dyn FnMut(&Tally)) -> anyhow::Result<Tally> {
    let (_, rel) = self::seed(target, root)?;
    std::fs::create_dir_all(root.join("work"))?;
    let state_file = state_path(root, target);
    write_state(&state_file, &State::default())?;
    let _ = std::fs::remove_file(hang_marker(root, target));
    let mut next = 0u64;
    while next < inputs {
        let chunk_end = (next + 4096).min(inputs);
        let status = Command::new(exe)
            .args(["worker", "--target", target.name, "--out"])
            .arg(root)
            .args(["--seed", &seed.to_string(), "--from", &next.to_string(), "--to", &chunk_end.to_string(), "--timeout-ms", &limit.as_millis().to_string()])
            .status()
            .with_context(|| format!("starting a worker of {}", exe.display()))?;
        let mut state = read_state(&state_file).with_context(|| format!("{}: the worker left no state ({status})", target.name))?;
        if status.success() {
            next = chunk_end;
        } else {
            // The worker died on input `state.next`: a hang (the watchdog's exit) or a crash.
            let index = state.next;
            // The input as the worker left it on disk (made again here, a structural input
            // could crash this process too).
            let bytes = std::fs::read(root.join("work").join(target.name).join(&rel)).unwrap_or_default();
            let marker = hang_marker(root, target);
            let kind = if status.code() == Some(HANG_EXIT) || marker.exists() { "hang" } else { "crash" };
            let _ = std::fs::remove_file(&marker);
            save_finding(root, target, &rel, kind, index, &bytes, &format!("{}\n{status}\n", state.ops))?;
            state.tally.inputs += 1;
            if kind == "hang" {
                state.tally.hangs += 1;
            } else {
                state.tally.crashes += 1;
            }
            state.next = index + 1;
            write_state(&state_file, &state)?;
            next = index + 1;
        }
        progress(&state.tally);
    }
    let tally = read_state(&state_file).map(|s| s.tally).unwrap_or_default();
    if tally.inputs != inputs {
        bail!("{}: {} inputs counted of {inputs}", target.name, tally.inputs);
    }
    Ok(tally)
}

/// Reads the saved `input` with `target`'s reader, in a copy of its seed under `root`: the
/// reader's verdict (a panic propagates).
pub fn replay(target: &Target, input: &Path, root: &Path) -> anyhow::Result<Result<(), String>> {
    let (seed_dir, rel) = self::seed(target, root)?;
    let work = root.join("replay").join(target.name);
    if work.exists() {
        std::fs::remove_dir_all(&work)?;
    }
    copy_dir(&seed_dir, &work)?;
    std::fs::copy(input, work.join(&rel)).with_context(|| format!("copying {}", input.display()))?;
    Ok((target.read)(&work))
}

/// The campaign's table (Markdown): one row per target and their sum.
pub fn table(rows: &[(&Target, Tally)], seed: u64, seconds: f64) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(out, "| reader | target | inputs | of them structural | accepted | rejected | panics | crashes | hangs | slowest (ms) |");
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|");
    let mut total = Tally::default();
    for (t, r) in rows {
        let _ = writeln!(
            out,
            "| {} | `{}` | {} | {} | {} | {} | {} | {} | {} | {:.0} |",
            t.reader, t.name, r.inputs, r.structural, r.accepted, r.rejected, r.panics, r.crashes, r.hangs, r.slowest_ms
        );
        total.inputs += r.inputs;
        total.structural += r.structural;
        total.accepted += r.accepted;
        total.rejected += r.rejected;
        total.panics += r.panics;
        total.crashes += r.crashes;
        total.hangs += r.hangs;
        total.slowest_ms = total.slowest_ms.max(r.slowest_ms);
    }
    let _ = writeln!(
        out,
        "| **all** | | **{}** | {} | {} | {} | **{}** | **{}** | **{}** | {:.0} |\n\ncampaign seed {seed}, {seconds:.0} s",
        total.inputs, total.structural, total.accepted, total.rejected, total.panics, total.crashes, total.hangs, total.slowest_ms
    );
    out
}
