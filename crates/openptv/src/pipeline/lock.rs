//! One writer per output folder: [`OutputLock`] is an OS advisory lock (`flock` on Unix,
//! `LockFileEx` on Windows) on the file [`LOCK_FILE`] in the folder a run writes its
//! results into. Every front end takes it before it writes results there (the CLI's
//! `run`, `detect`, `sequence`, `track`, `ipr`, `stb`; the GUI's Run), so a second run on
//! the same folder is refused at once instead of interleaving its files with the first's.
//!
//! The lock belongs to the open file, not to the file on disk: it ends when the
//! [`OutputLock`] is dropped or the process ends in any way (also `SIGKILL` or a power cut),
//! so a crashed run never leaves a stale lock behind (a killed run leaves the file, which
//! then locks nothing). While held, the file names its holder (pid, command, start time)
//! for the refusal message. On release it is removed (on Unix; elsewhere emptied and left in
//! place): the holder unlinks it while still holding the lock, and a process that locks a
//! file that is no longer the one at the path (it lost the race with the unlink) lets go and
//! tries again, so two processes never both hold "the" lock file.
//!
//! Taking the lock also removes the temporary files that killed writers left in the folder
//! (`.<name>.tmp<pid>` of [`write_atomic`](crate::formats::atomic::write_atomic), of
//! processes that no longer run): no one else writes there while the lock is held.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use fs4::FileExt;

use crate::error::{Error, Result};
use crate::formats::atomic::temp_file_owner;

/// Name of the lock file inside the output folder.
pub const LOCK_FILE: &str = ".openptv.lock";

/// How deep below the locked folder stale temporary files are looked for (`res/`,
/// `img/cam1/` ...).
const CLEAN_DEPTH: usize = 3;

/// Who holds an output folder, as its lock file says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Holder {
    /// Process id.
    pub pid: u32,
    /// The command it runs (e.g. `openptv run data/test_cavity --out /tmp/o`).
    pub command: String,
    /// When it took the lock, UTC (`2026-12-21T19:30:01Z`).
    pub started: String,
}

impl Holder {
    fn to_text(&self) -> String {
        format!(
            "pid: {}\ncommand: {}\nstarted: {}\n",
            self.pid, self.command, self.started
        )
    }

    fn parse(text: &str) -> Option<Holder> {
        let field = |key: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(key)?.strip_prefix(": "))
                .map(str::to_string)
        };
        Some(Holder {
            pid: field("pid")?.trim().parse().ok()?,
            command: field("command").unwrap_or_default(),
            started: field("started").unwrap_or_default(),
        })
    }
}

/// The refusal: `folder` is locked by another run (or another [`OutputLock`] of this
/// process). Carried as the source of an [`Error::Io`] of kind
/// [`WouldBlock`](std::io::ErrorKind::WouldBlock) naming the folder; get it back with
/// [`FolderBusy::of`].
#[derive(Debug, Clone, thiserror::Error)]
#[error(
    "output folder in use by another run ({}); wait for it to end or write elsewhere (lock file {})",
    holder_text(.holder),
    .lock_file.display()
)]
pub struct FolderBusy {
    /// The locked output folder.
    pub folder: PathBuf,
    /// Its lock file.
    pub lock_file: PathBuf,
    /// The holder, when its lock file could be read.
    pub holder: Option<Holder>,
}

fn holder_text(h: &Option<Holder>) -> String {
    match h {
        Some(h) => format!(
            "pid {}, `{}`, started {}",
            h.pid,
            if h.command.is_empty() {
                "?"
            } else {
                &h.command
            },
            if h.started.is_empty() {
                "?"
            } else {
                &h.started
            }
        ),
        None => "holder unknown: its lock file could not be read".to_string(),
    }
}

impl FolderBusy {
    /// The refusal inside an error of [`OutputLock::acquire`], if it is one.
    pub fn of(e: &Error) -> Option<&FolderBusy> {
        match e {
            Error::Io { source, .. } => source.get_ref()?.downcast_ref::<FolderBusy>(),
            _ => None,
        }
    }
}

/// An exclusive lock on an output folder, held until dropped (see the module docs).
#[derive(Debug)]
pub struct OutputLock {
    file: File,
    folder: PathBuf,
    path: PathBuf,
}

impl OutputLock {
    /// Locks `folder` (created if missing) for the calling process, which runs `command`
    /// (written to the lock file for the refusal message of others), and removes the
    /// temporary files of dead writers below it.
    ///
    /// Never waits: when another holds the folder, returns at once an [`Error::Io`] naming
    /// `folder`, of kind [`WouldBlock`](std::io::ErrorKind::WouldBlock), whose source is a
    /// [`FolderBusy`] naming the holder.
    pub fn acquire(folder: &Path, command: &str) -> Result<OutputLock> {
        std::fs::create_dir_all(folder).map_err(|e| Error::io(folder, e))?;
        let path = folder.join(LOCK_FILE);
        // A holder that has just locked has maybe not yet written its text, and one that
        // has just released has removed or emptied it: look again a few times before
        // saying "unknown".
        let mut tries = 0;
        let mut file = loop {
            // Not truncated on open: the holder's text stays readable for the refusal.
            let mut file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(|e| Error::io(&path, e))?;
            match FileExt::try_lock(&file) {
                Ok(()) if is_at(&file, &path) => break file,
                // Locked the file a releasing holder has just removed: try the new one.
                Ok(()) => tries += 1,
                Err(fs4::TryLockError::WouldBlock) => {
                    let holder = read_holder_from(&mut file);
                    tries += 1;
                    if holder.is_some() || tries >= 10 {
                        let busy = FolderBusy {
                            folder: folder.to_path_buf(),
                            lock_file: path.clone(),
                            holder,
                        };
                        return Err(Error::io(
                            folder,
                            std::io::Error::new(std::io::ErrorKind::WouldBlock, busy),
                        ));
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
                Err(fs4::TryLockError::Error(e)) => return Err(Error::io(&path, e)),
            }
            if tries >= 100 {
                return Err(Error::io(
                    &path,
                    std::io::Error::other("the lock file keeps being replaced"),
                ));
            }
        };
        let holder = Holder {
            pid: std::process::id(),
            command: command.replace(['\n', '\r'], " "),
            started: utc_now(),
        };
        let write = |f: &mut File| -> std::io::Result<()> {
            f.set_len(0)?;
            f.seek(SeekFrom::Start(0))?;
            f.write_all(holder.to_text().as_bytes())?;
            f.flush()
        };
        write(&mut file).map_err(|e| Error::io(&path, e))?;
        let lock = OutputLock {
            file,
            folder: folder.to_path_buf(),
            path,
        };
        remove_stale_temp_files(&lock.folder, CLEAN_DEPTH);
        Ok(lock)
    }

    /// The locked folder.
    pub fn folder(&self) -> &Path {
        &self.folder
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Removed (Unix) or emptied while still held, then released (closing the file
        // releases it too).
        if cfg!(unix) {
            let _ = std::fs::remove_file(&self.path);
        } else {
            let _ = self.file.set_len(0);
        }
        let _ = FileExt::unlock(&self.file);
    }
}

/// Whether the open `file` is the one at `path` now (Unix: same device and inode; elsewhere
/// the file is never removed, so it is).
fn is_at(file: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (file, path);
        true
    }
}

/// The holder named in `folder`'s lock file, if the file names one. Says nothing about
/// whether the lock is held: a process that died leaves its text behind.
pub fn read_holder(folder: &Path) -> Option<Holder> {
    let mut f = File::open(folder.join(LOCK_FILE)).ok()?;
    read_holder_from(&mut f)
}

fn read_holder_from(f: &mut File) -> Option<Holder> {
    let mut text = String::new();
    f.seek(SeekFrom::Start(0)).ok()?;
    f.read_to_string(&mut text).ok()?;
    Holder::parse(&text)
}

/// Removes, in `dir` and its subfolders down to `depth` levels, the temporary files of
/// [`write_atomic`](crate::formats::atomic::write_atomic) whose writer is gone (another
/// pid, and on Linux no `/proc/PID`). Best effort: unreadable folders are skipped. Returns
/// how many were removed.
pub fn remove_stale_temp_files(dir: &Path, depth: usize) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let own = std::process::id();
    let mut removed = 0;
    for entry in entries.flatten() {
        let Ok(kind) = entry.file_type() else {
            continue;
        };
        if kind.is_dir() {
            if depth > 0 {
                removed += remove_stale_temp_files(&entry.path(), depth - 1);
            }
            continue;
        }
        if !kind.is_file() {
            continue;
        }
        let name = entry.file_name();
        let Some(pid) = temp_file_owner(&name.to_string_lossy()) else {
            continue;
        };
        if pid != own && !process_alive(pid) && std::fs::remove_file(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Whether a process `pid` runs (Linux: `/proc/PID` exists). Elsewhere unknown, taken as
/// gone: the lock keeps other openptv writers out of the folder.
fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new("/proc").join(pid.to_string()).exists()
    } else {
        false
    }
}

/// Now, UTC, as `YYYY-MM-DDTHH:MM:SSZ`.
fn utc_now() -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    utc_text(secs)
}

/// `secs` since the Unix epoch as `YYYY-MM-DDTHH:MM:SSZ` (proleptic Gregorian calendar).
fn utc_text(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Days to civil date (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_with_the_holder_until_the_first_is_released() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let first = OutputLock::acquire(&out, "openptv run exp --out out").unwrap();
        let h = read_holder(&out).unwrap();
        assert_eq!(h.pid, std::process::id());
        assert_eq!(h.command, "openptv run exp --out out");
        assert_eq!(
            h.started.len(),
            "2026-12-21T19:30:01Z".len(),
            "{}",
            h.started
        );

        // A second open file description conflicts, also within one process.
        let e = OutputLock::acquire(&out, "openptv track exp").unwrap_err();
        let busy = FolderBusy::of(&e).expect("a FolderBusy");
        assert_eq!(busy.holder.as_ref(), Some(&h));
        assert_eq!(busy.folder, out);
        let text = e.to_string();
        assert!(text.starts_with(&out.display().to_string()), "{text}");
        assert!(
            text.contains(&format!("pid {}", std::process::id())),
            "{text}"
        );
        assert!(text.contains("`openptv run exp --out out`"), "{text}");
        assert!(text.contains(&h.started), "{text}");
        match &e {
            Error::Io { source, .. } => {
                assert_eq!(source.kind(), std::io::ErrorKind::WouldBlock)
            }
            other => panic!("{other:?}"),
        }

        drop(first);
        // Released: removed (elsewhere than Unix emptied).
        assert_eq!(out.join(LOCK_FILE).exists(), !cfg!(unix));
        assert_eq!(read_holder(&out), None);
        let again = OutputLock::acquire(&out, "openptv track exp").unwrap();
        assert_eq!(read_holder(&out).unwrap().command, "openptv track exp");
        assert_eq!(again.folder(), out);
    }

    #[test]
    fn many_threads_taking_and_releasing_never_hold_it_together() {
        // Each thread takes the lock (retrying when refused), checks that no one else
        // holds it, and releases it: the removal on release must not let two in at once.
        let dir = tempfile::tempdir().unwrap();
        let inside = std::sync::atomic::AtomicUsize::new(0);
        std::thread::scope(|s| {
            for t in 0..4 {
                let (dir, inside) = (dir.path(), &inside);
                s.spawn(move || {
                    let mut taken = 0;
                    while taken < 50 {
                        let Ok(lock) = OutputLock::acquire(dir, &format!("thread {t}")) else {
                            continue;
                        };
                        assert_eq!(inside.fetch_add(1, std::sync::atomic::Ordering::SeqCst), 0);
                        std::thread::yield_now();
                        inside.fetch_sub(1, std::sync::atomic::Ordering::SeqCst);
                        drop(lock);
                        taken += 1;
                    }
                });
            }
        });
    }

    #[test]
    fn stale_temporary_files_of_dead_writers_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let res = dir.path().join("res");
        std::fs::create_dir_all(res.join("deep")).unwrap();
        // pid 0 is never a process of ours (nor in /proc): a dead writer's.
        let stale = res.join(".rt_is.10001.tmp0");
        let stale_deep = res.join("deep").join(".cam1.10001_targets.tmp0");
        let own = res.join(format!(".ptv_is.10001.tmp{}", std::process::id()));
        let result = res.join("rt_is.10001");
        for p in [&stale, &stale_deep, &own, &result] {
            std::fs::write(p, "x").unwrap();
        }
        let _lock = OutputLock::acquire(dir.path(), "test").unwrap();
        assert!(!stale.exists() && !stale_deep.exists());
        assert!(own.exists(), "a live writer's temporary file stays");
        assert!(result.exists());
    }

    #[test]
    fn utc_dates() {
        assert_eq!(utc_text(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc_text(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(utc_text(1_798_572_601), "2026-12-29T19:30:01Z");
    }
}
