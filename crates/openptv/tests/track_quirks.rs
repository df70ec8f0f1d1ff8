//! liboptv's tracking quirks (spec liboptv.md §4.5, §5.14, §8.3): reproduced by default,
//! fixed behind `TrackOptions`.
//!
//! References: `crates/openptv/tests/fixtures/track/` from `tools/gen_track_fixtures.py`
//! (optv 0.3.2's `Tracker.full_forward()` / `full_backward()`):
//! * `newpart/`: liboptv's py_bind test setup (3 cameras, frame 10003 empty), all files;
//! * `cavity_empty_10004.txt`: data/test_cavity with `rt_is.10004` emptied, size and
//!   FNV-1a digest of every file liboptv wrote.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use openptv::formats::experiment::{short_base, Experiment};
use openptv::formats::results::read_rt_is;
use openptv::pipeline::track::{run_track, TrackFiles, TrackRun};
use openptv::tracking::{TrackOptions, TrackSummary};

fn manifest() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

fn files_of(dir: &Path, exp: &Experiment) -> TrackFiles {
    let bases: Vec<String> = exp
        .sequence
        .img_base_names
        .iter()
        .map(|b| short_base(b))
        .collect();
    TrackFiles::in_place(dir, &bases)
}

fn track(
    dir: &Path,
    exp: &Experiment,
    tpar: &openptv::params::TrackParams,
    (first, last): (i32, i32),
    backward: bool,
    options: TrackOptions,
) -> TrackSummary {
    let run = TrackRun {
        cpar: &exp.control,
        vpar: &exp.volume,
        tpar,
        cals: &exp.cals,
        first,
        last,
        backward,
        options,
    };
    run_track(&run, &files_of(dir, exp)).unwrap()
}

/// The file liboptv wrote for `name` in a snapshot folder (`res/` or `img/` in ours).
fn ours(dir: &Path, name: &str) -> PathBuf {
    if name.ends_with("_targets") {
        dir.join("img").join(name)
    } else {
        dir.join("res").join(name)
    }
}

#[test]
fn newpart_empty_frame_matches_optv_byte_for_byte() {
    let fx = manifest().join("tests/fixtures/track/newpart");
    let dir = tempfile::tempdir().unwrap();
    copy_tree(&fx.join("input"), dir.path());
    let exp = Experiment::load(dir.path()).unwrap();
    for (stage, backward) in [("forward", false), ("backward", true)] {
        track(
            dir.path(),
            &exp,
            &exp.track,
            (10001, 10005),
            backward,
            TrackOptions::default(),
        );
        for e in std::fs::read_dir(fx.join("expected").join(stage)).unwrap() {
            let e = e.unwrap();
            let name = e.file_name().into_string().unwrap();
            let want = std::fs::read_to_string(e.path()).unwrap();
            let got = std::fs::read_to_string(ours(dir.path(), &name)).unwrap();
            assert_eq!(got, want, "{stage}/{name}");
        }
    }
    // The empty frame is written as liboptv writes an unreadable one.
    let p = std::fs::read_to_string(dir.path().join("res/ptv_is.10003")).unwrap();
    assert_eq!(p, "-1\n");
}

#[test]
fn fix_empty_frames_writes_a_zero_header() {
    let fx = manifest().join("tests/fixtures/track/newpart");
    let dir = tempfile::tempdir().unwrap();
    copy_tree(&fx.join("input"), dir.path());
    let exp = Experiment::load(dir.path()).unwrap();
    let fix = TrackOptions {
        fix_empty_frames: true,
        ..TrackOptions::default()
    };
    track(dir.path(), &exp, &exp.track, (10001, 10005), false, fix);
    for kind in ["rt_is", "ptv_is", "added"] {
        let p = std::fs::read_to_string(dir.path().join(format!("res/{kind}.10003"))).unwrap();
        assert_eq!(p, "0\n", "{kind}");
    }
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

fn fnv1a64(data: &[u8]) -> u64 {
    data.iter()
        .fold(FNV_OFFSET, |h, &b| (h ^ b as u64).wrapping_mul(FNV_PRIME))
}

/// data/test_cavity's sequence-step outputs (frames 10000-10004) in a scratch folder.
fn cavity_scratch() -> (tempfile::TempDir, Experiment) {
    let cav = manifest().join("../../data/test_cavity");
    let dir = tempfile::tempdir().unwrap();
    copy_tree(&cav.join("parameters"), &dir.path().join("parameters"));
    copy_tree(&cav.join("cal"), &dir.path().join("cal"));
    copy_tree(
        &cav.join("reference_liboptv/sequence"),
        &dir.path().join("res"),
    );
    copy_tree(
        &cav.join("reference_liboptv/detect"),
        &dir.path().join("img"),
    );
    let exp = Experiment::load(dir.path()).unwrap();
    (dir, exp)
}

#[test]
fn cavity_unreadable_frame_keeps_stale_targets_like_optv() {
    let (dir, exp) = cavity_scratch();
    std::fs::write(dir.path().join("res/rt_is.10004"), "0\n").unwrap();
    let fixture =
        std::fs::read_to_string(manifest().join("tests/fixtures/track/cavity_empty_10004.txt"))
            .unwrap();
    let mut want: BTreeMap<&str, Vec<(&str, usize, u64)>> = BTreeMap::new();
    for line in fixture.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = line.split_whitespace().collect();
        want.entry(f[0]).or_default().push((
            f[1],
            f[2].parse().unwrap(),
            u64::from_str_radix(f[3], 16).unwrap(),
        ));
    }
    let mut tpar = exp.track;
    tpar.add = false; // as the generator (liboptv corrupts its heap with add = 1 here)
    for (stage, backward) in [("forward", false), ("backward", true)] {
        track(
            dir.path(),
            &exp,
            &tpar,
            (10000, 10004),
            backward,
            TrackOptions::default(),
        );
        for &(name, size, digest) in &want[stage] {
            let got = std::fs::read(ours(dir.path(), name)).unwrap();
            assert_eq!((got.len(), fnv1a64(&got)), (size, digest), "{stage}/{name}");
        }
    }
    // The quirk itself: frame 10004 was written with frame 10000's targets.
    let a = std::fs::read(dir.path().join("img/cam1.10004_targets")).unwrap();
    let b = std::fs::read(dir.path().join("img/cam1.10000_targets")).unwrap();
    assert_eq!(a, b);
}

#[test]
fn fix_empty_frames_uses_the_frames_own_targets() {
    let (dir, exp) = cavity_scratch();
    std::fs::write(dir.path().join("res/rt_is.10004"), "0\n").unwrap();
    // Without particles no target of 10004 can be in use.
    for cam in 1..=4 {
        let p = dir.path().join(format!("img/cam{cam}.10004_targets"));
        let mut t = openptv::formats::targets::read_targets(&p).unwrap();
        t.iter_mut().for_each(|t| t.tnr = -1);
        openptv::formats::targets::write_targets(&p, &t).unwrap();
    }
    let own = std::fs::read(dir.path().join("img/cam1.10004_targets")).unwrap();
    let mut tpar = exp.track;
    tpar.add = false;
    let fix = TrackOptions {
        fix_empty_frames: true,
        ..TrackOptions::default()
    };
    track(dir.path(), &exp, &tpar, (10000, 10004), false, fix);
    let got = std::fs::read(dir.path().join("img/cam1.10004_targets")).unwrap();
    assert_eq!(got, own);
    let rt = std::fs::read_to_string(dir.path().join("res/rt_is.10004")).unwrap();
    assert_eq!(rt, "0\n");
}

#[test]
fn fix_backward_add_creates_particles_liboptv_never_creates() {
    let (dir, exp) = cavity_scratch();
    let range = (10000, 10004);
    track(
        dir.path(),
        &exp,
        &exp.track,
        range,
        false,
        TrackOptions::default(),
    );
    let counts = |d: &Path| -> Vec<usize> {
        (10000..=10004)
            .map(|f| read_rt_is(&d.join(format!("res/rt_is.{f}"))).unwrap().len())
            .collect()
    };
    let fw = counts(dir.path());
    // Default: the backward pass only links (liboptv's `0 < y < 0` volume check).
    let work = tempfile::tempdir().unwrap();
    copy_tree(dir.path(), work.path());
    track(
        work.path(),
        &exp,
        &exp.track,
        range,
        true,
        TrackOptions::default(),
    );
    assert_eq!(counts(work.path()), fw);
    // Fixed: it also creates particles (prio 2) in the earlier frames.
    let fix = TrackOptions {
        fix_backward_add: true,
        ..TrackOptions::default()
    };
    track(dir.path(), &exp, &exp.track, range, true, fix);
    let bw = counts(dir.path());
    assert!(
        bw.iter().zip(&fw).any(|(b, f)| b > f),
        "forward {fw:?} backward {bw:?}"
    );
    assert!(bw.iter().zip(&fw).all(|(b, f)| b >= f));
}

#[test]
fn fix_stale_lookahead_changes_only_the_last_step() {
    let (a, exp) = cavity_scratch();
    let b = tempfile::tempdir().unwrap();
    copy_tree(a.path(), b.path());
    let range = (10000, 10004);
    let compat = track(
        a.path(),
        &exp,
        &exp.track,
        range,
        false,
        TrackOptions::default(),
    );
    let fix = TrackOptions {
        fix_stale_lookahead: true,
        ..TrackOptions::default()
    };
    let fixed = track(b.path(), &exp, &exp.track, range, false, fix);
    assert_eq!(compat.steps[..3], fixed.steps[..3]);
    assert_ne!(compat.steps[3], fixed.steps[3]);
    for f in 10000..=10002 {
        for kind in ["rt_is", "ptv_is", "added"] {
            let n = format!("res/{kind}.{f}");
            let x = std::fs::read(a.path().join(&n)).unwrap();
            assert_eq!(x, std::fs::read(b.path().join(&n)).unwrap(), "{n}");
        }
    }
}
