//! Geometry bindings: sensor transforms, projection, epipolar curves, ray intersection.
//! Every array function checks its input shape (`ValueError`) and runs its loop without
//! the GIL.

use numpy::ndarray::{Array1, Array2, ArrayView2, ArrayView3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyReadonlyArray3};
use openptv::camera::{rotation_matrix as core_rotation_matrix, Calibration};
use openptv::epipolar::epi_mm_2d;
use openptv::params::ControlParams;
use openptv::projection::{flat_image_coord, img_coord};
use openptv::reconstruction::point_position;
use openptv::transforms::{
    correct_brown_affine, dist_to_flat, distort_brown_affine, metric_to_pixel, pixel_to_metric,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::{cal_from, checked_cal, cpar_from, mm_from, vpar_from, CAL_LEN};

/// liboptv's `COORD_UNUSED`: a camera without a target in `point_positions` input.
const COORD_UNUSED: f64 = -1e10;

fn check_cols(a: &ArrayView2<'_, f64>, cols: usize, what: &str) -> PyResult<()> {
    if a.ncols() != cols {
        return Err(PyValueError::new_err(format!(
            "{what} must have shape (n, {cols}), got ({}, {})",
            a.nrows(),
            a.ncols()
        )));
    }
    Ok(())
}

/// Applies `f` to every row of an (n, cols) array, without the GIL; returns (n, 2).
fn map_rows<'py, F>(
    py: Python<'py>,
    inp: &PyReadonlyArray2<'py, f64>,
    cols: usize,
    f: F,
) -> PyResult<Bound<'py, PyArray2<f64>>>
where
    F: Fn(&[f64]) -> (f64, f64) + Send + Sync,
{
    let a = inp.as_array();
    check_cols(&a, cols, "input")?;
    let out = py.allow_threads(|| {
        let mut out = Array2::<f64>::zeros((a.nrows(), 2));
        let mut row = vec![0.0; cols];
        for (i, r) in a.rows().into_iter().enumerate() {
            for (k, v) in r.iter().enumerate() {
                row[k] = *v;
            }
            let (x, y) = f(&row);
            out[[i, 0]] = x;
            out[[i, 1]] = y;
        }
        out
    });
    Ok(out.into_pyarray(py))
}

/// Pixel (n,2) to metric sensor mm, liboptv's `pixel_to_metric` per row.
#[pyfunction]
fn pixel_to_metric_arr<'py>(
    py: Python<'py>,
    inp: PyReadonlyArray2<'py, f64>,
    control: [f64; 9],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let cpar = cpar_from(&control)?;
    map_rows(py, &inp, 2, |r| pixel_to_metric(r[0], r[1], &cpar))
}

/// Metric sensor mm (n,2) to pixel, liboptv's `metric_to_pixel` per row.
#[pyfunction]
fn metric_to_pixel_arr<'py>(
    py: Python<'py>,
    inp: PyReadonlyArray2<'py, f64>,
    control: [f64; 9],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let cpar = cpar_from(&control)?;
    map_rows(py, &inp, 2, |r| metric_to_pixel(r[0], r[1], &cpar))
}

/// `correct_brown_affin` per row on the calibration's raw distortion (no xh/yh shift).
#[pyfunction]
fn correct_brown_affine_arr<'py>(
    py: Python<'py>,
    inp: PyReadonlyArray2<'py, f64>,
    cal: [f64; CAL_LEN],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let c = cal_from(&cal);
    map_rows(py, &inp, 2, |r| correct_brown_affine(r[0], r[1], &c.added))
}

/// `distort_brown_affin` per row on the calibration's raw distortion (no xh/yh shift).
#[pyfunction]
fn distort_brown_affine_arr<'py>(
    py: Python<'py>,
    inp: PyReadonlyArray2<'py, f64>,
    cal: [f64; CAL_LEN],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let c = cal_from(&cal);
    map_rows(py, &inp, 2, |r| distort_brown_affine(r[0], r[1], &c.added))
}

/// Distorted metric (n,2) to flat metric, liboptv's `dist_to_flat` (tolerance `tol`, mm).
#[pyfunction]
fn distorted_to_flat_arr<'py>(
    py: Python<'py>,
    inp: PyReadonlyArray2<'py, f64>,
    cal: [f64; CAL_LEN],
    tol: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let c = cal_from(&cal);
    map_rows(py, &inp, 2, |r| dist_to_flat(r[0], r[1], &c, tol))
}

/// Flat metric (n,2) to distorted metric, liboptv's `flat_to_dist`.
#[pyfunction]
fn flat_to_distorted_arr<'py>(
    py: Python<'py>,
    inp: PyReadonlyArray2<'py, f64>,
    cal: [f64; CAL_LEN],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let c = cal_from(&cal);
    map_rows(py, &inp, 2, |r| {
        openptv::transforms::flat_to_dist(r[0], r[1], &c)
    })
}

/// World points (n,3, mm) to flat sensor mm through the media `mm`.
#[pyfunction]
fn flat_image_coordinates_arr<'py>(
    py: Python<'py>,
    inp: PyReadonlyArray2<'py, f64>,
    cal: [f64; CAL_LEN],
    mm: [f64; 4],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let c = checked_cal(&cal)?;
    let m = mm_from(&mm);
    map_rows(py, &inp, 3, |r| {
        flat_image_coord([r[0], r[1], r[2]], &c, &m)
    })
}

/// World points (n,3, mm) to distorted metric sensor mm (`img_coord`).
#[pyfunction]
fn image_coordinates_arr<'py>(
    py: Python<'py>,
    inp: PyReadonlyArray2<'py, f64>,
    cal: [f64; CAL_LEN],
    mm: [f64; 4],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let c = checked_cal(&cal)?;
    let m = mm_from(&mm);
    map_rows(py, &inp, 3, |r| img_coord([r[0], r[1], r[2]], &c, &m))
}

/// optv's `epipolar_curve`: `num_points` pixel positions in the projection camera of the
/// ray of `image_point` (pixel, origin camera), from `Zmin_lay[0]` to `Zmax_lay[0]`
/// (numpy's linspace), each projected with `img_coord` + `metric_to_pixel`.
#[pyfunction]
fn epipolar_curve_arr<'py>(
    py: Python<'py>,
    image_point: [f64; 2],
    origin_cam: [f64; CAL_LEN],
    project_cam: [f64; CAL_LEN],
    num_points: usize,
    control: [f64; 9],
    volume: [f64; 12],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let c1 = checked_cal(&origin_cam)?;
    let c2 = checked_cal(&project_cam)?;
    let cpar: ControlParams = cpar_from(&control)?;
    let vpar = vpar_from(&volume);
    let out = py.allow_threads(|| {
        let pts = openptv::epipolar::epipolar_curve(
            (image_point[0], image_point[1]),
            &c1,
            &c2,
            &cpar,
            &vpar,
            num_points,
        );
        let mut out = Array2::<f64>::zeros((num_points, 2));
        for (i, (xp, yp)) in pts.into_iter().enumerate() {
            out[[i, 0]] = xp;
            out[[i, 1]] = yp;
        }
        out
    });
    Ok(out.into_pyarray(py))
}

/// Positions (n,3) and mean skew distances (n,).
type Positions<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);

/// optv's `point_positions`: per point, the intersection of the rays of the flat positions
/// `targets[pt, cam]` (mm; `x == -1e10` marks a missing camera) and the mean skew distance;
/// with one camera, the ray's point at mid-depth of the volume (`epi_mm_2D`) and 0.
/// Intersections of fewer than two rays are NaN.
#[pyfunction]
fn point_positions_arr<'py>(
    py: Python<'py>,
    targets: PyReadonlyArray3<'py, f64>,
    mm: [f64; 4],
    cals: Vec<[f64; CAL_LEN]>,
    volume: [f64; 12],
) -> PyResult<Positions<'py>> {
    let t: ArrayView3<'_, f64> = targets.as_array();
    let (n, ncams, two) = t.dim();
    if two != 2 || ncams != cals.len() {
        return Err(PyValueError::new_err(format!(
            "targets must have shape (n, {}, 2), got ({n}, {ncams}, {two})",
            cals.len()
        )));
    }
    let cals: Vec<Calibration> = cals.iter().map(checked_cal).collect::<PyResult<_>>()?;
    let m = mm_from(&mm);
    let vpar = vpar_from(&volume);
    let (res, rcm) = py.allow_threads(|| {
        let mut res = Array2::<f64>::zeros((n, 3));
        let mut rcm = Array1::<f64>::zeros(n);
        let mut flat = vec![None; ncams];
        for pt in 0..n {
            if ncams == 1 {
                let p = epi_mm_2d(t[[pt, 0, 0]], t[[pt, 0, 1]], &cals[0], &m, &vpar);
                for k in 0..3 {
                    res[[pt, k]] = p[k];
                }
                continue;
            }
            for (cam, f) in flat.iter_mut().enumerate() {
                let x = t[[pt, cam, 0]];
                *f = if x == COORD_UNUSED {
                    None
                } else {
                    Some((x, t[[pt, cam, 1]]))
                };
            }
            let (p, d) = point_position(&flat, &cals, &m).unwrap_or(([f64::NAN; 3], f64::NAN));
            for k in 0..3 {
                res[[pt, k]] = p[k];
            }
            rcm[pt] = d;
        }
        (res, rcm)
    });
    Ok((res.into_pyarray(py), rcm.into_pyarray(py)))
}

/// liboptv's `rotation_matrix(omega, phi, kappa)` (rad), row-major 3x3.
#[pyfunction]
fn rotation_matrix(omega: f64, phi: f64, kappa: f64) -> [[f64; 3]; 3] {
    core_rotation_matrix(omega, phi, kappa)
}

/// Adds the geometry functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(pixel_to_metric_arr, m)?)?;
    m.add_function(wrap_pyfunction!(metric_to_pixel_arr, m)?)?;
    m.add_function(wrap_pyfunction!(correct_brown_affine_arr, m)?)?;
    m.add_function(wrap_pyfunction!(distort_brown_affine_arr, m)?)?;
    m.add_function(wrap_pyfunction!(distorted_to_flat_arr, m)?)?;
    m.add_function(wrap_pyfunction!(flat_to_distorted_arr, m)?)?;
    m.add_function(wrap_pyfunction!(flat_image_coordinates_arr, m)?)?;
    m.add_function(wrap_pyfunction!(image_coordinates_arr, m)?)?;
    m.add_function(wrap_pyfunction!(epipolar_curve_arr, m)?)?;
    m.add_function(wrap_pyfunction!(point_positions_arr, m)?)?;
    m.add_function(wrap_pyfunction!(rotation_matrix, m)?)?;
    Ok(())
}
