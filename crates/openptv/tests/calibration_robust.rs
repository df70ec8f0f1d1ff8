//! The robust target-plate calibration on test_cavity: from `.ori` files perturbed by 3 mm
//! and 0.01 rad it lands back where liboptv's `full_calibration` lands from the shipped
//! `.ori` (fixtures of `tools/calibration_reference.py`, case "ext"), while liboptv itself
//! lands far away from that start (case "perturbed").

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use openptv::calibration::{calibrate_plate_robust, RobustOptions};
use openptv::camera::Calibration;
use openptv::formats::calblock::{read_calblock, read_sortgrid_par};
use openptv::formats::ori::read_calibration;
use openptv::formats::par::read_control_par;
use openptv::formats::targets::read_targets;
use openptv::params::OrientParams;

/// Required recovery of the camera position, mm (issue 7).
const POS_RECOVERY_MM: f64 = 0.5;
/// Required recovery of the angles, rad (issue 7).
const ANG_RECOVERY_RAD: f64 = 1e-3;

fn cavity(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/test_cavity")
        .join(p)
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

/// The perturbation of `tools/calibration_reference.py` (3 mm, 0.01 rad).
fn perturb(c: &Calibration, cam: usize) -> Calibration {
    perturb_by(c, cam, 3.0, 0.01)
}

/// The same sign pattern with other amplitudes (mm, rad).
fn perturb_by(c: &Calibration, cam: usize, dp: f64, da: f64) -> Calibration {
    let s = if cam % 2 == 0 { 1.0 } else { -1.0 };
    let mut c = *c;
    c.ext.x0 += dp * s;
    c.ext.y0 -= dp * s;
    c.ext.z0 += dp * s;
    c.ext.omega += da * s;
    c.ext.phi -= da * s;
    c.ext.kappa += da * s;
    c.ext.update_rotation();
    c
}

/// Beyond the target: from 10 mm / 0.03 rad off all four cameras still land on
/// liboptv's solution from the shipped start; from 20 mm / 0.05 rad cameras 1 and 4 are
/// reported unreliable instead of being silently wrong.
#[test]
fn robust_range_and_unreliable_report() {
    use openptv::calibration::CalibError;
    let cpar = read_control_par(&cavity("parameters/ptv.par")).unwrap();
    let fix: Vec<_> = read_calblock(&cavity("cal/target_on_a_side.txt"))
        .unwrap()
        .iter()
        .map(|p| p.pos)
        .collect();
    let opts = RobustOptions {
        eps: read_sortgrid_par(&cavity("parameters/sortgrid.par")).unwrap(),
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
        let f = OrientParams::default();
        let r = calibrate_plate_robust(
            &perturb_by(&shipped, cam, 10.0, 0.03),
            &cpar,
            &fix,
            &det,
            &f,
            &opts,
        )
        .unwrap();
        let e = &r.orient.cal.ext;
        let got = [e.x0, e.y0, e.z0, e.omega, e.phi, e.kappa];
        let dpos = (0..3).map(|i| (got[i] - want[i]).abs()).fold(0.0, f64::max);
        let dang = (3..6).map(|i| (got[i] - want[i]).abs()).fold(0.0, f64::max);
        assert!(
            dpos < POS_RECOVERY_MM && dang < ANG_RECOVERY_RAD,
            "cam{k} from 10 mm: {dpos} mm"
        );
        let far = calibrate_plate_robust(
            &perturb_by(&shipped, cam, 20.0, 0.05),
            &cpar,
            &fix,
            &det,
            &f,
            &opts,
        );
        if k == 1 || k == 4 {
            assert!(
                matches!(far, Err(CalibError::Unreliable(_))),
                "cam{k}: {far:?}"
            );
        }
    }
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
            (0..3)
                .map(|i| (bad["ext"][i] - want[i]).abs())
                .fold(0.0, f64::max)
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

/// With outlier rejection on, the perturbed start and the shipped start land at the same
/// place (self-consistency; the reference is our own result from the shipped `.ori`).
#[test]
fn robust_with_rejection_is_start_independent_on_test_cavity() {
    let cpar = read_control_par(&cavity("parameters/ptv.par")).unwrap();
    let fix: Vec<_> = read_calblock(&cavity("cal/target_on_a_side.txt"))
        .unwrap()
        .iter()
        .map(|p| p.pos)
        .collect();
    let opts = RobustOptions {
        eps: read_sortgrid_par(&cavity("parameters/sortgrid.par")).unwrap(),
        final_reject_k: Some(3.0),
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
        let f = OrientParams::default();
        let a = calibrate_plate_robust(&shipped, &cpar, &fix, &det, &f, &opts).unwrap();
        let b =
            calibrate_plate_robust(&perturb(&shipped, cam), &cpar, &fix, &det, &f, &opts).unwrap();
        let (ea, eb) = (&a.orient.cal.ext, &b.orient.cal.ext);
        let dpos = (ea.x0 - eb.x0)
            .abs()
            .max((ea.y0 - eb.y0).abs())
            .max((ea.z0 - eb.z0).abs());
        let dang = (ea.omega - eb.omega)
            .abs()
            .max((ea.phi - eb.phi).abs())
            .max((ea.kappa - eb.kappa).abs());
        eprintln!(
            "cam{k}: {} rejected, start-to-start |dpos| {dpos:.2e} mm",
            a.rejected.len()
        );
        assert!(
            !a.rejected.is_empty() || k > 2,
            "cam{k}: the 6 px outlier should go"
        );
        assert!(dpos < POS_RECOVERY_MM && dang < ANG_RECOVERY_RAD, "cam{k}");
    }
}

/// Deterministic pseudo-random numbers in [0, 1) (a 64-bit LCG), for generated data.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Generated ground truth: test_cavity's cam1 calibration projects the calibration body;
/// detections get 0.05 px noise, every 7th point is missing, 3 points are displaced by
/// 8 px, 15 spurious detections are scattered over the image. From the perturbed start the
/// robust pipeline recovers the true pose.
#[test]
fn robust_recovers_generated_truth_with_outliers() {
    use openptv::projection::point_to_pixel;
    use openptv::target::Target;
    const NOISE_PX: f64 = 0.05;
    let cpar = read_control_par(&cavity("parameters/ptv.par")).unwrap();
    let fix: Vec<_> = read_calblock(&cavity("cal/target_on_a_side.txt"))
        .unwrap()
        .iter()
        .map(|p| p.pos)
        .collect();
    let truth = read_calibration(
        &cavity("cal/cam1.tif.ori"),
        Some(&cavity("cal/cam1.tif.addpar")),
    )
    .unwrap();
    let mut rng = Lcg(7);
    let mut det = Vec::new();
    let mk = |x: f64, y: f64| Target {
        pnr: 0,
        x,
        y,
        n: 20,
        nx: 5,
        ny: 5,
        sumg: 2000,
        tnr: -1,
    };
    for (i, &p) in fix.iter().enumerate() {
        let (x, y) = point_to_pixel(p, &truth, &cpar);
        if i % 7 == 3 || !(0.0..1280.0).contains(&x) || !(0.0..1024.0).contains(&y) {
            continue;
        }
        let (mut x, mut y) = (
            x + NOISE_PX * (rng.next() - 0.5),
            y + NOISE_PX * (rng.next() - 0.5),
        );
        if i % 11 == 5 {
            x += 8.0;
            y -= 2.0;
        }
        det.push(mk(x, y));
    }
    for _ in 0..15 {
        det.push(mk(1280.0 * rng.next(), 1024.0 * rng.next()));
    }
    let opts = RobustOptions {
        eps: 20.0,
        final_reject_k: Some(3.0),
        ..RobustOptions::default()
    };
    let r = calibrate_plate_robust(
        &perturb(&truth, 0),
        &cpar,
        &fix,
        &det,
        &OrientParams::default(),
        &opts,
    )
    .unwrap();
    let (e, t) = (&r.orient.cal.ext, &truth.ext);
    let dpos = (e.x0 - t.x0)
        .abs()
        .max((e.y0 - t.y0).abs())
        .max((e.z0 - t.z0).abs());
    let dang = (e.omega - t.omega)
        .abs()
        .max((e.phi - t.phi).abs())
        .max((e.kappa - t.kappa).abs());
    eprintln!(
        "generated: |dpos| {dpos:.3e} mm |dang| {dang:.2e} rad, {} used, rejected {:?}",
        r.orient.used.len(),
        r.rejected
    );
    assert!(dpos < POS_RECOVERY_MM && dang < ANG_RECOVERY_RAD);
}

/// Clear errors: no detections, collinear calibration points.
#[test]
fn robust_errors() {
    use openptv::calibration::{orient, CalibError};
    use openptv::target::Target;
    let cpar = read_control_par(&cavity("parameters/ptv.par")).unwrap();
    let fix: Vec<_> = read_calblock(&cavity("cal/target_on_a_side.txt"))
        .unwrap()
        .iter()
        .map(|p| p.pos)
        .collect();
    let cal = read_calibration(&cavity("cal/cam1.tif.ori"), None).unwrap();
    let e = calibrate_plate_robust(
        &cal,
        &cpar,
        &fix,
        &[],
        &OrientParams::default(),
        &RobustOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, CalibError::TooFewPoints { got: 0, .. }), "{e}");
    let line: Vec<_> = (0..10).map(|i| [i as f64, 2.0 * i as f64, 0.0]).collect();
    let pix: Vec<Target> = line
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let (x, y) = openptv::projection::point_to_pixel(p, &cal, &cpar);
            Target {
                pnr: i as i32,
                x,
                y,
                n: 1,
                nx: 1,
                ny: 1,
                sumg: 1,
                tnr: -1,
            }
        })
        .collect();
    let e = orient(&cal, &cpar, &line, &pix, &OrientParams::default()).unwrap_err();
    assert!(matches!(e, CalibError::Degenerate(_)), "{e}");
    assert_eq!(
        e.to_string(),
        "degenerate configuration: all calibration points lie on one line"
    );
}
