//! `openptv calibrate` on a copy of test_cavity (with the calibration-image detections that
//! `tools/calibration_reference.py` wrote with liboptv): from the shipped `.ori` it lands
//! where optv 0.3.2's `full_calibration` lands; with `--robust` from `.ori` files perturbed
//! by 3 mm / 0.01 rad it lands back within 0.5 mm / 1e-3 rad; failures leave the old files.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Issue 7: agreement with liboptv's full_calibration from the same start, mm.
const SAME_START_POS_MM: f64 = 0.05;
/// Issue 7: agreement with liboptv's full_calibration from the same start, rad.
const SAME_START_ANG_RAD: f64 = 1e-4;
/// Issue 7: recovery from the perturbed start, mm.
const RECOVERY_POS_MM: f64 = 0.5;
/// Issue 7: recovery from the perturbed start, rad.
const RECOVERY_ANG_RAD: f64 = 1e-3;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}
fn fixtures() -> PathBuf {
    repo().join("crates/openptv/tests/fixtures/calibration/test_cavity")
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let t = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &t);
        } else {
            std::fs::copy(e.path(), t).unwrap();
        }
    }
}

/// A copy of test_cavity (parameters, cal) with the liboptv detections of the calibration
/// images as `cal/camN.tif_targets`.
fn experiment() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    for sub in ["parameters", "cal"] {
        copy_dir(
            &repo().join("data/test_cavity").join(sub),
            &d.path().join(sub),
        );
    }
    for k in 1..=4 {
        let name = format!("cam{k}.tif_targets");
        std::fs::copy(fixtures().join(&name), d.path().join("cal").join(&name)).unwrap();
    }
    d
}

fn ori_ext(p: &Path) -> [f64; 6] {
    let t = std::fs::read_to_string(p).unwrap();
    let v: Vec<f64> = t
        .split_whitespace()
        .take(6)
        .map(|x| x.parse().unwrap())
        .collect();
    [v[0], v[1], v[2], v[3], v[4], v[5]]
}

fn liboptv_ext(k: usize) -> [f64; 6] {
    let t = std::fs::read_to_string(fixtures().join(format!("full_cam{k}_ext.txt"))).unwrap();
    let m: HashMap<&str, Vec<f64>> = t
        .lines()
        .map(|l| {
            let mut it = l.split_whitespace();
            (it.next().unwrap(), it.map(|x| x.parse().unwrap()).collect())
        })
        .collect();
    let e = &m["ext"];
    [e[0], e[1], e[2], e[3], e[4], e[5]]
}

fn deviation(a: &[f64; 6], b: &[f64; 6]) -> (f64, f64) {
    let p = (0..3).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max);
    let r = (3..6).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max);
    (p, r)
}

fn run(dir: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_openptv"))
        .arg("calibrate")
        .arg(dir)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn calibrate_from_shipped_ori_equals_liboptv() {
    let d = experiment();
    let old = std::fs::read(d.path().join("cal/cam1.tif.ori")).unwrap();
    let out = run(d.path(), &[]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("cam1: 43 points used"), "{stdout}");
    assert!(stdout.contains("RMS residual 1.043 px"), "{stdout}");
    assert!(
        stdout.contains("x0 =    81.31150230 +/- 1.29e0 mm"),
        "{stdout}"
    );
    for k in 1..=4 {
        let got = ori_ext(&d.path().join(format!("cal/cam{k}.tif.ori")));
        let (p, r) = deviation(&got, &liboptv_ext(k));
        assert!(
            p < SAME_START_POS_MM && r < SAME_START_ANG_RAD,
            "cam{k}: {p} mm {r} rad"
        );
        let svg = std::fs::read_to_string(d.path().join(format!("cal/cam{k}.tif.residuals.svg")))
            .unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("<line"));
    }
    assert_eq!(
        std::fs::read(d.path().join("cal/cam1.tif.ori.bck")).unwrap(),
        old
    );
    assert!(d.path().join("cal/cam1.tif.addpar.bck").exists());
}

fn perturb_ori(p: &Path, cam: usize) {
    let t = std::fs::read_to_string(p).unwrap();
    let mut v: Vec<f64> = t.split_whitespace().map(|x| x.parse().unwrap()).collect();
    let s = if cam % 2 == 0 { 1.0 } else { -1.0 };
    for (i, d) in [3.0, -3.0, 3.0, 0.01, -0.01, 0.01].iter().enumerate() {
        v[i] += s * d;
    }
    let txt: Vec<String> = v.iter().map(|x| format!("{x:.10}")).collect();
    std::fs::write(p, txt.join("\n")).unwrap();
}

#[test]
fn robust_calibrate_recovers_perturbed_ori() {
    let d = experiment();
    for cam in 0..4 {
        perturb_ori(&d.path().join(format!("cal/cam{}.tif.ori", cam + 1)), cam);
    }
    let out = run(d.path(), &["--robust"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for k in 1..=4 {
        let got = ori_ext(&d.path().join(format!("cal/cam{k}.tif.ori")));
        let (p, r) = deviation(&got, &liboptv_ext(k));
        assert!(
            p < RECOVERY_POS_MM && r < RECOVERY_ANG_RAD,
            "cam{k}: {p} mm {r} rad"
        );
    }
}

#[test]
fn failures_leave_old_ori_in_place() {
    let d = experiment();
    let cal = d.path().join("cal");
    let before: Vec<Vec<u8>> = (1..=4)
        .map(|k| std::fs::read(cal.join(format!("cam{k}.tif.ori"))).unwrap())
        .collect();
    // Too few points in camera 2; camera 3 has no detections at all.
    std::fs::write(
        cal.join("cam2.tif_targets"),
        "2\n   0  100.0000  100.0000    10     3     3  1000    -1\n   1  200.0000  200.0000    10     3     3  1000    -1\n",
    )
    .unwrap();
    std::fs::remove_file(cal.join("cam3.tif_targets")).unwrap();
    let out = run(d.path(), &[]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no .ori/.addpar written"), "{err}");
    assert!(err.contains("cam2: too few calibration points"), "{err}");
    assert!(err.contains("cam3.tif_targets: no detections"), "{err}");
    for k in 1..=4 {
        assert_eq!(
            std::fs::read(cal.join(format!("cam{k}.tif.ori"))).unwrap(),
            before[k - 1]
        );
        assert!(!cal.join(format!("cam{k}.tif.ori.bck")).exists());
    }
    // liboptv does not converge with k1 and k2 free on test_cavity (fixture full_cam1_k1k2).
    std::fs::write(
        d.path().join("parameters/orient.par"),
        "0\n0\n0\n0\n1\n1\n0\n0\n0\n0\n0\n0\n",
    )
    .unwrap();
    let out = run(d.path(), &["--cam", "1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cam1: orientation did not converge in 80 iterations"),
        "{err}"
    );
    assert_eq!(std::fs::read(cal.join("cam1.tif.ori")).unwrap(), before[0]);
    std::fs::write(
        d.path().join("parameters/orient.par"),
        "0\n0\n0\n0\n0\n0\n0\n0\n0\n0\n0\n0\n",
    )
    .unwrap();
    // A single camera that is fine still works with --cam.
    let out = run(d.path(), &["--cam", "1"]);
    assert!(out.status.success());
    let out = run(d.path(), &["--cam", "5"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("cameras 1..4"));
}
