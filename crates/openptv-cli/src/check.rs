//! `openptv check EXP_DIR`: validates an experiment folder before a long run and lists every
//! problem found (missing files, malformed lines as file:line, inconsistent camera counts,
//! missing images or images of the wrong size; images are checked from their headers only),
//! then every warning: what liboptv goes on past (a missing `.addpar`: no distortion).

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use openptv::formats::experiment::{format_frame_name, read_camera_calibration};
use openptv::formats::parameter_set::ParameterSet;

use crate::exit::BadInput;
use crate::{ctx, progress};

/// Arguments of `openptv check`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (holds `parameters/`, `cal/`, images).
    pub exp_dir: PathBuf,
    #[command(flatten)]
    pub frames: crate::ctx::FrameRange,
}

/// What `check` found, as printable lines.
#[derive(Debug, Default)]
pub struct Findings {
    /// What stops a run (exit code 3).
    pub problems: Vec<String>,
    /// What a run goes on past as liboptv does (listed, exit code 0): the library's
    /// [`openptv::formats::experiment::LoadWarning`]s.
    pub warnings: Vec<String>,
}

/// All problems and warnings of the folder.
pub fn findings(args: &Args) -> Findings {
    let dir = &args.exp_dir;
    if !dir.is_dir() {
        return Findings {
            problems: vec![format!("{}: experiment folder not found", dir.display())],
            warnings: Vec::new(),
        };
    }
    let source = ctx::params_source(dir);
    let mut found = Findings::default();
    let out = &mut found.problems;
    let ps = if source.is_file() {
        match ParameterSet::load(&source) {
            Ok(ps) => Some(ps),
            Err(e) => {
                out.push(e.to_string());
                None
            }
        }
    } else {
        match ParameterSet::load_dir_collect(&source) {
            Ok(ps) => Some(ps),
            Err(errs) => {
                out.extend(errs.iter().map(|e| e.to_string()));
                sequence_count_problem(&source, out);
                None
            }
        }
    };
    if let Some(ps) = ps {
        consistency(&ps, &source, out);
        calibrations(dir, &ps, &mut found);
        images(dir, &ps, args, &mut found.problems);
    }
    found
}

/// With a broken `sequence.par`, say whether its name count disagrees with `ptv.par`.
fn sequence_count_problem(params: &Path, out: &mut Vec<String>) {
    let ptv = params.join("ptv.par");
    let seq = params.join("sequence.par");
    let (Ok(c), Ok(text)) = (
        openptv::formats::par::read_control_par(&ptv),
        std::fs::read_to_string(&seq),
    ) else {
        return;
    };
    let n = text.split_ascii_whitespace().count();
    if n != c.num_cams + 2 {
        out.push(format!(
            "{}: holds {} image names, ptv.par has {} cameras",
            seq.display(),
            n.saturating_sub(2),
            c.num_cams
        ));
    }
}

fn consistency(ps: &ParameterSet, source: &Path, out: &mut Vec<String>) {
    let n = ps.num_cams();
    let src = source.display();
    if n > 4 {
        out.push(format!(
            "{src}: {n} cameras, but targ_rec.par holds grey thresholds for 4 (liboptv's maximum)"
        ));
    }
    if let Some(c) = &ps.cal_ori {
        if c.img_cal_name.len() < n {
            out.push(format!(
                "{src}: cal_ori lists {} calibration images for {n} cameras",
                c.img_cal_name.len()
            ));
        }
    }
    if let Some(m) = &ps.man_ori {
        if m.nr.len() < 4 * n {
            out.push(format!(
                "{src}: man_ori holds point numbers for {} cameras, {n} needed",
                m.nr.len() / 4
            ));
        }
    }
    if let Some(m) = &ps.man_ori_coordinates {
        if m.cameras.len() < n {
            out.push(format!(
                "{src}: man_ori.dat / man_ori_coordinates hold {} cameras, {n} needed",
                m.cameras.len()
            ));
        }
    }
    // liboptv reads any chfield and uses it as it is (so does every command): a code other
    // than 0, 1, 2 then means a full frame, which is not what its author wrote.
    let chfield = ps.control.chfield;
    if !chfield.is_documented() {
        out.push(format!(
            "{src}: ptv.par's chfield is {}, not 0 (frame), 1 (odd field) or 2 (even field); \
             liboptv (and openptv) use it as 0 (full frame)",
            chfield.code()
        ));
    }
    let v = &ps.criteria;
    for side in 0..2 {
        if v.zmin_lay[side] > v.zmax_lay[side] {
            out.push(format!(
                "{src}: criteria Zmin_lay[{side}] ({}) is above Zmax_lay[{side}] ({})",
                v.zmin_lay[side], v.zmax_lay[side]
            ));
        }
    }
}

fn calibrations(dir: &Path, ps: &ParameterSet, found: &mut Findings) {
    for (cam, base) in ps.control.cal_img_base_names.iter().enumerate() {
        // As the library's loader (and liboptv): a missing .addpar is a warning.
        match read_camera_calibration(dir, base, cam) {
            Ok((cal, warning)) => {
                // Read and used as liboptv does, but no camera looks like that.
                if cal.int.cc == 0.0 {
                    found.problems.push(format!(
                        "{}: cc (principal distance) is 0: every point projects onto the \
                         principal point",
                        dir.join(format!("{base}.ori")).display()
                    ));
                }
                found.warnings.extend(warning.map(|w| w.to_string()));
            }
            Err(e) => found.problems.push(e.to_string()),
        }
    }
}

fn images(dir: &Path, ps: &ParameterSet, args: &Args, out: &mut Vec<String>) {
    if ps.pft_version.is_some_and(|p| p.existing_target != 0) {
        ctx::say("note: pft_version.par asks for existing _targets files; images not checked");
        return;
    }
    let (first, last) = match args.frames.resolve(&ps.sequence, &ctx::params_source(dir)) {
        Ok(range) => range,
        Err(e) => {
            out.push(e.to_string());
            return;
        }
    };
    let (w, h) = (ps.control.imx, ps.control.imy);
    // Splitter mode: one image holds the 4 views, each imx x imy.
    let (cams, w, h) = if ps.splitter || ctx::global().splitter {
        (1, 2 * w, 2 * h)
    } else {
        (ps.num_cams(), w, h)
    };
    let jobs: Vec<(i32, usize)> = (first..=last)
        .flat_map(|f| (0..cams).map(move |c| (f, c)))
        .collect();
    let stage = progress::stage("check images", jobs.len());
    let found: Vec<Option<String>> = jobs
        .par_iter()
        .map(|&(frame, cam)| {
            let path = dir.join(format_frame_name(&ps.sequence.img_base_names[cam], frame));
            let r = image_problem(&path, w, h);
            stage.inc(1);
            r
        })
        .collect();
    stage.finish();
    out.extend(found.into_iter().flatten());
}

/// A problem of the image `path` (missing, undecodable header, size other than `w x h`).
fn image_problem(path: &Path, w: usize, h: usize) -> Option<String> {
    if !path.is_file() {
        return Some(format!("{}: image not found", path.display()));
    }
    let dims = image::ImageReader::open(path)
        .and_then(|r| r.with_guessed_format())
        .map_err(|e| e.to_string())
        .and_then(|r| r.into_dimensions().map_err(|e| e.to_string()));
    match dims {
        Err(e) => Some(format!("{}: not a readable image: {e}", path.display())),
        Ok((iw, ih)) if (iw as usize, ih as usize) != (w, h) => Some(format!(
            "{}: image is {iw} x {ih} pixels, the parameters say {w} x {h}",
            path.display()
        )),
        Ok(_) => None,
    }
}

/// Runs `openptv check`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let found = findings(&args);
    for p in &found.problems {
        println!("{p}");
    }
    for w in &found.warnings {
        ctx::say(format!("warning: {w}"));
    }
    let dir = args.exp_dir.display();
    let warnings = match found.warnings.len() {
        0 => String::new(),
        1 => ", 1 warning".to_string(),
        n => format!(", {n} warnings"),
    };
    if found.problems.is_empty() {
        ctx::say(format!("{dir}: no problems found{warnings}"));
        return Ok(());
    }
    Err(BadInput(format!(
        "{} problem{} found in {dir}{warnings}",
        found.problems.len(),
        if found.problems.len() == 1 { "" } else { "s" },
    ))
    .into())
}
