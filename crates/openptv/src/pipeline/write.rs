//! Writing many result files at once: the content is formatted on the rayon pool (CPU
//! work) or by the I/O threads, the files are written by a few I/O threads, so that the
//! `fsync` of each atomic write ([`write_atomic`]) waits in parallel and never holds a CPU.
//! [`with_file_sink`] lets a computation hand files over while it is still running (the
//! tracker's finished frames), so that their writes overlap the rest of the work.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{mpsc, Mutex};

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::formats::atomic::write_atomic;

/// Threads waiting on the disk. Each costs little CPU; several let the file system merge
/// the journal commits of concurrent `fsync`s.
pub const IO_THREADS: usize = 8;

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
    with_file_sink(current, IO_THREADS.min(jobs.len()), |sink| {
        jobs.par_iter()
            .enumerate()
            .for_each(|(i, job)| sink.write(i, path(job), content(job)));
    })
    .1
}

/// The content of a file handed to a [`FileSink`]: ready, or formatted by the I/O thread.
enum Content<'a> {
    Text(String),
    Later(Box<dyn FnOnce() -> String + Send + 'a>),
}

/// Where a computation running inside [`with_file_sink`] hands over files to be written
/// atomically by the sink's I/O threads.
#[derive(Debug)]
pub struct FileSink<'a> {
    tx: mpsc::Sender<(usize, PathBuf, Content<'a>)>,
}

impl std::fmt::Debug for Content<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Content::Text(t) => write!(f, "Text({} bytes)", t.len()),
            Content::Later(_) => f.write_str("Later"),
        }
    }
}

impl<'a> FileSink<'a> {
    /// Writes `text` to `path`; `order` ranks the job for error reporting (the failing job
    /// with the lowest `order` is reported).
    pub fn write(&self, order: usize, path: PathBuf, text: String) {
        self.send(order, path, Content::Text(text));
    }

    /// Writes `content()` to `path`, calling `content` on an I/O thread.
    pub fn write_with(
        &self,
        order: usize,
        path: PathBuf,
        content: impl FnOnce() -> String + Send + 'a,
    ) {
        self.send(order, path, Content::Later(Box::new(content)));
    }

    fn send(&self, order: usize, path: PathBuf, c: Content<'a>) {
        // The receivers live until the sink is gone: sending cannot fail.
        let _ = self.tx.send((order, path, c));
    }
}

/// Runs `body` with a [`FileSink`] served by `threads` I/O threads (at least one) and
/// returns its result once every file handed over has been written, with the error of the
/// failing file of lowest order (every file is attempted). A file listed in `current` with
/// exactly the content to be written is left untouched (no temporary file, no `fsync`, no
/// rename). Files are written as they arrive, while `body` still runs.
pub fn with_file_sink<'a, R>(
    current: &HashMap<PathBuf, String>,
    threads: usize,
    body: impl FnOnce(&FileSink<'a>) -> R,
) -> (R, Result<()>) {
    let (tx, rx) = mpsc::channel::<(usize, PathBuf, Content<'a>)>();
    let rx = Mutex::new(rx);
    let errors: Mutex<Vec<(usize, Error)>> = Mutex::new(Vec::new());
    let serve = || loop {
        // A poisoned lock only means another I/O thread panicked; the queue is fine.
        let msg = rx.lock().unwrap_or_else(|e| e.into_inner()).recv();
        let Ok((i, path, content)) = msg else {
            break;
        };
        let text = match content {
            Content::Text(t) => t,
            Content::Later(f) => f(),
        };
        if current.get(&path).is_some_and(|old| *old == text) {
            continue;
        }
        if let Err(e) = write_atomic(&path, text.as_bytes()) {
            errors
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push((i, e));
        }
    };
    let r = std::thread::scope(|s| {
        // The first I/O thread starts the others (off the caller's thread: `body` starts
        // at once, the spawning overlaps it), then serves the queue too.
        s.spawn(move || {
            for _ in 1..threads.max(1) {
                s.spawn(serve);
            }
            serve()
        });
        let sink = FileSink { tx };
        body(&sink)
        // `sink` is dropped here: the I/O threads end when the queue is empty.
    });
    let mut errors = errors.into_inner().unwrap_or_else(|e| e.into_inner());
    errors.sort_by_key(|e| e.0);
    let res = match errors.into_iter().next() {
        Some((_, e)) => Err(e),
        None => Ok(()),
    };
    (r, res)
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

    #[test]
    fn a_sink_writes_while_the_body_still_runs() {
        let dir = tempfile::tempdir().unwrap();
        let current = HashMap::new();
        let (seen, res) = with_file_sink(&current, 2, |sink| {
            let p = dir.path().join("early");
            sink.write_with(0, p.clone(), || "early\n".to_string());
            // The body waits (up to 20 s) for the file: it appears only if the sink writes
            // before the body returns.
            let t0 = std::time::Instant::now();
            while !p.exists() && t0.elapsed().as_secs() < 20 {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            let seen = std::fs::read_to_string(&p).ok();
            sink.write(1, dir.path().join("late"), "late\n".into());
            seen
        });
        res.unwrap();
        assert_eq!(seen.as_deref(), Some("early\n"));
        assert_eq!(
            std::fs::read_to_string(dir.path().join("late")).unwrap(),
            "late\n"
        );
    }
}
