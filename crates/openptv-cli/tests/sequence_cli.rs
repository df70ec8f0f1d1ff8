//! `openptv sequence` on the bundled test_cavity (frames 10000-10004): detection,
//! correspondences and 3D positions must write exactly liboptv 0.3.2's files
//! (`data/test_cavity/reference_liboptv/`, made by `tools/liboptv_reference.py`): every
//! `res/rt_is.FRAME` and every `_targets` file (with its `tnr` column) byte for byte.

use std::path::Path;
use std::process::Command;

#[test]
fn sequence_writes_liboptv_rt_is_and_targets_byte_identical() {
    let exp = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
    let out = tempfile::tempdir().unwrap();
    let status = Command::new(env!("CARGO_BIN_EXE_openptv"))
        .arg("sequence")
        .arg(&exp)
        .args(["--first", "10000", "--last", "10004", "--quiet", "--out"])
        .arg(out.path())
        .status()
        .unwrap();
    assert!(status.success());
    let reference = exp.join("reference_liboptv");
    for frame in 10000..=10004 {
        let ours = std::fs::read_to_string(out.path().join(format!("res/rt_is.{frame}"))).unwrap();
        let theirs =
            std::fs::read_to_string(reference.join(format!("sequence/rt_is.{frame}"))).unwrap();
        assert!(ours == theirs, "rt_is.{frame} differs");
        for cam in 1..=4 {
            let name = format!("cam{cam}.{frame}_targets");
            let ours = std::fs::read_to_string(out.path().join("img").join(&name)).unwrap();
            let theirs = std::fs::read_to_string(reference.join("detect").join(&name)).unwrap();
            assert!(ours == theirs, "{name} differs");
        }
    }
}
