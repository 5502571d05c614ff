//! Atomic file outputs, the one helper every writer of the workspace goes through
//! (architecture.md §4: nothing written is lost, nothing half-written looks complete).
//!
//! A file is written under its *part name* beside it, `.NAME.part.EXT` for `NAME.EXT` (hidden,
//! and with the extension kept, so that libraries that pick a format by extension, HDF5 and
//! PNG writers, still work), and renamed over the final name once it is complete. A rename
//! within one folder is atomic on POSIX file systems, so a reader sees the old file or the new
//! one, never a piece. A run killed mid-write leaves only the part file; the next write of the
//! same file removes it first, and [`remove_stale_parts`] clears a whole folder.
//!
//! The data reach the page cache, not necessarily the disk: a killed process loses nothing that
//! was renamed, a power cut may (no `fsync`, which would cost more than the writes here).
//!
//! ```
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("poses.csv");
//! lear_io::write_bytes(&path, b"id,tx\n1,0.5\n")?;
//! assert_eq!(std::fs::read(&path)?, b"id,tx\n1,0.5\n");
//! // A writer that fails leaves no file at all.
//! let out = dir.path().join("figure.png");
//! let failed: Result<(), std::io::Error> = lear_io::write_with(&out, |part| {
//!     std::fs::write(part, b"half")?;
//!     Err(std::io::Error::other("the encoder failed"))
//! });
//! assert!(failed.is_err() && !out.exists() && !lear_io::part_path(&out).exists());
//! # Ok::<(), std::io::Error>(())
//! ```

use std::ffi::OsString;
use std::io;
use std::path::{Path, PathBuf};

/// The marker between a part file's name and its extension.
const PART: &str = ".part";

/// The part name of `path`: `.NAME.part.EXT` beside `NAME.EXT` (`.NAME.part` without an
/// extension).
pub fn part_path(path: &Path) -> PathBuf {
    let stem = path.file_stem().map(|s| s.to_os_string()).unwrap_or_default();
    let mut name = OsString::from(".");
    name.push(stem);
    name.push(PART);
    if let Some(ext) = path.extension() {
        name.push(".");
        name.push(ext);
    }
    path.with_file_name(name)
}

/// Whether `path` is a part file (a write in progress, or one a killed run left).
pub fn is_part(path: &Path) -> bool {
    let Some(name) = path.file_name().and_then(|n| n.to_str()) else { return false };
    if !name.starts_with('.') {
        return false;
    }
    let body = &name[1..];
    match body.rsplit_once('.') {
        Some((head, "part")) => !head.is_empty(),
        Some((head, _ext)) => head.ends_with(PART) && head.len() > PART.len(),
        None => false,
    }
}

/// Writes `path` through `write`, which is given the part name to create and fill; when it
/// returns `Ok`, the part is renamed over `path`. On an error the part is removed and `path`
/// is left as it was. A part left by an earlier, killed write is removed first.
pub fn write_with<E: From<io::Error>>(path: &Path, write: impl FnOnce(&Path) -> Result<(), E>) -> Result<(), E> {
    write_with_mapped(path, write, E::from)
}

/// [`write_with`] for writers whose error type does not come from an I/O error: `io_error`
/// makes one of the helper's own I/O errors (removing an old part, the rename), which name the
/// file.
pub fn write_with_mapped<E>(path: &Path, write: impl FnOnce(&Path) -> Result<(), E>, io_error: impl FnOnce(io::Error) -> E) -> Result<(), E> {
    let part = part_path(path);
    if let Err(e) = remove_if_present(&part) {
        return Err(io_error(e));
    }
    match write(&part) {
        Ok(()) => std::fs::rename(&part, path).map_err(|e| io_error(with_path(e, "renaming into place", path))),
        Err(e) => {
            let _ = std::fs::remove_file(&part);
            Err(e)
        }
    }
}

/// Writes `bytes` to `path` atomically. Errors name the file.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_with(path, |part| std::fs::write(part, bytes).map_err(|e| with_path(e, "writing", part)))
}

/// Removes the part files directly in `dir` (left by killed runs); returns what it removed.
/// A missing folder has none.
pub fn remove_stale_parts(dir: &Path) -> io::Result<Vec<PathBuf>> {
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(with_path(e, "listing", dir)),
    };
    let mut removed = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| with_path(e, "listing", dir))?.path();
        if is_part(&path) && path.is_file() {
            remove_if_present(&path)?;
            removed.push(path);
        }
    }
    removed.sort();
    Ok(removed)
}

/// Removes the file at `path` if there is one (a part a killed run left, say); an error other
/// than "not found" names the file.
pub fn remove_if_present(path: &Path) -> io::Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != io::ErrorKind::NotFound => Err(with_path(e, "removing", path)),
        _ => Ok(()),
    }
}

/// `e` with the action and the file in its message (std's I/O errors name neither).
fn with_path(e: io::Error, action: &str, path: &Path) -> io::Error {
    io::Error::new(e.kind(), format!("{action} {}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn part_names_keep_the_extension_and_are_recognised() {
        let p = |s: &str| part_path(Path::new(s));
        assert_eq!(p("/a/b/frame_00003.h5"), Path::new("/a/b/.frame_00003.part.h5"));
        assert_eq!(p("trajectory.png"), Path::new(".trajectory.part.png"));
        assert_eq!(p("/x/state"), Path::new("/x/.state.part"));
        assert_eq!(p("/x/archive.tar.gz"), Path::new("/x/.archive.tar.part.gz"));
        for name in ["/a/b/frame_00003.h5", "trajectory.png", "/x/state", "/x/archive.tar.gz", "/x/.hidden.csv"] {
            assert!(is_part(&p(name)), "{name}");
            assert!(!is_part(Path::new(name)), "{name}");
        }
        for name in [".part", ".part.h5", "x.part.h5", ".gitignore", "part.csv", ".a.partial.csv"] {
            assert!(!is_part(Path::new(name)), "{name}");
        }
    }

    #[test]
    fn a_write_replaces_the_file_only_when_complete() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.csv");
        write_bytes(&path, b"old").unwrap();
        // A failing writer leaves the old file and no part.
        let failed: io::Result<()> = write_with(&path, |part| {
            std::fs::write(part, b"new but half")?;
            Err(io::Error::other("stopped"))
        });
        assert!(failed.is_err());
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        assert!(!part_path(&path).exists());
        // A part left by a killed run is removed by the next write and by the folder sweep.
        std::fs::write(part_path(&path), b"left by kill -9").unwrap();
        write_bytes(&path, b"new").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        assert!(!part_path(&path).exists());
        let other = dir.path().join("figure.png");
        std::fs::write(part_path(&other), b"left").unwrap();
        assert_eq!(remove_stale_parts(dir.path()).unwrap(), vec![part_path(&other)]);
        assert!(remove_stale_parts(&dir.path().join("missing")).unwrap().is_empty());
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, vec![OsString::from("m.csv")]);
    }

    #[test]
    fn errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no-such-folder").join("x.csv");
        let e = write_bytes(&path, b"x").unwrap_err().to_string();
        assert!(e.contains("no-such-folder") && e.contains(".x.part.csv"), "{e}");
    }
}
