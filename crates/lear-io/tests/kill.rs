//! A writer killed with SIGKILL mid-way leaves the file it was replacing intact and only a part
//! file beside it, which the next write removes.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

const CHILD: &str = "LEAR_IO_KILL_CHILD";

/// In the child: rewrites the file forever, a chunk at a time (the parent kills it).
#[test]
fn child_writer() {
    let Ok(path) = std::env::var(CHILD) else { return };
    let path = Path::new(&path);
    let _ = lear_io::write_with(path, |part| -> std::io::Result<()> {
        use std::io::Write;
        let mut f = std::fs::File::create(part)?;
        loop {
            f.write_all(&[b'n'; 4096])?;
            f.flush()?;
            std::thread::sleep(Duration::from_millis(5));
        }
    });
}

#[test]
fn a_killed_write_leaves_the_old_file_and_a_part_the_next_write_removes() {
    if std::env::var(CHILD).is_ok() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.h5");
    lear_io::write_bytes(&path, b"the old, complete file").unwrap();
    let part = lear_io::part_path(&path);
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "child_writer", "--nocapture", "--test-threads", "1"])
        .env(CHILD, &path)
        .spawn()
        .unwrap();
    let started = Instant::now();
    while std::fs::metadata(&part).map_or(true, |m| m.len() < 64 * 1024) {
        assert!(started.elapsed() < Duration::from_secs(60), "the child never wrote");
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), b"the old, complete file");
    assert!(part.exists());
    lear_io::write_bytes(&path, b"new").unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), b"new");
    assert!(!part.exists());
}
