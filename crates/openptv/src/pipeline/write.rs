//! Writing many result files at once: the content is formatted on the rayon pool (CPU
//! work), the files are written by a few I/O threads, so that the `fsync` of each atomic
//! write ([`write_atomic`]) waits in parallel and never holds a CPU.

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
                // The receivers live until every sender is gone: sending cannot fail.
                let _ = tx.send((i, path(job), content(job)));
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
}
