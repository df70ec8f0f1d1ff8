//! `openptv detect` end to end on a copy of the bundled test_cavity: `_targets` files where
//! liboptv writes them, equal to liboptv 0.3.2's (`data/test_cavity/reference_liboptv/detect`,
//! made by `tools/liboptv_reference.py`); `--out`; `pft_version.par`'s Existing_Target; and
//! clear errors for damaged images and size mismatches.

use std::path::Path;
use std::process::Command;

/// The reference holds `%9.4f` positions; we print the same format, so the text matches
/// except where a last-digit rounding could differ: compare numbers within this (pixels).
const POSITION_TOL_PX: f64 = 1e-3;

mod common;
use common::{cavity, copy_dir};

/// A scratch copy of test_cavity without its reference outputs.
fn scratch() -> tempfile::TempDir {
    let tmp = tempfile::tempdir().unwrap();
    for d in ["parameters", "cal", "img"] {
        copy_dir(&cavity().join(d), &tmp.path().join(d));
    }
    tmp
}

fn openptv(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_openptv"))
        .args(args)
        .output()
        .unwrap()
}

fn assert_same_targets(got: &Path, want: &Path) {
    let g = std::fs::read_to_string(got).unwrap_or_else(|e| panic!("{}: {e}", got.display()));
    let w = std::fs::read_to_string(want).unwrap();
    let (gl, wl): (Vec<&str>, Vec<&str>) = (g.lines().collect(), w.lines().collect());
    assert_eq!(gl.len(), wl.len(), "{}", got.display());
    assert_eq!(gl[0], wl[0]);
    for (a, b) in gl[1..].iter().zip(&wl[1..]) {
        let a: Vec<f64> = a.split_whitespace().map(|v| v.parse().unwrap()).collect();
        let b: Vec<f64> = b.split_whitespace().map(|v| v.parse().unwrap()).collect();
        // pnr n nx ny sumg identical; tnr is -1 here (the reference has it after
        // correspondences).
        assert_eq!(
            [a[0], a[3], a[4], a[5], a[6]],
            [b[0], b[3], b[4], b[5], b[6]]
        );
        assert!((a[1] - b[1]).abs() <= POSITION_TOL_PX && (a[2] - b[2]).abs() <= POSITION_TOL_PX);
        assert_eq!(a[7], -1.0);
    }
}

#[test]
fn detect_writes_liboptv_targets_next_to_the_images() {
    let tmp = scratch();
    let exp = tmp.path().to_str().unwrap();
    let out = openptv(&["detect", exp, "--first", "10000", "--last", "10004"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let refdir = cavity().join("reference_liboptv/detect");
    let mut n = 0;
    for cam in 1..=4 {
        for frame in 10000..=10004 {
            let name = format!("cam{cam}.{frame}_targets");
            assert_same_targets(&tmp.path().join("img").join(&name), &refdir.join(&name));
            n += 1;
        }
    }
    assert_eq!(n, 20);

    // --out: the same relative paths under another folder; the experiment is not touched.
    let out_dir = tempfile::tempdir().unwrap();
    let out = openptv(&[
        "detect",
        exp,
        "--first",
        "10001",
        "--last",
        "10001",
        "--out",
        out_dir.path().to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_same_targets(
        &out_dir.path().join("img/cam3.10001_targets"),
        &refdir.join("cam3.10001_targets"),
    );

    // Existing_Target = 1: the existing files are used (here: replaced by a 1-target file,
    // which detection would never produce), not the images.
    std::fs::write(tmp.path().join("parameters/pft_version.par"), "1\n").unwrap();
    let one = "1\n   0  100.0000  200.0000    10     3     3   999    -1\n";
    for cam in 1..=4 {
        std::fs::write(tmp.path().join(format!("img/cam{cam}.10002_targets")), one).unwrap();
    }
    let out3 = tempfile::tempdir().unwrap();
    let out = openptv(&[
        "detect",
        exp,
        "--first",
        "10002",
        "--last",
        "10002",
        "--out",
        out3.path().to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got = std::fs::read_to_string(out3.path().join("img/cam2.10002_targets")).unwrap();
    assert_eq!(got, one);
}

#[test]
fn damaged_images_and_size_mismatch_are_reported() {
    let tmp = scratch();
    let exp = tmp.path().to_str().unwrap();
    // Truncated image file.
    let img = tmp.path().join("img/cam2.10003");
    let bytes = std::fs::read(&img).unwrap();
    std::fs::write(&img, &bytes[..bytes.len() / 4]).unwrap();
    let out = openptv(&["detect", exp, "--first", "10003", "--last", "10003"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cam2.10003"), "{err}");
    // Missing image.
    std::fs::remove_file(&img).unwrap();
    let out = openptv(&["detect", exp, "--first", "10003", "--last", "10003"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("cam2.10003"), "{err}");
    // ptv.par says 1024 x 1024: every 1280 x 1024 image is rejected by name and size.
    let ptv = tmp.path().join("parameters/ptv.par");
    let text = std::fs::read_to_string(&ptv)
        .unwrap()
        .replace("\n1280\n", "\n1024\n");
    std::fs::write(&ptv, text).unwrap();
    let out = openptv(&["detect", exp, "--first", "10000", "--last", "10000"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("1280 x 1024") && err.contains("1024 x 1024"),
        "{err}"
    );
}
