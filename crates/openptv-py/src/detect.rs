//! Image bindings: liboptv's `prepare_image` (optv's `preprocess_image`) and `targ_rec`
//! (optv's `target_recognition`), on 8-bit images.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use openptv::detection::{targ_rec_window, SearchWindow, TargRecOptions};
use openptv::image_processing::{prepare_image, GreyImage, HighpassFilter};
use openptv::params::{Chfield, TargetParams};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::calib::TargetTuple;
use crate::convert::to_py;

fn grey(img: &PyReadonlyArray2<'_, u8>) -> PyResult<GreyImage<u8>> {
    let a = img.as_array();
    let (h, w) = a.dim();
    GreyImage::new(w, h, a.iter().copied().collect()).map_err(to_py)
}

/// liboptv's `prepare_image`: highpass (image minus its `fast_box_blur(lowpass_dim)`,
/// clamped at 0), field split for `chfield` 1/2 (any other code: none), then `lowpass_3`
/// when `filter_hp == 1`.
#[pyfunction]
fn preprocess_arr<'py>(
    py: Python<'py>,
    img: PyReadonlyArray2<'py, u8>,
    filter_hp: i32,
    lowpass_dim: usize,
    chfield: i32,
) -> PyResult<Bound<'py, PyArray2<u8>>> {
    let g = grey(&img)?;
    let filter = match filter_hp {
        0 => HighpassFilter::None,
        1 => HighpassFilter::Lowpass3,
        _ => {
            return Err(PyValueError::new_err(format!(
                "filter_hp must be 0 or 1 here, not {filter_hp}"
            )))
        }
    };
    // Any code, as liboptv's `prepare_image`: codes other than 1 and 2 split nothing.
    let field = Chfield::from_code(chfield.into()).unwrap_or(Chfield::Other(chfield));
    let out = py
        .allow_threads(|| prepare_image(&g, lowpass_dim, &filter, field))
        .map_err(to_py)?;
    let arr = Array2::from_shape_vec((out.height(), out.width()), out.data().to_vec())
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(arr.into_pyarray(py))
}

/// liboptv's `targ_rec` for camera `cam` in the window `[xmin, xmax) x [ymin, ymax)`;
/// `tpar` = gvthres[4], discont, nnmin, nnmax, nxmin, nxmax, nymin, nymax, sumg_min, cr_sz.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn targ_rec_arr(
    py: Python<'_>,
    img: PyReadonlyArray2<'_, u8>,
    tpar: [i32; 13],
    cam: usize,
    xmin: i64,
    xmax: i64,
    ymin: i64,
    ymax: i64,
) -> PyResult<Vec<TargetTuple>> {
    let g = grey(&img)?;
    let tp = TargetParams {
        gvthres: tpar[0..4].to_vec(),
        discont: tpar[4],
        nnmin: tpar[5],
        nnmax: tpar[6],
        nxmin: tpar[7],
        nxmax: tpar[8],
        nymin: tpar[9],
        nymax: tpar[10],
        sumg_min: tpar[11],
        cr_sz: tpar[12],
    };
    let window = SearchWindow {
        xmin,
        xmax,
        ymin,
        ymax,
    };
    let t = py
        .allow_threads(|| targ_rec_window(&g, &tp, cam, window, &TargRecOptions::default()))
        .map_err(to_py)?;
    Ok(t.iter()
        .map(|t| (t.pnr, t.x, t.y, t.n, t.nx, t.ny, t.sumg, t.tnr))
        .collect())
}

/// Adds the image functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(preprocess_arr, m)?)?;
    m.add_function(wrap_pyfunction!(targ_rec_arr, m)?)?;
    Ok(())
}
