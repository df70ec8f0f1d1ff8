//! Atomic file output: results are written to a temporary file in the destination folder and
//! renamed into place, so an interrupted run never leaves a half-written file.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Writes `bytes` to `path` atomically (temp file in the same folder, fsync, rename).
/// Creates the parent folder if needed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        Ok(())
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// Like [`write_atomic`], but when `path` exists it is first copied to `path` + `.bck`
/// (the backup liboptv / PyPTV users expect before a calibration overwrites an `.ori`).
pub fn write_atomic_with_backup(path: &Path, bytes: &[u8]) -> Result<()> {
    if path.exists() {
        let mut bck = path.as_os_str().to_owned();
        bck.push(".bck");
        let bck = PathBuf::from(bck);
        std::fs::copy(path, &bck).map_err(|e| Error::io(&bck, e))?;
    }
    write_atomic(path, bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_backs_up() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub/a.ori");
        write_atomic(&p, b"one").unwrap();
        write_atomic_with_backup(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(
            std::fs::read(dir.path().join("sub/a.ori.bck")).unwrap(),
            b"one"
        );
        let leftovers = std::fs::read_dir(dir.path().join("sub")).unwrap().count();
        assert_eq!(leftovers, 2);
    }
}
