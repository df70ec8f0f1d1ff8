//! The sequence stage on the bundled test_cavity experiment (4 cameras, frames 10000-10004)
//! against liboptv 0.3.2's outputs in `data/test_cavity/reference_liboptv/` (made by
//! `tools/liboptv_reference.py`): input = liboptv's `detect/*_targets`, expected = its
//! `sequence/rt_is.*` and the `tnr` column of the same `_targets` files (written after
//! correspondences). The exact comparison with optv on the same (rounded) input is in
//! `tests/correspondences_optv.rs`.

use std::path::{Path, PathBuf};

use openptv::correspondences::{CandidateSearch, CorrespondenceOptions};
use openptv::formats::experiment::Experiment;
use openptv::formats::results::{format_rt_is, parse_rt_is, read_rt_is};
use openptv::formats::targets::{format_targets, read_targets};
use openptv::pipeline::sequence::{process_frame, Scene, SequenceOptions};

/// Tolerance on 3D positions (mm), compared between the written files (3 decimals). liboptv's
/// reference triangulated the detections at full precision while its `_targets` files (our
/// input) hold 4 decimals, so a few positions differ in the last written digit.
const POS_TOL_MM: f64 = 1e-3;
/// Float slack (mm) on differences of 3-decimal numbers parsed back.
const PARSE_SLACK_MM: f64 = 1e-9;
/// Bound (mm) for the few ill-conditioned points where the 4-decimal rounding of the input
/// pixel positions moves the triangulation by more than [`POS_TOL_MM`] (one point of 5134,
/// at z = 45.8 mm far outside the volume, moves by 2e-3 mm; optv itself, fed the same rounded
/// input, gives exactly our output: `tests/correspondences_optv.rs`).
const ROUNDED_INPUT_TOL_MM: f64 = 2.5e-3;
/// Points allowed beyond [`POS_TOL_MM`] per frame (within [`ROUNDED_INPUT_TOL_MM`]).
const MAX_OUTLIERS: usize = 1;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity")
}

fn check(search: CandidateSearch) {
    let exp = Experiment::load(&root()).unwrap();
    let refdir = root().join("reference_liboptv");
    let scene = Scene {
        cpar: &exp.control,
        vpar: &exp.volume,
        cals: &exp.cals,
    };
    let opts = SequenceOptions {
        sort_y: false,
        // The input files hold the tnr of liboptv's run: clear them, as detection would.
        reset_tnr: true,
        corresp: CorrespondenceOptions {
            search,
            ..Default::default()
        },
    };
    for frame in 10000..=10004 {
        let names: Vec<PathBuf> = (1..=4)
            .map(|c| refdir.join(format!("detect/cam{c}.{frame}_targets")))
            .collect();
        let targets: Vec<_> = names.iter().map(|p| read_targets(p).unwrap()).collect();
        let out = process_frame(frame, targets, &scene, &opts);
        assert_eq!(out.truncated_searches, 0);
        let rt_path = refdir.join(format!("sequence/rt_is.{frame}"));
        let expected = read_rt_is(&rt_path).unwrap();
        let ours = format_rt_is(&out.rt_is);
        let written = parse_rt_is(Path::new("ours"), &ours).unwrap();
        assert_eq!(
            written.len(),
            expected.len(),
            "frame {frame}: number of points"
        );
        // Row of the reference holding our row k: k itself, or a neighbour where two
        // cliques of nearly equal score swapped places (the reference scored targets at full
        // precision, we read them rounded to 4 decimals).
        let mut to_ref: Vec<usize> = (0..written.len()).collect();
        let mut swaps = 0;
        let mut outliers = 0;
        for (k, a) in written.iter().enumerate() {
            if a.p != expected[k].p {
                let j = [k.wrapping_sub(1), k + 1]
                    .into_iter()
                    .find(|&j| expected.get(j).is_some_and(|e| e.p == a.p))
                    .unwrap_or_else(|| {
                        panic!(
                            "frame {frame} row {}: ids {:?} vs {:?}",
                            k + 1,
                            a.p,
                            expected[k].p
                        )
                    });
                to_ref[k] = j;
                swaps += 1;
            }
            let b = &expected[to_ref[k]];
            let dev = (0..3)
                .map(|d| (a.pos[d] - b.pos[d]).abs())
                .fold(0.0, f64::max);
            outliers += (dev > POS_TOL_MM + PARSE_SLACK_MM) as usize;
            for d in 0..3 {
                assert!(
                    (a.pos[d] - b.pos[d]).abs() <= ROUNDED_INPUT_TOL_MM + PARSE_SLACK_MM,
                    "frame {frame} row {}: {:?} vs {:?}",
                    k + 1,
                    a.pos,
                    b.pos
                );
            }
        }
        assert!(swaps <= 2, "frame {frame}: {swaps} rows out of place");
        assert!(
            outliers <= MAX_OUTLIERS,
            "frame {frame}: {outliers} points beyond {POS_TOL_MM} mm"
        );
        let text = std::fs::read_to_string(&rt_path).unwrap();
        let differing = ours
            .lines()
            .zip(text.lines())
            .filter(|(a, b)| a != b)
            .count();
        eprintln!(
            "frame {frame}: {} points, {swaps} rows swapped, {differing} lines differ (last digit or swap)",
            expected.len()
        );
        for (c, p) in names.iter().enumerate() {
            let text = std::fs::read_to_string(p).unwrap();
            let mut t = out.targets[c].clone();
            for x in t.iter_mut().filter(|x| x.tnr >= 0) {
                x.tnr = to_ref[x.tnr as usize] as i32;
            }
            let ours = format_targets(&t);
            for (k, (a, b)) in ours.lines().zip(text.lines()).enumerate() {
                assert_eq!(a, b, "{} line {}", p.display(), k + 1);
            }
            assert_eq!(ours.len(), text.len(), "{}", p.display());
        }
    }
}

#[test]
fn test_cavity_rt_is_equals_liboptv_grid_search() {
    check(CandidateSearch::Grid);
}

#[test]
fn test_cavity_rt_is_equals_liboptv_scan_search() {
    check(CandidateSearch::Scan);
}
