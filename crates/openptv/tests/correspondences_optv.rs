//! Correspondences + 3D positions against optv 0.3.2 on the fixtures made by
//! `tools/gen_corresp_fixtures.py` (`tests/fixtures/corresp/`): liboptv's 4x4-grid test scene
//! with 4, 3 and 2 cameras and with a darkened camera, and test_cavity with cameras 1-2,
//! 1-2-3 and all four (input: `data/test_cavity/reference_liboptv/detect/*_targets`).
//! Expected on test_cavity: the same `rt_is` file byte for byte, the same match counts per
//! clique size and the same `tnr` of every target. On the synthetic grid every epipolar
//! distance is ~1e-15 mm, so scores (corr / dist) tie up to rounding noise and their order is
//! arbitrary in both implementations: there the same cliques with positions within
//! [`POS_TOL_MM`] are required, in any order, and `tnr` pointing at the right row.

use std::path::{Path, PathBuf};

use openptv::formats::ori::read_calibration;
use openptv::formats::par::{read_control_par, read_volume_par};
use openptv::formats::results::{format_rt_is, parse_rt_is};
use openptv::formats::targets::read_targets;
use openptv::pipeline::sequence::{process_frame, Scene, SequenceOptions};
use openptv::target::Target;

/// Position tolerance (mm) on the written 3-decimal positions of the grid cases (plus float
/// slack): rounding noise near zero also flips the sign of `-0.000`.
const POS_TOL_MM: f64 = 1e-3 + 1e-9;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/corresp")
}

fn cavity_targets(cam: usize, frame: i32) -> Vec<Target> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!(
        "../../data/test_cavity/reference_liboptv/detect/cam{}.{frame}_targets",
        cam + 1
    ));
    read_targets(&p).unwrap()
}

/// Runs one case; `cams` are the test_cavity cameras (None: targets in the case folder).
fn check(case: &str, cams: Option<&[usize]>, frames: &[Option<i32>], exact_order: bool) {
    let d = fixtures().join(case);
    let cpar = read_control_par(&d.join("control.par")).unwrap();
    let vpar = read_volume_par(&d.join("criteria.par")).unwrap();
    let n = cpar.num_cams;
    let cals: Vec<_> = (1..=n)
        .map(|k| {
            let add = d.join(format!("cal{k}.addpar"));
            read_calibration(&d.join(format!("cal{k}.ori")), Some(&add)).unwrap()
        })
        .collect();
    let scene = Scene {
        cpar: &cpar,
        vpar: &vpar,
        cals: &cals,
    };
    for &frame in frames {
        let sfx = frame.map_or(String::new(), |f| format!(".{f}"));
        let targets: Vec<Vec<Target>> = match cams {
            Some(c) => c
                .iter()
                .map(|&c| cavity_targets(c, frame.unwrap()))
                .collect(),
            None => (1..=n)
                .map(|k| read_targets(&d.join(format!("cam{k}_targets"))).unwrap())
                .collect(),
        };
        // The cavity inputs carry the tnr of liboptv's 4-camera run; the generator cleared
        // them before calling optv.
        let opts = SequenceOptions {
            reset_tnr: cams.is_some(),
            ..Default::default()
        };
        let out = process_frame(frame.unwrap_or(0), targets, &scene, &opts);
        let what = format!("{case}{sfx}");
        let counts: Vec<usize> = std::fs::read_to_string(d.join(format!("counts{sfx}")))
            .unwrap()
            .split_whitespace()
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(out.counts, counts, "{what}: match counts");
        let expected = std::fs::read_to_string(d.join(format!("rt_is{sfx}"))).unwrap();
        let ours = format_rt_is(&out.rt_is);
        assert_eq!(ours.lines().count(), expected.lines().count(), "{what}");
        if !exact_order {
            same_cliques(&what, &ours, &expected, &out.targets);
            continue;
        }
        for (k, (a, b)) in ours.lines().zip(expected.lines()).enumerate() {
            assert_eq!(a, b, "{what}: rt_is line {}", k + 1);
        }
        let tnr = std::fs::read_to_string(d.join(format!("tnr{sfx}"))).unwrap();
        for (cam, line) in tnr.lines().enumerate() {
            let exp: Vec<i32> = line
                .split_whitespace()
                .map(|s| s.parse().unwrap())
                .collect();
            let got: Vec<i32> = out.targets[cam].iter().map(|t| t.tnr).collect();
            assert_eq!(got, exp, "{what}: tnr of camera {}", cam + 1);
        }
    }
}

/// Order-insensitive comparison of two rt_is texts, and `tnr` consistency.
fn same_cliques(what: &str, ours: &str, expected: &str, targets: &[Vec<Target>]) {
    let parse = |t: &str| {
        let mut v: Vec<(Vec<i32>, [f64; 3])> = parse_rt_is(Path::new(what), t)
            .unwrap()
            .into_iter()
            .map(|r| (r.p, r.pos))
            .collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    };
    let (a, b) = (parse(ours), parse(expected));
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.0, y.0, "{what}: cliques");
        for d in 0..3 {
            assert!(
                (x.1[d] - y.1[d]).abs() <= POS_TOL_MM,
                "{what}: {:?} vs {:?}",
                x,
                y
            );
        }
    }
    let rows = parse_rt_is(Path::new(what), ours).unwrap();
    for (cam, ts) in targets.iter().enumerate() {
        for t in ts {
            let used = rows.iter().position(|r| r.p[cam] == t.pnr);
            assert_eq!(used.map_or(-1, |r| r as i32), t.tnr, "{what}: tnr");
        }
    }
}

#[test]
fn grid_4_cameras_16_quadruplets() {
    check("grid4_4cam", None, &[None], false);
}

#[test]
fn grid_4_cameras_one_dark_16_triplets() {
    check("grid4_4cam_dark2", None, &[None], false);
}

#[test]
fn grid_3_cameras_16_triplets() {
    check("grid4_3cam", None, &[None], false);
}

#[test]
fn grid_2_cameras_16_pairs() {
    check("grid4_2cam", None, &[None], false);
}

#[test]
fn test_cavity_cameras_1_2() {
    check(
        "cavity_cams12",
        Some(&[0, 1]),
        &[Some(10000), Some(10001)],
        true,
    );
}

#[test]
fn test_cavity_cameras_1_2_3() {
    check(
        "cavity_cams123",
        Some(&[0, 1, 2]),
        &[Some(10000), Some(10001)],
        true,
    );
}

#[test]
fn test_cavity_4_cameras_same_input_as_optv() {
    let frames: Vec<Option<i32>> = (10000..=10004).map(Some).collect();
    check("cavity_4cam", Some(&[0, 1, 2, 3]), &frames, true);
}
