//! `openptv track` end to end on a copy of data/test_cavity's sequence-step outputs:
//! forward then backward into `--out DIR` reproduce liboptv 0.3.2's files
//! (`data/test_cavity/reference_liboptv/{forward,backward}/`, from tools/liboptv_reference.py),
//! and the inputs are left untouched.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{cavity, copy_dir};

fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v = Vec::new();
    for sub in ["res", "img"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            let p = e.unwrap().path();
            v.push((p.clone(), std::fs::read(&p).unwrap()));
        }
    }
    v.sort();
    v
}

#[test]
fn track_forward_and_backward_into_out_dir() {
    let exp = tempfile::tempdir().unwrap();
    let c = cavity();
    copy_dir(&c.join("parameters"), &exp.path().join("parameters"));
    copy_dir(&c.join("cal"), &exp.path().join("cal"));
    copy_dir(
        &c.join("reference_liboptv/sequence"),
        &exp.path().join("res"),
    );
    copy_dir(&c.join("reference_liboptv/detect"), &exp.path().join("img"));
    let before = snapshot(exp.path());
    let out = exp.path().join("tracked");
    let bin = env!("CARGO_BIN_EXE_openptv");
    for extra in [&[][..], &["--backward"][..]] {
        let st = Command::new(bin)
            .arg("track")
            .arg(exp.path())
            .args(["--first", "10000", "--last", "10004", "--quiet", "--out"])
            .arg(&out)
            .args(extra)
            .status()
            .unwrap();
        assert!(st.success());
        let stage = if extra.is_empty() {
            "forward"
        } else {
            "backward"
        };
        for f in 10000..=10004 {
            for kind in ["rt_is", "ptv_is", "added"] {
                let n = format!("{kind}.{f}");
                let want = std::fs::read(c.join("reference_liboptv").join(stage).join(&n)).unwrap();
                assert_eq!(std::fs::read(out.join(&n)).unwrap(), want, "{stage}/{n}");
            }
        }
    }
    assert!(out.join("cam1.10004_targets").exists());
    assert_eq!(snapshot(exp.path()), before, "inputs unchanged");
    // A missing input is a clear error, not a panic.
    let o = Command::new(bin)
        .arg("track")
        .arg(exp.path())
        .args(["--first", "10000", "--last", "10009", "--quiet"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("rt_is.10005"), "{msg}");
}
