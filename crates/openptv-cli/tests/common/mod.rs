//! Helpers shared by the end-to-end CLI tests (each test crate uses a subset of them).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The bundled experiment, `data/test_cavity`.
pub fn cavity() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity")
}

/// Copies the folder `src` (recursively) to `dst`, creating it.
pub fn copy_dir(src: &Path, dst: &Path) {
    std::fs::create_dir_all(dst).unwrap();
    for e in std::fs::read_dir(src).unwrap() {
        let e = e.unwrap();
        let to = dst.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &to);
        } else {
            std::fs::copy(e.path(), &to).unwrap();
        }
    }
}

/// The `openptv` binary under test, run from the repository root (so `data/...` paths work).
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_openptv"));
    c.current_dir(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.."));
    c
}

/// Runs `c`, asserts success (showing its stderr otherwise) and returns its stdout.
pub fn ok(c: &mut Command) -> String {
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

/// `openptv synth EXP ARGS...`, asserted to succeed.
pub fn synth(exp: &Path, args: &[&str]) {
    ok(bin().arg("synth").arg(exp).args(args));
}

/// `openptv score EXP --results RES --json JSON`, asserted to succeed; returns the JSON
/// report's `scores` object.
pub fn score(exp: &Path, res: &Path, json: &Path) -> serde_json::Value {
    ok(bin()
        .arg("score")
        .arg(exp)
        .arg("--results")
        .arg(res)
        .arg("--json")
        .arg(json));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    v["scores"].clone()
}

/// `openptv SUBCOMMAND` on a 1-frame synth experiment with `--first 5 --last 3` fails and
/// says why.
pub fn assert_bad_frame_range_fails(subcommand: &str) {
    let dir = tempfile::tempdir().unwrap();
    let exp = dir.path().join("exp");
    synth(&exp, &["--particles", "10", "--frames", "1"]);
    let o = bin()
        .arg(subcommand)
        .arg(&exp)
        .args(["--first", "5", "--last", "3"])
        .output()
        .unwrap();
    // A usage error (exit 2), as for every subcommand that walks the frames (cli.rs).
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr)
        .contains("empty frame range: --first 5 is after --last 3"));
}
