//! File bindings: `.par` readers, `.ori`/`.addpar` reading and writing, `_targets` files.
//! Values cross to Python as plain numbers, strings, tuples and dicts.

use std::path::PathBuf;

use openptv::formats::{atomic, experiment, ori, par, results, targets};
use openptv::target::Target;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{cal_from, cal_values, to_py, vpar_values, CAL_LEN};

/// `ptv.par` as a dict: `num_cams`, `img_base_names`, `cal_img_base_names`, `hp_flag`,
/// `allcam_flag`, `tiff_flag`, `imx`, `imy`, `pix_x`, `pix_y`, `chfield`, `n1`, `n2`, `n3`,
/// `d`.
#[pyfunction]
fn read_control_par(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let c = par::read_control_par(&path).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("num_cams", c.num_cams)?;
    d.set_item("img_base_names", c.img_base_names)?;
    d.set_item("cal_img_base_names", c.cal_img_base_names)?;
    d.set_item("hp_flag", c.hp_flag)?;
    d.set_item("allcam_flag", c.all_cam_flag)?;
    d.set_item("tiff_flag", c.tiff_flag)?;
    d.set_item("imx", c.imx)?;
    d.set_item("imy", c.imy)?;
    d.set_item("pix_x", c.pix_x)?;
    d.set_item("pix_y", c.pix_y)?;
    d.set_item("chfield", c.chfield.code())?;
    d.set_item("n1", c.mm.n1)?;
    d.set_item("n2", c.mm.n2)?;
    d.set_item("n3", c.mm.n3)?;
    d.set_item("d", c.mm.d)?;
    Ok(d)
}

/// `sequence.par`: (image base names, first, last).
#[pyfunction]
fn read_sequence_par(path: PathBuf, num_cams: usize) -> PyResult<(Vec<String>, i32, i32)> {
    let s = par::read_sequence_par(&path, num_cams).map_err(to_py)?;
    Ok((s.img_base_names, s.first, s.last))
}

/// `criteria.par`: the 12 volume values (layout of `convert`).
#[pyfunction]
fn read_volume_par(path: PathBuf) -> PyResult<[f64; 12]> {
    let v = par::read_volume_par(&path).map_err(to_py)?;
    Ok(vpar_values(&v))
}

/// `track.par`: (dvxmin, dvxmax, dvymin, dvymax, dvzmin, dvzmax, dangle, dacc, add).
#[pyfunction]
fn read_track_par(path: PathBuf) -> PyResult<([f64; 8], bool)> {
    let t = par::read_track_par(&path).map_err(to_py)?;
    Ok((
        [
            t.dvxmin, t.dvxmax, t.dvymin, t.dvymax, t.dvzmin, t.dvzmax, t.dangle, t.dacc,
        ],
        t.add,
    ))
}

/// `targ_rec.par` / `detect_plate.par`: (gvthres[4], discont, nnmin, nnmax, nxmin, nxmax,
/// nymin, nymax, sumg_min, cr_sz).
#[pyfunction]
fn read_target_par(path: PathBuf) -> PyResult<(Vec<i32>, [i32; 9])> {
    let t = par::read_target_par(&path).map_err(to_py)?;
    Ok((
        t.gvthres,
        [
            t.discont, t.nnmin, t.nnmax, t.nxmin, t.nxmax, t.nymin, t.nymax, t.sumg_min, t.cr_sz,
        ],
    ))
}

/// Reads an `.ori` and optionally an `.addpar` (none: no distortion); the 19 values.
#[pyfunction]
#[pyo3(signature = (ori_file, add_file=None))]
fn read_calibration(ori_file: PathBuf, add_file: Option<PathBuf>) -> PyResult<[f64; CAL_LEN]> {
    let c = ori::read_calibration(&ori_file, add_file.as_deref()).map_err(to_py)?;
    Ok(cal_values(&c))
}

/// Writes the calibration's `.ori` (and `.addpar` when given) as liboptv does.
#[pyfunction]
#[pyo3(signature = (cal, ori_file, add_file=None))]
fn write_calibration(
    cal: [f64; CAL_LEN],
    ori_file: PathBuf,
    add_file: Option<PathBuf>,
) -> PyResult<()> {
    let c = cal_from(&cal);
    // As optv: no `.bck` backups, just the two files (each written atomically).
    atomic::write_atomic(&ori_file, ori::format_ori(&c).as_bytes()).map_err(to_py)?;
    if let Some(a) = add_file {
        atomic::write_atomic(&a, ori::format_addpar(&c.added).as_bytes()).map_err(to_py)?;
    }
    Ok(())
}

use crate::calib::TargetTuple;

/// Reads a `_targets` file (its full name) into target tuples.
#[pyfunction]
fn read_targets(py: Python<'_>, path: PathBuf) -> PyResult<Vec<TargetTuple>> {
    let t = py
        .allow_threads(|| targets::read_targets(&path))
        .map_err(to_py)?;
    Ok(t.iter()
        .map(|t| (t.pnr, t.x, t.y, t.n, t.nx, t.ny, t.sumg, t.tnr))
        .collect())
}

/// Writes target tuples to a `_targets` file (its full name), liboptv's layout.
#[pyfunction]
fn write_targets(py: Python<'_>, path: PathBuf, targs: Vec<TargetTuple>) -> PyResult<()> {
    let t: Vec<Target> = targs
        .into_iter()
        .map(|(pnr, x, y, n, nx, ny, sumg, tnr)| Target {
            pnr,
            x,
            y,
            n,
            nx,
            ny,
            sumg,
            tnr,
        })
        .collect();
    py.allow_threads(|| targets::write_targets(&path, &t))
        .map_err(to_py)
}

/// liboptv's read name of a `_targets` file (`base%04d_targets`, or `base_targets` for
/// frame <= 0).
#[pyfunction]
fn targets_read_name(base: &str, frame: i32) -> String {
    targets::targets_read_name(base, frame)
}

/// liboptv's write name of a `_targets` file.
#[pyfunction]
fn targets_write_name(base: &str, frame: i32) -> String {
    targets::targets_write_name(base, frame)
}

/// An `rt_is` file: positions (world mm) and, per particle, the target `pnr` per camera
/// (-1 none).
#[pyfunction]
fn read_rt_is(py: Python<'_>, path: PathBuf) -> PyResult<RtIs> {
    let recs = py
        .allow_threads(|| results::read_rt_is(&path))
        .map_err(to_py)?;
    Ok(recs.into_iter().map(|r| (r.pos, r.p)).unzip())
}

/// Writes an `rt_is` file (liboptv's layout) from positions (world mm) and per-particle
/// target numbers per camera (-1 none).
#[pyfunction]
fn write_rt_is(
    py: Python<'_>,
    path: PathBuf,
    pos: Vec<[f64; 3]>,
    corres: Vec<Vec<i32>>,
) -> PyResult<()> {
    if pos.len() != corres.len() {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "one row of target numbers per position",
        ));
    }
    let recs: Vec<results::RtIsRecord> = pos
        .into_iter()
        .zip(corres)
        .map(|(pos, p)| results::RtIsRecord { pos, p })
        .collect();
    py.allow_threads(|| results::write_rt_is(&path, &recs))
        .map_err(to_py)
}

/// A link row: (prev, next, x, y, z, prio).
type LinkTuple = (i32, i32, f64, f64, f64, i32);

/// A `ptv_is` (or, with `prio`, `added`) file: per row (prev, next, x, y, z, prio).
#[pyfunction]
#[pyo3(signature = (path, prio=false))]
fn read_links(path: PathBuf, prio: bool) -> PyResult<Vec<LinkTuple>> {
    let text = openptv::formats::tokens::read_text(&path).map_err(to_py)?;
    let recs = results::parse_links(&path, &text, prio).map_err(to_py)?;
    Ok(recs
        .iter()
        .map(|r| (r.prev, r.next, r.pos[0], r.pos[1], r.pos[2], r.prio))
        .collect())
}

/// The trajectories of `res_dir/ptv_is.FIRST..=LAST` ([`openptv::pipeline::export`]) with at
/// least `min_len` points, as one (n, 11) float array with the columns of `openptv export`'s
/// CSV: trajectory, frame, x, y, z (world mm), u, v, w (mm/frame, or mm/s with
/// `frame_rate`), ax, ay, az (mm/frame², or mm/s²).
#[pyfunction]
#[pyo3(signature = (res_dir, first, last, min_len=2, frame_rate=None))]
fn trajectories_table<'py>(
    py: Python<'py>,
    res_dir: PathBuf,
    first: i32,
    last: i32,
    min_len: usize,
    frame_rate: Option<f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    if min_len == 0 {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "min_len must be at least 1",
        ));
    }
    if let Some(r) = frame_rate {
        if !(r.is_finite() && r > 0.0) {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "frame_rate must be a positive number, not {r}"
            )));
        }
    }
    let flat = py
        .allow_threads(|| -> openptv::Result<Vec<f64>> {
            let trajs =
                openptv::pipeline::export::load_trajectories(&res_dir, first, last, min_len)?;
            let mut flat = Vec::new();
            for t in &trajs {
                let d = t.derivatives_at(frame_rate);
                for (k, p) in t.points.iter().enumerate() {
                    flat.extend_from_slice(&[t.id as f64, p.frame as f64]);
                    flat.extend_from_slice(&p.pos);
                    flat.extend_from_slice(&d.vel[k]);
                    flat.extend_from_slice(&d.acc[k]);
                }
            }
            Ok(flat)
        })
        .map_err(to_py)?;
    let arr = numpy::ndarray::Array2::from_shape_vec((flat.len() / 11, 11), flat)
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    Ok(numpy::IntoPyArray::into_pyarray(arr, py))
}

/// Post-processing of `res_dir/ptv_is.FIRST..=LAST` ([`openptv::pipeline::postprocess`]):
/// one (n, 16) float array with the columns of `openptv postprocess`'s CSV (trajectory,
/// frame, filtered x, y, z (mm), u, v, w, ax, ay, az, measured x, y, z (NaN in a bridged
/// gap), residual (mm), flags), (n, 31) with the gradient columns when `gradient_radius`
/// is given; with the noise (mm) and the half window (frames) used. `outlier_sigmas` 0: no
/// outlier test.
#[pyfunction]
#[pyo3(signature = (res_dir, first, last, min_len=2, frame_rate=None, half_window=None,
    max_half_window=10, order=3, noise=None, outlier_sigmas=5.0, max_gap=0,
    bridge_radius=1.0, max_acc=None, max_jerk=None, gradient_radius=None,
    gradient_min_points=8))]
#[allow(clippy::too_many_arguments)]
fn postprocess_table<'py>(
    py: Python<'py>,
    res_dir: PathBuf,
    first: i32,
    last: i32,
    min_len: usize,
    frame_rate: Option<f64>,
    half_window: Option<usize>,
    max_half_window: usize,
    order: usize,
    noise: Option<f64>,
    outlier_sigmas: f64,
    max_gap: usize,
    bridge_radius: f64,
    max_acc: Option<f64>,
    max_jerk: Option<f64>,
    gradient_radius: Option<f64>,
    gradient_min_points: usize,
) -> PyResult<(Bound<'py, numpy::PyArray2<f64>>, f64, usize)> {
    use openptv::pipeline::postprocess::{postprocess_results, PostprocessOptions};
    use openptv::postprocess::{GradientParams, ValidateParams};
    if min_len == 0 {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "min_len must be at least 1",
        ));
    }
    let opts = PostprocessOptions {
        half_window,
        max_half_window,
        order,
        noise,
        outlier_sigmas: (outlier_sigmas > 0.0).then_some(outlier_sigmas),
        validate: ValidateParams {
            max_gap,
            bridge_radius,
            max_acc,
            max_jerk,
        },
        gradient: gradient_radius.map(|radius| GradientParams {
            radius,
            min_points: gradient_min_points,
        }),
        grid: None,
        frame_rate,
    };
    let cols = if gradient_radius.is_some() { 31 } else { 16 };
    let (flat, noise, h) = py
        .allow_threads(|| -> openptv::Result<(Vec<f64>, f64, usize)> {
            let pp = postprocess_results(&res_dir, first, last, min_len, &opts)?;
            let mut flat = Vec::new();
            for (k, t) in pp.filtered.iter().enumerate() {
                for (i, p) in t.points.iter().enumerate() {
                    flat.extend_from_slice(&[t.id as f64, p.frame as f64]);
                    flat.extend_from_slice(&p.pos);
                    flat.extend_from_slice(&p.vel);
                    flat.extend_from_slice(&p.acc);
                    flat.extend_from_slice(&p.raw.unwrap_or([f64::NAN; 3]));
                    flat.extend_from_slice(&[p.residual, p.flags as f64]);
                    if let Some(g) = &pp.gradients {
                        match g[k][i] {
                            Some(gp) => {
                                for row in gp.grad {
                                    flat.extend_from_slice(&row);
                                }
                                flat.extend_from_slice(&[gp.div, gp.rel_div]);
                                flat.extend_from_slice(&gp.vorticity);
                                flat.push(gp.points as f64);
                            }
                            None => {
                                flat.extend_from_slice(&[f64::NAN; 14]);
                                flat.push(0.0);
                            }
                        }
                    }
                }
            }
            Ok((flat, pp.noise, pp.half_window))
        })
        .map_err(to_py)?;
    let arr = numpy::ndarray::Array2::from_shape_vec((flat.len() / cols, cols), flat)
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    Ok((numpy::IntoPyArray::into_pyarray(arr, py), noise, h))
}

/// An image file (TIFF, PNG, BMP, JPEG; 16 bit reduced as PyPTV's `img_as_ubyte`) as an
/// (h, w) uint8 array.
#[pyfunction]
fn read_image_u8<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, numpy::PyArray2<u8>>> {
    let img = py
        .allow_threads(|| openptv::formats::image::read_image(&path))
        .map_err(to_py)?
        .into_u8_pyptv();
    let arr =
        numpy::ndarray::Array2::from_shape_vec((img.height(), img.width()), img.data().to_vec())
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    Ok(numpy::IntoPyArray::into_pyarray(arr, py))
}

/// Camera `cam`'s (0-based) view of an image splitter's image (`2 imx` x `2 imy`, cut as
/// PyPTV's `image_split(img, order=[0, 1, 3, 2])`) as an (imy, imx) uint8 array.
#[pyfunction]
fn read_view_u8<'py>(
    py: Python<'py>,
    path: PathBuf,
    cam: usize,
    imx: usize,
    imy: usize,
) -> PyResult<Bound<'py, numpy::PyArray2<u8>>> {
    let img = py
        .allow_threads(|| openptv::formats::image::read_split_view(&path, cam, imx, imy))
        .map_err(to_py)?
        .into_u8_pyptv();
    let arr =
        numpy::ndarray::Array2::from_shape_vec((img.height(), img.width()), img.data().to_vec())
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    Ok(numpy::IntoPyArray::into_pyarray(arr, py))
}

/// PyPTV 0.4.3's `_targets` bases of the `n` views of an image splitter whose image name
/// is `base` (`img/C%d.tif` -> `img/cam1.`, ...).
#[pyfunction]
fn splitter_target_bases(base: &str, n: usize) -> Vec<String> {
    experiment::splitter_target_bases(base, n)
}

/// Positions and per-camera target numbers of an `rt_is` file.
type RtIs = (Vec<[f64; 3]>, Vec<Vec<i32>>);

/// An image name for `frame` from a sequence base name (`img/cam1.%d`, `%05d`, or a
/// prefix), as PyPTV formats it.
#[pyfunction]
fn format_frame_name(base: &str, frame: i32) -> String {
    experiment::format_frame_name(base, frame)
}

/// PyPTV's short base of a sequence name (the printf pattern removed).
#[pyfunction]
fn short_base(base: &str) -> String {
    experiment::short_base(base)
}

/// liboptv's result-file name `base.frame`.
#[pyfunction]
fn result_name(base: &str, frame: i32) -> String {
    results::result_name(base, frame)
}

/// Adds the file functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(read_control_par, m)?)?;
    m.add_function(wrap_pyfunction!(read_sequence_par, m)?)?;
    m.add_function(wrap_pyfunction!(read_volume_par, m)?)?;
    m.add_function(wrap_pyfunction!(read_track_par, m)?)?;
    m.add_function(wrap_pyfunction!(read_target_par, m)?)?;
    m.add_function(wrap_pyfunction!(read_calibration, m)?)?;
    m.add_function(wrap_pyfunction!(write_calibration, m)?)?;
    m.add_function(wrap_pyfunction!(read_targets, m)?)?;
    m.add_function(wrap_pyfunction!(write_targets, m)?)?;
    m.add_function(wrap_pyfunction!(targets_read_name, m)?)?;
    m.add_function(wrap_pyfunction!(targets_write_name, m)?)?;
    m.add_function(wrap_pyfunction!(read_rt_is, m)?)?;
    m.add_function(wrap_pyfunction!(write_rt_is, m)?)?;
    m.add_function(wrap_pyfunction!(read_links, m)?)?;
    m.add_function(wrap_pyfunction!(trajectories_table, m)?)?;
    m.add_function(wrap_pyfunction!(postprocess_table, m)?)?;
    m.add_function(wrap_pyfunction!(read_image_u8, m)?)?;
    m.add_function(wrap_pyfunction!(read_view_u8, m)?)?;
    m.add_function(wrap_pyfunction!(splitter_target_bases, m)?)?;
    m.add_function(wrap_pyfunction!(format_frame_name, m)?)?;
    m.add_function(wrap_pyfunction!(short_base, m)?)?;
    m.add_function(wrap_pyfunction!(result_name, m)?)?;
    Ok(())
}
