//! The detection stage over an experiment: for every frame and camera, read the image
//! named by `sequence.par`, preprocess it as PyPTV's batch run does, detect targets with
//! liboptv's `targ_rec` and sort them by y (optv's `TargetArray.sort_y()`).
//!
//! With an image splitter ([`Experiment::splitter`]) each camera's image is its view cut
//! from the one image of the frame, as PyPTV's `ext_sequence_splitter` plugin does.
//!
//! Per image (PyPTV `py_sequence_loop`): RGB → grey, 16 bit → 8 bit (`img_as_ubyte`),
//! optional negative, optional background subtraction, highpass
//! (`preprocess_image(img, 0, cpar, 25)`) when `ptv.par`'s `hp_flag` is set, `targ_rec`,
//! `sort_y`. With `pft_version.par`'s `Existing_Target = 1` the existing `_targets` files
//! are read (and y-sorted) instead. Camera-frames run in parallel (rayon). Nothing is written.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::detection::{sort_targets_y, targ_rec, targ_rec_reusing, SearchWindow, TargRecOptions};
use crate::error::{Error, Result};
use crate::formats::experiment::{format_frame_name, Experiment};
use crate::formats::image::{read_image_sized, read_image_sized_reusing, Image};
use crate::formats::par::read_single_int;
use crate::formats::targets::{read_targets, targets_read_name};
use crate::image_processing::{
    highpass_pyptv, negative, split_fields, subtract_background, subtract_box_blur_reusing,
    BackgroundMode, BlurScratch, GreyImage, Pixel, PYPTV_HIGHPASS_SIZE,
};
use crate::params::{ControlParams, TargetParams};
use crate::target::Target;

/// Grey depth the detection works at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Depth {
    /// PyPTV / liboptv: everything 8-bit; 16-bit files are converted with `v >> 8`.
    #[default]
    Pyptv8,
    /// 16-bit files stay 16-bit through highpass and detection (grey thresholds, grey sums
    /// and discontinuity then in 16-bit units); 8-bit files are unchanged.
    Native,
}

/// Options of the detection stage beyond the experiment's parameter files.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DetectOptions {
    /// Options of `targ_rec` (liboptv's always-one-target quirk on by default).
    pub targ_rec: TargRecOptions,
    /// PyPTV's "negative images" (`ptv.inverse`): invert before everything else.
    pub negative: bool,
    /// PyPTV's background image per camera (`masking.mask_base_name`), a pattern formatted
    /// with the 1-based camera number (`background_%d.tif`), relative to the experiment
    /// folder; subtracted after the negative, before the highpass.
    pub background: Option<String>,
    /// How the background is subtracted.
    pub background_mode: BackgroundMode,
    /// Overrides `pft_version.par`'s `Existing_Target` when set.
    pub existing_targets: Option<bool>,
    /// Grey depth.
    pub depth: Depth,
}

/// The targets of one frame, one list per camera (y-sorted, `pnr` = index).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTargets {
    /// Frame number.
    pub frame: i32,
    /// Targets per camera (0-based camera index).
    pub cams: Vec<Vec<Target>>,
}

/// `pft_version.par`'s `Existing_Target` (0 when the file is absent, as PyPTV's default).
pub fn existing_target_flag(exp: &Experiment) -> Result<bool> {
    if exp.params_dir.is_file() {
        // A PyPTV 0.4 YAML parameter file: its `pft_version.Existing_Target`.
        let ps = crate::formats::parameter_set::ParameterSet::load(&exp.params_dir)?;
        return match ps.pft_version.map_or(0, |p| p.existing_target) {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(Error::Parse {
                path: exp.params_dir.clone(),
                line: 1,
                expected: "pft_version.Existing_Target (0 or 1)".into(),
                found: v.to_string(),
            }),
        };
    }
    let path = exp.params_dir.join("pft_version.par");
    if !path.exists() {
        return Ok(false);
    }
    match read_single_int(&path, "Existing_Target (0 or 1)")? {
        0 => Ok(false),
        1 => Ok(true),
        v => Err(Error::Parse {
            path,
            line: 1,
            expected: "Existing_Target (0 or 1)".into(),
            found: v.to_string(),
        }),
    }
}

/// The image as the detection sees it (PyPTV's batch preprocessing): optional negative,
/// optional background subtraction, highpass when `control.hp_flag`. Shared by the
/// detection and the dense methods (IPR, STB), so both see the same grey values.
pub fn preprocess_image<T: Pixel>(
    img: &GreyImage<T>,
    background: Option<&GreyImage<T>>,
    control: &ControlParams,
    opts: &DetectOptions,
) -> Result<GreyImage<T>> {
    let neg = opts.negative.then(|| negative(img));
    let cur = neg.as_ref().unwrap_or(img);
    let sub = match background {
        Some(bg) => Some(subtract_generic(cur, bg, opts.background_mode)?),
        None => None,
    };
    let cur = sub.as_ref().unwrap_or(cur);
    if control.hp_flag {
        highpass_pyptv(cur, control.chfield)
    } else {
        Ok(cur.clone())
    }
}

/// Preprocessing and detection of one camera image (the algorithm part of the stage):
/// [`preprocess_image`], `targ_rec` for camera `cam`, y-sort.
pub fn detect_in_image<T: Pixel>(
    img: &GreyImage<T>,
    background: Option<&GreyImage<T>>,
    control: &ControlParams,
    tpar: &TargetParams,
    cam: usize,
    opts: &DetectOptions,
) -> Result<Vec<Target>> {
    let cur = preprocess_image(img, background, control, opts)?;
    let mut t = targ_rec(&cur, tpar, cam, &opts.targ_rec)?;
    sort_targets_y(&mut t);
    Ok(t)
}

/// Camera `cam`'s image of `frame` as the detection sees it ([`preprocess_image`] at the
/// grey depth of `opts.depth`, with the background of `opts.background`), as grey values
/// and the sensor's largest value at that depth (255 or 65535).
pub fn preprocessed_image(
    exp: &Experiment,
    cam: usize,
    frame: i32,
    opts: &DetectOptions,
) -> Result<(Vec<f32>, f32)> {
    let c = &exp.control;
    let background = match &opts.background {
        None => None,
        Some(pattern) => {
            let p = exp.dir.join(format_frame_name(pattern, cam as i32 + 1));
            Some(read_image_sized(&p, c.imx, c.imy)?)
        }
    };
    let img = exp.read_camera_image(cam, frame)?;
    fn grey<T: Pixel>(g: &GreyImage<T>) -> Vec<f32> {
        g.data().iter().map(|v| v.to_i64() as f32).collect()
    }
    Ok(match (img, opts.depth) {
        (Image::U16(g), Depth::Native) => {
            let bg = match background {
                Some(Image::U16(b)) => Some(b),
                Some(Image::U8(b)) => Some(GreyImage::new(
                    b.width(),
                    b.height(),
                    b.data().iter().map(|&v| (v as u16) << 8).collect(),
                )?),
                None => None,
            };
            (grey(&preprocess_image(&g, bg.as_ref(), c, opts)?), 65535.0)
        }
        (img, _) => {
            let g = img.into_u8_pyptv();
            let bg = background.map(Image::into_u8_pyptv);
            (grey(&preprocess_image(&g, bg.as_ref(), c, opts)?), 255.0)
        }
    })
}

fn subtract_generic<T: Pixel>(
    img: &GreyImage<T>,
    bg: &GreyImage<T>,
    mode: BackgroundMode,
) -> Result<GreyImage<T>> {
    match mode {
        BackgroundMode::Clamp => crate::image_processing::subtract_img(img, bg),
        BackgroundMode::PyptvWrapping => {
            // Wrapping subtraction is PyPTV's uint8 arithmetic; route through u8.
            let a = to_u8(img)?;
            let b = to_u8(bg)?;
            let r = subtract_background(&a, &b, mode)?;
            GreyImage::new(
                r.width(),
                r.height(),
                r.data()
                    .iter()
                    .map(|&v| T::from_i64_wrapping(v as i64))
                    .collect(),
            )
        }
    }
}

fn to_u8<T: Pixel>(img: &GreyImage<T>) -> Result<GreyImage<u8>> {
    if T::MAX != 255 {
        return Err(Error::invalid(
            "background mode",
            "PyPTV's wrapping subtraction exists for 8-bit images only",
        ));
    }
    GreyImage::new(
        img.width(),
        img.height(),
        img.data().iter().map(|v| v.to_i64() as u8).collect(),
    )
}

/// Buffers one worker reuses from image to image (fresh multi-megabyte allocations cost
/// page faults that are a sizeable part of the stage's time).
#[derive(Debug, Default)]
struct Scratch {
    bytes: Vec<u8>,
    pool: Vec<Vec<u8>>,
    blur: BlurScratch,
    taken: Vec<u64>,
}

thread_local! {
    /// Each thread's detection buffers between calls of [`detect_frames`] (a few
    /// megabytes per thread that ran detection; taken while in use, so a nested or
    /// concurrent use on the same thread just starts with fresh ones).
    static SCRATCH: std::cell::Cell<Scratch> = std::cell::Cell::new(Scratch::default());
}

/// [`detect_in_image`] for an 8-bit image without negative or background, with the
/// worker's buffers (same result).
fn detect_u8_reusing(
    g: GreyImage<u8>,
    control: &ControlParams,
    tpar: &TargetParams,
    cam: usize,
    opts: &DetectOptions,
    s: &mut Scratch,
) -> Result<Vec<Target>> {
    let hp = if control.hp_flag {
        let out = s.pool.pop().unwrap_or_default();
        let mut hp = subtract_box_blur_reusing(PYPTV_HIGHPASS_SIZE, &g, &mut s.blur, out)?;
        split_fields(&mut hp, control.chfield);
        s.pool.push(g.into_data());
        hp
    } else {
        g
    };
    let window = SearchWindow::full(hp.width(), hp.height());
    let mut t = targ_rec_reusing(&hp, tpar, cam, window, &opts.targ_rec, &mut s.taken)?;
    s.pool.push(hp.into_data());
    sort_targets_y(&mut t);
    Ok(t)
}

/// The `_targets` file liboptv and the tracker read for camera `cam` at `frame`, under
/// `dir` (the experiment folder, or an output folder mirroring it).
pub fn targets_file(
    exp: &Experiment,
    dir: &std::path::Path,
    cam: usize,
    frame: i32,
) -> std::path::PathBuf {
    let base = &exp.target_bases()[cam];
    dir.join(targets_read_name(base, frame))
}

fn load_backgrounds(exp: &Experiment, opts: &DetectOptions) -> Result<Vec<Option<Image>>> {
    let n = exp.control.num_cams;
    match &opts.background {
        None => Ok(vec![None; n]),
        Some(pattern) => (0..n)
            .map(|cam| {
                let path = exp.dir.join(format_frame_name(pattern, cam as i32 + 1));
                read_image_sized(&path, exp.control.imx, exp.control.imy).map(Some)
            })
            .collect(),
    }
}

/// Detection in one camera image of the experiment.
fn detect_one(
    exp: &Experiment,
    cam: usize,
    frame: i32,
    existing: bool,
    background: Option<&Image>,
    opts: &DetectOptions,
    scratch: &mut Scratch,
) -> Result<Vec<Target>> {
    if existing {
        let mut t = read_targets(&targets_file(exp, &exp.dir, cam, frame))?;
        sort_targets_y(&mut t);
        return Ok(t);
    }
    let (c, tp) = (&exp.control, &exp.targets);
    let img = if exp.splitter {
        exp.read_camera_image(cam, frame)?
    } else {
        let path = exp.image_path(cam, frame);
        let pixels = scratch.pool.pop().unwrap_or_default();
        read_image_sized_reusing(&path, c.imx, c.imy, &mut scratch.bytes, pixels)?
    };
    match (img, opts.depth) {
        (Image::U16(g), Depth::Native) => {
            let bg = match background {
                Some(Image::U16(b)) => Some(b.clone()),
                Some(Image::U8(b)) => Some(GreyImage::new(
                    b.width(),
                    b.height(),
                    b.data().iter().map(|&v| (v as u16) << 8).collect(),
                )?),
                None => None,
            };
            detect_in_image(&g, bg.as_ref(), c, tp, cam, opts)
        }
        (img, _) => {
            let g = img.into_u8_pyptv();
            if !opts.negative && background.is_none() {
                return detect_u8_reusing(g, c, tp, cam, opts, scratch);
            }
            let bg = background.map(|b| b.clone().into_u8_pyptv());
            detect_in_image(&g, bg.as_ref(), c, tp, cam, opts)
        }
    }
}

/// Runs the detection stage for frames `first..=last`, all cameras, in parallel.
/// Returns one [`FrameTargets`] per frame, in frame order. Errors name the file concerned;
/// the first error (in frame, camera order) is returned.
pub fn detect_frames(
    exp: &Experiment,
    first: i32,
    last: i32,
    opts: &DetectOptions,
) -> Result<Vec<FrameTargets>> {
    if last < first {
        return Err(Error::invalid(
            "frame range",
            format!("first {first} is after last {last}"),
        ));
    }
    let existing = match opts.existing_targets {
        Some(v) => v,
        None => existing_target_flag(exp)?,
    };
    let backgrounds = if existing {
        vec![None; exp.control.num_cams]
    } else {
        load_backgrounds(exp, opts)?
    };
    let n = exp.control.num_cams;
    if exp.targets.gvthres.len() < n {
        return Err(Error::invalid(
            "targ_rec.par",
            format!(
                "{} grey thresholds for {n} cameras",
                exp.targets.gvthres.len()
            ),
        ));
    }
    let jobs: Vec<(i32, usize)> = (first..=last)
        .flat_map(|f| (0..n).map(move |c| (f, c)))
        .collect();
    // One worker per thread pulls jobs from a shared counter and keeps its buffers.
    let next = AtomicUsize::new(0);
    let workers = rayon::current_num_threads().clamp(1, jobs.len().max(1));
    let done: Vec<Vec<(usize, Result<Vec<Target>>)>> = (0..workers)
        .into_par_iter()
        .map(|_| {
            // The thread's buffers from its previous call (page faults of fresh buffers
            // are a sizeable part of a short call), or fresh ones; given back at the end.
            let mut scratch = SCRATCH.with(|s| s.take());
            let mut out = Vec::new();
            loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(frame, cam)) = jobs.get(i) else {
                    break;
                };
                let bg = backgrounds[cam].as_ref();
                out.push((
                    i,
                    detect_one(exp, cam, frame, existing, bg, opts, &mut scratch),
                ));
            }
            SCRATCH.with(|s| s.set(scratch));
            out
        })
        .collect();
    let mut results: Vec<Option<Result<Vec<Target>>>> = (0..jobs.len()).map(|_| None).collect();
    for (i, r) in done.into_iter().flatten() {
        results[i] = Some(r);
    }
    let mut out = Vec::with_capacity((last - first + 1) as usize);
    let mut it = results.into_iter();
    for frame in first..=last {
        let mut cams = Vec::with_capacity(n);
        for _ in 0..n {
            cams.push(it.next().flatten().expect("one result per job")?);
        }
        out.push(FrameTargets { frame, cams });
    }
    Ok(out)
}
