//! Running the `lear` binary under test, shared by lear-cli's end-to-end tests.
#![allow(dead_code)] // each test binary uses a part

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Runs `lear args` in `dir`: (success, stdout, stderr).
pub fn lear(args: &[&str], dir: &Path) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_lear")).args(args).current_dir(dir).env("RUST_BACKTRACE", "0").output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Starts `lear args` in `dir` (its output discarded) and kills it with SIGKILL as soon as
/// `ready()` holds, or after `timeout`.
pub fn kill_when(args: &[&str], dir: &Path, timeout: Duration, ready: impl Fn() -> bool) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_lear")).args(args).current_dir(dir).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let start = Instant::now();
    while !ready() && start.elapsed() < timeout {
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
}
