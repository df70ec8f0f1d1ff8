//! Writing many result files at once: the content is formatted on the rayon pool (CPU
//! work), the files are written by a few I/O threads, so that the `fsync` of each atomic
//! write ([`write_atomic`]) waits in parallel and never holds a CPU.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{mpsc, Mutex};

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::formats::atomic::write_atomic;

/// Threads waiting on the disk. Each costs little CPU; several let the file system merge
/// the journal commits of concurrent `fsync`s.
const IO_THREADS: usize = 8;

/// Writes, for every job, `content(job)` to `path(job)` atomically. All jobs are attempted;
/// the error of the first failing job (in `jobs` order) is returned.
pub fn write_files<J, P, C>(jobs: &[J], path: P, content: C) -> Result<()>
where
    J: Sync,
    P: Fn(&J) -> PathBuf + Sync,
    C: Fn(&J) -> String + Sync,
{
    write_changed_files(jobs, path, content, &HashMap::new())
}

/// [`write_files`], except that a file listed in `current` with exactly the content to be
/// written (its content as the caller read it) is left untouched: no temporary file, no
/// `fsync`, no rename (its modification time stays).
pub fn write_changed_files<J, P, C>(
    jobs: &[J],
    path: P,
    content: C,
    current: &HashMap<PathBuf, String>,
) -> Result<()>
where
    J: Sync,
    P: Fn(&J) -> PathBuf + Sync,
    C: Fn(&J) -> String + Sync,
{
    if jobs.is_empty() {
        return Ok(());
    }
    let (tx, rx) = mpsc::channel::<(usize, PathBuf, String)>();
    let rx = Mutex::new(rx);
    let errors: Mutex<Vec<(usize, Error)>> = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..IO_THREADS.min(jobs.len()) {
            s.spawn(|| loop {
                // A poisoned lock only means another I/O thread panicked; the queue is fine.
                let msg = rx.lock().unwrap_or_else(|e| e.into_inner()).recv();
                let Ok((i, path, text)) = msg else {
                    break;
                };
                if let Err(e) = write_atomic(&path, text.as_bytes()) {
                    errors
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .push((i, e));
                }
            });
        }
        jobs.par_iter()
            .enumerate()
            .for_each_with(tx, |tx, (i, job)| {
                let (p, text) = (path(job), content(job));
                if current.get(&p).is_some_and(|old| *old == text) {
                    return;
                }
                // The receivers live until every sender is gone: sending cannot fail.
                let _ = tx.send((i, p, text));
            });
    });
    let mut errors = errors.into_inner().unwrap_or_else(|e| e.into_inner());
    errors.sort_by_key(|e| e.0);
    match errors.into_iter().next() {
        Some((_, e)) => Err(e),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_every_file_and_reports_the_first_failure() {
        let dir = tempfile::tempdir().unwrap();
        let jobs: Vec<usize> = (0..40).collect();
        let path = |j: &usize| dir.path().join(format!("f{j}"));
        write_files(&jobs, path, |j| format!("{j}\n")).unwrap();
        for j in &jobs {
            assert_eq!(std::fs::read_to_string(path(j)).unwrap(), format!("{j}\n"));
        }
        // Jobs 7 and 30 cannot be written (their parent is a file); 7 is reported.
        for j in [7, 30] {
            std::fs::write(dir.path().join(format!("blocker{j}")), "x").unwrap();
        }
        let path = |j: &usize| {
            if *j == 7 || *j == 30 {
                dir.path().join(format!("blocker{j}")).join("g")
            } else {
                dir.path().join(format!("g{j}"))
            }
        };
        let err = write_files(&jobs, path, |j| format!("{j}\n")).unwrap_err();
        assert!(err.to_string().contains("blocker7"), "{err}");
        assert!(dir.path().join("g39").exists(), "the other jobs still ran");
    }

    #[test]
    fn unchanged_files_are_left_alone() {
        let dir = tempfile::tempdir().unwrap();
        let jobs: Vec<usize> = (0..6).collect();
        let path = |j: &usize| dir.path().join(format!("f{j}"));
        write_files(&jobs, path, |j| format!("{j}\n")).unwrap();
        // What the caller believes the files hold: 0..3 as written, 3 differently, 4 and 5
        // not listed. Files 0..3 are then replaced by blockers (folders): a write attempt
        // on them would fail, so their success shows they were skipped.
        let mut current = HashMap::new();
        for j in 0..4usize {
            let text = if j == 3 {
                "old\n".to_string()
            } else {
                format!("{j}\n")
            };
            current.insert(path(&j), text);
        }
        for j in 0..3usize {
            std::fs::remove_file(path(&j)).unwrap();
            std::fs::create_dir(path(&j)).unwrap();
        }
        write_changed_files(&jobs, path, |j| format!("{j}\n"), &current).unwrap();
        for j in 0..3usize {
            assert!(path(&j).is_dir(), "{j} untouched");
        }
        for j in 3..6usize {
            assert_eq!(std::fs::read_to_string(path(&j)).unwrap(), format!("{j}\n"));
        }
        // A listed file whose content differs is written (and fails here on the blocker).
        current.insert(path(&0), "zero\n".into());
        assert!(write_changed_files(&jobs, path, |j| format!("{j}\n"), &current).is_err());
    }
}
