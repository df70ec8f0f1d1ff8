//! Dense seeding over an experiment folder: the image reading and the result files of IPR
//! ([`crate::ipr`]) and Shake-The-Box ([`crate::stb`]), shared by `openptv ipr` /
//! `openptv stb` and the Python package (`openptv.ipr`, `openptv.stb`).
//!
//! Files written (in the output folder):
//! * `rt_is.FRAME`: the particles (world mm; every camera column -1, IPR does not use
//!   `_targets`);
//! * STB only: `ptv_is.FRAME` (the same rows with liboptv's prev/next links, -1 / -2 =
//!   none), `trajectories.csv` (`track,frame,x,y,z`, world mm, 4 decimals, one line per
//!   track point) and `stb_frames.csv` (per frame of the forward pass what it did, wall
//!   seconds, the rows written and the shift tolerance's half axes in mm).

use std::fmt::Write as _;
use std::path::Path;

use crate::calibration::vsc::{volume_self_calibration, Observation, VscOptions, VscResult};
use crate::camera::Calibration;
use crate::error::{Error, Result};
use crate::formats::atomic::write_atomic;
use crate::formats::experiment::Experiment;
use crate::formats::image::{read_image_sized, Image};
use crate::formats::ori::write_calibration;
use crate::formats::results::{format_links, result_name, write_rt_is, LinkRecord, RtIsRecord};
use crate::image_processing::subtract_sliding_minimum;
use crate::ipr::model::{estimate_camera_model, CameraImageModel, ModelOptions};
use crate::ipr::{IprParams, IprParticle, IprSetup};
use crate::pipeline::detect::{preprocessed_image, DetectOptions};
use crate::pipeline::run::detect_and_match;
use crate::pipeline::sequence::SequenceOptions;
use crate::stb::motion::{estimate_motion, CloudMatchOptions, MotionEstimate};
use crate::stb::{frame_rows, StbParams, StbResult};
use crate::vec3::norm;
use rayon::prelude::*;

/// One camera image as grey values (`imx * imy`, row-major) and the sensor's largest
/// value (255 for 8-bit, 65535 for 16-bit images); the size is checked against `ptv.par`.
pub fn read_grey(path: &Path, imx: usize, imy: usize) -> Result<(Vec<f32>, f32)> {
    Ok(grey_values(read_image_sized(path, imx, imy)?))
}

fn grey_values(img: Image) -> (Vec<f32>, f32) {
    match img {
        Image::U8(g) => (g.data().iter().map(|&v| f32::from(v)).collect(), 255.0),
        Image::U16(g) => (g.data().iter().map(|&v| f32::from(v)).collect(), 65535.0),
    }
}

/// Every camera's image of `frame` (`sequence.par`'s names; the views of an image
/// splitter: [`Experiment::read_camera_image`]) and the largest sensor value of the images.
pub fn read_frame(exp: &Experiment, frame: i32) -> Result<(Vec<Vec<f32>>, f32)> {
    let mut sat: f32 = 0.0;
    let mut images = Vec::with_capacity(exp.cals.len());
    for cam in 0..exp.cals.len() {
        let (px, s) = grey_values(exp.read_camera_image(cam, frame)?);
        sat = sat.max(s);
        images.push(px);
    }
    Ok((images, sat))
}

/// The frames `first..=last` ([`read_frame`] each), indexed `[frame - first][camera]`, and
/// the largest sensor value.
pub fn read_frames(exp: &Experiment, first: i32, last: i32) -> Result<(Vec<Vec<Vec<f32>>>, f32)> {
    if last < first {
        return Err(Error::invalid(
            "frames",
            format!("last frame {last} is before first frame {first}"),
        ));
    }
    let mut sat: f32 = 0.0;
    let mut frames = Vec::with_capacity((last - first + 1) as usize);
    for frame in first..=last {
        let (images, s) = read_frame(exp, frame)?;
        sat = sat.max(s);
        frames.push(images);
    }
    Ok((frames, sat))
}

/// `rt_is` rows of positions (world mm) without camera targets: the camera columns
/// (liboptv writes at least 4) are -1.
fn rt_is_rows(positions: impl Iterator<Item = [f64; 3]>, ncams: usize) -> Vec<RtIsRecord> {
    positions
        .map(|pos| RtIsRecord {
            pos,
            p: vec![-1; ncams.max(4)],
        })
        .collect()
}

/// Writes `out/rt_is.FRAME` with the particles' positions (camera columns -1).
pub fn write_ipr_frame(
    out: &Path,
    frame: i32,
    particles: &[IprParticle],
    ncams: usize,
) -> Result<()> {
    let recs = rt_is_rows(particles.iter().map(|p| p.pos), ncams);
    write_rt_is(&out.join(result_name("rt_is", frame)), &recs)
}

/// Writes STB's result files (module documentation) for a run over `nframes` frames whose
/// first frame number is `first`. Returns the rows written per frame.
pub fn write_stb(
    out: &Path,
    first: i32,
    nframes: usize,
    ncams: usize,
    res: &StbResult,
) -> Result<Vec<usize>> {
    let rows = frame_rows(&res.tracks, nframes);
    for (k, r) in rows.iter().enumerate() {
        let frame = first + k as i32;
        let recs = rt_is_rows(r.iter().map(|x| x.pos), ncams);
        write_rt_is(&out.join(result_name("rt_is", frame)), &recs)?;
        let links: Vec<LinkRecord> = r
            .iter()
            .map(|x| LinkRecord {
                prev: x.prev,
                next: x.next,
                pos: x.pos,
                prio: 4,
            })
            .collect();
        write_atomic(
            &out.join(result_name("ptv_is", frame)),
            format_links(links.len() as i64, &links, false).as_bytes(),
        )?;
    }
    let mut csv = String::from("track,frame,x,y,z\n");
    for (i, tr) in res.tracks.iter().enumerate() {
        for (j, p) in tr.particles.iter().enumerate() {
            let _ = writeln!(
                csv,
                "{i},{},{:.4},{:.4},{:.4}",
                first + (tr.start + j) as i32,
                p.pos[0],
                p.pos[1],
                p.pos[2]
            );
        }
    }
    write_atomic(&out.join("trajectories.csv"), csv.as_bytes())?;
    let mut fcsv = String::from(
        "frame,predicted,lost,new_particles,linked,started,tracked,full_ipr,shake_s,ipr_s,wall_s,output,tol_x_mm,tol_y_mm,tol_z_mm\n",
    );
    for s in &res.frames {
        let frame = first + s.frame as i32;
        let _ = writeln!(
            fcsv,
            "{frame},{},{},{},{},{},{},{},{:.3},{:.3},{:.3},{},{:.4},{:.4},{:.4}",
            s.predicted,
            s.lost,
            s.new_particles,
            s.linked,
            s.started,
            s.tracked,
            u8::from(s.full_ipr),
            s.shake_s,
            s.ipr_s,
            s.wall_s,
            rows.get(s.frame).map_or(0, Vec::len),
            s.shift_tol_mm[0],
            s.shift_tol_mm[1],
            s.shift_tol_mm[2]
        );
    }
    write_atomic(&out.join("stb_frames.csv"), fcsv.as_bytes())?;
    if !res.passes.is_empty() {
        let mut pcsv = String::from(
            "pass,frame,predicted,lost,new_particles,linked,started,tracked,ipr_s,wall_s\n",
        );
        for (p, pass) in res.passes.iter().enumerate() {
            for s in pass {
                let _ = writeln!(
                    pcsv,
                    "{},{},{},{},{},{},{},{},{:.3},{:.3}",
                    p + 2,
                    first + s.frame as i32,
                    s.predicted,
                    s.lost,
                    s.new_particles,
                    s.linked,
                    s.started,
                    s.tracked,
                    s.ipr_s,
                    s.wall_s
                );
            }
        }
        write_atomic(&out.join("stb_passes.csv"), pcsv.as_bytes())?;
    }
    Ok(rows.iter().map(Vec::len).collect())
}

/// Writes `stb_points.csv` (diagnostics): per output track point `track,frame,intensity,
/// width,amp_1..amp_N` (the shake's intensity and per-camera peak amplitudes, grey values
/// above the background, 0 where a camera does not see it; width relative to the
/// camera's sigma), tracks as in `trajectories.csv`.
pub fn write_stb_points(out: &Path, first: i32, ncams: usize, res: &StbResult) -> Result<()> {
    let mut csv = String::from("track,frame,intensity,width");
    for k in 1..=ncams {
        let _ = write!(csv, ",amp_{k}");
    }
    csv.push('\n');
    for (i, tr) in res.tracks.iter().enumerate() {
        for (j, p) in tr.particles.iter().enumerate() {
            let _ = write!(
                csv,
                "{i},{},{:.2},{:.3}",
                first + (tr.start + j) as i32,
                p.intensity,
                p.width
            );
            for k in 0..ncams {
                let _ = write!(csv, ",{:.2}", p.amp.get(k).copied().unwrap_or(0.0));
            }
            csv.push('\n');
        }
    }
    write_atomic(&out.join("stb_points.csv"), csv.as_bytes())
}

/// A dense method of `openptv run --method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DenseMethod {
    /// Iterative particle reconstruction per frame ([`crate::ipr`]).
    Ipr,
    /// Shake-The-Box over the sequence ([`crate::stb`]).
    Stb,
}

/// Options of [`run_dense`]: the method, the preprocessing, and overrides of what is
/// otherwise measured from the experiment (`None`: measured).
#[derive(Debug, Clone)]
pub struct DenseOptions {
    /// The method.
    pub method: DenseMethod,
    /// Preprocessing as the detection (negative, background, depth; the highpass follows
    /// `ptv.par`).
    pub detect: DetectOptions,
    /// Gaussian sigma of the particle images, pixels, all cameras (default: measured per
    /// camera, [`crate::ipr::model`]).
    pub sigma_px: Option<f64>,
    /// 2D peak threshold, grey values above the background (default per camera: the
    /// larger of `targ_rec.par`'s grey threshold and 4 noise standard deviations).
    pub threshold: Option<f32>,
    /// Search radius of a new track's first link, object-space pixels (default:
    /// measured, [`crate::stb::motion`]).
    pub search_px: Option<f64>,
    /// STB's parameters (image model, thresholds and search radius are set from the
    /// measurements above).
    pub stb: StbParams,
    /// IPR's parameters for [`DenseMethod::Ipr`].
    pub ipr: IprParams,
    /// Refine the cameras' exterior orientations from liboptv's correspondences of the
    /// same frames first ([`crate::calibration::vsc`]); the refined calibrations are used
    /// when more particles agree to 1 px with them. Default true.
    pub self_calibrate: bool,
    /// Subtract the static background after the preprocessing, when the run has at
    /// least 3 frames ([`subtract_temporal_minimum`]): each pixel's minimum over the
    /// frames where that pixel is static (walls, reflections, hot pixels), its static
    /// neighbours' elsewhere, so slow particles keep their light. Default false (not yet
    /// checked on test_cavity's real images; on realistic synthetic images it cuts the
    /// ghosts 3-5 x, `docs/stb.md`).
    pub static_background: bool,
    /// How the background is removed when `ptv.par`'s highpass flag is set.
    pub background: BackgroundFilter,
}

/// The background removal of the dense methods (when `ptv.par`'s highpass flag is set).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BackgroundFilter {
    /// The detection's highpass (image minus its 25 x 25 box mean, clipped at 0).
    Highpass,
    /// The sliding minimum of `(2 r + 1)^2` pixels, box-smoothed, subtracted
    /// ([`crate::image_processing::subtract_sliding_minimum`]): keeps the light of
    /// overlapping particle images at high seeding.
    SlidingMinimum(usize),
}

impl DenseOptions {
    /// The defaults of a method (the settings measured best, `docs/stb.md`).
    pub fn new(method: DenseMethod) -> Self {
        DenseOptions {
            method,
            detect: DetectOptions::default(),
            sigma_px: None,
            threshold: None,
            search_px: None,
            stb: dense_stb_defaults(),
            ipr: IprParams::default(),
            self_calibrate: true,
            static_background: false,
            background: BackgroundFilter::Highpass,
        }
    }
}

/// STB's defaults for real experiments: the dense settings of `docs/stb.md` (tracks
/// predicted from their second point, a linear predictor, 6 residual IPR loops, 3
/// passes) and tolerances scaled to the measured reconstruction error (`tol_sigmas` 3:
/// on test_cavity's real images 2 067 instead of 1 302 particles per frame, and 0.665
/// instead of 0.546 of liboptv's self-consistent tracked points within 0.2 mm).
pub fn dense_stb_defaults() -> StbParams {
    let mut p = StbParams {
        long_len: 2,
        fit_degree: 1,
        passes: 3,
        tol_sigmas: 3.0,
        ..StbParams::default()
    };
    p.residual_ipr.outer_loops = 6;
    p
}

/// What [`run_dense`] measured and used.
#[derive(Debug, Clone)]
pub struct DenseSetup {
    /// Per camera: the particle image model measured (None: too few isolated targets).
    pub models: Vec<Option<CameraImageModel>>,
    /// Per camera: the sigma used, pixels.
    pub sigma_px: Vec<f64>,
    /// Per camera: the 2D peak threshold used, grey values above the background.
    pub thresholds: Vec<f32>,
    /// The motion measured from liboptv-method tracks (STB only).
    pub motion: Option<MotionEstimate>,
    /// Search radius used, object-space pixels (STB only).
    pub search_px: f64,
    /// Object-space size of a pixel at the volume centre, mm.
    pub mm_per_px: f64,
    /// The volume self-calibration (None: not run or failed).
    pub vsc: Option<VscResult>,
    /// Whether the refined calibrations were used (then also written to `out/vsc/`).
    pub vsc_used: bool,
}

/// What [`run_dense`] did.
#[derive(Debug, Clone)]
pub struct DenseSummary {
    /// First and last frame.
    pub frames: (i32, i32),
    /// The measured setup.
    pub setup: DenseSetup,
    /// Rows written per frame.
    pub rows: Vec<usize>,
    /// Tracks written (STB).
    pub tracks: usize,
    /// The STB result (STB only).
    pub stb: Option<StbResult>,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// A progress event of [`run_dense`]: `done` of `total` units of `stage` ("setup",
/// "ipr", "stb") are finished.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DenseProgress {
    /// Stage name.
    pub stage: &'static str,
    /// Units done.
    pub done: usize,
    /// Units in the stage.
    pub total: usize,
}

/// The frames `first..=last` as the detection sees them ([`preprocessed_image`]),
/// indexed `[frame - first][camera]`, and the sensor's largest value.
pub fn read_preprocessed_frames(
    exp: &Experiment,
    first: i32,
    last: i32,
    opts: &DetectOptions,
) -> Result<(Vec<Vec<Vec<f32>>>, f32)> {
    if last < first {
        return Err(Error::invalid(
            "frames",
            format!("last frame {last} is before first frame {first}"),
        ));
    }
    let n = exp.cals.len();
    let jobs: Vec<(i32, usize)> = (first..=last)
        .flat_map(|f| (0..n).map(move |c| (f, c)))
        .collect();
    let imgs: Vec<(Vec<f32>, f32)> = jobs
        .par_iter()
        .map(|&(f, c)| preprocessed_image(exp, c, f, opts))
        .collect::<Result<_>>()?;
    let sat = imgs.iter().map(|x| x.1).fold(0.0, f32::max);
    let mut it = imgs.into_iter().map(|x| x.0);
    let frames = (first..=last)
        .map(|_| (0..n).map(|_| it.next().unwrap_or_default()).collect())
        .collect();
    Ok((frames, sat))
}

/// Pixels of a static structure hold a temporal median within this many noise sigmas of
/// their temporal minimum (noise alone: ~1.6 sigmas over 12 frames).
pub const STATIC_MEDIAN_SIGMAS: f32 = 3.0;
/// Half size of the window over which a pixel that is not static takes the static
/// background of its neighbours, pixels.
pub const STATIC_FILL_RADIUS: usize = 4;

/// Subtracts from every image (`frames[t][camera]`, `width x height` row-major) its
/// camera's static background: the per-pixel minimum over the frames where that pixel is
/// static (its temporal median within [`STATIC_MEDIAN_SIGMAS`] noise sigmas of its minimum:
/// walls, reflections, hot pixels, the floor), elsewhere (light that comes and goes: a
/// particle passing slowly) the mean static background of the static pixels within
/// [`STATIC_FILL_RADIUS`], so that slow particles keep their light. The noise sigma is
/// read from the differences of the first two frames (1.4826 MAD / sqrt 2, over the
/// pixels a highpass did not clip to 0).
pub fn subtract_temporal_minimum(frames: &mut [Vec<Vec<f32>>], width: usize, height: usize) {
    let Some(first) = frames.first() else { return };
    let ncam = first.len();
    let nf = frames.len();
    for k in 0..ncam {
        let npx = frames[0][k].len();
        if npx != width * height || frames.iter().any(|f| f[k].len() != npx) {
            continue;
        }
        let noise = if nf >= 2 {
            // Pixels clipped at 0 by a highpass carry no noise: left out.
            let mut d: Vec<f32> = frames[0][k]
                .iter()
                .zip(&frames[1][k])
                .filter(|(a, b)| **a > 0.0 && **b > 0.0)
                .map(|(a, b)| (a - b).abs())
                .collect();
            if d.is_empty() {
                0.0
            } else {
                let mid = d.len() / 2;
                let (_, m, _) = d.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
                1.4826 * *m / std::f32::consts::SQRT_2
            }
        } else {
            0.0
        };
        let mut min = vec![0.0f32; npx];
        let mut is_static = vec![false; npx];
        let mut col = vec![0.0f32; nf];
        for p in 0..npx {
            for (c, f) in col.iter_mut().zip(frames.iter()) {
                *c = f[k][p];
            }
            let (_, med, _) = col.select_nth_unstable_by(nf / 2, |a, b| a.total_cmp(b));
            let med = *med;
            let mn = col.iter().copied().fold(f32::INFINITY, f32::min);
            min[p] = mn;
            is_static[p] = med - mn <= STATIC_MEDIAN_SIGMAS * noise.max(0.5);
        }
        // Box sums of the static minimum and of the static mask (integral images).
        let (w, h) = (width, height);
        let mut sum = vec![0.0f64; (w + 1) * (h + 1)];
        let mut cnt = vec![0u32; (w + 1) * (h + 1)];
        for y in 0..h {
            for x in 0..w {
                let p = y * w + x;
                let (v, c) = if is_static[p] {
                    (min[p] as f64, 1)
                } else {
                    (0.0, 0)
                };
                let i = (y + 1) * (w + 1) + x + 1;
                sum[i] = v + sum[i - 1] + sum[i - (w + 1)] - sum[i - (w + 1) - 1];
                cnt[i] = c + cnt[i - 1] + cnt[i - (w + 1)] - cnt[i - (w + 1) - 1];
            }
        }
        let r = STATIC_FILL_RADIUS;
        let floor = {
            let mut m: Vec<f32> = min.clone();
            let mid = m.len() / 2;
            *m.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1
        };
        let mut bg = min;
        for y in 0..h {
            for x in 0..w {
                let p = y * w + x;
                if is_static[p] {
                    continue;
                }
                let (x0, x1, y0, y1) = (
                    x.saturating_sub(r),
                    (x + r + 1).min(w),
                    y.saturating_sub(r),
                    (y + r + 1).min(h),
                );
                let at = |yy: usize, xx: usize| yy * (w + 1) + xx;
                let s = sum[at(y1, x1)] - sum[at(y0, x1)] - sum[at(y1, x0)] + sum[at(y0, x0)];
                let c = cnt[at(y1, x1)] + cnt[at(y0, x0)] - cnt[at(y0, x1)] - cnt[at(y1, x0)];
                bg[p] = if c > 0 { (s / c as f64) as f32 } else { floor };
            }
        }
        for f in frames.iter_mut() {
            for (v, &m) in f[k].iter_mut().zip(&bg) {
                *v -= m;
            }
        }
    }
}

/// What a dense method runs with, measured from the experiment by [`dense_setup`]: the
/// calibrations (refined by the volume self-calibration when it was used) and the image
/// model's settings. A distributed run measures it once over the whole frame range and
/// runs every chunk with it ([`run_dense_chunk`]), as the single run does.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DenseConfig {
    /// The calibrations used, one per camera.
    pub cals: Vec<Calibration>,
    /// Per camera: the Gaussian sigma of the particle images, pixels.
    pub sigma_px: Vec<f64>,
    /// Per camera: the 2D peak threshold, grey values above the background.
    pub thresholds: Vec<f32>,
    /// Per camera: the background grey value (empty: IPR estimates it per image).
    pub background: Vec<f32>,
    /// The sensor's largest grey value (255 for 8-bit images).
    pub saturation: f32,
    /// STB: the search radius of a new track's first link, object-space pixels.
    pub search_px: f64,
}

impl DenseConfig {
    /// Sets the measured image model in IPR's parameters.
    fn configure(&self, p: &mut IprParams) {
        p.background = self.background.clone();
        p.sigma_px = self.sigma_px.clone();
        p.peak_thresholds = self.thresholds.clone();
        p.peak_threshold = self
            .thresholds
            .iter()
            .copied()
            .fold(f32::INFINITY, f32::min);
        p.saturation = self.saturation;
    }

    /// STB's parameters of `opts` with the measured settings.
    fn stb_params(&self, opts: &DenseOptions) -> StbParams {
        let mut prm = opts.stb.clone();
        self.configure(&mut prm.ipr);
        self.configure(&mut prm.residual_ipr);
        prm.search_px = self.search_px;
        prm
    }
}

/// The frames `first..=last` with the dense methods' preprocessing (`opts.background`,
/// and the static background when asked for and at least 3 frames), indexed
/// `[frame - first][camera]`, and the sensor's largest value.
fn read_dense_frames(
    exp: &Experiment,
    first: i32,
    last: i32,
    opts: &DenseOptions,
) -> Result<(Vec<Vec<Vec<f32>>>, f32)> {
    let (mut frames, sat) = match opts.background {
        BackgroundFilter::SlidingMinimum(r) if exp.control.hp_flag => {
            let mut plain = exp.clone();
            plain.control.hp_flag = false;
            let (mut f, sat) = read_preprocessed_frames(&plain, first, last, &opts.detect)?;
            let (w, h) = (exp.control.imx, exp.control.imy);
            f.par_iter_mut()
                .flat_map(|cams| cams.par_iter_mut())
                .for_each(|img| subtract_sliding_minimum(img, w, h, r));
            (f, sat)
        }
        _ => read_preprocessed_frames(exp, first, last, &opts.detect)?,
    };
    if opts.static_background && frames.len() >= 3 {
        subtract_temporal_minimum(&mut frames, exp.control.imx, exp.control.imy);
    }
    Ok((frames, sat))
}

/// Measures what a dense method over `first..=last` runs with (steps 2 and 3 of
/// [`run_dense`]): the image model from the first frame, the volume self-calibration
/// and (STB) the motion from liboptv's correspondences of all the frames. Writes the
/// refined calibrations into `out/vsc/` when they are used. Reads the images of the
/// first frame only (all frames with `opts.static_background`).
pub fn dense_setup(
    exp: &Experiment,
    first: i32,
    last: i32,
    out: &Path,
    opts: &DenseOptions,
) -> Result<(DenseSetup, DenseConfig)> {
    if last < first {
        return Err(Error::invalid(
            "frames",
            format!("last frame {last} is before first frame {first}"),
        ));
    }
    let read_last = if opts.static_background { last } else { first };
    let (frames, sat) = read_dense_frames(exp, first, read_last, opts)?;
    setup_from(exp, first, last, out, opts, &frames[0], sat)
}

/// [`dense_setup`] from the preprocessed images of the first frame (`frame0[camera]`).
fn setup_from(
    exp: &Experiment,
    first: i32,
    last: i32,
    out: &Path,
    opts: &DenseOptions,
    frame0: &[Vec<f32>],
    sat: f32,
) -> Result<(DenseSetup, DenseConfig)> {
    let n = exp.cals.len();
    // liboptv's detection and correspondences of the same frames (in memory): the
    // isolated targets calibrate the image model, the 3D clouds give the motion.
    let det = DetectOptions {
        existing_targets: Some(false),
        ..opts.detect.clone()
    };
    let (matched, _) = detect_and_match(
        exp,
        first,
        last,
        &det,
        &SequenceOptions::default(),
        &|_, _| {},
    )?;
    let models: Vec<Option<CameraImageModel>> = (0..n)
        .map(|k| {
            estimate_camera_model(
                &frame0[k],
                exp.control.imx,
                exp.control.imy,
                sat,
                &matched[0].targets[k],
                &ModelOptions::default(),
            )
        })
        .collect();
    // Volume self-calibration from the particles liboptv matched in 3 or more cameras.
    let obs: Vec<Observation> = matched
        .iter()
        .flat_map(|o| {
            o.rt_is.iter().filter_map(move |r| {
                let seen: Observation = (0..n)
                    .map(|k| {
                        let i = *r.p.get(k)?;
                        let t = o.targets[k].get(usize::try_from(i).ok()?)?;
                        Some((t.x, t.y))
                    })
                    .collect();
                (seen.iter().flatten().count() >= 3.min(n)).then_some(seen)
            })
        })
        .collect();
    let vsc = if opts.self_calibrate && n >= 2 {
        volume_self_calibration(&obs, &exp.cals, &exp.control, &VscOptions::default()).ok()
    } else {
        None
    };
    // Used only for a clear gain: 10 % more particles agreeing to 0.5 px.
    let vsc_used = vsc
        .as_ref()
        .is_some_and(|v| v.after.below_half_px as f64 > 1.1 * v.before.below_half_px as f64 + 5.0);
    let cals: Vec<Calibration> = match (&vsc, vsc_used) {
        (Some(v), true) => v.cals.clone(),
        _ => exp.cals.clone(),
    };
    if vsc_used {
        let dir = out.join("vsc");
        for (k, c) in cals.iter().enumerate() {
            let name = format!("cam{}", k + 1);
            write_calibration(
                c,
                &dir.join(format!("{name}.ori")),
                &dir.join(format!("{name}.addpar")),
            )?;
        }
    }
    let default_sigma = IprParams::default().sigma_px[0];
    let sigma_px: Vec<f64> = models
        .iter()
        .map(|m| {
            opts.sigma_px
                .unwrap_or_else(|| m.map_or(default_sigma, |m| m.sigma))
        })
        .collect();
    let thresholds: Vec<f32> = (0..n)
        .map(|k| {
            opts.threshold.unwrap_or_else(|| {
                let gv = exp.targets.gvthres.get(k).copied().unwrap_or(0) as f32;
                let noise = models[k].map_or(0.0, |m| 4.0 * m.noise) as f32;
                gv.max(noise).max(1.0)
            })
        })
        .collect();
    // The background per camera: the mode of the grey values (particle light does not
    // move it, unlike the median at high seeding), the first frame's.
    let background: Vec<f32> = if models.iter().all(Option::is_some) {
        models.iter().flatten().map(|m| m.background).collect()
    } else {
        Vec::new()
    };
    let mut cfg = DenseConfig {
        cals,
        sigma_px,
        thresholds,
        background,
        saturation: sat,
        search_px: 0.0,
    };
    let setup0 = IprSetup::new(frame0, &cfg.cals, &exp.control, &exp.volume, &{
        let mut p = opts.ipr.clone();
        cfg.configure(&mut p);
        p
    })?;
    let mm_per_px = setup0.mm_per_px;
    let mut motion = None;
    if opts.method == DenseMethod::Stb {
        let prm = &opts.stb;
        let t = &exp.track;
        let bound_mm = [
            t.dvxmin.abs().max(t.dvxmax.abs()),
            t.dvymin.abs().max(t.dvymax.abs()),
            t.dvzmin.abs().max(t.dvzmax.abs()),
        ];
        let bound_px = norm(bound_mm) / mm_per_px;
        // Particles of 3 or more cameras (fewer ghosts than pairs).
        let clouds: Vec<Vec<[f64; 3]>> = matched
            .iter()
            .map(|o| {
                o.rt_is
                    .iter()
                    .filter(|r| r.p.iter().filter(|&&k| k >= 0).count() >= 3.min(n))
                    .map(|r| r.pos)
                    .filter(|p| p.iter().all(|v| v.is_finite()))
                    .collect()
            })
            .collect();
        motion = estimate_motion(
            &clouds,
            &CloudMatchOptions {
                max_mm: norm(bound_mm),
                ratio: 0.5,
            },
        );
        cfg.search_px = opts.search_px.unwrap_or_else(|| {
            let measured = motion
                .as_ref()
                .map_or(prm.search_px, |m| 1.25 * m.p95_mm / mm_per_px);
            measured.max(prm.link_px * 2.0).min(bound_px)
        });
    }
    let setup = DenseSetup {
        models,
        sigma_px: cfg.sigma_px.clone(),
        thresholds: cfg.thresholds.clone(),
        motion,
        search_px: cfg.search_px,
        mm_per_px,
        vsc,
        vsc_used,
    };
    Ok((setup, cfg))
}

/// STB over the frames `first..=last` with a measured configuration (a chunk of a
/// distributed run, [`dense_setup`] measured over the whole range): the images through
/// the same preprocessing as [`run_dense`], the tracks returned (frame indices from
/// `first`), no file written. `progress` as [`run_dense`]'s "stb" stage.
pub fn run_dense_chunk(
    exp: &Experiment,
    first: i32,
    last: i32,
    opts: &DenseOptions,
    cfg: &DenseConfig,
    progress: &(dyn Fn(DenseProgress) + Sync),
) -> Result<StbResult> {
    let (frames, _) = read_dense_frames(exp, first, last, opts)?;
    run_stb_configured(exp, &frames, opts, cfg, progress)
}

fn run_stb_configured(
    exp: &Experiment,
    frames: &[Vec<Vec<f32>>],
    opts: &DenseOptions,
    cfg: &DenseConfig,
    progress: &(dyn Fn(DenseProgress) + Sync),
) -> Result<StbResult> {
    let prm = cfg.stb_params(opts);
    let done = std::sync::atomic::AtomicUsize::new(0);
    let total = frames.len() * prm.passes.max(1);
    let on_frame = |_: &crate::stb::FrameStats| {
        let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        progress(DenseProgress {
            stage: "stb",
            done: d.min(total),
            total,
        });
    };
    crate::stb::run_stb_with(
        frames,
        &cfg.cals,
        &exp.control,
        &exp.volume,
        &prm,
        &on_frame,
    )
}

/// IPR per frame of `first..=last` with a measured configuration, `out/rt_is.FRAME`
/// written (atomically) per frame. Returns the particles per frame.
pub fn run_ipr_frames(
    exp: &Experiment,
    first: i32,
    last: i32,
    out: &Path,
    opts: &DenseOptions,
    cfg: &DenseConfig,
    progress: &(dyn Fn(DenseProgress) + Sync),
) -> Result<Vec<usize>> {
    let (frames, _) = read_dense_frames(exp, first, last, opts)?;
    ipr_configured(exp, first, out, &frames, opts, cfg, progress)
}

fn ipr_configured(
    exp: &Experiment,
    first: i32,
    out: &Path,
    frames: &[Vec<Vec<f32>>],
    opts: &DenseOptions,
    cfg: &DenseConfig,
    progress: &(dyn Fn(DenseProgress) + Sync),
) -> Result<Vec<usize>> {
    let mut prm = opts.ipr.clone();
    cfg.configure(&mut prm);
    let n = cfg.cals.len();
    let mut rows = Vec::with_capacity(frames.len());
    for (i, images) in frames.iter().enumerate() {
        let r = crate::ipr::run_ipr(images, &cfg.cals, &exp.control, &exp.volume, &prm)?;
        write_ipr_frame(out, first + i as i32, &r.particles, n)?;
        rows.push(r.particles.len());
        progress(DenseProgress {
            stage: "ipr",
            done: i + 1,
            total: frames.len(),
        });
    }
    Ok(rows)
}

/// Runs a dense method over the frames `first..=last` of an experiment, configured from
/// the experiment itself, and writes its result files into `out` (module
/// documentation):
/// 1. the images through the detection's preprocessing ([`preprocessed_image`]);
/// 2. per camera the particle image model measured from the isolated targets the
///    detection finds ([`crate::ipr::model`]): sigma, noise, and the peak threshold
///    (the larger of `targ_rec.par`'s grey threshold and 4 noise sigmas);
/// 3. for STB the motion from the particle clouds of liboptv's correspondences in the
///    same frames ([`crate::stb::motion`]): the search radius of the first links is 1.25
///    x the 95th percentile of the matched displacements, within `track.par`'s bounds;
/// 4. the method, [`write_ipr_frame`] / [`write_stb`].
///
/// Steps 2 and 3 are [`dense_setup`]; a distributed run does them once and step 4 per
/// chunk ([`run_dense_chunk`], [`run_ipr_frames`]).
pub fn run_dense(
    exp: &Experiment,
    first: i32,
    last: i32,
    out: &Path,
    opts: &DenseOptions,
    progress: &(dyn Fn(DenseProgress) + Sync),
) -> Result<DenseSummary> {
    let t0 = std::time::Instant::now();
    let n = exp.cals.len();
    let nframes = (last - first + 1).max(0) as usize;
    let (frames, sat) = read_dense_frames(exp, first, last, opts)?;
    let (setup, cfg) = setup_from(exp, first, last, out, opts, &frames[0], sat)?;
    progress(DenseProgress {
        stage: "setup",
        done: 1,
        total: 1,
    });
    let (rows, stb) = match opts.method {
        DenseMethod::Ipr => (
            ipr_configured(exp, first, out, &frames, opts, &cfg, progress)?,
            None,
        ),
        DenseMethod::Stb => {
            let res = run_stb_configured(exp, &frames, opts, &cfg, progress)?;
            let rows = write_stb(out, first, nframes, n, &res)?;
            (rows, Some(res))
        }
    };
    Ok(DenseSummary {
        frames: (first, last),
        setup,
        rows,
        tracks: stb.as_ref().map_or(0, |r| r.tracks.len()),
        stb,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// One chunk's STB result as a file of a distributed run: the chunk's frames and its
/// tracks (frame indices from `first`), JSON with exact floats.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ChunkFile {
    /// First frame number of the chunk.
    pub first: i32,
    /// Last frame number of the chunk.
    pub last: i32,
    /// STB's result on the chunk.
    pub result: StbResult,
}

/// Writes a chunk's result to `path` (atomically): the tracks' positions, intensities and
/// widths and the per-frame statistics; the particles' per-camera projections and
/// amplitudes (only `stb_points.csv` shows them) are not kept.
pub fn write_stb_chunk(path: &Path, mut chunk: ChunkFile) -> Result<()> {
    for p in chunk
        .result
        .tracks
        .iter_mut()
        .flat_map(|t| t.particles.iter_mut())
    {
        p.pix = Vec::new();
        p.amp = Vec::new();
    }
    let text = serde_json::to_string(&chunk)
        .map_err(|e| Error::invalid("chunk", format!("cannot encode: {e}")))?;
    write_atomic(path, text.as_bytes())
}

/// Reads a chunk file of [`write_stb_chunk`].
pub fn read_stb_chunk(path: &Path) -> Result<ChunkFile> {
    let text = crate::formats::tokens::read_text(path)?;
    let c: ChunkFile = serde_json::from_str(&text).map_err(|e| Error::Parse {
        path: path.to_path_buf(),
        line: e.line(),
        expected: "a chunk of a distributed STB run (JSON)".into(),
        found: e.to_string(),
    })?;
    if c.last < c.first || c.result.frames.len() != (c.last - c.first + 1) as usize {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line: 1,
            expected: format!(
                "frames {}..{} with one forward-pass entry per frame",
                c.first, c.last
            ),
            found: format!("{} entries", c.result.frames.len()),
        });
    }
    Ok(c)
}

/// Stitches chunk results ([`crate::stb::stitch`]) covering `first..=last` and writes STB's
/// result files into `out` ([`write_stb`]) as a single run over the range writes them.
/// Returns the rows per frame, the tracks written and what was done at each cut.
pub fn write_stitched(
    out: &Path,
    first: i32,
    last: i32,
    ncams: usize,
    chunks: &[ChunkFile],
    opts: &crate::stb::stitch::StitchOptions,
) -> Result<(Vec<usize>, usize, Vec<crate::stb::stitch::CutReport>)> {
    if last < first {
        return Err(Error::invalid(
            "frames",
            format!("last frame {last} is before first frame {first}"),
        ));
    }
    let mut parts = Vec::with_capacity(chunks.len());
    for c in chunks {
        let offset = usize::try_from(c.first - first).map_err(|_| {
            Error::invalid(
                "chunks",
                format!("chunk {}..{} starts before frame {first}", c.first, c.last),
            )
        })?;
        parts.push(crate::stb::stitch::Chunk {
            offset,
            frames: (c.last - c.first + 1) as usize,
            result: c.result.clone(),
        });
    }
    parts.sort_by_key(|c| c.offset);
    let nframes = (last - first + 1) as usize;
    let (res, cuts) = crate::stb::stitch::stitch(&parts, nframes, opts)?;
    let rows = write_stb(out, first, nframes, ncams, &res)?;
    Ok((rows, res.tracks.len(), cuts))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ipr::IprParticle;
    use crate::stb::{FrameStats, Track};

    fn stats(frame: usize) -> FrameStats {
        FrameStats {
            frame,
            predicted: 3,
            lost: 1,
            new_particles: 2,
            linked: 1,
            started: 0,
            tracked: 5,
            full_ipr: frame == 0,
            shake_s: 0.125,
            ipr_s: 0.5,
            wall_s: 1.0 / 3.0,
            shift_tol_mm: [0.1, 0.2, 0.30000000000000004],
        }
    }

    #[test]
    fn chunk_files_round_trip_exactly_without_the_image_data() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("chunk.json");
        let p = |x: f64| IprParticle {
            pos: [x, -1.0 / 7.0, 1e-300],
            pix: vec![[1.0, 2.0]; 3],
            amp: vec![9.0; 3],
            intensity: 0.1 + 0.2,
            width: std::f64::consts::PI,
        };
        let result = StbResult {
            tracks: vec![Track {
                start: 1,
                particles: vec![p(0.1), p(1.0 / 3.0)],
                active: true,
            }],
            frames: (0..3).map(stats).collect(),
            passes: vec![vec![stats(2)]],
            backward: Vec::new(),
        };
        let chunk = ChunkFile {
            first: 10,
            last: 12,
            result,
        };
        write_stb_chunk(&path, chunk.clone()).unwrap();
        let back = read_stb_chunk(&path).unwrap();
        let mut want = chunk;
        for q in &mut want.result.tracks[0].particles {
            q.pix.clear();
            q.amp.clear();
        }
        assert_eq!(back, want);
        // A chunk whose statistics do not cover its frames is refused, naming the file.
        let mut bad = want.clone();
        bad.last = 13;
        write_stb_chunk(&path, bad).unwrap();
        let e = read_stb_chunk(&path).unwrap_err().to_string();
        assert!(e.contains("chunk.json") && e.contains("3 entries"), "{e}");
        std::fs::write(&path, "{").unwrap();
        assert!(read_stb_chunk(&path).is_err());
    }

    /// The static background goes (a wall, a hot pixel), a slow particle stays: it moves
    /// 0.15 px per frame (1.7 px over the frames), so its light comes and goes at every pixel
    /// it covers and it keeps it, where the plain per-pixel minimum takes much of it away.
    #[test]
    fn static_background_keeps_slow_particles() {
        let (w, h, nf) = (24usize, 24usize, 12usize);
        let spot = |x: f64, y: f64, px: usize, py: usize| {
            let d2 = (px as f64 + 0.5 - x).powi(2) + (py as f64 + 0.5 - y).powi(2);
            60.0 * (-d2 / 2.0).exp()
        };
        let mut frames: Vec<Vec<Vec<f32>>> = (0..nf)
            .map(|t| {
                let mut img = vec![0.0f32; w * h];
                for y in 0..h {
                    for x in 0..w {
                        let wall = if x < 5 { 50.0 } else { 0.0 };
                        let hot = if (x, y) == (10, 4) { 80.0 } else { 0.0 };
                        // Deterministic "noise" of +-1 grey.
                        let n = (((x * 7 + y * 13 + t * 5) % 3) as f64) - 1.0;
                        img[y * w + x] =
                            (10.0 + wall + hot + n + spot(12.0 + 0.15 * t as f64, 15.0, x, y))
                                as f32;
                    }
                }
                vec![img]
            })
            .collect();
        let before = frames.clone();
        subtract_temporal_minimum(&mut frames, w, h);
        let at = |f: &[Vec<Vec<f32>>], t: usize, x: usize, y: usize| f[t][0][y * w + x];
        // The wall and the hot pixel are gone (within the noise).
        for t in 0..nf {
            assert!(
                at(&frames, t, 2, 10).abs() <= 2.5,
                "wall {}",
                at(&frames, t, 2, 10)
            );
            assert!(
                at(&frames, t, 10, 4).abs() <= 2.5,
                "hot {}",
                at(&frames, t, 10, 4)
            );
        }
        // The particle's brightest pixel in the middle frame keeps most of its light.
        let t = nf / 2;
        let x = (12.0 + 0.15 * t as f64) as usize;
        let kept = at(&frames, t, x, 15);
        let raw = at(&before, t, x, 15) - 10.0;
        assert!(kept >= 0.8 * raw, "kept {kept} of {raw}");
        // The plain minimum over the frames would have taken much of it.
        let min = (0..nf)
            .map(|u| at(&before, u, x, 15))
            .fold(f32::INFINITY, f32::min);
        assert!(at(&before, t, x, 15) - min < 0.8 * raw);
    }
}
