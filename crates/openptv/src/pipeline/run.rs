//! The whole pipeline on an experiment folder, as PyPTV's batch run on liboptv does it:
//! detection (with highpass) -> correspondences + 3D positions (`_targets`, `res/rt_is.N`)
//! -> tracking forward (`rt_is`, `ptv_is`, `added`, rewritten `_targets`) -> tracking
//! backward. `openptv run` calls [`run_pipeline`], which
//! hands the results over in memory and writes each file once (see there); the stage
//! subcommands call the stage functions it is made of, through the files.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use crate::error::Result;
use crate::formats::experiment::Experiment;
use crate::formats::results::{format_rt_is, result_name};
use crate::formats::targets::{format_targets, targets_path};
use crate::pipeline::detect::{detect_frames, DetectOptions};
use crate::pipeline::sequence::{process_frame, FrameOutput, FrameSummary, Scene, SequenceOptions};
use crate::pipeline::track::{
    reread_sequence_frame, run_track, run_track_both, track_forward_backward, FrameFile,
    ResultNames, TrackFiles, TrackRun,
};
use crate::pipeline::write::write_files;
use crate::tracking::{FrameData, TrackOptions, TrackSummary};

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
    /// Wall time, seconds: from the stage's start to its end.
    pub seconds: f64,
    /// The stage ran at the same time as the one before it (its time is not part of the
    /// pipeline's wall time on top of that one's).
    pub concurrent: bool,
}

/// What [`run_pipeline`] did.
#[derive(Debug, Clone)]
pub struct PipelineSummary {
    /// First and last frame processed.
    pub frames: (i32, i32),
    /// Wall time per stage, in order.
    pub timings: Vec<StageTiming>,
    /// Wall time of the whole run, seconds.
    pub seconds: f64,
    /// Per frame: targets per camera, cliques, 3D points.
    pub sequence: Vec<FrameSummary>,
    /// Forward tracking statistics.
    pub forward: TrackSummary,
    /// Backward tracking statistics (None when skipped).
    pub backward: Option<TrackSummary>,
    /// Where the results were written.
    pub out_root: PathBuf,
}

/// The `_targets` bases of the experiment's cameras (`img/cam1.` for `img/cam1.%d`; the
/// views of an image splitter: [`Experiment::target_bases`]).
pub fn target_bases(exp: &Experiment) -> Vec<String> {
    exp.target_bases()
}

/// One file of the sequence step: a camera's `_targets` (`Some(cam)`) or `rt_is` (`None`).
type SequenceFile<'a> = (&'a FrameOutput, Option<usize>);

/// Writes the sequence-step files of all `outputs`: `_targets` per camera (next to the image
/// names, under `out_root`) and `out_root/res/rt_is.N`.
fn write_sequence_outputs(
    out_root: &Path,
    bases: &[String],
    outputs: &[FrameOutput],
) -> Result<()> {
    let jobs: Vec<SequenceFile> = outputs
        .iter()
        .flat_map(|o| {
            (0..o.targets.len())
                .map(Some)
                .chain(std::iter::once(None))
                .map(move |c| (o, c))
        })
        .collect();
    write_files(
        &jobs,
        |&(o, cam)| match cam {
            Some(cam) => targets_path(out_root, &bases[cam], o.frame),
            None => out_root.join(result_name("res/rt_is", o.frame)),
        },
        |&(o, cam)| match cam {
            Some(cam) => format_targets(&o.targets[cam]),
            None => format_rt_is(&o.rt_is),
        },
    )
}

/// Detection + correspondences + 3D of `first..=last`, in memory. Returns the per-frame
/// results and the detection's wall time (s).
pub fn detect_and_match(
    exp: &Experiment,
    first: i32,
    last: i32,
    detect: &DetectOptions,
    opts: &SequenceOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Vec<FrameOutput>, f64)> {
    let t0 = Instant::now();
    let detected = detect_frames(exp, first, last, detect)?;
    let t_detect = t0.elapsed().as_secs_f64();
    let scene = Scene {
        cpar: &exp.control,
        vpar: &exp.volume,
        cals: &exp.cals,
    };
    let total = detected.len();
    let done = AtomicUsize::new(0);
    let outputs = detected
        .into_par_iter()
        .map(|f| {
            let out = process_frame(f.frame, f.cams, &scene, opts);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            out
        })
        .collect();
    Ok((outputs, t_detect))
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
    let (outputs, t_detect) = detect_and_match(exp, first, last, detect, opts, progress)?;
    write_sequence_outputs(out_root, &target_bases(exp), &outputs)?;
    Ok((outputs.iter().map(FrameSummary::of).collect(), t_detect))
}

/// Tracking files when everything lives under `root` (liboptv's layout: `root/res/`, targets
/// next to the images).
pub fn track_files(exp: &Experiment, root: &Path) -> TrackFiles {
    TrackFiles::in_place(root, &target_bases(exp))
}

/// Tracking forward and backward of `first..=last` (the second half of [`run_pipeline`]):
/// reads the sequence step's files as [`sequence_stage`] wrote them under `in_root` and
/// writes under `out_root` the files `run_pipeline` leaves there, byte for byte (`rt_is`,
/// `ptv_is`, `added`, the `_targets`; the backward pass works on the forward pass's files
/// there, [`run_track_both`]). `in_root` may be `out_root`. A distributed run calls
/// this once after the sequence step of its frames ran on the workers.
pub fn track_stage(
    exp: &Experiment,
    first: i32,
    last: i32,
    in_root: &Path,
    out_root: &Path,
    opts: &PipelineOptions,
) -> Result<(TrackSummary, Option<TrackSummary>)> {
    let bases = target_bases(exp);
    let files = TrackFiles {
        res_in: in_root.join("res"),
        res_out: out_root.join("res"),
        names: ResultNames::default(),
        targets_in: bases.iter().map(|b| in_root.join(b)).collect(),
        targets_out: bases.iter().map(|b| out_root.join(b)).collect(),
    };
    let run = TrackRun {
        cpar: &exp.control,
        vpar: &exp.volume,
        tpar: &exp.track,
        cals: &exp.cals,
        first,
        last,
        backward: false,
        options: opts.track,
    };
    if opts.skip_backward {
        return Ok((run_track(&run, &files)?, None));
    }
    let both = run_track_both(&run, &files)?;
    Ok((both.forward, both.backward))
}

/// Whether the tracker, run on the files the sequence step writes under `out_root`, reads
/// back exactly those files and writes to the same ones: one `_targets` file per camera and
/// frame, all names distinct (not so e.g. for negative frame numbers, whose `_targets`
/// liboptv writes and reads under different names). Then the stages can hand their results
/// over in memory.
fn same_files(
    files: &TrackFiles,
    out_root: &Path,
    bases: &[String],
    (first, last): (i32, i32),
    num_cams: usize,
) -> bool {
    if bases.len() < num_cams
        || files.targets_in.len() < num_cams
        || files.targets_out.len() < num_cams
        || files.res_in != files.res_out
    {
        return false;
    }
    let mut seen = HashSet::new();
    for frame in first..=last {
        let rt = out_root.join(result_name("res/rt_is", frame));
        if rt != files.out_path(FrameFile::RtIs, frame) {
            return false;
        }
        for kind in FrameFile::all(num_cams) {
            if !seen.insert(files.out_path(kind, frame)) {
                return false;
            }
        }
        for (cam, base) in bases.iter().enumerate().take(num_cams) {
            let written = targets_path(out_root, base, frame);
            if written != files.targets_in_path(cam, frame)
                || written != files.out_path(FrameFile::Targets(cam), frame)
            {
                return false;
            }
        }
    }
    true
}

/// Runs the whole pipeline for `first..=last` (default: `sequence.par`'s range), writing all
/// results under `out_root` (liboptv: the experiment folder itself).
///
/// The stages hand their results to the next one in memory, exactly as the next one would
/// read them back from the files (positions with the decimals the files hold): only the
/// files liboptv leaves behind are written, each once, with the content liboptv's last
/// write gives it. The sequence step's files are all rewritten by the forward pass, the
/// forward pass's by the backward pass except those of the frames it does not write; when
/// a stage fails, the files of the stages before it are written before the error is
/// returned, as liboptv leaves them. `_targets` and `rt_is` of the forward pass are written
/// while the backward pass runs (the backward pass rewrites them only where they changed).
pub fn run_pipeline(
    exp: &Experiment,
    first: Option<i32>,
    last: Option<i32>,
    out_root: &Path,
    opts: &PipelineOptions,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<PipelineSummary> {
    let t_start = Instant::now();
    let first = first.unwrap_or(exp.sequence.first);
    let last = last.unwrap_or(exp.sequence.last);
    let n = (last - first + 1).max(0) as usize;
    let nc = exp.control.num_cams;
    let mut timings = Vec::new();
    let stage = |timings: &mut Vec<StageTiming>, stage, t0: Instant| {
        timings.push(StageTiming {
            stage,
            seconds: t0.elapsed().as_secs_f64(),
            concurrent: false,
        })
    };

    let t0 = Instant::now();
    let (outputs, t_detect) = detect_and_match(
        exp,
        first,
        last,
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
        concurrent: false,
    });
    timings.push(StageTiming {
        stage: "correspondences+3d",
        seconds: t_seq - t_detect,
        concurrent: false,
    });
    let sequence: Vec<FrameSummary> = outputs.iter().map(FrameSummary::of).collect();

    let bases = target_bases(exp);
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
    let done = |stage| {
        progress(Progress {
            stage,
            done: n,
            total: n,
        })
    };
    let reread: Option<Vec<FrameData>> = if same_files(&files, out_root, &bases, (first, last), nc)
    {
        outputs
            .iter()
            .map(|o| reread_sequence_frame(o.frame, &o.rt_is, &o.targets, nc))
            .collect()
    } else {
        None
    };
    let Some(frames) = reread else {
        // Through the files, as liboptv.
        let t0 = Instant::now();
        write_sequence_outputs(out_root, &bases, &outputs)?;
        stage(&mut timings, "write sequence", t0);
        let t0 = Instant::now();
        let forward = run_track(&run, &files)?;
        stage(&mut timings, "track_forward", t0);
        done("track_forward");
        let backward = if opts.skip_backward {
            None
        } else {
            run.backward = true;
            let t0 = Instant::now();
            let s = run_track(&run, &files)?;
            stage(&mut timings, "track_backward", t0);
            done("track_backward");
            Some(s)
        };
        return Ok(PipelineSummary {
            frames: (first, last),
            timings,
            seconds: t_start.elapsed().as_secs_f64(),
            sequence,
            forward,
            backward,
            out_root: out_root.to_path_buf(),
        });
    };

    // Forward and backward in memory, the files written while they run (the tracking
    // step's own one-run mode, `openptv track --both`): nothing of the sequence step is
    // on disk, every file it would write is rewritten by the forward pass.
    let both = track_forward_backward(
        &run,
        &files,
        frames,
        opts.skip_backward,
        &HashMap::new(),
        &|| write_sequence_outputs(out_root, &bases, &outputs),
        &done,
    )?;
    timings.extend(both.timings);
    let (forward, backward) = (both.forward, both.backward);
    Ok(PipelineSummary {
        frames: (first, last),
        timings,
        seconds: t_start.elapsed().as_secs_f64(),
        sequence,
        forward,
        backward,
        out_root: out_root.to_path_buf(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bases(names: &[&str]) -> Vec<String> {
        names.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn in_memory_hand_over_only_where_the_files_round_trip() {
        let root = Path::new("/exp");
        let b = bases(&["img/cam1.", "img/cam2."]);
        let files = TrackFiles::in_place(root, &b);
        assert!(same_files(&files, root, &b, (10000, 10004), 2));
        assert!(same_files(&files, root, &b, (0, 3), 2));
        // liboptv writes frame -1's targets as `cam1.-001_targets` but reads `cam1._targets`.
        assert!(!same_files(&files, root, &b, (-1, 2), 2));
        // Two cameras sharing one targets file.
        let dup = bases(&["img/cam1.", "img/cam1."]);
        assert!(!same_files(
            &TrackFiles::in_place(root, &dup),
            root,
            &dup,
            (1, 4),
            2
        ));
        // Fewer bases than cameras.
        assert!(!same_files(&files, root, &b, (1, 4), 3));
        // Tracker files elsewhere than where the sequence step writes.
        let mut other = files.clone();
        other.res_out = PathBuf::from("/elsewhere/res");
        assert!(!same_files(&other, root, &b, (1, 4), 2));
    }
}
