//! liboptv's own tracking regression figures (`liboptv/tests/check_track.c`, listed in
//! spec liboptv.md §5.14 / §6.1) on its test fodder, copied to `data/liboptv_fodder/c_tests/`
//! (LGPL-3.0, see `data/liboptv_fodder/NOTICE.md`).
//!
//! The C tests use `tr_new_legacy`, i.e. `flatten_tol = 10000`, copy `res_orig/` to `res/`
//! and `img_orig/` to `img/`, and sum `npart`/`nlinks` over the steps.

use std::path::{Path, PathBuf};

use openptv::formats::experiment::{short_base, Experiment};
use openptv::pipeline::track::{run_track, TrackFiles, TrackRun};
use openptv::tracking::{TrackOptions, TrackSummary};

/// The C tests compare the averages with `EPS = 1e-5`.
const AVG_EPS: f64 = 1e-5;
/// `tr_new_legacy`'s flatten tolerance (mm).
const LEGACY_FLATTEN_TOL: f64 = 10000.0;

fn fodder(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/liboptv_fodder/c_tests")
        .join(name)
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

/// A scratch copy of a fodder dataset laid out as the C tests do.
struct Scratch {
    _dir: tempfile::TempDir,
    exp: Experiment,
    files: TrackFiles,
}

fn scratch(name: &str) -> Scratch {
    let dir = tempfile::tempdir().unwrap();
    let src = fodder(name);
    for (a, b) in [
        ("parameters", "parameters"),
        ("cal", "cal"),
        ("res_orig", "res"),
        ("img_orig", "img"),
    ] {
        copy_dir(&src.join(a), &dir.path().join(b));
    }
    let exp = Experiment::load(dir.path()).unwrap();
    let bases: Vec<String> = exp
        .sequence
        .img_base_names
        .iter()
        .map(|b| short_base(b))
        .collect();
    let files = TrackFiles::in_place(dir.path(), &bases);
    Scratch {
        _dir: dir,
        exp,
        files,
    }
}

fn forward(s: &Scratch, first: i32, last: i32, add: bool) -> TrackSummary {
    let mut tpar = s.exp.track;
    tpar.add = add;
    let run = TrackRun {
        cpar: &s.exp.control,
        vpar: &s.exp.volume,
        tpar: &tpar,
        cals: &s.exp.cals,
        first,
        last,
        backward: false,
        options: TrackOptions {
            flatten_tol: Some(LEGACY_FLATTEN_TOL),
            ..TrackOptions::default()
        },
    };
    run_track(&run, &s.files).unwrap()
}

#[test]
fn test_cavity_without_and_with_add() {
    // check_track.c test_cavity: frames 10001-10004 (sequence.par).
    let s = scratch("test_cavity");
    let (first, last) = (s.exp.sequence.first, s.exp.sequence.last);
    assert_eq!((first, last), (10001, 10004));
    let r = forward(&s, first, last, false);
    let links: Vec<i32> = r.steps.iter().map(|x| x.links).collect();
    assert_eq!(r.npart, 672 + 699 + 711);
    assert_eq!(r.nlinks, 132 + 176 + 144, "links per step {links:?}");
    // Second run on the files the first one wrote, with add = 1 (as the C test does).
    let r = forward(&s, first, last, true);
    let links: Vec<i32> = r.steps.iter().map(|x| x.links).collect();
    assert_eq!(r.npart, 672 + 699 + 715);
    assert_eq!(r.nlinks, 132 + 180 + 149, "links per step {links:?}");
}

#[test]
fn burgers_without_and_with_add() {
    let s = scratch("burgers");
    let (first, last) = (s.exp.sequence.first, s.exp.sequence.last);
    let r = forward(&s, first, last, false);
    assert_eq!((r.npart, r.nlinks), (19, 17));
    let r = forward(&s, first, last, true);
    assert_eq!((r.npart, r.nlinks), (20, 20));
}

#[test]
fn track_two_cameras_one_particle() {
    // test_trackcorr_no_add: sequence.par's 10095-10105, add = 0 -> 0.8 / 0.8.
    let s = scratch("track");
    let r = forward(&s, 10095, 10105, false);
    assert!((r.avg_particles() - 0.8).abs() < AVG_EPS, "{r:?}");
    assert!((r.avg_links() - 0.8).abs() < AVG_EPS, "{r:?}");
}

#[test]
fn track_with_add_then_trackback() {
    // test_trackcorr_with_add: 10240-10250, add = 1 -> 1.0 / 0.7.
    let s = scratch("track");
    let r = forward(&s, 10240, 10250, true);
    assert!((r.avg_particles() - 1.0).abs() < AVG_EPS, "{r:?}");
    assert!((r.avg_links() - 0.7).abs() < AVG_EPS, "{r:?}");
    // test_trackback: then dv = +-50 (lmax follows) and trackback_c -> 1.0 (spec §5.14).
    let mut tpar = s.exp.track;
    tpar.add = true;
    (tpar.dvxmin, tpar.dvymin, tpar.dvzmin) = (-50.0, -50.0, -50.0);
    (tpar.dvxmax, tpar.dvymax, tpar.dvzmax) = (50.0, 50.0, 50.0);
    let run = TrackRun {
        cpar: &s.exp.control,
        vpar: &s.exp.volume,
        tpar: &tpar,
        cals: &s.exp.cals,
        first: 10240,
        last: 10250,
        backward: true,
        options: TrackOptions {
            flatten_tol: Some(LEGACY_FLATTEN_TOL),
            ..TrackOptions::default()
        },
    };
    let b = run_track(&run, &s.files).unwrap();
    assert!((b.avg_links() - 1.0).abs() < AVG_EPS, "{b:?}");
}
