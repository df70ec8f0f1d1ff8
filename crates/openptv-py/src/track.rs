//! Tracking binding: the core's tracking step over files (liboptv's `trackcorr_c_loop` /
//! `trackback_c` as optv's `Tracker.full_forward()` / `full_backward()` run them).

use std::path::PathBuf;

use openptv::camera::Calibration;
use openptv::params::TrackParams;
use openptv::pipeline::track::{run_track, ResultNames, TrackFiles, TrackRun};
use openptv::tracking::TrackOptions;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::{checked_cal, cpar_from, to_py, vpar_from, CAL_LEN};

/// Per step (step, curr, next, links, added), and the particle and link totals.
type Summary = (Vec<(i32, i32, i32, i32, i32)>, i64, i64);

/// Tracks frames `first..=last` forward (or backward over forward results): reads
/// `<corres>.N` (backward also `<linkage>.N`, `<prio>.N`), `result_bases` = [corres,
/// linkage, prio] as optv's `naming` (any names, e.g. `res/rt_is`, `res/ptv_is`,
/// `res/added`), and the `_targets` of every camera (`target_bases[cam]` + liboptv's
/// naming), writes what liboptv writes.
/// `track` = dvxmin dvxmax dvymin dvymax dvzmin dvzmax dangle dacc add.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn run_track_files(
    py: Python<'_>,
    control: [f64; 9],
    volume: [f64; 12],
    track: [f64; 9],
    cals: Vec<[f64; CAL_LEN]>,
    first: i32,
    last: i32,
    backward: bool,
    result_bases: [String; 3],
    target_bases: Vec<PathBuf>,
    flatten_tol: f64,
) -> PyResult<Summary> {
    let n = cals.len();
    if target_bases.len() != n || n == 0 {
        return Err(PyValueError::new_err(
            "one calibration and one target base name per camera",
        ));
    }
    let mut cpar = cpar_from(&control)?;
    cpar.num_cams = n;
    cpar.img_base_names = vec![String::new(); n];
    cpar.cal_img_base_names = vec![String::new(); n];
    let vpar = vpar_from(&volume);
    let tpar = TrackParams {
        dvxmin: track[0],
        dvxmax: track[1],
        dvymin: track[2],
        dvymax: track[3],
        dvzmin: track[4],
        dvzmax: track[5],
        dangle: track[6],
        dacc: track[7],
        add: track[8] != 0.0,
    };
    let cals: Vec<Calibration> = cals.iter().map(checked_cal).collect::<PyResult<_>>()?;
    let options = TrackOptions {
        flatten_tol: Some(flatten_tol),
        ..TrackOptions::default()
    };
    let run = TrackRun {
        cpar: &cpar,
        vpar: &vpar,
        tpar: &tpar,
        cals: &cals,
        first,
        last,
        backward,
        options,
    };
    let [corres, linkage, prio] = result_bases;
    // Empty folders: the bases are the paths, relative to the current folder as in optv.
    let files = TrackFiles {
        res_in: PathBuf::new(),
        res_out: PathBuf::new(),
        names: ResultNames {
            corres,
            linkage,
            prio,
        },
        targets_in: target_bases.clone(),
        targets_out: target_bases,
    };
    let summary = py
        .allow_threads(|| run_track(&run, &files))
        .map_err(to_py)?;
    Ok((
        summary
            .steps
            .iter()
            .map(|s| (s.step, s.curr, s.next, s.links, s.added))
            .collect(),
        summary.npart,
        summary.nlinks,
    ))
}

/// Adds the tracking function to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run_track_files, m)?)?;
    Ok(())
}
