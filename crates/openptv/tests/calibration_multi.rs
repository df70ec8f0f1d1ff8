//! Multi-plane, dumbbell and particle ("shaking") calibration recover a known calibration
//! from generated data (ground truth: test_cavity's shipped cameras, liboptv's projection
//! through the tank window) starting from a perturbed one. Issue 7's targets: positions
//! within 0.1 mm, angles within 1e-4 rad.

#![allow(clippy::needless_range_loop)]

use std::path::{Path, PathBuf};

use openptv::calibration::{
    calibrate_dumbbell, calibrate_multi_plane, pair_dumbbell_ends, shake, DumbbellFrame,
    DumbbellOptions, OrientOptions, Plane,
};
use openptv::camera::Calibration;
use openptv::formats::ori::read_calibration;
use openptv::formats::par::read_control_par;
use openptv::params::{ControlParams, OrientParams};
use openptv::projection::point_to_pixel;
use openptv::target::Target;
use openptv::vec3::Vec3;

/// Required recovery of camera positions, mm (issue 7).
const POS_MM: f64 = 0.1;
/// Required recovery of angles, rad (issue 7).
const ANG_RAD: f64 = 1e-4;

fn cavity(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/test_cavity")
        .join(p)
}

fn setup() -> (ControlParams, Vec<Calibration>) {
    let cpar = read_control_par(&cavity("parameters/ptv.par")).unwrap();
    let cals = (1..=4)
        .map(|k| {
            read_calibration(
                &cavity(&format!("cal/cam{k}.tif.ori")),
                Some(&cavity(&format!("cal/cam{k}.tif.addpar"))),
            )
            .unwrap()
        })
        .collect();
    (cpar, cals)
}

/// Deterministic pseudo-random numbers in [0, 1) (64-bit LCG).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
}

fn perturb(c: &Calibration, s: f64, dpos: f64, dang: f64) -> Calibration {
    let mut c = *c;
    c.ext.x0 += dpos * s;
    c.ext.y0 -= dpos * s;
    c.ext.z0 += 0.5 * dpos * s;
    c.ext.omega += dang * s;
    c.ext.phi -= dang * s;
    c.ext.kappa += 0.5 * dang * s;
    c.ext.update_rotation();
    c
}

fn deviation(a: &Calibration, b: &Calibration) -> (f64, f64) {
    let (p, q) = (a.ext.position(), b.ext.position());
    let dp = (0..3).map(|i| (p[i] - q[i]).abs()).fold(0.0, f64::max);
    let da = [
        a.ext.omega - b.ext.omega,
        a.ext.phi - b.ext.phi,
        a.ext.kappa - b.ext.kappa,
    ]
    .iter()
    .fold(0.0f64, |m, v| m.max(v.abs()));
    (dp, da)
}

fn pix(cal: &Calibration, cpar: &ControlParams, p: Vec3) -> Option<(f64, f64)> {
    let (x, y) = point_to_pixel(p, cal, cpar);
    ((0.0..cpar.imx as f64).contains(&x) && (0.0..cpar.imy as f64).contains(&y)).then_some((x, y))
}

fn target(x: f64, y: f64) -> Target {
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
}

/// Three positions (z = -15, 0, 15 mm) of a flat 9 x 7 dot plate (10 mm pitch) seen by
/// camera 1 (sortgrid radius 40 px: the plate pitch is ~100 px); start 1 mm / 3e-3 rad off with cc 0.5 mm and xh, yh 0.05 mm off; cc, xh, yh
/// freed without liboptv's pull to the start (free_prior_weight 0). A single plane could
/// not separate cc from the distance.
#[test]
fn multi_plane_recovers_pose_and_interior() {
    let (cpar, cals) = setup();
    let truth = cals[0];
    let planes_fix: Vec<Vec<Vec3>> = [-15.0, 0.0, 15.0]
        .iter()
        .map(|&z| {
            let mut v = Vec::new();
            for i in 0..9 {
                for j in 0..7 {
                    v.push([-40.0 + 10.0 * i as f64, -30.0 + 10.0 * j as f64, z]);
                }
            }
            v
        })
        .collect();
    let dets: Vec<Vec<Target>> = planes_fix
        .iter()
        .map(|f| {
            f.iter()
                .filter_map(|&p| pix(&truth, &cpar, p).map(|(x, y)| target(x, y)))
                .collect()
        })
        .collect();
    let planes: Vec<Plane> = planes_fix
        .iter()
        .zip(&dets)
        .map(|(f, d)| Plane {
            fix: f,
            detections: d,
        })
        .collect();
    let mut start = perturb(&truth, 1.0, 1.0, 3e-3);
    start.int.cc += 0.5;
    start.int.xh += 0.05;
    start.int.yh -= 0.05;
    let flags = OrientParams {
        ccflag: true,
        xhflag: true,
        yhflag: true,
        ..OrientParams::default()
    };
    let opts = OrientOptions {
        free_prior_weight: 0.0,
        ..OrientOptions::default()
    };
    eprintln!(
        "detections per plane: {:?}",
        dets.iter().map(Vec::len).collect::<Vec<_>>()
    );
    let r = calibrate_multi_plane(&start, &cpar, &planes, 40.0, &flags, &opts, 10).unwrap();
    let c = &r.plate.orient.cal;
    let (dp, da) = deviation(c, &truth);
    eprintln!(
        "multi-plane: {} points, |dpos| {dp:.2e} mm |dang| {da:.2e} rad, cc {:.6} (true {})",
        r.plate.orient.used.len(),
        c.int.cc,
        truth.int.cc
    );
    assert!(dp < POS_MM && da < ANG_RAD);
    assert!((c.int.cc - truth.int.cc).abs() < 1e-3);
    assert!((c.int.xh - truth.int.xh).abs() < 1e-3 && (c.int.yh - truth.int.yh).abs() < 1e-3);
    assert!(r.plane.iter().filter(|&&p| p == 2).count() == 63);
    // liboptv's own weighting (free_prior_weight 1) holds cc near its start value.
    let lib = calibrate_multi_plane(
        &start,
        &cpar,
        &planes,
        40.0,
        &flags,
        &OrientOptions::default(),
        10,
    );
    if let Ok(l) = lib {
        let cc = l.plate.orient.cal.int.cc;
        eprintln!("multi-plane with liboptv's prior weight: cc {cc:.6}");
        assert!((cc - truth.int.cc).abs() > 0.05, "cc {cc}");
    }
}

/// A 25 mm dumbbell in 40 random poses inside the cavity, seen by all four cameras;
/// cameras 2-4 start 1 mm / 3e-3 rad off, camera 1 is fixed.
#[test]
fn dumbbell_recovers_cameras() {
    let (cpar, cals) = setup();
    let mut rng = Lcg(11);
    let mut frames = Vec::new();
    while frames.len() < 40 {
        let c = [
            rng.range(-20.0, 20.0),
            rng.range(-15.0, 15.0),
            rng.range(-15.0, 15.0),
        ];
        let (th, ph) = (
            rng.range(0.0, std::f64::consts::PI),
            rng.range(0.0, std::f64::consts::TAU),
        );
        let d = [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()];
        let a = [c[0] + 12.5 * d[0], c[1] + 12.5 * d[1], c[2] + 12.5 * d[2]];
        let b = [c[0] - 12.5 * d[0], c[1] - 12.5 * d[1], c[2] - 12.5 * d[2]];
        let pa: Vec<_> = cals.iter().map(|cal| pix(cal, &cpar, a)).collect();
        let pb: Vec<_> = cals.iter().map(|cal| pix(cal, &cpar, b)).collect();
        if pa.iter().all(Option::is_some) && pb.iter().all(Option::is_some) {
            frames.push(DumbbellFrame { a: pa, b: pb });
        }
    }
    let start: Vec<Calibration> = cals
        .iter()
        .enumerate()
        .map(|(k, c)| {
            if k == 0 {
                *c
            } else {
                perturb(c, if k % 2 == 0 { 1.0 } else { -1.0 }, 1.0, 3e-3)
            }
        })
        .collect();
    // The end pairing recovers A/B per camera from unordered target pairs (with the true
    // calibration; with a poor one, frames whose ends nearly share an epipolar line are
    // ambiguous).
    for f in &frames {
        let swapped: Vec<Vec<(f64, f64)>> = (0..4)
            .map(|c| {
                let (p, q) = (f.a[c].unwrap(), f.b[c].unwrap());
                if c % 2 == 1 {
                    vec![q, p]
                } else {
                    vec![p, q]
                }
            })
            .collect();
        assert_eq!(pair_dumbbell_ends(&cals, &cpar, &swapped).as_ref(), Some(f));
    }
    let r = calibrate_dumbbell(&start, &cpar, &frames, &DumbbellOptions::default()).unwrap();
    for k in 0..4 {
        let (dp, da) = deviation(&r.cals[k], &cals[k]);
        eprintln!(
            "dumbbell cam{}: |dpos| {dp:.2e} mm |dang| {da:.2e} rad, rms {:.2e} px",
            k + 1,
            r.rms_px[k]
        );
        assert!(dp < POS_MM && da < ANG_RAD, "cam{}", k + 1);
    }
    assert!(r.length_rms_mm < 1e-3);
}

/// 300 particles in the cavity seen by all four cameras; camera 2 starts 1 mm / 3e-3 rad
/// off, the others are right.
#[test]
fn shaking_recovers_a_camera() {
    let (cpar, cals) = setup();
    let mut rng = Lcg(5);
    let mut obs = Vec::new();
    while obs.len() < 300 {
        let p = [
            rng.range(-25.0, 25.0),
            rng.range(-20.0, 20.0),
            rng.range(-15.0, 15.0),
        ];
        let o: Vec<_> = cals.iter().map(|c| pix(c, &cpar, p)).collect();
        if o.iter().all(Option::is_some) {
            obs.push(o);
        }
    }
    let mut start = cals.clone();
    start[1] = perturb(&cals[1], 1.0, 1.0, 3e-3);
    let r = shake(
        &start,
        &cpar,
        &obs,
        &OrientParams::default(),
        &[1],
        20,
        1e-6,
    )
    .unwrap();
    for k in 0..4 {
        let (dp, da) = deviation(&r.cals[k], &cals[k]);
        eprintln!(
            "shaking cam{}: |dpos| {dp:.2e} mm |dang| {da:.2e} rad ({} rounds)",
            k + 1,
            r.rounds
        );
        assert!(dp < POS_MM && da < ANG_RAD, "cam{}", k + 1);
    }
}
