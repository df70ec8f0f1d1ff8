//! `openptv run` end to end on the bundled test_cavity: the result files equal liboptv
//! 0.3.2's (reference: data/test_cavity/reference_liboptv/backward, written by
//! tools/liboptv_reference.py), and the input folder is left untouched.

use std::path::{Path, PathBuf};
use std::process::Command;

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity")
}

fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.clone(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn run_reproduces_liboptv_and_leaves_inputs_alone() {
    let before = (
        snapshot(&data().join("parameters")),
        snapshot(&data().join("img")),
    );
    let out = tempfile::tempdir().unwrap();
    let st = Command::new(env!("CARGO_BIN_EXE_openptv"))
        .args([
            "run",
            data().to_str().unwrap(),
            "--first",
            "10000",
            "--last",
            "10004",
        ])
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let stdout = String::from_utf8_lossy(&st.stdout);
    assert!(
        stdout.contains("track_backward"),
        "summary missing: {stdout}"
    );
    let reference = data().join("reference_liboptv/backward");
    let mut compared = 0;
    for e in std::fs::read_dir(&reference).unwrap() {
        let p = e.unwrap().path();
        let ours = out.path().join("res").join(p.file_name().unwrap());
        assert_eq!(
            std::fs::read(&ours).unwrap(),
            std::fs::read(&p).unwrap(),
            "{} differs from liboptv's",
            ours.display()
        );
        compared += 1;
    }
    assert_eq!(compared, 15, "rt_is, ptv_is, added for 5 frames");
    assert!(
        before
            == (
                snapshot(&data().join("parameters")),
                snapshot(&data().join("img"))
            ),
        "inputs modified"
    );
    assert!(
        !data().join("res").exists(),
        "run --out must not write into the input"
    );
}
