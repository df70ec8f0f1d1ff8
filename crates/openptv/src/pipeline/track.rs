//! The tracking step on an experiment folder: reads the sequence step's `rt_is` and
//! `_targets` files (forward) or the forward results (backward) once, tracks in memory
//! ([`crate::tracking`]), writes `rt_is`, `ptv_is`, `added` and the rewritten `_targets`
//! files once, each atomically — the files liboptv's tracker writes, with the same names
//! and content.

use std::path::{Path, PathBuf};

use crate::camera::Calibration;
use crate::error::{Error, Result};
use crate::formats::atomic::write_atomic;
use crate::formats::results::{
    format_links, format_rt_is, parse_links, read_rt_is, result_name, LinkRecord, RtIsRecord,
};
use crate::formats::targets::{
    format_targets, read_targets, targets_read_name, targets_write_name,
};
use crate::formats::tokens::read_text;
use crate::params::{ControlParams, TrackParams, VolumeParams};
use crate::tracking::{
    track_backward, track_forward, FrameData, Particle, TrackOptions, TrackSummary, Tracker,
};

/// Where the tracking step reads and writes.
#[derive(Debug, Clone)]
pub struct TrackFiles {
    /// Folder of the input `rt_is.N` (and, backward, `ptv_is.N` / `added.N`).
    pub res_in: PathBuf,
    /// Folder receiving `rt_is.N`, `ptv_is.N`, `added.N`.
    pub res_out: PathBuf,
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

/// Reads one frame. `links`: also `ptv_is` and `added` (backward).
fn read_frame(files: &TrackFiles, frame: i32, num_cams: usize, links: bool) -> Result<FrameData> {
    let rt_path = res_path(&files.res_in, "rt_is", frame);
    let recs: Vec<RtIsRecord> = read_rt_is(&rt_path)?;
    let unreadable = recs.is_empty();
    let mut particles: Vec<Particle> = recs
        .iter()
        .map(|r| {
            let mut corres = [-1; 4];
            for (c, v) in corres.iter_mut().zip(&r.p) {
                *c = *v;
            }
            Particle {
                pos: r.pos,
                corres,
                prev: -1,
                next: -2,
                prio: 4,
            }
        })
        .collect();
    if links {
        let lp = res_path(&files.res_in, "ptv_is", frame);
        let l = parse_links(&lp, &read_text(&lp)?, false)?;
        let ap = res_path(&files.res_in, "added", frame);
        let a: Vec<LinkRecord> = parse_links(&ap, &read_text(&ap)?, true)?;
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
    let mut targets = Vec::with_capacity(num_cams);
    for base in files.targets_in.iter().take(num_cams) {
        let tp = targets_in_path(base, frame);
        // liboptv does not read the targets of an unreadable frame; a missing file is then
        // no error.
        if unreadable && !tp.exists() {
            targets.push(Vec::new());
        } else {
            targets.push(read_targets(&tp)?);
        }
    }
    Ok(FrameData {
        frame,
        particles,
        unreadable,
        targets,
    })
}

/// Writes one frame as liboptv's `write_frame`: `rt_is`, `ptv_is`, `added`, `_targets`.
fn write_frame(files: &TrackFiles, f: &FrameData, num_cams: usize) -> Result<()> {
    let header = f.header();
    let rt: Vec<RtIsRecord> = f
        .particles
        .iter()
        .map(|p| RtIsRecord {
            pos: p.pos,
            p: p.corres.to_vec(),
        })
        .collect();
    let rt_text = if f.unreadable {
        format!("{header}\n")
    } else {
        format_rt_is(&rt)
    };
    let links: Vec<LinkRecord> = f
        .particles
        .iter()
        .map(|p| LinkRecord {
            prev: p.prev,
            next: p.next,
            pos: p.pos,
            prio: p.prio,
        })
        .collect();
    let d = &files.res_out;
    write_atomic(&res_path(d, "rt_is", f.frame), rt_text.as_bytes())?;
    write_atomic(
        &res_path(d, "ptv_is", f.frame),
        format_links(header, &links, false).as_bytes(),
    )?;
    write_atomic(
        &res_path(d, "added", f.frame),
        format_links(header, &links, true).as_bytes(),
    )?;
    for (cam, base) in files.targets_out.iter().take(num_cams).enumerate() {
        let t = f.targets.get(cam).map_or(&[][..], |v| &v[..]);
        write_atomic(
            &targets_out_path(base, f.frame),
            format_targets(t).as_bytes(),
        )?;
    }
    Ok(())
}

/// Runs the tracking step: reads frames `first..=last`, tracks forward (or backward over
/// forward results), writes the frames liboptv writes (forward: all; backward:
/// `first..last-1`). All files are read before the first one is written.
pub fn run_track(run: &TrackRun, files: &TrackFiles) -> Result<TrackSummary> {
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
    let mut frames = (run.first..=run.last)
        .map(|f| read_frame(files, f, nc, run.backward))
        .collect::<Result<Vec<_>>>()?;
    let tracker = Tracker::new(run.cpar, run.vpar, run.tpar, run.cals, run.options);
    if run.backward {
        let (summary, written) = track_backward(&tracker, &mut frames)?;
        for f in &frames {
            if written.contains(&f.frame) {
                write_frame(files, f, nc)?;
            }
        }
        Ok(summary)
    } else {
        let summary = track_forward(&tracker, &mut frames)?;
        for f in &frames {
            write_frame(files, f, nc)?;
        }
        Ok(summary)
    }
}
