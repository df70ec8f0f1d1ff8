//! The robust target-plate calibration on test_cavity: from `.ori` files perturbed by 3 mm
//! and 0.01 rad it lands back where liboptv's `full_calibration` lands from the shipped
//! `.ori` (fixtures of `tools/calibration_reference.py`, case "ext"), while liboptv itself
//! lands far away from that start (case "perturbed").

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use openptv::calibration::{calibrate_plate_robust, RobustOptions};
use openptv::camera::Calibration;
use openptv::formats::calblock::{read_calblock, read_sortgrid_par, read_targets};
use openptv::formats::ori::read_calibration;
use openptv::formats::par::read_control_par;
use openptv::params::OrientParams;

/// Required recovery of the camera position, mm (issue 7).
const POS_RECOVERY_MM: f64 = 0.5;
/// Required recovery of the angles, rad (issue 7).
const ANG_RECOVERY_RAD: f64 = 1e-3;

fn cavity(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity").join(p)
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

/// The perturbation of `tools/calibration_reference.py`.
fn perturb(c: &Calibration, cam: usize) -> Calibration {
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

#[test]
fn robust_recovers_from_perturbed_ori_on_test_cavity() {
    let cpar = read_control_par(&cavity("parameters/ptv.par")).unwrap();
    let fix: Vec<_> = read_calblock(&cavity("cal/target_on_a_side.txt"))
        .unwrap()
        .iter()
        .map(|p| p.pos)
        .collect();
    let eps = read_sortgrid_par(&cavity("parameters/sortgrid.par")).unwrap();
    let opts = RobustOptions {
        eps,
        ..RobustOptions::default()
    };
    for cam in 0..4 {
        let k = cam + 1;
        let shipped = read_calibration(
            &cavity(&format!("cal/cam{k}.tif.ori")),
            Some(&cavity(&format!("cal/cam{k}.tif.addpar"))),
        )
        .unwrap();
        let det = read_targets(&fixture(&format!("cam{k}.tif_targets"))).unwrap();
        let want = kv(&fixture(&format!("full_cam{k}_ext.txt")))["ext"].clone();
        let bad = kv(&fixture(&format!("full_cam{k}_perturbed.txt")));
        let start = perturb(&shipped, cam);
        let r = calibrate_plate_robust(&start, &cpar, &fix, &det, &OrientParams::default(), &opts)
            .unwrap();
        let e = &r.orient.cal.ext;
        let got = [e.x0, e.y0, e.z0, e.omega, e.phi, e.kappa];
        let dpos = (0..3).map(|i| (got[i] - want[i]).abs()).fold(0.0, f64::max);
        let dang = (3..6).map(|i| (got[i] - want[i]).abs()).fold(0.0, f64::max);
        let lib_dpos = if bad["converged"][0] == 1.0 {
            (0..3).map(|i| (bad["ext"][i] - want[i]).abs()).fold(0.0, f64::max)
        } else {
            f64::NAN
        };
        eprintln!(
            "cam{k}: robust |dpos| {dpos:.4} mm |dang| {dang:.2e} rad, {} used, {} rejected, {} rounds; liboptv from the same start: |dpos| {lib_dpos:.1} mm",
            r.orient.used.len(),
            r.rejected.len(),
            r.rounds
        );
        assert!(dpos < POS_RECOVERY_MM, "cam{k}: position off by {dpos} mm");
        assert!(dang < ANG_RECOVERY_RAD, "cam{k}: angle off by {dang} rad");
    }
}
