//! Differential tests of the calibration against liboptv (optv 0.3.2) on test_cavity: the
//! fixtures in `tests/fixtures/calibration/test_cavity/` were written by
//! `tools/calibration_reference.py` (see its docstring for what each file holds).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use openptv::calibration::{orient, raw_orient, sortgrid, CalibError, PT_UNUSED};
use openptv::camera::Calibration;
use openptv::formats::calblock::{
    man_ori_fix, parse_man_ori_dat, parse_man_ori_par, read_calblock, read_sortgrid_par,
};
use openptv::formats::ori::read_calibration;
use openptv::formats::par::read_control_par;
use openptv::formats::targets::read_targets;
use openptv::params::{ControlParams, OrientParams};
use openptv::vec3::Vec3;

/// Agreement of positions with liboptv, mm. Both sides run the same float operations (on the
/// development machine they agree to 1e-11 mm / 1e-13 rad); the
/// margin covers libm differences amplified by the iteration.
const POS_TOL: f64 = 1e-9;
/// Agreement of angles with liboptv, rad.
const ANG_TOL: f64 = 1e-11;
/// Agreement of interior / distortion parameters (mm or dimensionless).
const INT_TOL: f64 = 1e-11;
/// Agreement of residuals and standard errors (relative).
const REL_TOL: f64 = 1e-8;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}
fn cavity(p: &str) -> PathBuf {
    root().join("data/test_cavity").join(p)
}
fn fixture(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/calibration/test_cavity")
        .join(p)
}

fn kv(path: &Path) -> HashMap<String, Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            let k = it.next()?.to_string();
            Some((k, it.map(|v| v.parse::<f64>().unwrap()).collect()))
        })
        .collect()
}

struct Setup {
    cpar: ControlParams,
    fix: Vec<Vec3>,
    cals: Vec<Calibration>,
    eps: f64,
}

fn setup() -> Setup {
    let cpar = read_control_par(&cavity("parameters/ptv.par")).unwrap();
    let fix = read_calblock(&cavity("cal/target_on_a_side.txt"))
        .unwrap()
        .iter()
        .map(|p| p.pos)
        .collect();
    let cals = (1..=4)
        .map(|k| {
            read_calibration(
                &cavity(&format!("cal/cam{k}.tif.ori")),
                Some(&cavity(&format!("cal/cam{k}.tif.addpar"))),
            )
            .unwrap()
        })
        .collect();
    let eps = read_sortgrid_par(&cavity("parameters/sortgrid.par")).unwrap();
    Setup {
        cpar,
        fix,
        cals,
        eps,
    }
}

/// The perturbation of `tools/calibration_reference.py`.
pub fn perturb(c: &Calibration, cam: usize) -> Calibration {
    let s = if cam % 2 == 0 { 1.0 } else { -1.0 };
    let mut c = *c;
    c.ext.x0 += 3.0 * s;
    c.ext.y0 -= 3.0 * s;
    c.ext.z0 += 3.0 * s;
    c.ext.omega += 0.01 * s;
    c.ext.phi -= 0.01 * s;
    c.ext.kappa += 0.01 * s;
    c.ext.update_rotation();
    c
}

fn flags(case: &str) -> OrientParams {
    let mut f = OrientParams::default();
    match case {
        "ccxhyh" => {
            f.ccflag = true;
            f.xhflag = true;
            f.yhflag = true;
        }
        "k1k2" => {
            f.k1flag = true;
            f.k2flag = true;
        }
        "affine" => {
            f.scxflag = true;
            f.sheflag = true;
        }
        "p1p2" => {
            f.p1flag = true;
            f.p2flag = true;
        }
        _ => {}
    }
    f
}

fn close_rel(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1e-12 + b.abs())
}

fn check_cal(c: &Calibration, want: &HashMap<String, Vec<f64>>, what: &str) {
    let e = &c.ext;
    let ext = [e.x0, e.y0, e.z0, e.omega, e.phi, e.kappa];
    for (i, (&g, &w)) in ext.iter().zip(&want["ext"]).enumerate() {
        let tol = if i < 3 { POS_TOL } else { ANG_TOL };
        assert!((g - w).abs() < tol, "{what}: ext[{i}] {g} vs liboptv {w}");
    }
    let int = [c.int.xh, c.int.yh, c.int.cc];
    let a = &c.added;
    let added = [a.k1, a.k2, a.k3, a.p1, a.p2, a.scx, a.she];
    for (i, (&g, &w)) in int
        .iter()
        .chain(&added)
        .zip(want["int"].iter().chain(&want["added"]))
        .enumerate()
    {
        assert!(
            (g - w).abs() < INT_TOL,
            "{what}: interior/added[{i}] {g} vs liboptv {w}"
        );
    }
}

#[test]
fn sortgrid_full_calibration_and_raw_orient_equal_liboptv() {
    let s = setup();
    let text = std::fs::read_to_string(cavity("parameters/man_ori.par")).unwrap();
    let rows = parse_man_ori_par(&cavity("parameters/man_ori.par"), &text, 4).unwrap();
    let text = std::fs::read_to_string(cavity("parameters/man_ori.dat")).unwrap();
    let clicks = parse_man_ori_dat(&cavity("parameters/man_ori.dat"), &text, 4).unwrap();
    let calblock = read_calblock(&cavity("cal/target_on_a_side.txt")).unwrap();
    for cam in 0..4 {
        let k = cam + 1;
        let det = read_targets(&fixture(&format!("cam{k}.tif_targets"))).unwrap();
        let sorted = sortgrid(&s.cals[cam], &s.cpar, &s.fix, &det, s.eps);
        let text = std::fs::read_to_string(fixture(&format!("sortgrid_cam{k}.txt"))).unwrap();
        for (i, line) in text.lines().enumerate() {
            let v: Vec<&str> = line.split_whitespace().collect();
            let pnr: i32 = v[1].parse().unwrap();
            assert_eq!(sorted[i].pnr, pnr, "cam{k} sortgrid row {i}");
            if pnr != PT_UNUSED {
                assert_eq!(sorted[i].x, v[2].parse::<f64>().unwrap());
                assert_eq!(sorted[i].y, v[3].parse::<f64>().unwrap());
            }
        }
        for case in ["ext", "ccxhyh", "k1k2", "affine", "p1p2"] {
            let want = kv(&fixture(&format!("full_cam{k}_{case}.txt")));
            let got = orient(&s.cals[cam], &s.cpar, &s.fix, &sorted, &flags(case));
            let what = format!("cam{k} {case}");
            if want["converged"][0] == 0.0 {
                assert!(
                    matches!(got, Err(CalibError::NotConverged { .. })),
                    "{what}: liboptv does not converge, we got {got:?}"
                );
                continue;
            }
            let r = got.unwrap_or_else(|e| panic!("{what}: {e}"));
            check_cal(&r.cal, &want, &what);
            let used: Vec<usize> = want["used"].iter().map(|&u| u as usize).collect();
            assert_eq!(r.used, used, "{what}: used points");
            for (i, (&g, &w)) in r.residuals.iter().zip(&want["resid"]).enumerate() {
                assert!(
                    close_rel(g, w, REL_TOL) || (g - w).abs() < 1e-12,
                    "{what}: resid[{i}] {g} vs {w}"
                );
            }
            for (i, (&g, &w)) in r.sigmabeta.iter().zip(&want["sigmabeta"]).enumerate() {
                assert!(
                    close_rel(g, w, REL_TOL),
                    "{what}: sigmabeta[{i}] {g} vs {w}"
                );
            }
        }
        // liboptv from the perturbed start: sortgrid mismatches and the fit lands far away;
        // the compatible pipeline must land at the same place.
        let pc = perturb(&s.cals[cam], cam);
        let sp = sortgrid(&pc, &s.cpar, &s.fix, &det, s.eps);
        let want = kv(&fixture(&format!("full_cam{k}_perturbed.txt")));
        let got = orient(&pc, &s.cpar, &s.fix, &sp, &OrientParams::default());
        if want["converged"][0] == 0.0 {
            assert!(got.is_err(), "cam{k} perturbed");
        } else {
            check_cal(&got.unwrap().cal, &want, &format!("cam{k} perturbed"));
        }

        let fix4 = man_ori_fix(&calblock, &rows[cam]).unwrap();
        let want = kv(&fixture(&format!("raw_cam{k}.txt")));
        let r = raw_orient(&s.cals[cam], &s.cpar, &fix4, &clicks[cam]).unwrap();
        assert_eq!(r.converged, want["converged"][0] == 1.0, "cam{k} raw");
        check_cal(&r.cal, &want, &format!("cam{k} raw_orient"));
    }
}
