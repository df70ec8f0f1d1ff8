//! Helpers shared by the end-to-end CLI tests.

use std::path::PathBuf;
use std::process::Command;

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
