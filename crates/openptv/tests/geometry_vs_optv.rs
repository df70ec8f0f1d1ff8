//! The geometry against optv 0.3.2 (liboptv through its Python bindings).
//!
//! Reference values: `tests/fixtures/geometry/*.txt`, written by
//! `tools/gen_geometry_fixtures.py` with `optv==0.3.2` from PyPI (random world points and
//! pixels over every calibration of `data/test_cavity` and `data/liboptv_fodder`, plus
//! test_cavity's cameras with random distortion in `fixtures/geometry/cal/distorted_cavity`).
//! See the generator's docstring for the record layouts.
//!
//! The Rust code follows liboptv's operation order, so results agree to the last bit in
//! practice; the tolerances below only leave room for a different libm (`sin`, `atan`,
//! `asin` may differ by 1 ulp between platforms), amplified by liboptv's iterations.

use std::path::{Path, PathBuf};

use openptv::camera::{Calibration, DistortionModel};
use openptv::epipolar::{epi_mm, epi_mm_2d};
use openptv::formats::ori::{format_addpar, format_ori, read_calibration};
use openptv::formats::par::{read_control_par, read_volume_par};
use openptv::multimedia::{multimed_r_nlay, ray_tracing, trans_cam_point};
use openptv::params::{Chfield, ControlParams, VolumeParams};
use openptv::projection::{flat_image_coord, img_coord, point_to_pixel};
use openptv::reconstruction::point_position;
use openptv::transforms::{
    correct_brown_affine, correct_brown_affine_exact_optv, dist_to_flat, distort_brown_affine,
    flat_to_dist, metric_to_pixel, pixel_to_metric,
};

/// Sensor coordinates (flat or metric), mm.
const TOL_SENSOR_MM: f64 = 1e-12;
/// World coordinates (ray vertices, epipolar points), mm.
const TOL_WORLD_MM: f64 = 1e-9;
/// Pixel coordinates, pixels (sensor tolerance / smallest pixel pitch 0.00556 mm).
const TOL_PIXEL: f64 = 1e-9;
/// Unit ray directions and the multimedia radial factor (dimensionless).
const TOL_UNIT: f64 = 1e-12;
/// Triangulated points, mm: the mean of pairwise ray midpoints (world tolerance).
const TOL_TRI_MM: f64 = 1e-9;
/// The liboptv dist_to_flat tolerance used by the generator, mm.
const OPTV_FLAT_TOL: f64 = 1e-5;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/geometry")
}

struct Set {
    name: String,
    cpar: ControlParams,
    vpar: VolumeParams,
    cals: Vec<Calibration>,
    records: Vec<(String, Vec<f64>)>,
}

fn load_set(name: &str) -> Set {
    let path = fixtures().join(format!("{name}.txt"));
    let text = std::fs::read_to_string(&path).unwrap();
    let mut cpar = None;
    let mut vpar = None;
    let mut cals = Vec::new();
    let mut records = Vec::new();
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.first().copied() {
            None | Some("#") => {}
            Some("ptv") => cpar = Some(read_control_par(&repo().join(w[1])).unwrap()),
            Some("criteria") => vpar = Some(read_volume_par(&repo().join(w[1])).unwrap()),
            Some("cam") => {
                let add = (w[3] != "-").then(|| repo().join(w[3]));
                cals.push(read_calibration(&repo().join(w[2]), add.as_deref()).unwrap());
            }
            Some(kind) => records.push((
                kind.to_string(),
                w[1..].iter().map(|v| v.parse::<f64>().unwrap()).collect(),
            )),
        }
    }
    Set {
        name: name.to_string(),
        cpar: cpar.unwrap(),
        vpar: vpar.unwrap(),
        cals,
        records,
    }
}

const SETS: &[&str] = &[
    "test_cavity",
    "distorted_cavity",
    "distorted_cavity_scx1",
    "c_test_cavity",
    "c_burgers",
    "c_cal",
    "c_sym_cam",
    "c_track",
    "py_burgers",
    "py_calibration",
    "py_dumbbell",
    "py_single_cam",
    "py_track",
];

/// Largest deviation seen per quantity, checked against its tolerance at the end.
#[derive(Default)]
struct Dev {
    rows: Vec<(String, f64, f64, usize)>,
}

impl Dev {
    fn check(&mut self, what: &str, got: &[f64], want: &[f64], tol: f64) {
        assert_eq!(got.len(), want.len());
        let d = got
            .iter()
            .zip(want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            d <= tol,
            "{what}: got {got:?}, optv {want:?} (|diff| {d:e} > {tol:e})"
        );
        match self.rows.iter_mut().find(|r| r.0 == what) {
            Some(r) => {
                r.1 = r.1.max(d);
                r.3 += 1;
            }
            None => self.rows.push((what.to_string(), d, tol, 1)),
        }
    }

    fn report(&self) {
        for (what, d, tol, n) in &self.rows {
            eprintln!("{what:24} n={n:5} max|diff|={d:e} (tol {tol:e})");
        }
    }
}

fn run_set(set: &Set, dev: &mut Dev) -> usize {
    let mm = &set.cpar.mm;
    let mut n = 0;
    for (kind, v) in &set.records {
        n += 1;
        match kind.as_str() {
            "proj" => {
                let cal = &set.cals[v[0] as usize];
                let p = [v[1], v[2], v[3]];
                let fl = flat_image_coord(p, cal, mm);
                dev.check("flat_image_coord", &[fl.0, fl.1], &v[4..6], TOL_SENSOR_MM);
                let im = img_coord(p, cal, mm);
                dev.check("img_coord", &[im.0, im.1], &v[6..8], TOL_SENSOR_MM);
                let px = point_to_pixel(p, cal, &set.cpar);
                dev.check("point_to_pixel", &[px.0, px.1], &v[8..10], TOL_PIXEL);
                let gf = trans_cam_point(&cal.ext, mm, cal.glass, p);
                dev.check(
                    "trans_cam_point",
                    &[gf.pos_t[0], gf.pos_t[2], gf.cam_z],
                    &v[10..13],
                    TOL_WORLD_MM,
                );
                let f = multimed_r_nlay([0.0, 0.0, gf.cam_z], mm, gf.pos_t);
                dev.check("multimed_r_nlay", &[f], &v[13..14], TOL_UNIT);
            }
            "pix" => {
                let cal = &set.cals[v[0] as usize];
                let met = pixel_to_metric(v[1], v[2], &set.cpar);
                dev.check("pixel_to_metric", &[met.0, met.1], &v[3..5], TOL_SENSOR_MM);
                let fl = dist_to_flat(v[3], v[4], cal, OPTV_FLAT_TOL);
                dev.check("dist_to_flat", &[fl.0, fl.1], &v[5..7], TOL_SENSOR_MM);
                // the consistent model agrees with optv within optv's tolerance when scx == 1
                // (and differs by about (scx - 1) y otherwise: see geometry_properties.rs)
                if cal.added.scx == 1.0 {
                    let c = cal.with_model(DistortionModel::Optv032Consistent);
                    let fc = dist_to_flat(v[3], v[4], &c, OPTV_FLAT_TOL);
                    dev.check(
                        "consistent (scx = 1)",
                        &[fc.0, fc.1],
                        &v[5..7],
                        OPTV_FLAT_TOL,
                    );
                }
                let di = flat_to_dist(v[5], v[6], cal);
                dev.check("flat_to_dist", &[di.0, di.1], &v[7..9], TOL_SENSOR_MM);
                let ray = ray_tracing(v[5], v[6], cal, mm);
                dev.check("ray_tracing vertex", &ray.vertex, &v[9..12], TOL_WORLD_MM);
                dev.check("ray_tracing dir", &ray.dir, &v[12..15], TOL_UNIT);
            }
            "epi" => {
                let (c1, c2) = (&set.cals[v[0] as usize], &set.cals[v[1] as usize]);
                let (a, b) = epi_mm(v[2], v[3], c1, c2, mm, &set.vpar);
                dev.check("epi_mm", &[a.0, a.1, b.0, b.1], &v[4..8], TOL_SENSOR_MM);
            }
            "epi2d" => {
                let cal = &set.cals[v[0] as usize];
                let out = epi_mm_2d(v[1], v[2], cal, mm, &set.vpar);
                dev.check("epi_mm_2d", &out, &v[3..6], TOL_WORLD_MM);
            }
            "dist" => {
                let ap = &set.cals[v[0] as usize].added;
                let d = distort_brown_affine(v[1], v[2], ap);
                dev.check("distort_brown_affin", &[d.0, d.1], &v[3..5], TOL_SENSOR_MM);
                let c = correct_brown_affine(v[1], v[2], ap);
                dev.check("correct_brown_affin", &[c.0, c.1], &v[5..7], TOL_SENSOR_MM);
                let e = correct_brown_affine_exact_optv(v[1], v[2], ap, 1e-5);
                dev.check(
                    "correct_exact tol 1e-5",
                    &[e.0, e.1],
                    &v[7..9],
                    TOL_SENSOR_MM,
                );
                let e = correct_brown_affine_exact_optv(v[1], v[2], ap, 1e4);
                dev.check(
                    "correct_exact tol 1e4",
                    &[e.0, e.1],
                    &v[9..11],
                    TOL_SENSOR_MM,
                );
            }
            "chf" => {
                let mut cpar = set.cpar.clone();
                cpar.chfield = Chfield::from_code(v[0] as i64).unwrap();
                let met = pixel_to_metric(v[1], v[2], &cpar);
                dev.check(
                    "pixel_to_metric chfield",
                    &[met.0, met.1],
                    &v[3..5],
                    TOL_SENSOR_MM,
                );
                let pix = metric_to_pixel(v[5], v[6], &cpar);
                dev.check(
                    "metric_to_pixel chfield",
                    &[pix.0, pix.1],
                    &v[7..9],
                    TOL_PIXEL,
                );
            }
            "tri" => {
                let mask = v[0] as usize;
                let nc = set.cals.len();
                let flats: Vec<Option<(f64, f64)>> = (0..nc)
                    .map(|i| (mask >> i & 1 == 1).then(|| (v[4 + 2 * i], v[5 + 2 * i])))
                    .collect();
                let want = &v[4 + 2 * nc..8 + 2 * nc];
                let (res, rcm) = point_position(&flats, &set.cals, mm).unwrap();
                dev.check(
                    "point_position",
                    &[res[0], res[1], res[2], rcm],
                    want,
                    TOL_TRI_MM,
                );
                // The whole chain from the world point: project, back to flat, intersect.
                let p = [v[1], v[2], v[3]];
                let chain: Vec<Option<(f64, f64)>> = (0..nc)
                    .map(|i| {
                        (mask >> i & 1 == 1).then(|| {
                            let cal = &set.cals[i];
                            let (px, py) = point_to_pixel(p, cal, &set.cpar);
                            let (xm, ym) = pixel_to_metric(px, py, &set.cpar);
                            dist_to_flat(xm, ym, cal, OPTV_FLAT_TOL)
                        })
                    })
                    .collect();
                let (res, rcm) = point_position(&chain, &set.cals, mm).unwrap();
                dev.check(
                    "project+triangulate",
                    &[res[0], res[1], res[2], rcm],
                    want,
                    TOL_TRI_MM,
                );
            }
            other => panic!("{}: unknown record {other}", set.name),
        }
    }
    n
}

#[test]
fn geometry_matches_optv_on_every_calibration() {
    let mut dev = Dev::default();
    let mut total = 0;
    for name in SETS {
        let set = load_set(name);
        assert!(!set.records.is_empty(), "{name}: no records");
        total += run_set(&set, &mut dev);
    }
    dev.report();
    eprintln!("{total} records from {} calibration sets", SETS.len());
    for kind in [
        "flat_image_coord",
        "img_coord",
        "point_to_pixel",
        "multimed_r_nlay",
        "dist_to_flat",
        "ray_tracing vertex",
        "epi_mm",
        "epi_mm_2d",
        "correct_brown_affin",
        "point_position",
        "project+triangulate",
        "pixel_to_metric chfield",
        "metric_to_pixel chfield",
    ] {
        assert!(dev.rows.iter().any(|r| r.0 == kind), "no {kind} records");
    }
}

/// Every `.ori` under `data/` read by us and written by us equals what optv's
/// `Calibration.write` wrote after reading it (fixtures/geometry/ori_written), byte for byte,
/// and reading our output gives the same values again.
#[test]
fn ori_and_addpar_writers_match_optv_byte_for_byte() {
    let dir = fixtures().join("ori_written");
    let index = std::fs::read_to_string(dir.join("index.txt")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let mut n = 0;
    for line in index.lines().filter(|l| !l.starts_with('#')) {
        let w: Vec<&str> = line.split_whitespace().collect();
        let add = (w[1] != "-").then(|| repo().join(w[1]));
        let cal = read_calibration(&repo().join(w[0]), add.as_deref()).unwrap();
        let want_ori = std::fs::read_to_string(dir.join(format!("{}.ori", w[2]))).unwrap();
        let want_add = std::fs::read_to_string(dir.join(format!("{}.addpar", w[2]))).unwrap();
        assert_eq!(format_ori(&cal), want_ori, "{}", w[0]);
        assert_eq!(format_addpar(&cal.added), want_add, "{}", w[0]);
        // read-write-read: the values written read back to the same calibration
        let (o, a) = (tmp.path().join("c.ori"), tmp.path().join("c.addpar"));
        openptv::formats::ori::write_calibration(&cal, &o, &a).unwrap();
        let back = read_calibration(&o, Some(&a)).unwrap();
        assert_eq!(back, cal, "{}: read-write-read", w[0]);
        // and writing that again is a fixed point
        assert_eq!(format_ori(&back), want_ori, "{}", w[0]);
        assert_eq!(format_addpar(&back.added), want_add, "{}", w[0]);
        n += 1;
    }
    assert!(n >= 39, "only {n} calibrations");
}

/// Files in `data/` that liboptv itself wrote (their bytes are what its writer produces for
/// their values): our writer reproduces them byte for byte from what it read.
#[test]
fn writers_reproduce_files_liboptv_wrote() {
    let ori_files = [
        "data/liboptv_fodder/py_tests/calibration/cam1.tif.ori",
        "data/liboptv_fodder/py_tests/dumbbell/cam1.tif.ori",
        "data/liboptv_fodder/c_tests/test_cavity/cal/cam1.tif.ori",
        "data/liboptv_fodder/c_tests/track/cal/cam1.tif.ori",
        "data/test_cavity/cal/cam1.tif.ori",
        "data/test_cavity/cal/cam2.tif.ori",
        "data/test_cavity/cal/cam3.tif.ori",
        "data/test_cavity/cal/cam4.tif.ori",
    ];
    for f in ori_files {
        let text = std::fs::read_to_string(repo().join(f)).unwrap();
        let cal = read_calibration(&repo().join(f), None).unwrap();
        assert_eq!(format_ori(&cal), text, "{f}");
    }
    let addpar_files = [
        "data/liboptv_fodder/c_tests/track/cal/cam1.tif.addpar",
        "data/liboptv_fodder/c_tests/track/cal/cam2.tif.addpar",
        "data/liboptv_fodder/c_tests/burgers/cal/cam1.tif.addpar",
        "data/test_cavity/cal/cam1.tif.addpar",
    ];
    for f in addpar_files {
        let path = repo().join(f);
        let text = std::fs::read_to_string(&path).unwrap();
        let ap = openptv::formats::ori::parse_addpar(&path, &text).unwrap();
        assert_eq!(format_addpar(&ap), text, "{f}");
    }
}
