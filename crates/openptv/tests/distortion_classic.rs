//! `DistortionModel::Classic` (liboptv 2016-2024's trafo.c), and optv 0.3.2's model on the
//! same cases, against the values liboptv produces, from `../shared/spec/liboptv.md` section
//! 5.3 (its "[verified]" numbers: both trafo.c versions compiled and run, on liboptv's
//! `check_trafo.c` cases).
//! The spec prints 6-9 significant digits, hence the tolerances.

use openptv::camera::{AddedPar, Calibration, DistortionModel, Exterior, Interior};
use openptv::transforms::{
    correct_brown_affine_exact_classic, correct_brown_affine_exact_optv, dist_to_flat,
    distort_brown_affine, distort_brown_affine_classic, flat_to_dist,
};

/// Half a unit in the last digit the spec prints (5-10 decimals), sensor mm.
const SPEC_5_DECIMALS: f64 = 5e-6;
const SPEC_7_DECIMALS: f64 = 5e-8;
const SPEC_9_DECIMALS: f64 = 5e-10;
const SPEC_10_DECIMALS: f64 = 5e-11;

fn k1(k1: f64) -> AddedPar {
    AddedPar {
        k1,
        ..AddedPar::default()
    }
}

#[test]
fn shear_case_of_check_trafo() {
    let ap = AddedPar {
        she: 1.0,
        ..AddedPar::default()
    };
    for (x, y) in [
        distort_brown_affine_classic(1.0, 1.0, &ap),
        distort_brown_affine(1.0, 1.0, &ap),
    ] {
        assert!((x - 0.158529).abs() < SPEC_5_DECIMALS && (y - 0.540302).abs() < SPEC_5_DECIMALS);
    }
}

#[test]
fn radial_correction_tolerances() {
    let ap = k1(1e-3);
    let (xd, yd) = distort_brown_affine_classic(3.0, -4.0, &ap);
    assert!((xd - 3.075).abs() < 1e-15 && (yd + 4.1).abs() < 1e-15);
    // the legacy tracker's tol 1e4: one pass plus the final step
    let (x, y) = correct_brown_affine_exact_classic(xd, yd, &ap, 1e4);
    assert!((x - 3.00043).abs() < SPEC_5_DECIMALS && (y + 4.00058).abs() < SPEC_5_DECIMALS);
    let (x, y) = correct_brown_affine_exact_classic(xd, yd, &ap, 1e-5);
    assert!((x - 3.0000000137).abs() < SPEC_10_DECIMALS, "{x}");
    assert!((y + 4.0000000182).abs() < SPEC_10_DECIMALS, "{y}");
    // optv 0.3.2's correction on the same point: a single half step with tol 1e4
    let (x, y) = correct_brown_affine_exact_optv(xd, yd, &ap, 1e4);
    assert!((x - 3.03462).abs() < SPEC_5_DECIMALS && (y + 4.04616).abs() < SPEC_5_DECIMALS);
    let (x, y) = correct_brown_affine_exact_optv(xd, yd, &ap, 1e-5);
    assert!((x - 3.0000015).abs() < SPEC_7_DECIMALS, "{x}");
    assert!((y + 4.0000020).abs() < SPEC_7_DECIMALS, "{y}");
}

#[test]
fn single_pass_correct_brown_affin() {
    // check_trafo.c: k1 = 0.05 at (1, 1), classic correct_brown_affin = exact with tol 1e5
    let ap = k1(0.05);
    let (xd, yd) = distort_brown_affine_classic(1.0, 1.0, &ap);
    let (x, y) = correct_brown_affine_exact_classic(xd, yd, &ap, 1e5);
    assert!((x - 1.009604943).abs() < SPEC_9_DECIMALS, "{x}");
    assert!((y - 1.009604943).abs() < SPEC_9_DECIMALS, "{y}");
}

#[test]
fn dist_flat_round_trip_of_check_trafo() {
    let cal = Calibration::new(
        Exterior::new([0.0, 0.0, 0.0], 0.0, 0.0, 0.0),
        Interior {
            xh: 1.5,
            yh: 1.5,
            cc: 60.0,
        },
        [0.0, 0.0, 1.0],
        k1(5e-4),
    )
    .unwrap()
    .with_model(DistortionModel::Classic);
    let (xd, yd) = flat_to_dist(10.0, 10.0, &cal);
    let (x, _) = dist_to_flat(xd, yd, &cal, 1e-3);
    assert!((x - 10.001016251).abs() < SPEC_9_DECIMALS, "{x}");
    let (x, _) = dist_to_flat(xd, yd, &cal, 1e-5);
    assert!((x - 9.999990009).abs() < SPEC_9_DECIMALS, "{x}");
    // the same case with optv 0.3.2's model (spec: HEAD 10.000091516 with tol 1e-3)
    let head = cal.with_model(DistortionModel::Optv032);
    let (xd, yd) = flat_to_dist(10.0, 10.0, &head);
    let (x, _) = dist_to_flat(xd, yd, &head, 1e-3);
    assert!((x - 10.000091516).abs() < SPEC_9_DECIMALS, "{x}");
}
