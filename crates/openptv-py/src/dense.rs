//! Dense-seeding bindings: IPR ([`openptv::ipr::run_ipr`]) per frame and Shake-The-Box
//! ([`openptv::stb::run_stb`]) over a sequence, on numpy images or over an experiment
//! folder (the same library calls and result files as `openptv ipr` / `openptv stb`), and
//! the synthetic sequences with ground truth of `openptv synth` (in memory) with the
//! one-to-one scoring of `openptv score`.
//!
//! Parameters cross as dicts whose keys are the fields of [`IprParams`] / [`StbParams`]
//! (the STB dict holds the two IPR dicts under `ipr` and `residual_ipr`); a missing key
//! keeps the default, an unknown key is a `ValueError`. Positions are world mm, image
//! quantities pixels and grey values.

use std::path::{Path, PathBuf};

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use openptv::camera::Calibration;
use openptv::formats::experiment::Experiment;
use openptv::ipr::{run_ipr, IprParams, IprParticle, IprResult};
use openptv::params::{ControlParams, VolumeParams};
use openptv::pipeline::dense::{
    read_frame, read_frames, run_dense, write_ipr_frame, write_stb, DenseMethod, DenseOptions,
};
use openptv::score::match_points;
use openptv::stb::{run_stb, FrameStats, StbParams, StbResult};
use openptv::synth::{self, SynthParams};
use openptv::vec3::Vec3;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::convert::{checked_cal, cpar_from, to_py, vpar_from, CAL_LEN};

/// The IPR parameters as a dict (keys = field names).
fn ipr_dict<'py>(py: Python<'py>, p: &IprParams) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("sigma_px", p.sigma_px.clone())?;
    d.set_item("window_sigmas", p.window_sigmas)?;
    d.set_item("background", p.background.clone())?;
    d.set_item("saturation", p.saturation)?;
    d.set_item("peak_threshold", p.peak_threshold)?;
    d.set_item("outer_loops", p.outer_loops)?;
    d.set_item("reduced_loops", p.reduced_loops)?;
    d.set_item("shake_iterations", p.shake_iterations)?;
    d.set_item("gn_iterations", p.gn_iterations)?;
    d.set_item("lm_damping", p.lm_damping)?;
    d.set_item("max_step_px", p.max_step_px)?;
    d.set_item("width_range", p.width_range.to_vec())?;
    d.set_item("fd_step_mm", p.fd_step_mm)?;
    d.set_item("tol_px", p.tol_px)?;
    d.set_item("tol_growth", p.tol_growth)?;
    d.set_item("tol_max_px", p.tol_max_px)?;
    d.set_item("tol_3d_px", p.tol_3d_px)?;
    d.set_item("ghost_fraction", p.ghost_fraction)?;
    d.set_item("duplicate_px", p.duplicate_px)?;
    Ok(d)
}

fn unknown(what: &str, key: &str) -> PyErr {
    PyValueError::new_err(format!("unknown {what} parameter {key:?}"))
}

/// `base` with the entries of `d` applied.
fn ipr_from(base: &IprParams, d: Option<&Bound<'_, PyDict>>) -> PyResult<IprParams> {
    let mut p = base.clone();
    let Some(d) = d else {
        return Ok(p);
    };
    for (k, v) in d.iter() {
        let key: String = k.extract()?;
        match key.as_str() {
            "sigma_px" => {
                p.sigma_px = match v.extract::<f64>() {
                    Ok(s) => vec![s],
                    Err(_) => v.extract()?,
                }
            }
            "window_sigmas" => p.window_sigmas = v.extract()?,
            "background" => {
                p.background = match v.extract::<f32>() {
                    Ok(s) => vec![s],
                    Err(_) => v.extract()?,
                }
            }
            "saturation" => p.saturation = v.extract()?,
            "peak_threshold" => p.peak_threshold = v.extract()?,
            "outer_loops" => p.outer_loops = v.extract()?,
            "reduced_loops" => p.reduced_loops = v.extract()?,
            "shake_iterations" => p.shake_iterations = v.extract()?,
            "gn_iterations" => p.gn_iterations = v.extract()?,
            "lm_damping" => p.lm_damping = v.extract()?,
            "max_step_px" => p.max_step_px = v.extract()?,
            "width_range" => p.width_range = v.extract()?,
            "fd_step_mm" => p.fd_step_mm = v.extract()?,
            "tol_px" => p.tol_px = v.extract()?,
            "tol_growth" => p.tol_growth = v.extract()?,
            "tol_max_px" => p.tol_max_px = v.extract()?,
            "tol_3d_px" => p.tol_3d_px = v.extract()?,
            "ghost_fraction" => p.ghost_fraction = v.extract()?,
            "duplicate_px" => p.duplicate_px = v.extract()?,
            _ => return Err(unknown("IPR", &key)),
        }
    }
    Ok(p)
}

/// The STB parameters as a dict (keys = field names; `ipr`, `residual_ipr` as dicts).
fn stb_dict<'py>(py: Python<'py>, p: &StbParams) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("ipr", ipr_dict(py, &p.ipr)?)?;
    d.set_item("residual_ipr", ipr_dict(py, &p.residual_ipr)?)?;
    d.set_item("long_len", p.long_len)?;
    d.set_item("fit_points", p.fit_points)?;
    d.set_item("fit_degree", p.fit_degree)?;
    d.set_item("tol_sigmas", p.tol_sigmas)?;
    d.set_item("shake_iterations", p.shake_iterations)?;
    d.set_item("final_shakes", p.final_shakes)?;
    d.set_item("joint_shake", p.joint_shake)?;
    d.set_item("search_px", p.search_px)?;
    d.set_item("neighbour_px", p.neighbour_px)?;
    d.set_item("neighbour_link_px", p.neighbour_link_px)?;
    d.set_item("link_px", p.link_px)?;
    d.set_item("max_shift_px", p.max_shift_px)?;
    d.set_item("ghost_fraction", p.ghost_fraction)?;
    d.set_item("new_ghost_fraction", p.new_ghost_fraction)?;
    d.set_item("min_len", p.min_len)?;
    d.set_item("backward", p.backward)?;
    d.set_item("passes", p.passes)?;
    d.set_item("pass_window", p.pass_window)?;
    Ok(d)
}

fn stb_from(d: Option<&Bound<'_, PyDict>>) -> PyResult<StbParams> {
    let mut p = StbParams::default();
    let Some(d) = d else {
        return Ok(p);
    };
    for (k, v) in d.iter() {
        let key: String = k.extract()?;
        match key.as_str() {
            "ipr" => p.ipr = ipr_from(&p.ipr, Some(v.downcast::<PyDict>()?))?,
            "residual_ipr" => {
                p.residual_ipr = ipr_from(&p.residual_ipr, Some(v.downcast::<PyDict>()?))?
            }
            "long_len" => p.long_len = v.extract()?,
            "fit_points" => p.fit_points = v.extract()?,
            "fit_degree" => p.fit_degree = v.extract()?,
            "tol_sigmas" => p.tol_sigmas = v.extract()?,
            "shake_iterations" => p.shake_iterations = v.extract()?,
            "final_shakes" => p.final_shakes = v.extract()?,
            "joint_shake" => p.joint_shake = v.extract()?,
            "search_px" => p.search_px = v.extract()?,
            "neighbour_px" => p.neighbour_px = v.extract()?,
            "neighbour_link_px" => p.neighbour_link_px = v.extract()?,
            "link_px" => p.link_px = v.extract()?,
            "max_shift_px" => p.max_shift_px = v.extract()?,
            "ghost_fraction" => p.ghost_fraction = v.extract()?,
            "new_ghost_fraction" => p.new_ghost_fraction = v.extract()?,
            "min_len" => p.min_len = v.extract()?,
            "backward" => p.backward = v.extract()?,
            "passes" => p.passes = v.extract()?,
            "pass_window" => p.pass_window = v.extract()?,
            _ => return Err(unknown("STB", &key)),
        }
    }
    Ok(p)
}

/// IPR's default parameters.
#[pyfunction]
fn ipr_default_params(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    ipr_dict(py, &IprParams::default())
}

/// STB's default parameters.
#[pyfunction]
fn stb_default_params(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    stb_dict(py, &StbParams::default())
}

/// The camera setup of the array functions: calibrations, control (with the number of
/// cameras), volume.
fn setup(
    cals: &[[f64; CAL_LEN]],
    control: &[f64; 9],
    volume: &[f64; 12],
) -> PyResult<(Vec<Calibration>, ControlParams, VolumeParams)> {
    let n = cals.len();
    if n < 2 {
        return Err(PyValueError::new_err("need at least 2 cameras"));
    }
    let mut cpar = cpar_from(control)?;
    cpar.num_cams = n;
    cpar.img_base_names = vec![String::new(); n];
    cpar.cal_img_base_names = vec![String::new(); n];
    let cals = cals.iter().map(checked_cal).collect::<PyResult<_>>()?;
    Ok((cals, cpar, vpar_from(volume)))
}

/// One frame's images (one (imy, imx) float32 array per camera) as the core's flat rows.
fn frame_images(
    images: &[PyReadonlyArray2<'_, f32>],
    cpar: &ControlParams,
) -> PyResult<Vec<Vec<f32>>> {
    images
        .iter()
        .enumerate()
        .map(|(k, a)| {
            let v = a.as_array();
            if v.dim() != (cpar.imy, cpar.imx) {
                return Err(PyValueError::new_err(format!(
                    "image of camera {} has shape {:?}, expected ({}, {}) (imy, imx)",
                    k + 1,
                    v.dim(),
                    cpar.imy,
                    cpar.imx
                )));
            }
            Ok(v.iter().copied().collect())
        })
        .collect()
}

fn arr2(rows: usize, cols: usize, v: Vec<f64>) -> PyResult<Array2<f64>> {
    Array2::from_shape_vec((rows, cols), v).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Particles as a dict of arrays: `positions` (n, 3) mm, `pixels` (n, cams, 2),
/// `amplitudes` (n, cams), `intensity` (n,), `width` (n,).
fn particles_dict<'py>(py: Python<'py>, ps: &[IprParticle]) -> PyResult<Bound<'py, PyDict>> {
    let n = ps.len();
    let ncam = ps.first().map_or(0, |p| p.pix.len());
    let d = PyDict::new(py);
    let pos: Vec<f64> = ps.iter().flat_map(|p| p.pos).collect();
    d.set_item("positions", arr2(n, 3, pos)?.into_pyarray(py))?;
    let pix: Vec<f64> = ps
        .iter()
        .flat_map(|p| p.pix.iter().flat_map(|q| *q))
        .collect();
    let pix = Array3::from_shape_vec((n, ncam, 2), pix)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    d.set_item("pixels", pix.into_pyarray(py))?;
    let amp: Vec<f64> = ps.iter().flat_map(|p| p.amp.iter().copied()).collect();
    d.set_item("amplitudes", arr2(n, ncam, amp)?.into_pyarray(py))?;
    let it: Array1<f64> = ps.iter().map(|p| p.intensity).collect();
    d.set_item("intensity", it.into_pyarray(py))?;
    let w: Array1<f64> = ps.iter().map(|p| p.width).collect();
    d.set_item("width", w.into_pyarray(py))?;
    Ok(d)
}

/// An IPR result: [`particles_dict`] plus `loops`, one dict per outer loop (`cameras`,
/// `tol_px`, `peaks`, `candidates`, `particles`).
fn ipr_result<'py>(py: Python<'py>, r: &IprResult) -> PyResult<Bound<'py, PyDict>> {
    let d = particles_dict(py, &r.particles)?;
    let loops = PyList::empty(py);
    for l in &r.loops {
        let e = PyDict::new(py);
        e.set_item("cameras", l.cameras.clone())?;
        e.set_item("tol_px", l.tol_px)?;
        e.set_item("peaks", l.peaks)?;
        e.set_item("candidates", l.candidates)?;
        e.set_item("particles", l.particles)?;
        loops.append(e)?;
    }
    d.set_item("loops", loops)?;
    Ok(d)
}

/// An STB result: `tracks` (list of dicts: `start` frame index, `positions` (len, 3) mm,
/// `intensity` (len,)), `frames` (forward-pass stats per frame), `passes` (per later pass
/// of `passes > 1`, its stats per frame in the order it ran), `backward` (per frame of the
/// shake-only backward pass).
fn stb_result<'py>(py: Python<'py>, r: &StbResult) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let tracks = PyList::empty(py);
    for tr in &r.tracks {
        let e = PyDict::new(py);
        e.set_item("start", tr.start)?;
        let pos: Vec<f64> = tr.particles.iter().flat_map(|p| p.pos).collect();
        e.set_item("positions", arr2(tr.len(), 3, pos)?.into_pyarray(py))?;
        let it: Array1<f64> = tr.particles.iter().map(|p| p.intensity).collect();
        e.set_item("intensity", it.into_pyarray(py))?;
        tracks.append(e)?;
    }
    d.set_item("tracks", tracks)?;
    d.set_item("frames", frame_stats_list(py, &r.frames)?)?;
    let passes = PyList::empty(py);
    for pass in &r.passes {
        passes.append(frame_stats_list(py, pass)?)?;
    }
    d.set_item("passes", passes)?;
    let back = PyList::empty(py);
    for s in &r.backward {
        let e = PyDict::new(py);
        e.set_item("frame", s.frame)?;
        e.set_item("predicted", s.predicted)?;
        e.set_item("extended", s.extended)?;
        e.set_item("merged", s.merged)?;
        e.set_item("wall_s", s.wall_s)?;
        back.append(e)?;
    }
    d.set_item("backward", back)?;
    Ok(d)
}

/// The per-frame statistics of one STB pass as a list of dicts ([`frame_stats`]).
fn frame_stats_list<'py>(py: Python<'py>, stats: &[FrameStats]) -> PyResult<Bound<'py, PyList>> {
    let l = PyList::empty(py);
    for s in stats {
        l.append(frame_stats(py, s)?)?;
    }
    Ok(l)
}

/// One frame's statistics of a forward-running or later STB pass as a dict.
fn frame_stats<'py>(py: Python<'py>, s: &FrameStats) -> PyResult<Bound<'py, PyDict>> {
    let e = PyDict::new(py);
    e.set_item("frame", s.frame)?;
    e.set_item("predicted", s.predicted)?;
    e.set_item("lost", s.lost)?;
    e.set_item("new_particles", s.new_particles)?;
    e.set_item("linked", s.linked)?;
    e.set_item("started", s.started)?;
    e.set_item("tracked", s.tracked)?;
    e.set_item("full_ipr", s.full_ipr)?;
    e.set_item("shake_s", s.shake_s)?;
    e.set_item("ipr_s", s.ipr_s)?;
    e.set_item("wall_s", s.wall_s)?;
    e.set_item("shift_tol_mm", s.shift_tol_mm.to_vec())?;
    Ok(e)
}

/// IPR of one frame: `images` one (imy, imx) float32 array per camera (grey values).
#[pyfunction]
#[pyo3(signature = (images, cals, control, volume, params=None))]
fn ipr_reconstruct<'py>(
    py: Python<'py>,
    images: Vec<PyReadonlyArray2<'py, f32>>,
    cals: Vec<[f64; CAL_LEN]>,
    control: [f64; 9],
    volume: [f64; 12],
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let prm = ipr_from(&IprParams::default(), params)?;
    let (cals, cpar, vpar) = setup(&cals, &control, &volume)?;
    let imgs = frame_images(&images, &cpar)?;
    let r = py
        .allow_threads(|| run_ipr(&imgs, &cals, &cpar, &vpar, &prm))
        .map_err(to_py)?;
    ipr_result(py, &r)
}

/// STB over a sequence: `frames[t][k]` camera `k`'s (imy, imx) float32 image of frame
/// index `t`.
#[pyfunction]
#[pyo3(signature = (frames, cals, control, volume, params=None))]
fn stb_run<'py>(
    py: Python<'py>,
    frames: Vec<Vec<PyReadonlyArray2<'py, f32>>>,
    cals: Vec<[f64; CAL_LEN]>,
    control: [f64; 9],
    volume: [f64; 12],
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let prm = stb_from(params)?;
    let (cals, cpar, vpar) = setup(&cals, &control, &volume)?;
    let imgs: Vec<Vec<Vec<f32>>> = frames
        .iter()
        .map(|f| frame_images(f, &cpar))
        .collect::<PyResult<_>>()?;
    let r = py
        .allow_threads(|| run_stb(&imgs, &cals, &cpar, &vpar, &prm))
        .map_err(to_py)?;
    stb_result(py, &r)
}

/// The experiment, the frame range (default `sequence.par`'s) and the output folder
/// (default `EXP_DIR/res`).
fn open_exp(
    exp_dir: &Path,
    first: Option<i32>,
    last: Option<i32>,
    out: Option<PathBuf>,
) -> PyResult<(Experiment, i32, i32, PathBuf)> {
    let exp = Experiment::load(exp_dir).map_err(to_py)?;
    let first = first.unwrap_or(exp.sequence.first);
    let last = last.unwrap_or(exp.sequence.last);
    if last < first {
        return Err(PyValueError::new_err(format!(
            "last frame {last} is before first frame {first}"
        )));
    }
    let out = out.unwrap_or_else(|| exp.dir.join("res"));
    Ok((exp, first, last, out))
}

/// `openptv ipr` over an experiment folder: per frame of `first..=last` IPR on its images
/// (the sensor's saturation from the image depth), `out/rt_is.FRAME` written. Returns
/// {frame: result dict}.
#[pyfunction]
#[pyo3(signature = (exp_dir, first=None, last=None, out=None, params=None))]
fn ipr_run_experiment<'py>(
    py: Python<'py>,
    exp_dir: PathBuf,
    first: Option<i32>,
    last: Option<i32>,
    out: Option<PathBuf>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (exp, first, last, out) = open_exp(&exp_dir, first, last, out)?;
    let base = ipr_from(&IprParams::default(), params)?;
    let sat_given = params.is_some_and(|d| d.contains("saturation").unwrap_or(false));
    let d = PyDict::new(py);
    for frame in first..=last {
        let r = py
            .allow_threads(|| -> openptv::Result<IprResult> {
                let (images, sat) = read_frame(&exp, frame)?;
                let mut prm = base.clone();
                if !sat_given {
                    prm.saturation = sat;
                }
                let r = run_ipr(&images, &exp.cals, &exp.control, &exp.volume, &prm)?;
                write_ipr_frame(&out, frame, &r.particles, exp.cals.len())?;
                Ok(r)
            })
            .map_err(to_py)?;
        d.set_item(frame, ipr_result(py, &r)?)?;
    }
    Ok(d)
}

/// `openptv stb` over an experiment folder: STB over the images of `first..=last` (the
/// sensor's saturation from the image depth unless given), its result files written into
/// `out` (`pipeline::dense::write_stb`). Returns the result dict with `first` added.
#[pyfunction]
#[pyo3(signature = (exp_dir, first=None, last=None, out=None, params=None))]
fn stb_run_experiment<'py>(
    py: Python<'py>,
    exp_dir: PathBuf,
    first: Option<i32>,
    last: Option<i32>,
    out: Option<PathBuf>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (exp, first, last, out) = open_exp(&exp_dir, first, last, out)?;
    let mut prm = stb_from(params)?;
    let sat_given = |k: &str| {
        params
            .and_then(|d| d.get_item(k).ok().flatten())
            .and_then(|v| {
                v.downcast::<PyDict>()
                    .ok()
                    .map(|x| x.contains("saturation"))
            })
            .and_then(|r| r.ok())
            .unwrap_or(false)
    };
    let (given_ipr, given_res) = (sat_given("ipr"), sat_given("residual_ipr"));
    let r = py
        .allow_threads(|| -> openptv::Result<StbResult> {
            let (frames, sat) = read_frames(&exp, first, last)?;
            if !given_ipr {
                prm.ipr.saturation = sat;
            }
            if !given_res {
                prm.residual_ipr.saturation = sat;
            }
            let r = run_stb(&frames, &exp.cals, &exp.control, &exp.volume, &prm)?;
            write_stb(&out, first, frames.len(), exp.cals.len(), &r)?;
            Ok(r)
        })
        .map_err(to_py)?;
    let d = stb_result(py, &r)?;
    d.set_item("first", first)?;
    Ok(d)
}

/// `openptv run EXP_DIR --method stb|ipr` (`pipeline::dense::run_dense`): the dense
/// method configured from the experiment, its files written into `out` (default
/// `EXP_DIR/res`). `sigma`, `threshold`, `search_px`, `passes` override the measured or
/// default settings. Returns a dict: `rows` (per frame), `tracks`, `seconds`,
/// `sigma_px` and `thresholds` (per camera), `search_px`, `self_calibrated`, and the
/// disparity counts `vsc_below_1px` (before, after) when the self-calibration ran.
/// `splitter`: the images hold the four views of an image splitter.
#[pyfunction]
#[pyo3(signature = (exp_dir, method, first=None, last=None, out=None, sigma=None, threshold=None, search_px=None, passes=None, self_calibrate=true, splitter=false))]
#[allow(clippy::too_many_arguments)]
fn dense_run<'py>(
    py: Python<'py>,
    exp_dir: PathBuf,
    method: &str,
    first: Option<i32>,
    last: Option<i32>,
    out: Option<PathBuf>,
    sigma: Option<f64>,
    threshold: Option<f32>,
    search_px: Option<f64>,
    passes: Option<usize>,
    self_calibrate: bool,
    splitter: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let method = match method {
        "stb" => DenseMethod::Stb,
        "ipr" => DenseMethod::Ipr,
        m => {
            return Err(PyValueError::new_err(format!(
                "method must be 'stb' or 'ipr', not {m:?}"
            )))
        }
    };
    let (mut exp, first, last, out) = open_exp(&exp_dir, first, last, out)?;
    // An image splitter's views (the .par folder cannot say so).
    exp.splitter |= splitter;
    let opts = dense_options(method, sigma, threshold, search_px, passes, self_calibrate);
    let s = py
        .allow_threads(|| run_dense(&exp, first, last, &out, &opts, &|_| {}))
        .map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("first", first)?;
    d.set_item("rows", s.rows.clone())?;
    d.set_item("tracks", s.tracks)?;
    d.set_item("seconds", s.seconds)?;
    d.set_item("sigma_px", s.setup.sigma_px.clone())?;
    d.set_item("thresholds", s.setup.thresholds.clone())?;
    d.set_item("search_px", s.setup.search_px)?;
    d.set_item("self_calibrated", s.setup.vsc_used)?;
    if let Some(v) = &s.setup.vsc {
        d.set_item("vsc_below_1px", (v.before.below_1px, v.after.below_1px))?;
    }
    Ok(d)
}

/// The options of `openptv run --method stb|ipr` with the overrides of [`dense_run`].
pub(crate) fn dense_options(
    method: DenseMethod,
    sigma: Option<f64>,
    threshold: Option<f32>,
    search_px: Option<f64>,
    passes: Option<usize>,
    self_calibrate: bool,
) -> DenseOptions {
    let mut opts = DenseOptions::new(method);
    opts.sigma_px = sigma;
    opts.threshold = threshold;
    opts.search_px = search_px;
    opts.self_calibrate = self_calibrate;
    if let Some(p) = passes {
        opts.stb.passes = p.max(1);
    }
    opts
}

/// A synthetic sequence as `openptv synth` makes it, in memory: `particles` particles in
/// the observation box of `volume` (criteria.par), carried by synth's flow with the
/// largest speed `speed` mm/frame (default 2 % of the box's largest extent), rendered
/// with synth's default appearance and noise from `seed`. Returns (images: per frame a
/// list of (imy, imx) uint8 arrays per camera, truth: per frame the (particles, 3)
/// positions in mm, particle `i` = row `i` in every frame).
#[pyfunction]
#[pyo3(signature = (cals, control, volume, particles, frames, seed=1, speed=None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn synth_sequence<'py>(
    py: Python<'py>,
    cals: Vec<[f64; CAL_LEN]>,
    control: [f64; 9],
    volume: [f64; 12],
    particles: usize,
    frames: usize,
    seed: u64,
    speed: Option<f64>,
) -> PyResult<(
    Vec<Vec<Bound<'py, PyArray2<u8>>>>,
    Vec<Bound<'py, PyArray2<f64>>>,
)> {
    let (cals, cpar, vpar) = setup(&cals, &control, &volume)?;
    let bounds = synth::observation_box(&vpar, &cals, &cpar).map_err(to_py)?;
    let size = bounds.size();
    let mut p = SynthParams::new(particles, frames, seed);
    p.max_speed = speed.unwrap_or(0.02 * size[0].max(size[1]).max(size[2]));
    let (imgs, paths) = py
        .allow_threads(|| -> openptv::Result<_> {
            let paths = synth::particle_paths(&p, &bounds)?;
            let imgs: Vec<Vec<Vec<u8>>> = paths
                .iter()
                .enumerate()
                .map(|(k, pos)| {
                    let truth = synth::truth_frame(pos, &cals, &cpar);
                    (0..cals.len())
                        .map(|cam| synth::render_camera(&truth, cam, k, &cpar, &p).pixels)
                        .collect()
                })
                .collect();
            Ok((imgs, paths))
        })
        .map_err(to_py)?;
    let mut images = Vec::with_capacity(frames);
    for f in imgs {
        let mut cams = Vec::with_capacity(f.len());
        for px in f {
            let a = Array2::from_shape_vec((cpar.imy, cpar.imx), px)
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            cams.push(a.into_pyarray(py));
        }
        images.push(cams);
    }
    let truth = paths
        .into_iter()
        .map(|pos| {
            let n = pos.len();
            Ok(arr2(n, 3, pos.into_iter().flatten().collect())?.into_pyarray(py))
        })
        .collect::<PyResult<_>>()?;
    Ok((images, truth))
}

fn points(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<Vec3>> {
    let v = a.as_array();
    if v.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "{what} must have shape (n, 3), got ({}, {})",
            v.nrows(),
            v.ncols()
        )));
    }
    Ok(v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect())
}

/// `openptv score`'s one-to-one matching of reconstructed `points` to `truth` (both
/// (n, 3) mm) within `tol_mm`: (matched pairs, RMS error of the pairs in mm, per point
/// the truth index it matched or -1).
#[pyfunction]
fn match_points_arr(
    truth: PyReadonlyArray2<'_, f64>,
    points_: PyReadonlyArray2<'_, f64>,
    tol_mm: f64,
) -> PyResult<(usize, f64, Vec<i64>)> {
    let t = points(&truth, "truth")?;
    let p = points(&points_, "points")?;
    let m = match_points(&t, &p, tol_mm);
    let of_point: Vec<i64> = m
        .point_to_truth
        .iter()
        .map(|x| x.map_or(-1, |i| i as i64))
        .collect();
    let rms = if m.matched > 0 {
        (m.sq_err.iter().sum::<f64>() / m.matched as f64).sqrt()
    } else {
        0.0
    };
    Ok((m.matched, rms, of_point))
}

/// Adds the dense-seeding functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(ipr_default_params, m)?)?;
    m.add_function(wrap_pyfunction!(stb_default_params, m)?)?;
    m.add_function(wrap_pyfunction!(ipr_reconstruct, m)?)?;
    m.add_function(wrap_pyfunction!(stb_run, m)?)?;
    m.add_function(wrap_pyfunction!(ipr_run_experiment, m)?)?;
    m.add_function(wrap_pyfunction!(stb_run_experiment, m)?)?;
    m.add_function(wrap_pyfunction!(dense_run, m)?)?;
    m.add_function(wrap_pyfunction!(synth_sequence, m)?)?;
    m.add_function(wrap_pyfunction!(match_points_arr, m)?)?;
    Ok(())
}
