//! liboptv's own calibration tests (`check_orientation.c`, `check_sortgrid.c`, and
//! `py_bind/test/test_orientation.py`), reproduced with the fodder files copied into
//! `data/liboptv_fodder/calibration/`. Reference figures: spec section 5.9/5.10/6.1
//! (the test files' assertions, and the values marked [verified] there, obtained by running
//! liboptv HEAD).

use std::path::{Path, PathBuf};

use openptv::calibration::{
    nearest_neighbour_pix, orient, raw_orient, sortgrid, OrientResult, PT_UNUSED,
};
use openptv::camera::Calibration;
use openptv::formats::calblock::{
    man_ori_fix, parse_man_ori_par, read_calblock, read_sortgrid_par,
};
use openptv::formats::ori::read_calibration;
use openptv::formats::par::{read_control_par, read_orient_par};
use openptv::formats::targets::read_targets;
use openptv::params::ControlParams;
use openptv::projection::point_to_pixel;
use openptv::target::Target;
use openptv::vec3::Vec3;

fn fodder(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/liboptv_fodder/calibration")
        .join(name)
}

fn cal(ori: &str) -> Calibration {
    read_calibration(&fodder(ori), Some(&fodder("cam1.tif.addpar"))).unwrap()
}

fn cpar() -> ControlParams {
    read_control_par(&fodder("ptv.par")).unwrap()
}

fn target(pnr: i32, x: f64, y: f64) -> Target {
    Target {
        pnr,
        x,
        y,
        n: 0,
        nx: 0,
        ny: 0,
        sumg: 0,
        tnr: -1,
    }
}

/// The 64-point grid of `test_orient`: `(10 ix - 60, 5 iy, 5 iz)`.
fn grid64() -> Vec<Vec3> {
    let mut v = Vec::new();
    for ix in 0..4 {
        for iy in 0..4 {
            for iz in 0..4 {
                v.push([(ix * 10 - 60) as f64, (iy * 5) as f64, (iz * 5) as f64]);
            }
        }
    }
    v
}

fn ext_diff(a: &Calibration, b: &Calibration, ang_div: f64) -> f64 {
    (a.ext.x0 - b.ext.x0).abs()
        + (a.ext.y0 - b.ext.y0).abs()
        + (a.ext.z0 - b.ext.z0).abs()
        + ((a.ext.omega - b.ext.omega).abs()
            + (a.ext.phi - b.ext.phi).abs()
            + (a.ext.kappa - b.ext.kappa).abs())
            / ang_div
}

fn perturb(c: &mut Calibration) {
    c.ext.x0 -= 15.0;
    c.ext.y0 += 15.0;
    c.ext.z0 -= 15.0;
    c.ext.omega -= 0.5;
    c.ext.phi += 0.5;
    c.ext.kappa += 0.5;
    c.ext.update_rotation();
}

/// `check_orientation.c` test_orient: exact recovery (tolerance 1e-6 of the C test), then the
/// figure 19.495073 (1e-6) with cc and xh freed and yh left wrong.
#[test]
fn check_orientation_test_orient() {
    const RECOVERY_TOL: f64 = 1e-6; // sum of |d pos| mm + |d ang| rad, from the C test
    const FIGURE_TOL: f64 = 1e-6; // C test tolerance on 19.495073
    let org = cal("sym_cam1.tif.ori");
    let cpar = cpar();
    let fix = grid64();
    let pix: Vec<Target> = fix
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let (x, y) = point_to_pixel(p, &org, &cpar);
            target(i as i32, x, y)
        })
        .collect();
    let mut opar = read_orient_par(&fodder("orient.par")).unwrap();
    let mut c = org;
    perturb(&mut c);
    let r: OrientResult = orient(&c, &cpar, &fix, &pix, &opar).unwrap();
    assert!(ext_diff(&r.cal, &org, 1.0) < RECOVERY_TOL);
    assert_eq!(r.used.len(), 64);
    assert_eq!(r.residuals.len(), 2 * 64 + 10);
    assert!(r.sigma0() < 1e-10, "sigma0 {}", r.sigma0());

    let mut c = r.cal;
    perturb(&mut c);
    c.int.cc -= 5.0;
    c.int.xh += 1.0;
    c.int.yh -= 1.0;
    opar.ccflag = true;
    opar.xhflag = true;
    let r = orient(&c, &cpar, &fix, &pix, &opar).unwrap();
    let d = ext_diff(&r.cal, &org, 180.0);
    assert!((d - 19.495073).abs() < FIGURE_TOL, "figure {d}");
    // The spec's [verified] run of liboptv HEAD: cc 95.000725, xh 0.999639, sigma0 5.44e-3.
    assert!(
        (r.cal.int.cc - 95.000725).abs() < 1e-6,
        "cc {}",
        r.cal.int.cc
    );
    assert!(
        (r.cal.int.xh - 0.999639).abs() < 1e-6,
        "xh {}",
        r.cal.int.xh
    );
    assert!((r.sigma0() - 5.44e-3).abs() < 1e-5, "sigma0 {}", r.sigma0());
    assert_eq!(r.cal.int.yh, c.int.yh);
}

/// `check_orientation.c` test_raw_orient: man_ori.par camera 0 picks calblock rows 1 2 4 5
/// (`fix4[3][2] == 8`); projected with cal/cam1.tif.ori, y jiggled by -0.1 px, raw_orient
/// converges within 1e-3 of the file's orientation.
#[test]
fn check_orientation_test_raw_orient() {
    const RAW_TOL: f64 = 1e-3; // sum of |d pos| mm + |d ang| rad, from the C test
    let cb = read_calblock(&fodder("calblock.txt")).unwrap();
    assert_eq!(cb.len(), 5);
    let text = std::fs::read_to_string(fodder("man_ori.par")).unwrap();
    let rows = parse_man_ori_par(&fodder("man_ori.par"), &text, 4).unwrap();
    assert_eq!(rows[0], [1, 2, 4, 5]);
    let fix4 = man_ori_fix(&cb, &rows[0]).unwrap();
    assert_eq!(fix4[3][2], 8.0);
    let org = cal("cam1.tif.ori");
    let cpar = cpar();
    let pix: Vec<(f64, f64)> = fix4
        .iter()
        .map(|&p| {
            let (x, y) = point_to_pixel(p, &org, &cpar);
            (x, y - 0.1)
        })
        .collect();
    let r = raw_orient(&org, &cpar, &fix4, &pix).unwrap();
    assert!(r.converged);
    assert!(ext_diff(&r.cal, &org, 1.0) < RAW_TOL);
    // [verified] liboptv HEAD result (spec 5.9), to the 6/8 printed digits.
    let e = &r.cal.ext;
    for (v, want, tol) in [
        (e.x0, 105.263381, 1e-6),
        (e.y0, 102.745732, 1e-6),
        (e.z0, 403.881548, 1e-6),
        (e.omega, -0.23834684, 1e-8),
        (e.phi, 0.24428087, 1e-8),
        (e.kappa, 0.05526173, 1e-8),
    ] {
        assert!((v - want).abs() < tol, "{v} vs {want}");
    }
}

/// `check_sortgrid.c`: nearest_neighbour_pix and sortgrid on sample_0042_targets.
#[test]
fn check_sortgrid() {
    let t = vec![target(0, 1127.0, 796.0), target(1, 796.0, 809.0)];
    assert_eq!(nearest_neighbour_pix(&t, 1127.0, 796.0, 0.0), None);
    assert_eq!(nearest_neighbour_pix(&t, 1127.0, 796.0, -1.0), None);
    assert_eq!(nearest_neighbour_pix(&t, -1127.0, -796.0, 1e-5), None);
    assert_eq!(nearest_neighbour_pix(&t, 1127.0, 796.0, 1e-5), Some(0));

    assert_eq!(read_sortgrid_par(&fodder("sortgrid.par")).unwrap(), 25.0);
    let pix = read_targets(&fodder("sample_0042_targets")).unwrap();
    assert_eq!(pix.len(), 2);
    let cb = read_calblock(&fodder("calblock.txt")).unwrap();
    let fix: Vec<Vec3> = cb.iter().map(|p| p.pos).collect();
    let c = cal("cam1.tif.ori");
    let cpar = cpar();
    let s = sortgrid(&c, &cpar, &fix, &pix, 25.0);
    assert_eq!(s.len(), 5);
    assert_eq!(s[0].pnr, PT_UNUSED);
    assert_eq!(s[1].pnr, PT_UNUSED);
    let s = sortgrid(&c, &cpar, &fix, &pix, 120.0);
    assert_eq!(s[1].pnr, 1);
    assert_eq!(s[1].x, 796.0);
}

/// `useflag` (orient.par's first value) selects the points by index as liboptv does
/// (1: odd, 2: even, 3: not divisible by 3); `interfflag` adds the two glass-tilt columns
/// (no liboptv figure exists for it: optv's full_calibration always passes 0) and, from
/// the exact calibration, stays there.
#[test]
fn useflag_and_interfflag() {
    let org = cal("sym_cam1.tif.ori");
    let cpar = cpar();
    let fix = grid64();
    let pix: Vec<Target> = fix
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let (x, y) = point_to_pixel(p, &org, &cpar);
            target(i as i32, x, y)
        })
        .collect();
    let mut opar = read_orient_par(&fodder("orient.par")).unwrap();
    for (flag, want) in [(1, 32), (2, 32), (3, 42)] {
        opar.useflag = flag;
        let r = orient(&org, &cpar, &fix, &pix, &opar).unwrap();
        assert_eq!(r.used.len(), want);
        assert!(r.used.iter().all(|&i| match flag {
            1 => i % 2 == 1,
            2 => i % 2 == 0,
            _ => i % 3 != 0,
        }));
    }
    opar.useflag = 0;
    opar.interfflag = true;
    let r = orient(&org, &cpar, &fix, &pix, &opar).unwrap();
    assert!(ext_diff(&r.cal, &org, 1.0) < 1e-6);
    for c in 0..3 {
        assert!((r.cal.glass[c] - org.glass[c]).abs() < 1e-6);
    }
    assert!(r.sigmabeta[16] > 0.0 && r.sigmabeta[17] > 0.0 && r.sigmabeta[18] == 0.0);
}
