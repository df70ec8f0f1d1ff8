//! The tracking step on an experiment folder: reads the sequence step's `rt_is` and
//! `_targets` files (forward) or the forward results (backward) once, tracks in memory
//! ([`crate::tracking`]), writes `rt_is`, `ptv_is`, `added` and the rewritten `_targets`
//! files once, each atomically — the files liboptv's tracker writes, with the same names
//! and content.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;

use crate::camera::Calibration;
use crate::error::{Error, Result};
use crate::formats::atomic::write_atomic;
use crate::formats::fixed;
use crate::formats::results::{
    format_links, format_rt_is_rows, parse_links, parse_rt_is_rows, result_name, LinkRecord,
    RtIsRecord,
};
use crate::formats::targets::{
    format_targets, parse_targets, targets_read_name, targets_write_name,
};
use crate::formats::tokens::read_text;
use crate::params::{ControlParams, TrackParams, VolumeParams};
use crate::pipeline::run::StageTiming;
use crate::pipeline::write::{with_file_sink, IO_THREADS};
use crate::target::Target;
use crate::tracking::{
    backward_creates, track_backward_with, track_forward_with, FrameData, Particle, TrackOptions,
    TrackSummary, Tracker,
};
use crate::vec3::Vec3;

/// Base names of the tracker's result files, liboptv's `tracking_run` naming (optv's
/// `Tracker(naming=...)`): frame N of a base is `<base>.N`, joined to the result folders of
/// [`TrackFiles`] (a base may hold a folder part; with empty folders the bases are the paths).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ResultNames {
    /// The particles (`corres`): liboptv's `rt_is`.
    pub corres: String,
    /// The links (`linkage`): liboptv's `ptv_is`.
    pub linkage: String,
    /// The priorities (`prio`): liboptv's `added`.
    pub prio: String,
}

impl Default for ResultNames {
    /// liboptv's names: `rt_is`, `ptv_is`, `added`.
    fn default() -> Self {
        ResultNames {
            corres: "rt_is".into(),
            linkage: "ptv_is".into(),
            prio: "added".into(),
        }
    }
}

/// Where the tracking step reads and writes.
#[derive(Debug, Clone)]
pub struct TrackFiles {
    /// Folder of the input `rt_is.N` (and, backward, `ptv_is.N` / `added.N`).
    pub res_in: PathBuf,
    /// Folder receiving `rt_is.N`, `ptv_is.N`, `added.N`.
    pub res_out: PathBuf,
    /// The result files' base names in those folders (default `rt_is`, `ptv_is`, `added`).
    pub names: ResultNames,
    /// Per camera: base of the input `_targets` files (`EXP/img/cam1.` reads
    /// `EXP/img/cam1.10001_targets`).
    pub targets_in: Vec<PathBuf>,
    /// Per camera: base of the rewritten `_targets` files (liboptv: the same as the input).
    pub targets_out: Vec<PathBuf>,
}

impl TrackFiles {
    /// liboptv's layout: everything in place (`EXP/res/`, targets next to the images,
    /// named by `sequence.par`'s image bases without the frame pattern).
    pub fn in_place(exp_dir: &Path, short_bases: &[String]) -> Self {
        let bases: Vec<PathBuf> = short_bases.iter().map(|b| exp_dir.join(b)).collect();
        TrackFiles {
            res_in: exp_dir.join("res"),
            res_out: exp_dir.join("res"),
            names: ResultNames::default(),
            targets_in: bases.clone(),
            targets_out: bases,
        }
    }
}

/// Parameters of one tracking run.
#[derive(Debug, Clone)]
pub struct TrackRun<'a> {
    /// `ptv.par`.
    pub cpar: &'a ControlParams,
    /// `criteria.par`.
    pub vpar: &'a VolumeParams,
    /// `track.par`.
    pub tpar: &'a TrackParams,
    /// Calibrations, one per camera.
    pub cals: &'a [Calibration],
    /// First frame.
    pub first: i32,
    /// Last frame (inclusive).
    pub last: i32,
    /// Backward pass over forward results instead of the forward pass.
    pub backward: bool,
    /// Quirk fixes (default: liboptv's behaviour).
    pub options: TrackOptions,
}

fn with_suffix(base: &Path, name: String) -> PathBuf {
    // `base` ends in a file-name prefix (`.../cam1.`): the name replaces its last component.
    let prefix = base
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let parent = base.parent().unwrap_or(Path::new(""));
    debug_assert!(name.starts_with(&prefix));
    parent.join(name)
}

fn targets_in_path(base: &Path, frame: i32) -> PathBuf {
    let prefix = base.file_name().map(|s| s.to_string_lossy().into_owned());
    with_suffix(base, targets_read_name(&prefix.unwrap_or_default(), frame))
}

fn targets_out_path(base: &Path, frame: i32) -> PathBuf {
    let prefix = base.file_name().map(|s| s.to_string_lossy().into_owned());
    with_suffix(base, targets_write_name(&prefix.unwrap_or_default(), frame))
}

fn res_path(dir: &Path, kind: &str, frame: i32) -> PathBuf {
    dir.join(result_name(kind, frame))
}

/// The particle of an `rt_is` record as liboptv's `read_frame` takes it: camera columns
/// beyond the fourth dropped, missing ones -1; links -1 / -2, priority 4.
fn particle_of(pos: Vec3, p: &[i32]) -> Particle {
    let mut corres = [-1; 4];
    for (c, v) in corres.iter_mut().zip(p) {
        *c = *v;
    }
    Particle {
        pos,
        corres,
        prev: -1,
        next: -2,
        prio: 4,
    }
}

/// Reads one frame. `links`: also `ptv_is` and `added` (backward).
#[cfg(test)]
fn read_frame(files: &TrackFiles, frame: i32, num_cams: usize, links: bool) -> Result<FrameData> {
    read_frame_texts(files, frame, num_cams, links).map(|(f, _)| f)
}

/// A frame and every file read for it, with its text.
type FrameTexts = (FrameData, Vec<(PathBuf, String)>);

/// One camera's targets of a frame and the file read for them, with its text (none for an
/// unreadable frame's missing file).
type CamTargets = (Vec<Target>, Option<(PathBuf, String)>);

/// [`read_frame`], also returning every file read with its text.
fn read_frame_texts(
    files: &TrackFiles,
    frame: i32,
    num_cams: usize,
    links: bool,
) -> Result<FrameTexts> {
    let mut texts = Vec::with_capacity(3 + num_cams);
    let rt_path = res_path(&files.res_in, &files.names.corres, frame);
    let rt_text = read_text(&rt_path)?;
    let mut particles = parse_rt_is_rows(&rt_path, &rt_text, particle_of)?;
    texts.push((rt_path.clone(), rt_text));
    let unreadable = particles.is_empty();
    if links {
        let lp = res_path(&files.res_in, &files.names.linkage, frame);
        let lt = read_text(&lp)?;
        let l = parse_links(&lp, &lt, false)?;
        let ap = res_path(&files.res_in, &files.names.prio, frame);
        let at = read_text(&ap)?;
        let a: Vec<LinkRecord> = parse_links(&ap, &at, true)?;
        texts.push((lp.clone(), lt));
        texts.push((ap.clone(), at));
        for (path, n) in [(&lp, l.len()), (&ap, a.len())] {
            if n != particles.len() {
                return Err(Error::Parse {
                    path: path.clone(),
                    line: 1,
                    expected: format!(
                        "{} records, as {} holds",
                        particles.len(),
                        rt_path.display()
                    ),
                    found: format!("{n} records"),
                });
            }
        }
        for ((p, l), a) in particles.iter_mut().zip(&l).zip(&a) {
            p.prev = l.prev;
            p.next = l.next;
            p.prio = a.prio;
        }
    }
    // The cameras' files in parallel too (a frame holds most of the work, and there are
    // few frames per thread); the first failing camera reports.
    let read: Vec<Result<CamTargets>> = files
        .targets_in
        .par_iter()
        .take(num_cams)
        .map(|base| {
            let tp = targets_in_path(base, frame);
            // liboptv does not read the targets of an unreadable frame; a missing file is
            // then no error.
            if unreadable && !tp.exists() {
                Ok((Vec::new(), None))
            } else {
                let text = read_text(&tp)?;
                let t = parse_targets(&tp, &text)?;
                Ok((t, Some((tp, text))))
            }
        })
        .collect();
    let mut targets = Vec::with_capacity(num_cams);
    for r in read {
        let (t, text) = r?;
        targets.push(t);
        texts.extend(text);
    }
    let f = FrameData {
        frame,
        particles,
        unreadable,
        targets,
    };
    Ok((f, texts))
}

/// One of the files the tracker writes per frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameFile {
    /// `rt_is.N`: positions and target columns.
    RtIs,
    /// `ptv_is.N`: links.
    PtvIs,
    /// `added.N`: links and priorities.
    Added,
    /// The `_targets` file of camera `k` (0-based).
    Targets(usize),
}

impl FrameFile {
    /// All files of a frame with `num_cams` cameras, in liboptv's `write_frame` order.
    pub fn all(num_cams: usize) -> impl Iterator<Item = FrameFile> {
        [FrameFile::RtIs, FrameFile::PtvIs, FrameFile::Added]
            .into_iter()
            .chain((0..num_cams).map(FrameFile::Targets))
    }
}

impl TrackFiles {
    /// Where the tracker writes `kind` of `frame`.
    pub fn out_path(&self, kind: FrameFile, frame: i32) -> PathBuf {
        let (d, n) = (&self.res_out, &self.names);
        match kind {
            FrameFile::RtIs => res_path(d, &n.corres, frame),
            FrameFile::PtvIs => res_path(d, &n.linkage, frame),
            FrameFile::Added => res_path(d, &n.prio, frame),
            FrameFile::Targets(cam) => targets_out_path(&self.targets_out[cam], frame),
        }
    }

    /// Where the tracker reads camera `cam`'s targets of `frame`.
    pub fn targets_in_path(&self, cam: usize, frame: i32) -> PathBuf {
        targets_in_path(&self.targets_in[cam], frame)
    }
}

/// The content liboptv's `write_frame` gives file `kind` of frame `f`.
pub fn format_frame_file(f: &FrameData, kind: FrameFile) -> String {
    let links = || -> Vec<LinkRecord> {
        f.particles
            .iter()
            .map(|p| LinkRecord {
                prev: p.prev,
                next: p.next,
                pos: p.pos,
                prio: p.prio,
            })
            .collect()
    };
    match kind {
        FrameFile::RtIs => {
            if f.unreadable {
                format!("{}\n", f.header())
            } else {
                format_rt_is_rows(f.particles.iter().map(|p| (p.pos, &p.corres[..])))
            }
        }
        FrameFile::PtvIs => format_links(f.header(), &links(), false),
        FrameFile::Added => format_links(f.header(), &links(), true),
        FrameFile::Targets(cam) => format_targets(f.targets.get(cam).map_or(&[][..], |v| &v[..])),
    }
}

/// Writes file `kind` of frame `f` (atomically) where the tracker writes it.
pub fn write_frame_file(files: &TrackFiles, f: &FrameData, kind: FrameFile) -> Result<()> {
    write_atomic(
        &files.out_path(kind, f.frame),
        format_frame_file(f, kind).as_bytes(),
    )
}

/// Writes one frame as liboptv's `write_frame`: `rt_is`, `ptv_is`, `added`, `_targets`.
#[cfg(test)]
fn write_frame(files: &TrackFiles, f: &FrameData, num_cams: usize) -> Result<()> {
    for kind in FrameFile::all(num_cams) {
        write_frame_file(files, f, kind)?;
    }
    Ok(())
}

/// `x` as it comes back from a result file that holds it with `decimals` decimals (Rust's
/// and C's `%.Nf`: the exact binary value correctly rounded): the `f64` nearest to that
/// decimal, as the file readers parse it. Equal to `format!("{x:.decimals$}").parse()`;
/// computed without text where the rounding is unambiguous. Non-finite values, which the
/// readers reject, give `None`.
pub fn as_written(x: f64, decimals: usize) -> Option<f64> {
    if !x.is_finite() {
        return None;
    }
    // The digits the writer prints (formats::fixed's rounding), divided back: k and the
    // scale are exact integers < 2^53, so k / scale is the correctly rounded quotient, as
    // the parser's result; "-0.000" parses as -0.0, as the signed zero here.
    if let (Some((negative, k)), Some(scale)) = (fixed::scaled(x, decimals), fixed::scale(decimals))
    {
        let v = k as f64 / scale;
        return Some(if negative { -v } else { v });
    }
    format!("{x:.decimals$}").parse().ok()
}

/// Decimals of positions in `rt_is` (`%9.3f`).
const POS_DECIMALS: usize = 3;
/// Decimals of target coordinates in `_targets` (`%9.4f`).
const PIXEL_DECIMALS: usize = 4;

/// Targets as the tracker reads them back from the `_targets` files they are written to.
fn targets_as_written(targets: &[Vec<Target>]) -> Option<Vec<Vec<Target>>> {
    targets
        .iter()
        .map(|cam| {
            cam.iter()
                .map(|t| {
                    Some(Target {
                        x: as_written(t.x, PIXEL_DECIMALS)?,
                        y: as_written(t.y, PIXEL_DECIMALS)?,
                        ..*t
                    })
                })
                .collect()
        })
        .collect()
}

/// The frame the forward tracker reads after the sequence step wrote frame `frame`'s
/// `rt_is` records and `targets` (liboptv's layout, every file written before it is read):
/// the same as reading the files back, without them. `None` when the files would not read
/// back (a non-finite value): the file path then gives liboptv's error.
pub fn reread_sequence_frame(
    frame: i32,
    recs: &[RtIsRecord],
    targets: &[Vec<Target>],
    num_cams: usize,
) -> Option<FrameData> {
    if targets.len() < num_cams {
        // A camera without targets file: the tracker would read whatever the folder holds.
        return None;
    }
    let mut particles: Vec<Particle> = recs.iter().map(|r| particle_of(r.pos, &r.p)).collect();
    for p in particles.iter_mut() {
        for v in p.pos.iter_mut() {
            *v = as_written(*v, POS_DECIMALS)?;
        }
    }
    let targets = targets_as_written(&targets[..num_cams])?;
    Some(FrameData {
        frame,
        unreadable: particles.is_empty(),
        particles,
        targets,
    })
}

/// The frame the backward pass reads after the forward pass wrote `f` (all of its files):
/// positions with the 3 decimals of `rt_is`, links and priorities as written, targets with
/// the 4 decimals of `_targets`; a frame without particles reads as unreadable. `None`
/// when the files would not read back (a non-finite value).
pub fn reread_tracked_frame(f: &FrameData, num_cams: usize) -> Option<FrameData> {
    let mut particles = f.particles.clone();
    for p in particles.iter_mut() {
        for v in p.pos.iter_mut() {
            *v = as_written(*v, POS_DECIMALS)?;
        }
    }
    let mut targets = targets_as_written(&f.targets[..num_cams.min(f.targets.len())])?;
    targets.resize(num_cams, Vec::new());
    Some(FrameData {
        frame: f.frame,
        unreadable: particles.is_empty(),
        particles,
        targets,
    })
}

/// The frame range and target bases of `run` on `files`, checked.
fn check_run(run: &TrackRun, files: &TrackFiles) -> Result<()> {
    if run.last < run.first {
        return Err(Error::invalid(
            "frame range",
            format!(
                "last frame {} is before first frame {}",
                run.last, run.first
            ),
        ));
    }
    let nc = run.cpar.num_cams;
    if files.targets_in.len() < nc || files.targets_out.len() < nc {
        return Err(Error::invalid(
            "target file bases",
            format!("{nc} cameras need {nc} target file bases"),
        ));
    }
    Ok(())
}

/// Reads frames `first..=last` of `run` (with the links when `links`), in parallel; the
/// first failing frame (in frame order) reports. Also returns every file read with its
/// text: a file that would be rewritten with the same bytes is left as it is.
fn read_frames(
    run: &TrackRun,
    files: &TrackFiles,
    links: bool,
) -> Result<(Vec<FrameData>, HashMap<PathBuf, String>)> {
    let nc = run.cpar.num_cams;
    let read: Vec<Result<FrameTexts>> = (run.first..=run.last)
        .into_par_iter()
        .map(|f| read_frame_texts(files, f, nc, links))
        .collect();
    let mut frames = Vec::with_capacity(read.len());
    let mut current = HashMap::new();
    for r in read {
        let (f, texts) = r?;
        frames.push(f);
        current.extend(texts);
    }
    Ok((frames, current))
}

/// I/O threads for the tracker's files of `kinds` kinds per frame: enough for the last
/// two frames' files (handed over together at the end) to wait on their `fsync`s at once,
/// not in two rounds.
fn track_io_threads(kinds: usize) -> usize {
    IO_THREADS.max(2 * kinds).min(4 * IO_THREADS)
}

/// Runs the tracking step: reads frames `first..=last`, tracks forward (or backward over
/// forward results), writes the frames liboptv writes (forward: all; backward:
/// `first..last-1`). All files are read before the first one is written.
pub fn run_track(run: &TrackRun, files: &TrackFiles) -> Result<TrackSummary> {
    check_run(run, files)?;
    let nc = run.cpar.num_cams;
    let (mut frames, current) = read_frames(run, files, run.backward)?;
    let tracker = Tracker::new(run.cpar, run.vpar, run.tpar, run.cals, run.options);
    // Every frame is handed to the I/O threads as soon as the tracker is done with it
    // (formatted there and written while the tracker works on the later frames).
    let kinds: Vec<FrameFile> = FrameFile::all(nc).collect();
    let (summary, written) = with_file_sink(&current, track_io_threads(kinds.len()), |sink| {
        // The tracker never reads a frame again once handed over: it moves to the I/O
        // threads without a copy (`frames` is not used after tracking).
        let mut done = |f: &mut FrameData| {
            let f = Arc::new(std::mem::take(f));
            let at = (f.frame - run.first) as usize * kinds.len();
            for (k, &kind) in kinds.iter().enumerate() {
                let fk = Arc::clone(&f);
                sink.write_with(at + k, files.out_path(kind, f.frame), move || {
                    format_frame_file(&fk, kind)
                });
            }
        };
        if run.backward {
            track_backward_with(&tracker, &mut frames, &mut done).map(|(s, _)| s)
        } else {
            track_forward_with(&tracker, &mut frames, &mut done)
        }
    });
    let summary = summary?;
    written?;
    Ok(summary)
}

/// What [`track_forward_backward`] (and [`run_track_both`]) did.
#[derive(Debug, Clone)]
pub struct BothSummary {
    /// Forward pass statistics.
    pub forward: TrackSummary,
    /// Backward pass statistics (`None` when skipped).
    pub backward: Option<TrackSummary>,
    /// Wall time per stage: "track_forward", "track_backward" (each pass, the writes of
    /// the frames it is done with running beside it), "write results" (after the
    /// tracking, until every file is written), and where the backward pass reads the
    /// files (see [`track_forward_backward`]) its "track_backward" after that.
    pub timings: Vec<StageTiming>,
}

/// The forward pass's and then the backward pass's tracking of `frames` (`run.first..`,
/// exactly as the forward pass reads them from `files`), in memory, leaving the files
/// liboptv's forward then backward passes leave (`run.backward` is not used; with
/// `skip_backward`, those of the forward pass): each file is written once, with the
/// content of its last write by liboptv, by I/O threads while the tracking runs.
///
/// The backward pass gets the forward's frames exactly as it would read them back from
/// the files ([`reread_tracked_frame`]); where a value would not read back (non-finite),
/// all forward files are written and the backward pass reads them ([`run_track`]), with
/// liboptv's error naming the file and line. Files of `current` (path -> content as read)
/// that would be rewritten with the same bytes are left untouched. The files:
/// - `rt_is` and `_targets` of the forward pass, of every frame, as soon as the forward
///   pass is done with the frame; those the backward pass changes (it creates particles
///   only with `fix_backward_add`) again at the end;
/// - `ptv_is` and `added` of the frames the backward pass rewrites (`first..last-1`) from
///   it, as soon as it is done with each, those of the other frames (`last`) from the
///   forward pass.
///
/// `on_forward_error` runs when the forward pass fails (before anything is written: its
/// errors are those of its input), before the error is returned. `stage_done` is called
/// with "track_forward" and "track_backward" as each pass ends.
pub fn track_forward_backward(
    run: &TrackRun,
    files: &TrackFiles,
    mut frames: Vec<FrameData>,
    skip_backward: bool,
    current: &HashMap<PathBuf, String>,
    on_forward_error: &dyn Fn() -> Result<()>,
    stage_done: &(dyn Fn(&'static str) + Sync),
) -> Result<BothSummary> {
    let nc = run.cpar.num_cams;
    let first = frames.first().map_or(run.first, |f| f.frame);
    let tracker = Tracker::new(run.cpar, run.vpar, run.tpar, run.cals, run.options);
    let kinds: Vec<FrameFile> = FrameFile::all(nc).collect();
    let nk = kinds.len();
    let t0 = Instant::now();
    let mut timings = Vec::new();
    let mut stage = |name: &'static str, t: &Instant| {
        timings.push(StageTiming {
            stage: name,
            seconds: t.elapsed().as_secs_f64(),
            concurrent: false,
        })
    };
    // Backward results that differ in `rt_is` / `_targets` from the forward's: written
    // once the I/O threads are done (the same file is never in two of them at once).
    let mut changed: Vec<(FrameData, FrameFile)> = Vec::new();
    // Whether the backward pass must read the forward's files.
    let mut through_files = false;
    let mut t_tracked = t0;
    let (result, written) = with_file_sink(current, track_io_threads(nk), |sink| {
        let send = |f: &Arc<FrameData>, kind: FrameFile| {
            let k = kinds.iter().position(|&k| k == kind).unwrap_or(0);
            let at = (f.frame - first) as usize * nk + k;
            let fk = Arc::clone(f);
            sink.write_with(at, files.out_path(kind, f.frame), move || {
                format_frame_file(&fk, kind)
            });
        };
        let early: Vec<FrameFile> = if skip_backward {
            kinds.clone()
        } else {
            std::iter::once(FrameFile::RtIs)
                .chain((0..nc).map(FrameFile::Targets))
                .collect()
        };
        let mut forward: Vec<Arc<FrameData>> = Vec::with_capacity(frames.len());
        let mut input: Option<Vec<FrameData>> =
            (!skip_backward).then(|| Vec::with_capacity(frames.len()));
        let fw = track_forward_with(&tracker, &mut frames, &mut |f| {
            // Final: the tracker does not read it again.
            let f = Arc::new(std::mem::take(f));
            if let Some(inp) = input.as_mut() {
                match reread_tracked_frame(&f, nc) {
                    Some(r) => inp.push(r),
                    None => input = None,
                }
            }
            for &kind in &early {
                send(&f, kind);
            }
            forward.push(f);
        });
        let fw = match fw {
            Ok(s) => s,
            Err(e) => return Err(on_forward_error().err().unwrap_or(e)),
        };
        stage("track_forward", &t0);
        stage_done("track_forward");
        // The last frame is never in the backward pass's range (`first..=last-1`, see
        // `track_backward_with`), whatever happens next: its forward links are final now
        // and go out at once, not in the tail after the backward pass.
        let last_frame = forward.last().map(|f| f.frame);
        if !skip_backward {
            if let Some(f) = forward.last() {
                send(f, FrameFile::PtvIs);
                send(f, FrameFile::Added);
            }
        }
        // The links of the other frames (the last one's are out already).
        let links_of = |frames: &mut dyn Iterator<Item = &Arc<FrameData>>| {
            for f in frames.filter(|f| Some(f.frame) != last_frame) {
                send(f, FrameFile::PtvIs);
                send(f, FrameFile::Added);
            }
        };
        if skip_backward {
            t_tracked = Instant::now();
            return Ok((fw, None));
        }
        let Some(input) = input else {
            // A value the files would not hold: the backward pass reads the files.
            links_of(&mut forward.iter());
            through_files = true;
            t_tracked = Instant::now();
            return Ok((fw, None));
        };
        let t1 = Instant::now();
        // The frames whose rt_is / _targets the backward pass may change, as they went in:
        // all when it can create particles, else only the unreadable ones (their slot's
        // targets are not loaded, liboptv's quirk); a readable frame without creations
        // comes back with its positions, correspondences and targets
        // ([`backward_creates`]), so it is not copied.
        let creates = backward_creates(&tracker);
        let before: Vec<Option<FrameData>> = input
            .iter()
            .map(|f| (creates || f.unreadable).then(|| f.clone()))
            .collect();
        let mut bw = input;
        let back = track_backward_with(&tracker, &mut bw, &mut |after| {
            if let Some(before) = &before[(after.frame - first) as usize] {
                if after.unreadable != before.unreadable
                    || after.particles.len() != before.particles.len()
                    || after
                        .particles
                        .iter()
                        .zip(&before.particles)
                        .any(|(a, b)| a.pos != b.pos || a.corres != b.corres)
                {
                    changed.push((after.clone(), FrameFile::RtIs));
                }
                for cam in 0..nc {
                    if after.targets.get(cam) != before.targets.get(cam) {
                        changed.push((after.clone(), FrameFile::Targets(cam)));
                    }
                }
            }
            let a = Arc::new(std::mem::take(after));
            send(&a, FrameFile::PtvIs);
            send(&a, FrameFile::Added);
        });
        let (bs, range) = match back {
            Ok(r) => r,
            Err(e) => {
                // liboptv leaves the forward pass's files.
                links_of(&mut forward.iter());
                return Err(e);
            }
        };
        stage("track_backward", &t1);
        stage_done("track_backward");
        // The frames the backward pass does not write keep the forward's links.
        links_of(&mut forward.iter().filter(|f| !range.contains(&f.frame)));
        t_tracked = Instant::now();
        Ok((fw, Some(bs)))
    });
    let (forward, mut backward) = result?;
    written?;
    let jobs: Vec<(&FrameData, FrameFile)> = changed.iter().map(|(f, k)| (f, *k)).collect();
    crate::pipeline::write::write_files(
        &jobs,
        |&(f, kind)| files.out_path(kind, f.frame),
        |&(f, kind)| format_frame_file(f, kind),
    )?;
    timings.push(StageTiming {
        stage: "write results",
        seconds: t_tracked.elapsed().as_secs_f64(),
        concurrent: false,
    });
    if through_files {
        let t = Instant::now();
        let mut bw_run = run.clone();
        bw_run.backward = true;
        let bw_files = TrackFiles {
            res_in: files.res_out.clone(),
            res_out: files.res_out.clone(),
            names: files.names.clone(),
            targets_in: files.targets_out.clone(),
            targets_out: files.targets_out.clone(),
        };
        backward = Some(run_track(&bw_run, &bw_files)?);
        timings.push(StageTiming {
            stage: "track_backward",
            seconds: t.elapsed().as_secs_f64(),
            concurrent: false,
        });
        stage_done("track_backward");
    }
    Ok(BothSummary {
        forward,
        backward,
        timings,
    })
}

/// Forward then backward tracking of `first..=last` in one run (`run.backward` is not
/// used): the files `run_track` forward and then `run_track` backward leave, byte for
/// byte, each input read once and each output written once ([`track_forward_backward`]).
/// With `files.res_out` / `files.targets_out` elsewhere than the inputs, the backward
/// pass works on the forward's results there, as `run_track` backward on them would. All
/// inputs are read (and checked) before the first file is written.
pub fn run_track_both(run: &TrackRun, files: &TrackFiles) -> Result<BothSummary> {
    check_run(run, files)?;
    let (frames, current) = read_frames(run, files, false)?;
    track_forward_backward(run, files, frames, false, &current, &|| Ok(()), &|_| {})
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::results::{format_rt_is, parse_rt_is, write_rt_is};
    use crate::formats::targets::{parse_targets, write_targets};
    use proptest::prelude::*;

    /// The definition [`as_written`] short-cuts: Rust's `%.Nf` and the readers' parse.
    fn via_text(x: f64, d: usize) -> Option<f64> {
        let v: f64 = format!("{x:.d$}").parse().ok()?;
        v.is_finite().then_some(v)
    }

    fn same(a: Option<f64>, b: Option<f64>) -> bool {
        a.map(f64::to_bits) == b.map(f64::to_bits)
    }

    #[test]
    fn as_written_at_exact_ties_zeros_and_limits() {
        // m / 16 * 1000 and m / 32 * 10000 end in .5 for odd m: exact decimal ties.
        for m in -4000..4000 {
            let x = m as f64 / 16.0;
            assert!(same(as_written(x, 3), via_text(x, 3)), "{x}");
            let x = m as f64 / 32.0;
            assert!(same(as_written(x, 4), via_text(x, 4)), "{x}");
        }
        for x in [
            0.0, -0.0, -1e-9, 1e-9, -0.0004, 0.0005, -0.0005, 1e12, -3e15, 1e300,
        ] {
            for d in [0, 3, 4, 9] {
                assert!(same(as_written(x, d), via_text(x, d)), "{x} {d}");
            }
        }
        assert_eq!(
            as_written(-0.0001, 3).map(f64::to_bits),
            Some((-0.0f64).to_bits())
        );
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(as_written(x, 3), None);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20_000))]
        #[test]
        fn as_written_equals_format_and_parse(x in -2000.0f64..2000.0, y in -1e7f64..1e7) {
            for d in [3, 4] {
                prop_assert!(same(as_written(x, d), via_text(x, d)), "{} {}", x, d);
                prop_assert!(same(as_written(y, d), via_text(y, d)), "{} {}", y, d);
            }
            // Values next to the decimal ties.
            let t = (x * 1000.0).trunc() / 1000.0 + 0.0005;
            for v in [t, f64::from_bits(t.to_bits() + 1), f64::from_bits(t.to_bits() - 1)] {
                prop_assert!(same(as_written(v, 3), via_text(v, 3)), "{}", v);
            }
        }
    }

    fn target(pnr: i32, x: f64, y: f64, tnr: i32) -> Target {
        Target {
            pnr,
            x,
            y,
            n: 7,
            nx: 3,
            ny: 2,
            sumg: 123,
            tnr,
        }
    }

    /// Frames the tracker reads from files, written by this module's writers: ground truth
    /// for the in-memory hand-over.
    fn write_and_read(
        dir: &Path,
        frame: &FrameData,
        nc: usize,
        links: bool,
    ) -> (TrackFiles, FrameData) {
        let files = TrackFiles::in_place(dir, &["img/cam1.".into(), "img/cam2.".into()]);
        std::fs::create_dir_all(dir.join("img")).unwrap();
        std::fs::create_dir_all(dir.join("res")).unwrap();
        write_frame(&files, frame, nc).unwrap();
        let back = read_frame(&files, frame.frame, nc, links).unwrap();
        (files, back)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn reread_equals_reading_the_files(
            pos in proptest::collection::vec((-100.0f64..100.0, -100.0f64..100.0, -50.0f64..50.0, -1i32..5, -2i32..5), 0..6),
            px in proptest::collection::vec((0.0f64..1280.0, 0.0f64..1024.0, -1i32..4), 0..6),
        ) {
            let dir = tempfile::tempdir().unwrap();
            let nc = 2;
            let particles: Vec<Particle> = pos
                .iter()
                .map(|&(x, y, z, c, l)| Particle {
                    pos: [x, y, z],
                    corres: [c, -1, c, 0],
                    prev: l.max(-1),
                    next: l,
                    prio: (l & 3) + 1,
                })
                .collect();
            let targets: Vec<Target> = px
                .iter()
                .enumerate()
                .map(|(k, &(x, y, t))| target(k as i32, x, y, t))
                .collect();
            let frame = FrameData {
                frame: 10001,
                particles: particles.clone(),
                unreadable: particles.is_empty(),
                targets: vec![targets.clone(), targets[..targets.len() / 2].to_vec()],
            };
            // The forward pass's files, read by the backward pass.
            let (_, back) = write_and_read(dir.path(), &frame, nc, true);
            prop_assert_eq!(&reread_tracked_frame(&frame, nc).unwrap(), &back);
            // The sequence step's files (rt_is and _targets), read by the forward pass.
            let recs: Vec<RtIsRecord> = particles
                .iter()
                .map(|p| RtIsRecord { pos: p.pos, p: p.corres[..3].to_vec() })
                .collect();
            let files = TrackFiles::in_place(dir.path(), &["img/cam1.".into(), "img/cam2.".into()]);
            write_rt_is(&files.out_path(FrameFile::RtIs, 10002), &recs).unwrap();
            for (cam, t) in frame.targets.iter().enumerate() {
                write_targets(&files.out_path(FrameFile::Targets(cam), 10002), t).unwrap();
            }
            let back = read_frame(&files, 10002, nc, false).unwrap();
            prop_assert_eq!(
                &reread_sequence_frame(10002, &recs, &frame.targets, nc).unwrap(),
                &back
            );
        }
    }

    #[test]
    fn values_the_files_cannot_hold_are_not_handed_over() {
        let recs = vec![RtIsRecord {
            pos: [f64::NAN, 0.0, 0.0],
            p: vec![0, -1, -1, -1],
        }];
        let t = vec![vec![target(0, 1.0, 2.0, 0)], vec![]];
        assert!(reread_sequence_frame(1, &recs, &t, 2).is_none());
        // ... and indeed do not read back.
        assert!(parse_rt_is(Path::new("x"), &format_rt_is(&recs)).is_err());
        let bad = vec![vec![target(0, f64::INFINITY, 2.0, 0)], vec![]];
        assert!(reread_sequence_frame(1, &[], &bad, 2).is_none());
        assert!(parse_targets(Path::new("x"), &format_targets(&bad[0])).is_err());
        // A camera without targets.
        assert!(reread_sequence_frame(1, &[], &t[..1], 2).is_none());
    }

    #[test]
    fn frames_are_handed_over_once_final_and_in_order() {
        // data/test_cavity's sequence-step outputs (the reference inputs of
        // tests/track_test_cavity.rs): every frame handed to `done` must be exactly the
        // frame the tracker returns at the end, else a streamed write would be wrong.
        use crate::formats::experiment::Experiment;
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
        let exp = Experiment::load(&root).unwrap();
        let refd = root.join("reference_liboptv");
        let nc = exp.control.num_cams;
        let files = TrackFiles {
            res_in: refd.join("sequence"),
            res_out: PathBuf::new(),
            names: ResultNames::default(),
            targets_in: (1..=nc)
                .map(|c| refd.join(format!("detect/cam{c}.")))
                .collect(),
            targets_out: Vec::new(),
        };
        let (first, last) = (10000, 10004);
        let mut frames: Vec<FrameData> = (first..=last)
            .map(|f| read_frame(&files, f, nc, false).unwrap())
            .collect();
        let input = frames.clone();
        let tr = Tracker::new(
            &exp.control,
            &exp.volume,
            &exp.track,
            &exp.cals,
            TrackOptions::default(),
        );
        let mut seen = Vec::new();
        track_forward_with(&tr, &mut frames, &mut |f| seen.push(f.clone())).unwrap();
        assert_eq!(seen, frames, "forward: every frame once, final, in order");
        assert_ne!(frames, input, "the tracker changed the frames");
        let mut plain = input;
        crate::tracking::track_forward(&tr, &mut plain).unwrap();
        assert_eq!(plain, frames);

        let forward = frames.clone();
        let mut seen = Vec::new();
        let (_, range) =
            track_backward_with(&tr, &mut frames, &mut |f| seen.push(f.clone())).unwrap();
        assert_eq!(range, first..=last - 1);
        let expected: Vec<FrameData> = frames[..frames.len() - 1].iter().rev().cloned().collect();
        assert_eq!(seen, expected, "backward: last-1 down to first, final");
        assert_ne!(frames, forward, "the backward pass changed the frames");

        // `done` may take the frames (as run_track does): the tracker never reads one
        // again, so the frames handed over are the same.
        let mut taken = Vec::new();
        let mut moved = plain_input(&files, first, last, nc);
        track_forward_with(&tr, &mut moved, &mut |f| taken.push(std::mem::take(f))).unwrap();
        assert_eq!(taken, forward, "forward with the frames taken");
        assert!(moved.iter().all(|f| *f == FrameData::default()));
        let mut moved = forward.clone();
        let mut taken = Vec::new();
        track_backward_with(&tr, &mut moved, &mut |f| taken.push(std::mem::take(f))).unwrap();
        assert_eq!(taken, expected, "backward with the frames taken");
    }

    #[test]
    fn values_the_files_cannot_hold_reach_the_backward_pass_through_the_files() {
        // A forward result that `rt_is` cannot hold (a non-finite position): the backward
        // pass of `track_forward_backward` reads the forward's files, as after
        // `run_track` forward, and fails as it would, naming the file and the line; the
        // forward's files are all written first (liboptv leaves them).
        use crate::formats::experiment::Experiment;
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
        let exp = Experiment::load(&root).unwrap();
        let refd = root.join("reference_liboptv");
        let nc = exp.control.num_cams;
        let out = tempfile::tempdir().unwrap();
        let files = TrackFiles {
            res_in: refd.join("sequence"),
            res_out: out.path().to_path_buf(),
            names: ResultNames::default(),
            targets_in: (1..=nc)
                .map(|c| refd.join(format!("detect/cam{c}.")))
                .collect(),
            targets_out: (1..=nc)
                .map(|c| out.path().join(format!("cam{c}.")))
                .collect(),
        };
        let (first, last) = (10000, 10004);
        let mut frames = plain_input(&files, first, last, nc);
        let n = frames[2].particles.len();
        frames[2].particles[n - 1].pos[1] = f64::NAN;
        let run = TrackRun {
            cpar: &exp.control,
            vpar: &exp.volume,
            tpar: &exp.track,
            cals: &exp.cals,
            first,
            last,
            backward: false,
            options: TrackOptions::default(),
        };
        let err = track_forward_backward(
            &run,
            &files,
            frames,
            false,
            &HashMap::new(),
            &|| Ok(()),
            &|_| {},
        )
        .unwrap_err();
        let text = read_text(&out.path().join("rt_is.10002")).unwrap();
        let line = text
            .lines()
            .position(|l| l.to_ascii_lowercase().contains("nan"))
            .unwrap()
            + 1;
        match err {
            Error::Parse { path, line: l, .. } => {
                assert_eq!(path, out.path().join("rt_is.10002"));
                assert_eq!(l, line);
            }
            e => panic!("unexpected error {e}"),
        }
        for f in first..=last {
            for kind in FrameFile::all(nc) {
                assert!(files.out_path(kind, f).exists(), "{kind:?} {f}");
            }
        }
    }

    fn plain_input(files: &TrackFiles, first: i32, last: i32, nc: usize) -> Vec<FrameData> {
        (first..=last)
            .map(|f| read_frame(files, f, nc, false).unwrap())
            .collect()
    }

    #[test]
    fn result_names_name_the_files_read_and_written() {
        let mut files = TrackFiles::in_place(Path::new("/x"), &["img/cam1.".to_string()]);
        assert_eq!(
            files.out_path(FrameFile::PtvIs, 7),
            Path::new("/x/res/ptv_is.7")
        );
        // optv's naming {"corres": "res/particles", "linkage": "links/linkage", ...}.
        files.res_in = PathBuf::new();
        files.res_out = PathBuf::new();
        files.names = ResultNames {
            corres: "res/particles".into(),
            linkage: "links/linkage".into(),
            prio: "res/prio".into(),
        };
        assert_eq!(
            files.out_path(FrameFile::RtIs, 7),
            Path::new("res/particles.7")
        );
        assert_eq!(
            files.out_path(FrameFile::PtvIs, 7),
            Path::new("links/linkage.7")
        );
        assert_eq!(files.out_path(FrameFile::Added, 7), Path::new("res/prio.7"));
        let e = read_frame(&files, 7, 1, false).unwrap_err().to_string();
        assert!(e.contains("res/particles.7"), "{e}");
    }
}
