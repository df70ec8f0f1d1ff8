//! Forward and backward tracking on data/test_cavity against liboptv 0.3.2.
//!
//! Reference: `data/test_cavity/reference_liboptv/{forward,backward}/`, produced by
//! `tools/liboptv_reference.py` (optv 0.3.2's `Tracker(...).full_forward()` then a new
//! `Tracker(...).full_backward()`, frames 10000-10004) from the sequence-step outputs
//! `reference_liboptv/sequence/rt_is.*` and `reference_liboptv/detect/*_targets`, which
//! are the inputs here too.

use std::path::{Path, PathBuf};

use openptv::formats::experiment::{short_base, Experiment};
use openptv::formats::results::{parse_links, parse_rt_is};
use openptv::pipeline::track::{run_track, FrameFile, TrackFiles, TrackRun};
use openptv::tracking::TrackOptions;

/// Positions are written with 3 decimals; a difference beyond one unit of the last digit
/// would be a real disagreement (mm).
const POS_TOL_MM: f64 = 1e-3;
const FIRST: i32 = 10000;
const LAST: i32 = 10004;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity")
}

/// A scratch copy: `res/rt_is.*` from the sequence step, `img/camN.*_targets` from detect.
fn scratch(exp: &Experiment) -> (tempfile::TempDir, TrackFiles) {
    let dir = tempfile::tempdir().unwrap();
    let refd = root().join("reference_liboptv");
    std::fs::create_dir_all(dir.path().join("res")).unwrap();
    std::fs::create_dir_all(dir.path().join("img")).unwrap();
    for f in FIRST..=LAST {
        let n = format!("rt_is.{f}");
        std::fs::copy(
            refd.join("sequence").join(&n),
            dir.path().join("res").join(&n),
        )
        .unwrap();
        for cam in 1..=exp.control.num_cams {
            let n = format!("cam{cam}.{f}_targets");
            std::fs::copy(
                refd.join("detect").join(&n),
                dir.path().join("img").join(&n),
            )
            .unwrap();
        }
    }
    let bases: Vec<String> = exp
        .sequence
        .img_base_names
        .iter()
        .map(|b| short_base(b))
        .collect();
    let files = TrackFiles::in_place(dir.path(), &bases);
    (dir, files)
}

/// Compares our `kind.frame` with liboptv's: same rows, identical links and camera
/// columns, positions within [`POS_TOL_MM`]. Returns whether the files are byte-identical.
fn compare(ours: &Path, reference: &Path, kind: &str, frame: i32) -> bool {
    let a_path = ours.join(format!("{kind}.{frame}"));
    let b_path = reference.join(format!("{kind}.{frame}"));
    let a = std::fs::read_to_string(&a_path).unwrap();
    let b = std::fs::read_to_string(&b_path).unwrap();
    assert_eq!(a.lines().next(), b.lines().next(), "{kind}.{frame}: header");
    if kind == "rt_is" {
        let ra = parse_rt_is(&a_path, &a).unwrap();
        let rb = parse_rt_is(&b_path, &b).unwrap();
        assert_eq!(ra.len(), rb.len(), "{kind}.{frame}: rows");
        for (i, (x, y)) in ra.iter().zip(&rb).enumerate() {
            assert_eq!(x.p, y.p, "{kind}.{frame} row {}: targets", i + 1);
            for k in 0..3 {
                assert!(
                    (x.pos[k] - y.pos[k]).abs() <= POS_TOL_MM,
                    "{kind}.{frame} row {}: {:?} vs {:?}",
                    i + 1,
                    x.pos,
                    y.pos
                );
            }
        }
    } else {
        let prio = kind == "added";
        let la = parse_links(&a_path, &a, prio).unwrap();
        let lb = parse_links(&b_path, &b, prio).unwrap();
        assert_eq!(la.len(), lb.len(), "{kind}.{frame}: rows");
        for (i, (x, y)) in la.iter().zip(&lb).enumerate() {
            assert_eq!(
                (x.prev, x.next, x.prio),
                (y.prev, y.next, y.prio),
                "{kind}.{frame} row {}: links",
                i
            );
            for k in 0..3 {
                assert!(
                    (x.pos[k] - y.pos[k]).abs() <= POS_TOL_MM,
                    "{kind}.{frame} row {i}: {:?} vs {:?}",
                    x.pos,
                    y.pos
                );
            }
        }
    }
    a == b
}

#[test]
fn forward_then_backward_reproduce_liboptv() {
    let exp = Experiment::load(&root()).unwrap();
    let (dir, files) = scratch(&exp);
    let mut run = TrackRun {
        cpar: &exp.control,
        vpar: &exp.volume,
        tpar: &exp.track,
        cals: &exp.cals,
        first: FIRST,
        last: LAST,
        backward: false,
        options: TrackOptions::default(),
    };
    let fw = run_track(&run, &files).unwrap();
    let res = dir.path().join("res");
    let refd = root().join("reference_liboptv");
    let mut identical = 0;
    for f in FIRST..=LAST {
        for kind in ["rt_is", "ptv_is", "added"] {
            identical += compare(&res, &refd.join("forward"), kind, f) as usize;
        }
    }
    assert_eq!(identical, 15, "forward files byte-identical to liboptv's");
    assert_eq!(fw.steps.len(), 4);

    run.backward = true;
    let bw = run_track(&run, &files).unwrap();
    let mut identical = 0;
    for f in FIRST..=LAST {
        for kind in ["rt_is", "ptv_is", "added"] {
            identical += compare(&res, &refd.join("backward"), kind, f) as usize;
        }
    }
    assert_eq!(identical, 15, "backward files byte-identical to liboptv's");
    assert_eq!(bw.steps.len(), 3);
}

#[test]
fn sequential_forward_equals_liboptv_too() {
    // The parallel speculation must not change anything: the strictly sequential loop
    // gives the same files.
    let exp = Experiment::load(&root()).unwrap();
    let (dir, files) = scratch(&exp);
    let run = TrackRun {
        cpar: &exp.control,
        vpar: &exp.volume,
        tpar: &exp.track,
        cals: &exp.cals,
        first: FIRST,
        last: LAST,
        backward: false,
        options: TrackOptions {
            parallel: false,
            ..TrackOptions::default()
        },
    };
    run_track(&run, &files).unwrap();
    let res = dir.path().join("res");
    let refd = root().join("reference_liboptv/forward");
    for f in FIRST..=LAST {
        for kind in ["rt_is", "ptv_is", "added"] {
            assert!(compare(&res, &refd, kind, f), "{kind}.{f} byte-identical");
        }
    }
}

#[test]
fn fast_projection_changes_nothing_and_rarely_falls_back() {
    // Sequential (all work on this thread, so the per-thread counters see it): forward and
    // backward with the guarded fast projection, then with exact projections only; both
    // must give liboptv's files.
    use openptv::projection::stats as proj_stats;
    use openptv::tracking::search_stats;
    let exp = Experiment::load(&root()).unwrap();
    let mut counts = Vec::new();
    for fast in [true, false] {
        let (dir, files) = scratch(&exp);
        let mut run = TrackRun {
            cpar: &exp.control,
            vpar: &exp.volume,
            tpar: &exp.track,
            cals: &exp.cals,
            first: FIRST,
            last: LAST,
            backward: false,
            options: TrackOptions {
                parallel: false,
                fast_projection: fast,
                ..TrackOptions::default()
            },
        };
        proj_stats::reset();
        search_stats::reset();
        run_track(&run, &files).unwrap();
        let res = dir.path().join("res");
        let refd = root().join("reference_liboptv");
        for f in FIRST..=LAST {
            for kind in ["rt_is", "ptv_is", "added"] {
                assert!(
                    compare(&res, &refd.join("forward"), kind, f),
                    "fast {fast}: {kind}.{f}"
                );
            }
        }
        run.backward = true;
        run_track(&run, &files).unwrap();
        for f in FIRST..=LAST {
            for kind in ["rt_is", "ptv_is", "added"] {
                assert!(
                    compare(&res, &refd.join("backward"), kind, f),
                    "fast {fast}: {kind}.{f}"
                );
            }
        }
        let (calls, proj_fallbacks) = proj_stats::get();
        counts.push((calls, proj_fallbacks, search_stats::get()));
    }
    let (calls, proj_fb, search_fb) = counts[0];
    println!(
        "test_cavity forward+backward: {calls} fast projections, {proj_fb} fell back; \
         {search_fb} camera searches redone with exact projections"
    );
    assert!(calls > 10_000, "fast projections used: {calls}");
    assert!(
        proj_fb * 100 < calls,
        "projection fallbacks {proj_fb} of {calls}"
    );
    assert!(search_fb * 100 < calls / 9, "search fallbacks {search_fb}");
    assert_eq!(counts[1], (0, 0, 0), "exact run uses no fast projection");
}

/// Removes every `k`-th particle (rows 0, k, 2k, ...) of the sequence step's `rt_is` files
/// in `files`: the targets it used become unused, later rows are renumbered. The forward
/// pass then creates many particles from those targets.
fn thin(files: &TrackFiles, num_cams: usize, k: usize) {
    use openptv::formats::results::{read_rt_is, write_rt_is};
    use openptv::formats::targets::{read_targets, write_targets};
    for f in FIRST..=LAST {
        let rt = files.out_path(FrameFile::RtIs, f);
        let recs = read_rt_is(&rt).unwrap();
        let mut map = vec![-1i32; recs.len()];
        let mut kept = Vec::new();
        for (i, r) in recs.into_iter().enumerate() {
            if i % k != 0 {
                map[i] = kept.len() as i32;
                kept.push(r);
            }
        }
        write_rt_is(&rt, &kept).unwrap();
        for cam in 0..num_cams {
            let tp = files.targets_in_path(cam, f);
            let mut t = read_targets(&tp).unwrap();
            for x in t.iter_mut() {
                if x.tnr >= 0 {
                    x.tnr = map.get(x.tnr as usize).copied().unwrap_or(-1);
                }
            }
            write_targets(&tp, &t).unwrap();
        }
    }
}

#[test]
fn speculation_and_skips_equal_the_plain_loop_with_many_creations() {
    // Ground truth: the same tracker with `parallel`, `fast_search` and
    // `fast_projection` off (liboptv's loop as written, exact projections), on inputs with
    // a third / half / a quarter of the particles removed so that the forward pass creates
    // hundreds of particles: the default's speculative parallel run (its reuse checks) and
    // its skipped searches must change nothing, forward and backward, also with other
    // acceleration limits (the reach of the skip scales with `dacc`).
    let exp = Experiment::load(&root()).unwrap();
    let nc = exp.control.num_cams;
    let plain = TrackOptions {
        parallel: false,
        fast_search: false,
        fast_projection: false,
        ..TrackOptions::default()
    };
    let mut total_added = 0;
    for (k, dacc_scale, add_fix) in [(3, 1.0, false), (2, 2.0, true), (4, 0.5, false)] {
        let mut tpar = exp.track;
        tpar.dacc *= dacc_scale;
        let mut outputs = Vec::new();
        for options in [TrackOptions::default(), plain] {
            let options = TrackOptions {
                fix_backward_add: add_fix,
                ..options
            };
            let (dir, files) = scratch(&exp);
            thin(&files, nc, k);
            let mut run = TrackRun {
                cpar: &exp.control,
                vpar: &exp.volume,
                tpar: &tpar,
                cals: &exp.cals,
                first: FIRST,
                last: LAST,
                backward: false,
                options,
            };
            let fw = run_track(&run, &files).unwrap();
            let added: i32 = fw.steps.iter().map(|s| s.added).sum();
            let mut forward = Vec::new();
            for f in FIRST..=LAST {
                for kind in FrameFile::all(nc) {
                    forward.push(std::fs::read(files.out_path(kind, f)).unwrap());
                }
            }
            run.backward = true;
            let bw = run_track(&run, &files).unwrap();
            let mut backward = Vec::new();
            for f in FIRST..=LAST {
                for kind in FrameFile::all(nc) {
                    backward.push(std::fs::read(files.out_path(kind, f)).unwrap());
                }
            }
            outputs.push((added, fw.steps, bw.steps, forward, backward));
            drop(dir);
        }
        let (a, b) = (&outputs[0], &outputs[1]);
        assert_eq!(a.0, b.0, "k {k}: particles created");
        assert_eq!(a.1, b.1, "k {k}: forward step statistics");
        assert_eq!(a.2, b.2, "k {k}: backward step statistics");
        assert!(a.3 == b.3, "k {k}: forward files identical");
        assert!(a.4 == b.4, "k {k}: backward files identical");
        println!(
            "thinned 1/{k}, dacc x{dacc_scale}: {} particles created",
            a.0
        );
        total_added += a.0;
    }
    assert!(total_added > 150, "creations exercised: {total_added}");
}
