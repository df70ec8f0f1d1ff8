//! The whole pipeline on an experiment folder, as PyPTV's batch run on liboptv does it:
//! detection (with highpass) -> correspondences + 3D positions (writes `_targets` and
//! `res/rt_is.N`) -> tracking forward (writes `rt_is`, `ptv_is`, `added`, rewritten
//! `_targets`) -> tracking backward. The front ends (`openptv run`, the Python package) call
//! [`run_pipeline`]; the stage subcommands call the stage functions it is made of.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use crate::error::Result;
use crate::formats::experiment::{short_base, Experiment};
use crate::formats::results::{result_name, write_rt_is};
use crate::formats::targets::{targets_path, write_targets};
use crate::pipeline::detect::{detect_frames, DetectOptions};
use crate::pipeline::sequence::{run_sequence, FrameSummary, Scene, SequenceOptions};
use crate::pipeline::track::{run_track, TrackFiles, TrackRun};
use crate::tracking::{TrackOptions, TrackSummary};

/// A progress event: `done` of `total` units of `stage` are finished.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Stage name: "detect", "sequence", "track_forward", "track_backward".
    pub stage: &'static str,
    /// Units done (frames).
    pub done: usize,
    /// Units in the stage.
    pub total: usize,
}

/// Options of the whole pipeline (defaults: liboptv's behaviour).
#[derive(Debug, Clone, Default)]
pub struct PipelineOptions {
    /// Detection options.
    pub detect: DetectOptions,
    /// Correspondence options.
    pub sequence: SequenceOptions,
    /// Tracking quirk fixes and speed switches.
    pub track: TrackOptions,
    /// Skip the backward tracking pass.
    pub skip_backward: bool,
}

/// Wall time and counts of one stage.
#[derive(Debug, Clone, PartialEq)]
pub struct StageTiming {
    /// Stage name.
    pub stage: &'static str,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// What [`run_pipeline`] did.
#[derive(Debug, Clone)]
pub struct PipelineSummary {
    /// First and last frame processed.
    pub frames: (i32, i32),
    /// Wall time per stage, in order.
    pub timings: Vec<StageTiming>,
    /// Per frame: targets per camera, cliques, 3D points.
    pub sequence: Vec<FrameSummary>,
    /// Forward tracking statistics.
    pub forward: TrackSummary,
    /// Backward tracking statistics (None when skipped).
    pub backward: Option<TrackSummary>,
    /// Where the results were written.
    pub out_root: PathBuf,
}

/// The `_targets` bases of the experiment's cameras (`img/cam1.` for `img/cam1.%d`).
pub fn target_bases(exp: &Experiment) -> Vec<String> {
    exp.sequence
        .img_base_names
        .iter()
        .map(|b| short_base(b))
        .collect()
}

/// Detection + correspondences + 3D for `first..=last`, writing `_targets` (next to the image
/// names, under `out_root`) and `out_root/res/rt_is.N`. `progress(done, total)` is called
/// once per finished frame.
pub fn sequence_stage(
    exp: &Experiment,
    first: i32,
    last: i32,
    out_root: &Path,
    detect: &DetectOptions,
    opts: &SequenceOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Vec<FrameSummary>, f64)> {
    let t0 = Instant::now();
    let detected = detect_frames(exp, first, last, detect)?;
    let t_detect = t0.elapsed().as_secs_f64();
    let bases = target_bases(exp);
    let scene = Scene {
        cpar: &exp.control,
        vpar: &exp.volume,
        cals: &exp.cals,
    };
    let frames: Vec<i32> = detected.iter().map(|f| f.frame).collect();
    let total = frames.len();
    let done = AtomicUsize::new(0);
    let summaries = run_sequence(
        &frames,
        &scene,
        opts,
        |frame| Ok(detected[(frame - first) as usize].cams.clone()),
        |out| {
            for (cam, t) in out.targets.iter().enumerate() {
                write_targets(&targets_path(out_root, &bases[cam], out.frame), t)?;
            }
            write_rt_is(
                &out_root.join(result_name("res/rt_is", out.frame)),
                &out.rt_is,
            )?;
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            Ok(())
        },
    )?;
    Ok((summaries, t_detect))
}

/// Tracking files when everything lives under `root` (liboptv's layout: `root/res/`, targets
/// next to the images).
pub fn track_files(exp: &Experiment, root: &Path) -> TrackFiles {
    TrackFiles::in_place(root, &target_bases(exp))
}

/// Runs the whole pipeline for `first..=last` (default: `sequence.par`'s range), writing all
/// results under `out_root` (liboptv: the experiment folder itself).
pub fn run_pipeline(
    exp: &Experiment,
    first: Option<i32>,
    last: Option<i32>,
    out_root: &Path,
    opts: &PipelineOptions,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<PipelineSummary> {
    let first = first.unwrap_or(exp.sequence.first);
    let last = last.unwrap_or(exp.sequence.last);
    let n = (last - first + 1).max(0) as usize;
    let mut timings = Vec::new();

    let t0 = Instant::now();
    let (sequence, t_detect) = sequence_stage(
        exp,
        first,
        last,
        out_root,
        &opts.detect,
        &opts.sequence,
        &|done, total| {
            progress(Progress {
                stage: "sequence",
                done,
                total,
            })
        },
    )?;
    let t_seq = t0.elapsed().as_secs_f64();
    timings.push(StageTiming {
        stage: "detect",
        seconds: t_detect,
    });
    timings.push(StageTiming {
        stage: "correspondences+3d",
        seconds: t_seq - t_detect,
    });

    let files = track_files(exp, out_root);
    let mut run = TrackRun {
        cpar: &exp.control,
        vpar: &exp.volume,
        tpar: &exp.track,
        cals: &exp.cals,
        first,
        last,
        backward: false,
        options: opts.track,
    };
    let t0 = Instant::now();
    let forward = run_track(&run, &files)?;
    timings.push(StageTiming {
        stage: "track_forward",
        seconds: t0.elapsed().as_secs_f64(),
    });
    progress(Progress {
        stage: "track_forward",
        done: n,
        total: n,
    });

    let backward = if opts.skip_backward {
        None
    } else {
        run.backward = true;
        let t0 = Instant::now();
        let s = run_track(&run, &files)?;
        timings.push(StageTiming {
            stage: "track_backward",
            seconds: t0.elapsed().as_secs_f64(),
        });
        progress(Progress {
            stage: "track_backward",
            done: n,
            total: n,
        });
        Some(s)
    };
    Ok(PipelineSummary {
        frames: (first, last),
        timings,
        sequence,
        forward,
        backward,
        out_root: out_root.to_path_buf(),
    })
}
