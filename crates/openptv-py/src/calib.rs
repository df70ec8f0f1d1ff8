//! Calibration bindings: liboptv's `sortgrid` (match_detection_to_ref), `orient`
//! (full_calibration) and `raw_orient` (external_calibration).

use numpy::PyReadonlyArray2;
use openptv::calibration::{orient, raw_orient, sortgrid};
use openptv::params::OrientParams;
use openptv::target::Target;
use openptv::vec3::Vec3;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::{cal_values, checked_cal, cpar_from, raise, CAL_LEN};

/// A target as (pnr, x, y, n, nx, ny, sumg, tnr).
pub type TargetTuple = (i32, f64, f64, i32, i32, i32, i32, i32);

fn to_target(t: &TargetTuple) -> Target {
    let &(pnr, x, y, n, nx, ny, sumg, tnr) = t;
    Target {
        pnr,
        x,
        y,
        n,
        nx,
        ny,
        sumg,
        tnr,
    }
}

fn to_tuple(t: &Target) -> TargetTuple {
    (t.pnr, t.x, t.y, t.n, t.nx, t.ny, t.sumg, t.tnr)
}

fn rows<const N: usize>(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<[f64; N]>> {
    let v = a.as_array();
    if v.ncols() != N {
        return Err(PyValueError::new_err(format!(
            "{what} must have shape (n, {N}), got ({}, {})",
            v.nrows(),
            v.ncols()
        )));
    }
    Ok(v.rows()
        .into_iter()
        .map(|r| std::array::from_fn(|k| r[k]))
        .collect())
}

/// liboptv's `sortgrid`: per reference point (world mm, (n,3)) the nearest detection within
/// `eps` pixels of its projection (`pnr` = point index) or an unused slot (`pnr` = -999).
#[pyfunction]
fn sortgrid_targets(
    py: Python<'_>,
    cal: [f64; CAL_LEN],
    control: [f64; 9],
    ref_pts: PyReadonlyArray2<'_, f64>,
    targets: Vec<TargetTuple>,
    eps: f64,
) -> PyResult<Vec<TargetTuple>> {
    let c = checked_cal(&cal)?;
    let cpar = cpar_from(&control)?;
    let fix: Vec<Vec3> = rows::<3>(&ref_pts, "ref_pts")?;
    let pix: Vec<Target> = targets.iter().map(to_target).collect();
    let out = py.allow_threads(|| sortgrid(&c, &cpar, &fix, &pix, eps));
    Ok(out.iter().map(to_tuple).collect())
}

/// Result of [`orient_targets`]: calibration values, residuals, used point indices,
/// sigmabeta (20).
type Oriented = ([f64; CAL_LEN], Vec<f64>, Vec<usize>, Vec<f64>);

/// liboptv's `orient` with optv's flag names (`cc xh yh k1 k2 k3 p1 p2 scale shear`;
/// useflag 0, no glass). Raises `CalibrationError` (a `ValueError`) with optv's message
/// and the core's reason when the adjustment fails.
#[pyfunction]
fn orient_targets(
    py: Python<'_>,
    cal: [f64; CAL_LEN],
    control: [f64; 9],
    ref_pts: PyReadonlyArray2<'_, f64>,
    targets: Vec<TargetTuple>,
    flags: Vec<String>,
) -> PyResult<Oriented> {
    let c = checked_cal(&cal)?;
    let cpar = cpar_from(&control)?;
    let fix: Vec<Vec3> = rows::<3>(&ref_pts, "ref_pts")?;
    let pix: Vec<Target> = targets.iter().map(to_target).collect();
    let has = |n: &str| flags.iter().any(|f| f == n);
    let op = OrientParams {
        useflag: 0,
        ccflag: has("cc"),
        xhflag: has("xh"),
        yhflag: has("yh"),
        k1flag: has("k1"),
        k2flag: has("k2"),
        k3flag: has("k3"),
        p1flag: has("p1"),
        p2flag: has("p2"),
        scxflag: has("scale"),
        sheflag: has("shear"),
        interfflag: false,
    };
    let res = py.allow_threads(|| orient(&c, &cpar, &fix, &pix, &op));
    match res {
        Ok(r) => Ok((
            cal_values(&r.cal),
            r.residuals,
            r.used,
            r.sigmabeta.to_vec(),
        )),
        Err(e) => Err(raise(
            "CalibrationError",
            format!("Orientation iteration failed, need better setup. ({e})"),
            PyValueError::new_err,
        )),
    }
}

/// liboptv's `raw_orient` from reference points (n,3, world mm) and their pixel positions
/// (n,2). Returns the calibration as liboptv leaves it (distortion reset) and whether it
/// converged, or `None` when it cannot be computed (too few points, singular system).
#[pyfunction]
fn raw_orient_points(
    py: Python<'_>,
    cal: [f64; CAL_LEN],
    control: [f64; 9],
    ref_pts: PyReadonlyArray2<'_, f64>,
    img_pts: PyReadonlyArray2<'_, f64>,
) -> PyResult<Option<([f64; CAL_LEN], bool)>> {
    let c = checked_cal(&cal)?;
    let cpar = cpar_from(&control)?;
    let fix: Vec<Vec3> = rows::<3>(&ref_pts, "ref_pts")?;
    let pix: Vec<(f64, f64)> = rows::<2>(&img_pts, "img_pts")?
        .into_iter()
        .map(|p| (p[0], p[1]))
        .collect();
    let res = py.allow_threads(|| raw_orient(&c, &cpar, &fix, &pix));
    Ok(res.ok().map(|r| (cal_values(&r.cal), r.converged)))
}

/// Adds the calibration functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(sortgrid_targets, m)?)?;
    m.add_function(wrap_pyfunction!(orient_targets, m)?)?;
    m.add_function(wrap_pyfunction!(raw_orient_points, m)?)?;
    Ok(())
}
