//! `openptv calibrate` on a copy of test_cavity (with the calibration-image detections that
//! `tools/calibration_reference.py` wrote with liboptv): from the shipped `.ori` it lands
//! where optv 0.3.2's `full_calibration` lands; with `--robust` from `.ori` files perturbed
//! by 3 mm / 0.01 rad it lands back within 0.5 mm / 1e-3 rad; failures leave the old files.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::copy_dir;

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

/// liboptv's rotation matrix `Rx(omega) Ry(phi) Rz(kappa)`, row-major.
fn rotation(omega: f64, phi: f64, kappa: f64) -> [f64; 9] {
    let m = openptv::camera::rotation_matrix(omega, phi, kappa);
    [
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    ]
}

fn deviation(a: &[f64; 6], b: &[f64; 6]) -> (f64, f64) {
    let p = (0..3).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max);
    let r = (3..6).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max);
    (p, r)
}

/// `openptv calibrate DIR --use-targets EXTRA...` (the liboptv detections of the fixtures).
fn run(dir: &Path, extra: &[&str]) -> std::process::Output {
    run_raw(dir, &[&["--use-targets"], extra].concat())
}

fn run_raw(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_openptv"))
        .arg("calibrate")
        .arg(dir)
        .args(args)
        .output()
        .unwrap()
}

/// Without `--use-targets` the targets are detected on the calibration images (PyPTV's
/// highpass + targ_rec with detect_plate.par): same landing as liboptv's.
#[test]
fn calibrate_with_detection_on_images_equals_liboptv() {
    let d = experiment();
    for k in 1..=4 {
        std::fs::remove_file(d.path().join(format!("cal/cam{k}.tif_targets"))).unwrap();
    }
    let out = run_raw(d.path(), &[]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("cam1: 43 points used"), "{stdout}");
    for k in 1..=4 {
        let got = ori_ext(&d.path().join(format!("cal/cam{k}.tif.ori")));
        let (p, r) = deviation(&got, &liboptv_ext(k));
        assert!(
            p < SAME_START_POS_MM && r < SAME_START_ANG_RAD,
            "cam{k}: {p} mm {r} rad"
        );
    }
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
    assert!(
        err.contains("cam3.tif_targets: no detections for calibration image"),
        "{err}"
    );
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

/// `--init man`: liboptv's raw orientation from man_ori.par / man_ori.dat first; on
/// test_cavity it leads to the same solution (same sortgrid matches), nothing written with
/// `--dry-run`.
#[test]
fn init_from_manual_points() {
    let d = experiment();
    let before = std::fs::read(d.path().join("cal/cam1.tif.ori")).unwrap();
    let out = run(d.path(), &["--init", "man", "--dry-run"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("cam1: 43 points used, RMS residual 1.043 px"),
        "{stdout}"
    );
    assert!(
        stdout.contains("cam4: 70 points used, RMS residual 1.321 px"),
        "{stdout}"
    );
    assert_eq!(
        std::fs::read(d.path().join("cal/cam1.tif.ori")).unwrap(),
        before
    );
    assert!(!d.path().join("cal/cam1.tif.ori.bck").exists());
}

/// Issue 20: `--init clicks` from default `.ori` files (camera at the origin, no rotation;
/// the shipped interior orientation and glass vector): the pose from the 4 clicks of
/// man_ori.dat, then sortgrid + orient, lands within 0.05 mm and 1e-4 rad of the
/// calibration from the shipped `.ori` (liboptv's full_calibration from the shipped start,
/// the fixtures of tools/calibration_reference.py).
#[test]
fn init_from_clicks_with_default_ori() {
    let d = experiment();
    for k in 1..=4 {
        let p = d.path().join(format!("cal/cam{k}.tif.ori"));
        let t = std::fs::read_to_string(&p).unwrap();
        let lines: Vec<&str> = t.lines().collect();
        // Position, angles and the rotation matrix of a camera at the origin; keep the rest.
        let mut out = vec![
            "0.0 0.0 0.0",
            "0.0 0.0 0.0",
            "",
            "1.0 0.0 0.0",
            "0.0 1.0 0.0",
            "0.0 0.0 1.0",
        ];
        out.extend(&lines[6..]);
        std::fs::write(&p, out.join("\n") + "\n").unwrap();
    }
    // liboptv's raw orientation cannot start from there.
    let man = run(d.path(), &["--init", "man", "--dry-run"]);
    assert!(!man.status.success());
    let out = run(d.path(), &["--init", "clicks"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("cam1: pose from 4 clicks"), "{stdout}");
    for k in 1..=4 {
        let got = ori_ext(&d.path().join(format!("cal/cam{k}.tif.ori")));
        let want = liboptv_ext(k);
        let (p, _) = deviation(&got, &want);
        // The shipped angles are not reduced to one turn (omega -56.5 rad): compare the
        // rotations (a matrix entry moves by at most the angle change).
        let (a, b) = (
            rotation(got[3], got[4], got[5]),
            rotation(want[3], want[4], want[5]),
        );
        let r = (0..9).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max);
        assert!(
            p < SAME_START_POS_MM && r < SAME_START_ANG_RAD,
            "cam{k}: {p} mm {r} (rotation matrix)"
        );
    }
}

/// `--dumbbell` on generated data: test_cavity's cameras see a 25 mm dumbbell in 30 frames
/// (`_targets` files with the two ends in varying order); cameras 2-4 start 1 mm / 3e-3 rad
/// off; camera 1 is fixed. The cameras are recovered (issue 7: 0.1 mm, 1e-4 rad).
#[test]
fn dumbbell_from_sequence_targets() {
    use openptv::formats::ori::{format_ori, read_calibration};
    use openptv::formats::targets::format_targets;
    use openptv::projection::point_to_pixel;
    use openptv::target::Target;
    let d = experiment();
    let cal = |k: usize| {
        read_calibration(
            &d.path().join(format!("cal/cam{k}.tif.ori")),
            Some(&d.path().join(format!("cal/cam{k}.tif.addpar"))),
        )
        .unwrap()
    };
    let truth: Vec<_> = (1..=4).map(cal).collect();
    let cpar =
        openptv::formats::par::read_control_par(&d.path().join("parameters/ptv.par")).unwrap();
    std::fs::create_dir_all(d.path().join("img")).unwrap();
    std::fs::write(
        d.path().join("parameters/sequence.par"),
        "img/cam1.%d\nimg/cam2.%d\nimg/cam3.%d\nimg/cam4.%d\n20001\n20030\n",
    )
    .unwrap();
    for (i, frame) in (20001..=20030).enumerate() {
        let t = i as f64;
        let c = [
            15.0 * (0.7 * t).sin(),
            10.0 * (0.4 * t).cos(),
            10.0 * (0.9 * t).sin(),
        ];
        let dir = [
            (0.5 * t).cos(),
            (0.5 * t).sin() * (0.3 * t).cos(),
            (0.3 * t).sin(),
        ];
        let nd = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
        let end = |s: f64| {
            [
                c[0] + s * 12.5 * dir[0] / nd,
                c[1] + s * 12.5 * dir[1] / nd,
                c[2] + s * 12.5 * dir[2] / nd,
            ]
        };
        for (k, cal) in truth.iter().enumerate() {
            let mut ts: Vec<Target> = [end(1.0), end(-1.0)]
                .iter()
                .map(|&p| {
                    let (x, y) = point_to_pixel(p, cal, &cpar);
                    Target {
                        pnr: 0,
                        x,
                        y,
                        n: 20,
                        nx: 5,
                        ny: 5,
                        sumg: 2000,
                        tnr: -1,
                    }
                })
                .collect();
            if (i + k) % 2 == 1 {
                ts.reverse();
            }
            for (j, t) in ts.iter_mut().enumerate() {
                t.pnr = j as i32;
            }
            std::fs::write(
                d.path().join(format!("img/cam{}.{frame}_targets", k + 1)),
                format_targets(&ts),
            )
            .unwrap();
        }
    }
    for (k, t) in truth.iter().enumerate().skip(1) {
        let mut c = *t;
        let s = if k % 2 == 0 { 1.0 } else { -1.0 };
        c.ext.x0 += s;
        c.ext.y0 -= s;
        c.ext.omega += 3e-3 * s;
        c.ext.phi -= 3e-3 * s;
        c.ext.update_rotation();
        std::fs::write(
            d.path().join(format!("cal/cam{}.tif.ori", k + 1)),
            format_ori(&c),
        )
        .unwrap();
    }
    let out = run_raw(d.path(), &["--dumbbell"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("30 frames with 2 targets in every camera, 30 used"),
        "{stdout}"
    );
    for k in 1..=4 {
        let got = ori_ext(&d.path().join(format!("cal/cam{k}.tif.ori")));
        let e = &truth[k - 1].ext;
        let want = [e.x0, e.y0, e.z0, e.omega, e.phi, e.kappa];
        let (p, r) = deviation(&got, &want);
        assert!(p < 0.1 && r < 1e-4, "cam{k}: {p} mm {r} rad\n{stdout}");
    }
}
