//! Atomic file output: every file the library writes goes through [`write_atomic`], so a
//! reader never sees a half-written file and a crash leaves the old file intact.
//!
//! The scheme, per file: write a temporary file next to the target, `fsync` it (its data
//! and size are on disk), rename it over the target. A crash at any point leaves either
//! the old file or the complete new one, never a mix or a truncated file. Once
//! [`write_atomic`] returns, the new content is on disk; the rename itself (the directory
//! entry) is not `fsync`ed: it is journaled by the file system and reaches the disk with
//! the next journal commit (ext4: within its commit interval, 5 s by default, or with any
//! later `fsync` on that file system), so a power cut right after a run may show the old
//! file, complete. Callers writing many files wait on the `fsync`s concurrently
//! (`pipeline::write`; the tracker gives the last two frames' files one thread each), which
//! costs less wall time than one after the other. Measured on the development machine's
//! ext4 (virtio disk, 14 files of 60 kB): 2 threads ~22 ms, 8 threads ~11.8 ms, 14
//! threads ~11.1 ms; one `syncfs` for all instead of the `fsync`s 48-67 ms (it flushes
//! every dirty file of the file system, including other programs'), so it is not used.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Writes `bytes` to `path` atomically: the data goes to a temporary file in the same folder
/// (`.<name>.tmp<pid>`), is flushed to disk, and is then renamed over `path`.
///
/// Creates the parent folder if needed. On any error the temporary file is removed and
/// `path` is left as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let tmp = temp_path(path);
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// The backup name of `path`: `path` with `.bck` appended (`cam1.tif.ori` ->
/// `cam1.tif.ori.bck`), as PyPTV names its calibration backups.
pub fn backup_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_os_string();
    s.push(".bck");
    PathBuf::from(s)
}

/// As [`write_atomic`], but when `path` already exists its old content is first copied to
/// [`backup_path`]`(path)` (replacing an older backup). Returns the backup's path when one
/// was made.
pub fn write_atomic_with_backup(path: &Path, bytes: &[u8]) -> Result<Option<PathBuf>> {
    let backup = if path.exists() {
        let b = backup_path(path);
        let old = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        write_atomic(&b, &old)?;
        Some(b)
    } else {
        None
    };
    write_atomic(path, bytes)?;
    Ok(backup)
}

/// The pid of the writer of a temporary file of [`write_atomic`], from its name
/// (`.<name>.tmp<pid>`); `None` for any other name. Such files are never taken for results:
/// their names start with a dot and end with `.tmp<pid>`, so no result pattern (`rt_is.*`,
/// `*_targets`, ...) matches them. A writer killed between creating and renaming one
/// leaves it behind; [`OutputLock`](crate::pipeline::lock::OutputLock) removes those of
/// dead writers.
pub fn temp_file_owner(file_name: &str) -> Option<u32> {
    let rest = file_name.strip_prefix('.')?;
    let (name, pid) = rest.rsplit_once(".tmp")?;
    if name.is_empty() || pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp_name = format!(".{name}.tmp{}", std::process::id());
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.join(tmp_name),
        _ => PathBuf::from(tmp_name),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_replaces_and_backs_up() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.ori");
        assert_eq!(write_atomic_with_backup(&p, b"one").unwrap(), None);
        assert_eq!(std::fs::read(&p).unwrap(), b"one");
        let b = write_atomic_with_backup(&p, b"two").unwrap().unwrap();
        assert_eq!(b, dir.path().join("a.ori.bck"));
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read(&b).unwrap(), b"one");
        // no temporary files left behind
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");
    }

    #[test]
    fn temporary_names_are_recognised() {
        let t = temp_path(Path::new("res/rt_is.10001"));
        let name = t.file_name().unwrap().to_string_lossy().into_owned();
        assert_eq!(temp_file_owner(&name), Some(std::process::id()));
        for other in [
            "rt_is.10001",
            ".tmp12",
            ".a.tmp",
            ".a.tmp1x",
            "a.tmp12",
            ".openptv.lock",
        ] {
            assert_eq!(temp_file_owner(other), None, "{other}");
        }
    }

    #[test]
    fn error_names_path_and_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        // the parent "folder" is a plain file: neither it nor the target can be created
        let blocker = dir.path().join("not_a_dir");
        std::fs::write(&blocker, b"").unwrap();
        let p = blocker.join("x.ori");
        let e = write_atomic(&p, b"x").unwrap_err().to_string();
        assert!(e.contains("not_a_dir"), "{e}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
