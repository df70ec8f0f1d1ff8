//! `run_pipeline` hands the stages' results over in memory and writes each file once; the
//! ground truth is the stage-by-stage run through the files (liboptv's way: the sequence
//! step writes `_targets` and `rt_is`, the forward pass reads them and rewrites everything,
//! the backward pass reads that and rewrites frames `first..last-1`). Both runs must leave
//! byte-identical folders, `_targets` included, on data/test_cavity frames 10000-10004.

use std::path::{Path, PathBuf};

use openptv::formats::experiment::Experiment;
use openptv::pipeline::run::{run_pipeline, sequence_stage, track_files, PipelineOptions};
use openptv::pipeline::track::{run_track, TrackRun};
use openptv::tracking::TrackOptions;

const FIRST: i32 = 10000;
const LAST: i32 = 10004;

fn exp() -> Experiment {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
    Experiment::load(&d).unwrap()
}

fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_path_buf();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// The stages one after the other through the files.
fn through_files(exp: &Experiment, out: &Path, opts: &PipelineOptions) {
    sequence_stage(
        exp,
        FIRST,
        LAST,
        out,
        &opts.detect,
        &opts.sequence,
        &|_, _| {},
    )
    .unwrap();
    let files = track_files(exp, out);
    let mut run = TrackRun {
        cpar: &exp.control,
        vpar: &exp.volume,
        tpar: &exp.track,
        cals: &exp.cals,
        first: FIRST,
        last: LAST,
        backward: false,
        options: opts.track,
    };
    run_track(&run, &files).unwrap();
    if !opts.skip_backward {
        run.backward = true;
        run_track(&run, &files).unwrap();
    }
}

fn check(opts: PipelineOptions) {
    let exp = exp();
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let s = run_pipeline(&exp, Some(FIRST), Some(LAST), a.path(), &opts, &|_| {}).unwrap();
    through_files(&exp, b.path(), &opts);
    let (ours, truth) = (snapshot(a.path()), snapshot(b.path()));
    assert_eq!(
        ours.len(),
        5 * (3 + 4),
        "{:?}",
        ours.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((pa, ca), (pb, cb)) in ours.iter().zip(&truth) {
        assert_eq!(pa, pb);
        assert!(
            ca == cb,
            "{} differs from the run through the files",
            pa.display()
        );
    }
    assert_eq!(s.backward.is_some(), !opts.skip_backward);
}

#[test]
fn in_memory_pipeline_equals_the_run_through_the_files() {
    check(PipelineOptions::default());
}

#[test]
fn without_backward_pass() {
    check(PipelineOptions {
        skip_backward: true,
        ..Default::default()
    });
}

/// With `fix_backward_add` the backward pass creates particles: it then changes `rt_is`
/// and `_targets` of the frames it writes, which the pipeline must rewrite.
#[test]
fn backward_pass_creating_particles() {
    let opts = PipelineOptions {
        track: TrackOptions {
            fix_backward_add: true,
            ..Default::default()
        },
        ..Default::default()
    };
    check(opts.clone());
    // The case is what it claims: the backward pass changed rt_is and _targets files.
    let exp = exp();
    let fw = tempfile::tempdir().unwrap();
    let all = tempfile::tempdir().unwrap();
    let fw_opts = PipelineOptions {
        skip_backward: true,
        ..opts.clone()
    };
    run_pipeline(&exp, Some(FIRST), Some(LAST), fw.path(), &fw_opts, &|_| {}).unwrap();
    run_pipeline(&exp, Some(FIRST), Some(LAST), all.path(), &opts, &|_| {}).unwrap();
    let changed: Vec<String> = snapshot(fw.path())
        .into_iter()
        .zip(snapshot(all.path()))
        .filter(|(a, b)| a.1 != b.1)
        .map(|(a, _)| a.0.display().to_string())
        .collect();
    assert!(changed.iter().any(|n| n.contains("rt_is")), "{changed:?}");
    assert!(
        changed.iter().any(|n| n.ends_with("_targets")),
        "{changed:?}"
    );
}
