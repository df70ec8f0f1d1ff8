//! Correspondence bindings: optv's `MatchedCoords` preparation (flat coordinates, x-sorted)
//! and liboptv's `correspondences`.

use openptv::camera::Calibration;
use openptv::correspondences::{correspondences, flat_coords, CorrespondenceOptions, FlatCoord};
use openptv::target::Target;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::calib::TargetTuple;
use crate::convert::{checked_cal, cpar_from, vpar_from, CAL_LEN};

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

/// Flat coordinates (mm) of targets (pixel): `pixel_to_metric` then `dist_to_flat(tol)`,
/// sorted by x with liboptv's quicksort; (index in `targets`, x, y) per target.
#[pyfunction]
fn flat_coords_arr(
    py: Python<'_>,
    targets: Vec<TargetTuple>,
    control: [f64; 9],
    cal: [f64; CAL_LEN],
    tol: f64,
) -> PyResult<Vec<(usize, f64, f64)>> {
    let cpar = cpar_from(&control)?;
    let c = checked_cal(&cal)?;
    let t: Vec<Target> = targets.iter().map(to_target).collect();
    let f = py.allow_threads(|| flat_coords(&t, &cpar, &c, tol));
    Ok(f.iter().map(|f| (f.pnr, f.x, f.y)).collect())
}

/// Result of [`correspondences_arr`]: per clique the target index per camera (-1 none),
/// and the clique counts per stage (largest cliques first).
type Matches = (Vec<Vec<i32>>, Vec<usize>);

/// liboptv's `correspondences` on one frame. `flat[cam]` are the x-sorted flat coordinates
/// (index into `targets[cam]`, x, y) as [`flat_coords_arr`] returns them.
#[pyfunction]
fn correspondences_arr(
    py: Python<'_>,
    targets: Vec<Vec<TargetTuple>>,
    flat: Vec<Vec<(usize, f64, f64)>>,
    cals: Vec<[f64; CAL_LEN]>,
    control: [f64; 9],
    all_cam: bool,
    volume: [f64; 12],
) -> PyResult<Matches> {
    let n = cals.len();
    if targets.len() != n || flat.len() != n || n == 0 {
        return Err(PyValueError::new_err(
            "one target list, one flat-coordinate list and one calibration per camera",
        ));
    }
    let mut cpar = cpar_from(&control)?;
    cpar.all_cam_flag = all_cam;
    cpar.num_cams = n;
    cpar.img_base_names = vec![String::new(); n];
    cpar.cal_img_base_names = vec![String::new(); n];
    let cals: Vec<Calibration> = cals.iter().map(checked_cal).collect::<PyResult<_>>()?;
    let vpar = vpar_from(&volume);
    let t: Vec<Vec<Target>> = targets
        .iter()
        .map(|v| v.iter().map(to_target).collect())
        .collect();
    for (cam, f) in flat.iter().enumerate() {
        if let Some(bad) = f.iter().find(|c| c.0 >= t[cam].len()) {
            return Err(PyValueError::new_err(format!(
                "camera {cam}: flat coordinate of target {} but only {} targets",
                bad.0,
                t[cam].len()
            )));
        }
    }
    let fc: Vec<Vec<FlatCoord>> = flat
        .iter()
        .map(|v| {
            v.iter()
                .map(|&(pnr, x, y)| FlatCoord { pnr, x, y })
                .collect()
        })
        .collect();
    let res = py.allow_threads(|| {
        let tr: Vec<&[Target]> = t.iter().map(|v| v.as_slice()).collect();
        let fr: Vec<&[FlatCoord]> = fc.iter().map(|v| v.as_slice()).collect();
        correspondences(
            &tr,
            &fr,
            &cals,
            &cpar,
            &vpar,
            &CorrespondenceOptions::default(),
        )
    });
    Ok((res.cliques.into_iter().map(|c| c.pnr).collect(), res.counts))
}

/// Adds the correspondence functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(flat_coords_arr, m)?)?;
    m.add_function(wrap_pyfunction!(correspondences_arr, m)?)?;
    Ok(())
}
