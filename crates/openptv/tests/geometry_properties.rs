//! Property tests of the geometry (generated ground truth: random points and calibrations,
//! checked against the defining identities, no external reference values).
//!
//! * correct(distort(x)) == x for both distortion models, with the tolerance each one can
//!   reach (and optv 0.3.2's known miss of `(scx - 1) y` when `scx != 1`);
//! * triangulating the projections of a world point returns the point: to 1e-9 mm in air,
//!   and to [`TRI_REFRACTION_TOL_MM`] through a window, where liboptv's multimedia iteration
//!   stops once the radius changes by less than 0.001 mm.

use std::path::{Path, PathBuf};

use openptv::camera::{AddedPar, Calibration, DistortionModel};
use openptv::formats::ori::read_calibration;
use openptv::formats::par::read_control_par;
use openptv::params::ControlParams;
use openptv::projection::point_to_pixel;
use openptv::reconstruction::point_position;
use openptv::transforms::{
    correct_brown_affine, correct_brown_affine_exact_optv, correct_brown_affine_newton,
    dist_to_flat, distort_brown_affine, pixel_to_metric,
};
use proptest::prelude::*;

/// Round trip of the consistent model (Newton to 1e-14 mm), sensor mm.
const CONSISTENT_ROUND_TRIP_MM: f64 = 1e-12;
/// optv's `correct_brown_affin`: at most 20 steps damped by 0.7, each shrinking the error by
/// `|1 - 0.7 l|`, `l` an eigenvalue of the Brown Jacobian. With the strongest distortion
/// drawn here (l down to 0.62 at r = 10 mm) that is 0.57^20 = 1.1e-5 of an initial error
/// below 0.8 mm, so up to ~1e-5 mm; sensor mm.
const OPTV_DAMPED_ROUND_TRIP_MM: f64 = 2e-5;
/// The tolerance passed to optv's exact correction here, sensor mm. Its half steps leave an
/// error of at most about `tol / 2` once a full step is below `tol` (checked with `tol`).
const OPTV_EXACT_TOL_MM: f64 = 1e-6;
/// Triangulation in air: only rounding, world mm.
const TRI_AIR_TOL_MM: f64 = 1e-9;
/// Triangulation through the window, world mm: `multimed_r_nlay` stops when the radius (world
/// mm, in the window's frame) changes by less than 0.001 mm, so each camera's projection is
/// off by up to ~0.001 mm in object space and the intersection by about as much. Measured on
/// test_cavity over a 2 mm grid of its +-40 x +-40 x +-20 mm volume (35301 points): median
/// ~1e-4 mm, max 1.3e-3 mm (at the volume's corners, where rays are most oblique).
const TRI_REFRACTION_TOL_MM: f64 = 2e-3;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn load(cal_dir: &str, par: &str, n: usize) -> (Vec<Calibration>, ControlParams) {
    let cpar = read_control_par(&repo().join(par)).unwrap();
    let cals = (1..=n)
        .map(|k| {
            let b = repo().join(format!("{cal_dir}/cam{k}.tif"));
            read_calibration(
                &b.with_extension("tif.ori"),
                Some(&b.with_extension("tif.addpar")),
            )
            .unwrap()
        })
        .collect();
    (cals, cpar)
}

/// Realistic distortion: |k1| r^2 up to ~2 % at the sensor corner (r ~ 8 mm).
fn added_par() -> impl Strategy<Value = AddedPar> {
    (
        -3e-4..3e-4f64,
        -3e-6..3e-6f64,
        -2e-8..2e-8f64,
        -2e-4..2e-4f64,
        -2e-4..2e-4f64,
        0.995..1.005f64,
        -0.005..0.005f64,
    )
        .prop_map(|(k1, k2, k3, p1, p2, scx, she)| AddedPar {
            k1,
            k2,
            k3,
            p1,
            p2,
            scx,
            she,
        })
}

fn triangulate(p: [f64; 3], cals: &[Calibration], cpar: &ControlParams) -> ([f64; 3], f64) {
    let flats: Vec<_> = cals
        .iter()
        .map(|cal| {
            let (px, py) = point_to_pixel(p, cal, cpar);
            let (xm, ym) = pixel_to_metric(px, py, cpar);
            Some(dist_to_flat(xm, ym, cal, 1e-5))
        })
        .collect();
    point_position(&flats, cals, &cpar.mm).unwrap()
}

fn dist3(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn consistent_correction_inverts_distortion(
        ap in added_par(), x in -8.0..8.0f64, y in -6.5..6.5f64,
    ) {
        let (xd, yd) = distort_brown_affine(x, y, &ap);
        let (xc, yc) = correct_brown_affine_newton(xd, yd, &ap);
        prop_assert!((xc - x).abs() < CONSISTENT_ROUND_TRIP_MM, "{xc} vs {x}");
        prop_assert!((yc - y).abs() < CONSISTENT_ROUND_TRIP_MM, "{yc} vs {y}");
        // and the other way round: distort(correct(x)) == x
        let (xb, yb) = distort_brown_affine(xc, yc, &ap);
        prop_assert!((xb - xd).abs() < CONSISTENT_ROUND_TRIP_MM);
        prop_assert!((yb - yd).abs() < CONSISTENT_ROUND_TRIP_MM);
    }

    #[test]
    fn optv_damped_correction_inverts_distortion(
        ap in added_par(), x in -8.0..8.0f64, y in -6.5..6.5f64,
    ) {
        let (xd, yd) = distort_brown_affine(x, y, &ap);
        let (xc, yc) = correct_brown_affine(xd, yd, &ap);
        prop_assert!((xc - x).abs() < OPTV_DAMPED_ROUND_TRIP_MM, "{xc} vs {x}");
        prop_assert!((yc - y).abs() < OPTV_DAMPED_ROUND_TRIP_MM, "{yc} vs {y}");
    }

    /// optv 0.3.2's `correct_brown_affine_exact` (the default `dist_to_flat`) inverts the
    /// distortion within its tolerance when `scx == 1`. Otherwise it inverts the classic
    /// affine part: it returns `brown^-1(xd + sin(she) (cos(she) - 1) yd, scx yd)` instead of
    /// `brown^-1(xd, yd)` (`(xd, yd)` = the Brown-distorted point), a miss of about
    /// `(scx - 1) y` in y, as `docs/camera_model.md` derives.
    #[test]
    fn optv_exact_correction_misses_by_scx_minus_one(
        ap in added_par(), x in -8.0..8.0f64, y in -6.5..6.5f64,
    ) {
        let unit_scale = AddedPar { scx: 1.0, ..ap };
        let (xd, yd) = distort_brown_affine(x, y, &unit_scale);
        let (xc, yc) = correct_brown_affine_exact_optv(xd, yd, &unit_scale, OPTV_EXACT_TOL_MM);
        prop_assert!((xc - x).abs() < OPTV_EXACT_TOL_MM && (yc - y).abs() < OPTV_EXACT_TOL_MM);

        let (x1, y1) = distort_brown_affine(x, y, &ap);
        let (xc, yc) = correct_brown_affine_exact_optv(x1, y1, &ap, OPTV_EXACT_TOL_MM);
        // the Brown-only distortion of (x, y), and the target optv actually inverts
        let brown = AddedPar { scx: 1.0, she: 0.0, ..ap };
        let (xd, yd) = distort_brown_affine(x, y, &brown);
        let (s, c) = (ap.she.sin(), ap.she.cos());
        let (ex, ey) = correct_brown_affine_newton(xd + s * (c - 1.0) * yd, ap.scx * yd, &brown);
        prop_assert!((xc - ex).abs() < OPTV_EXACT_TOL_MM, "{xc} vs {ex}");
        prop_assert!((yc - ey).abs() < OPTV_EXACT_TOL_MM, "{yc} vs {ey}");
        // with the affine terms alone the miss is exactly (scx - 1) y
        let affine = AddedPar { scx: ap.scx, she: ap.she, ..AddedPar::default() };
        let (x1, y1) = distort_brown_affine(x, y, &affine);
        let (_, yc) = correct_brown_affine_exact_optv(x1, y1, &affine, OPTV_EXACT_TOL_MM);
        prop_assert!((yc - y - (ap.scx - 1.0) * y).abs() < 1e-12);
    }

    #[test]
    fn triangulating_projections_returns_the_point_in_air(
        x in -40.0..40.0f64, y in -40.0..40.0f64, z in -10.0..10.0f64,
    ) {
        let (cals, cpar) = load("data/liboptv_fodder/c_tests/burgers/cal",
            "data/liboptv_fodder/c_tests/burgers/parameters/ptv.par", 4);
        assert!(cpar.mm.is_air());
        let (res, rcm) = triangulate([x, y, z], &cals, &cpar);
        prop_assert!(dist3(res, [x, y, z]) < TRI_AIR_TOL_MM, "{res:?} vs {:?}", [x, y, z]);
        prop_assert!(rcm < TRI_AIR_TOL_MM);
    }

    #[test]
    fn triangulating_projections_returns_the_point_through_glass(
        x in -40.0..40.0f64, y in -40.0..40.0f64, z in -20.0..20.0f64,
    ) {
        let (cals, cpar) = load("data/test_cavity/cal", "data/test_cavity/parameters/ptv.par", 4);
        let (res, _) = triangulate([x, y, z], &cals, &cpar);
        prop_assert!(dist3(res, [x, y, z]) < TRI_REFRACTION_TOL_MM, "{res:?} vs {:?}", [x, y, z]);
    }

    /// With distortion, affine terms and glass, the consistent model returns the point; it is
    /// the model to use when scx != 1 (see the next test for optv's).
    #[test]
    fn triangulation_with_distortion_and_glass_consistent_model(
        x in -40.0..40.0f64, y in -40.0..40.0f64, z in -20.0..20.0f64,
    ) {
        let (cals, cpar) = load("crates/openptv/tests/fixtures/geometry/cal/distorted_cavity",
            "data/test_cavity/parameters/ptv.par", 4);
        let cals: Vec<_> = cals.into_iter()
            .map(|c| c.with_model(DistortionModel::Optv032Consistent)).collect();
        let (res, _) = triangulate([x, y, z], &cals, &cpar);
        prop_assert!(dist3(res, [x, y, z]) < TRI_REFRACTION_TOL_MM, "{res:?} vs {:?}", [x, y, z]);
    }
}

/// With optv 0.3.2's own correction (the compatibility default) the same cameras
/// (scx up to 1 +- 0.003) triangulate visibly off: the documented liboptv bug.
#[test]
fn optv_model_with_scx_not_one_misses_the_point() {
    let (cals, cpar) = load(
        "crates/openptv/tests/fixtures/geometry/cal/distorted_cavity",
        "data/test_cavity/parameters/ptv.par",
        4,
    );
    assert!(cals.iter().all(|c| c.added.scx != 1.0));
    let p = [10.0, -15.0, 5.0];
    let (res, rcm) = triangulate(p, &cals, &cpar);
    assert!(dist3(res, p) > 10.0 * TRI_REFRACTION_TOL_MM, "{res:?}");
    assert!(rcm > 10.0 * TRI_REFRACTION_TOL_MM, "{rcm}");
}
