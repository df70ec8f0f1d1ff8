//! One writer per output folder: while this test holds the folder's lock
//! (`openptv::pipeline::lock::OutputLock`, as another `openptv run` would), every command
//! that writes results there is refused at once, with exit code 1 and a message naming the
//! folder and the holder, and writes nothing; once released, the run goes through.

mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::{bin, cavity};
use openptv::pipeline::lock::{read_holder, OutputLock, LOCK_FILE};

/// Every file below `dir`, relative to it.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn a_locked_output_folder_is_refused_by_every_writing_command_then_released() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let holder_cmd = "openptv run data/test_cavity --out elsewhere (held by the test)";
    let lock = OutputLock::acquire(&out, holder_cmd).unwrap();
    let started = read_holder(&out).unwrap().started;
    let exp = cavity();
    let range = ["--first", "10000", "--last", "10004"];
    let commands: [&[&str]; 7] = [
        &["run"],
        &["run", "--method", "ipr"],
        &["detect"],
        &["sequence"],
        &["track", "--both"],
        &["ipr"],
        &["stb"],
    ];
    for cmd in commands {
        let t0 = Instant::now();
        let o = bin()
            .args(&cmd[..1])
            .arg(&exp)
            .args(&cmd[1..])
            .args(range)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let elapsed = t0.elapsed();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{cmd:?}: {err}");
        assert!(err.starts_with("error: "), "{cmd:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{cmd:?}: one line: {err}");
        for part in [
            out.display().to_string(),
            "in use by another run".to_string(),
            format!("pid {}", std::process::id()),
            format!("`{holder_cmd}`"),
            format!("started {started}"),
            out.join(LOCK_FILE).display().to_string(),
        ] {
            assert!(err.contains(&part), "{cmd:?}: {part:?} missing in {err}");
        }
        // Refused before any work (loading the experiment only).
        assert!(elapsed < Duration::from_secs(10), "{cmd:?}: {elapsed:?}");
        assert_eq!(
            files(&out),
            vec![PathBuf::from(LOCK_FILE)],
            "{cmd:?} wrote something"
        );
        // The holder's text is intact.
        assert_eq!(read_holder(&out).unwrap().command, holder_cmd);
    }

    drop(lock);
    let o = bin()
        .arg("run")
        .arg(&exp)
        .args(range)
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let written = files(&out);
    for f in [
        "res/rt_is.10000",
        "res/ptv_is.10003",
        "img/cam1.10002_targets",
    ] {
        assert!(written.contains(&PathBuf::from(f)), "{f}: {written:?}");
    }
    // The run released the lock: its file is gone (elsewhere than Unix: emptied) and the
    // lock can be taken again.
    assert!(read_holder(&out).is_none());
    assert_eq!(out.join(LOCK_FILE).exists(), !cfg!(unix));
    drop(OutputLock::acquire(&out, "again").unwrap());
}

#[test]
fn a_running_command_holds_the_lock_and_names_itself() {
    // The holder is a real `openptv run` (killed once seen holding): the refusal of an
    // in-process attempt names its pid and command line.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let mut child = bin()
        .arg("run")
        .arg(cavity())
        .args(["--first", "10000", "--last", "10004", "--quiet", "--out"])
        .arg(&out)
        .spawn()
        .unwrap();
    let pid = child.id();
    // Seen holding once its lock file names it (it is emptied before the lock is let go);
    // the lock is never tried meanwhile, so that the run cannot be refused by this test.
    let t0 = Instant::now();
    let mut named = false;
    while t0.elapsed() < Duration::from_secs(60) && child.try_wait().unwrap().is_none() {
        if read_holder(&out).is_some_and(|h| h.pid == pid) {
            named = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let refused = match named.then(|| OutputLock::acquire(&out, "test")) {
        Some(Err(e)) => Some(e),
        Some(Ok(l)) => {
            // Only if the run has let go, i.e. is ending: it must be gone very soon.
            drop(l);
            std::thread::sleep(Duration::from_millis(500));
            assert!(
                child.try_wait().unwrap().is_some(),
                "the lock was free while the run went on"
            );
            None
        }
        None => None,
    };
    let _ = child.kill();
    let _ = child.wait();
    let Some(e) = refused else {
        // The run ended before it was seen holding the lock (a very fast machine): nothing
        // to check about its refusal then.
        eprintln!("run ended before its lock was observed");
        return;
    };
    let busy = openptv::pipeline::lock::FolderBusy::of(&e).expect("FolderBusy");
    let h = busy.holder.as_ref().expect("holder named");
    assert_eq!(h.pid, pid);
    assert!(
        h.command.starts_with("openptv run ") && h.command.contains("--out"),
        "{}",
        h.command
    );
    // Killed with SIGKILL: the lock went with the process.
    OutputLock::acquire(&out, "after the kill").unwrap();
}
