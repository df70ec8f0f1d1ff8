//! Conversions between the flat value arrays the Python layer passes and the core structs,
//! and the mapping of core errors to Python exceptions.
//!
//! Layouts (all `f64`):
//! * calibration, 19 values: `x0 y0 z0` (world mm), `omega phi kappa` (rad), `xh yh cc`
//!   (sensor mm), `k1 k2 k3 p1 p2`, `scx she`, glass vector `gx gy gz` (world mm);
//! * control, 9 values: `imx imy` (pixels), `pix_x pix_y` (mm), `chfield` (liboptv's code),
//!   `n1 n2 n3 d` (media, d in mm);
//! * media, 4 values: `n1 n2 n3 d`;
//! * volume, 12 values: `X_lay[0..2] Zmin_lay[0..2] Zmax_lay[0..2] cn cnx cny csumg eps0
//!   corrmin`.

use openptv::camera::{AddedPar, Calibration, DistortionModel, Exterior, Interior};
use openptv::params::{Chfield, ControlParams, MultimediaParams, VolumeParams};
use openptv::Error;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// Number of values of a calibration array.
pub const CAL_LEN: usize = 19;

/// A calibration from its 19 values (not validated; see [`checked_cal`]).
pub fn cal_from(v: &[f64; CAL_LEN]) -> Calibration {
    Calibration {
        ext: Exterior::new([v[0], v[1], v[2]], v[3], v[4], v[5]),
        int: Interior {
            xh: v[6],
            yh: v[7],
            cc: v[8],
        },
        added: AddedPar {
            k1: v[9],
            k2: v[10],
            k3: v[11],
            p1: v[12],
            p2: v[13],
            scx: v[14],
            she: v[15],
        },
        glass: [v[16], v[17], v[18]],
        model: DistortionModel::Optv032,
    }
}

/// A calibration from its 19 values, validated for projection (finite values, affine
/// invertible): `ValueError` otherwise.
pub fn checked_cal(v: &[f64; CAL_LEN]) -> PyResult<Calibration> {
    let c = cal_from(v);
    c.validate().map_err(to_py)?;
    Ok(c)
}

/// The 19 values of a calibration.
pub fn cal_values(c: &Calibration) -> [f64; CAL_LEN] {
    let (e, i, a, g) = (&c.ext, &c.int, &c.added, &c.glass);
    [
        e.x0, e.y0, e.z0, e.omega, e.phi, e.kappa, i.xh, i.yh, i.cc, a.k1, a.k2, a.k3, a.p1, a.p2,
        a.scx, a.she, g[0], g[1], g[2],
    ]
}

/// Media from `n1 n2 n3 d`.
pub fn mm_from(v: &[f64; 4]) -> MultimediaParams {
    MultimediaParams {
        n1: v[0],
        n2: v[1],
        n3: v[2],
        d: v[3],
    }
}

/// liboptv's `chfield` code (any C int, as optv's `ControlParams.set_chfield`).
pub fn chfield_from(code: f64) -> PyResult<Chfield> {
    if code.fract() != 0.0 {
        return Err(PyValueError::new_err(format!(
            "chfield must be an integer, not {code}"
        )));
    }
    Chfield::from_code(code as i64)
        .ok_or_else(|| PyValueError::new_err(format!("chfield {code} does not fit a C int")))
}

/// Control parameters (one camera, no names) from the 9 control values; `ValueError` for
/// a chfield that is not a C int or a negative size. Any chfield code is used as liboptv
/// uses it (see `Chfield::Other`).
pub fn cpar_from(v: &[f64; 9]) -> PyResult<ControlParams> {
    let chfield = chfield_from(v[4])?;
    if !(v[0] >= 0.0 && v[1] >= 0.0) {
        return Err(PyValueError::new_err("image size must be >= 0 pixels"));
    }
    Ok(ControlParams {
        num_cams: 1,
        img_base_names: vec![String::new()],
        cal_img_base_names: vec![String::new()],
        hp_flag: false,
        all_cam_flag: false,
        tiff_flag: false,
        imx: v[0] as usize,
        imy: v[1] as usize,
        pix_x: v[2],
        pix_y: v[3],
        chfield,
        mm: MultimediaParams {
            n1: v[5],
            n2: v[6],
            n3: v[7],
            d: v[8],
        },
    })
}

/// Volume parameters from the 12 volume values.
pub fn vpar_from(v: &[f64; 12]) -> VolumeParams {
    VolumeParams {
        x_lay: [v[0], v[1]],
        zmin_lay: [v[2], v[3]],
        zmax_lay: [v[4], v[5]],
        cn: v[6],
        cnx: v[7],
        cny: v[8],
        csumg: v[9],
        eps0: v[10],
        corrmin: v[11],
    }
}

/// The 12 volume values.
pub fn vpar_values(p: &VolumeParams) -> [f64; 12] {
    [
        p.x_lay[0],
        p.x_lay[1],
        p.zmin_lay[0],
        p.zmin_lay[1],
        p.zmax_lay[0],
        p.zmax_lay[1],
        p.cn,
        p.cnx,
        p.cny,
        p.csumg,
        p.eps0,
        p.corrmin,
    ]
}

/// Instantiates `openptv.errors.<name>` with `msg`, or `fallback` if the module is missing.
pub fn raise(name: &str, msg: String, fallback: fn(String) -> PyErr) -> PyErr {
    Python::with_gil(|py| {
        let cls = py.import("openptv.errors").and_then(|m| m.getattr(name));
        match cls {
            Ok(cls) => match cls.call1((msg.clone(),)) {
                Ok(inst) => PyErr::from_value(inst),
                Err(e) => e,
            },
            Err(_) => fallback(msg),
        }
    })
}

/// A core error as a Python exception with the core's message:
/// `Io` -> `FileError` (`OSError`; `MissingFileError` also a `FileNotFoundError`),
/// `Parse` -> `ParseError` and `Image` -> `ImageError` (both `OSError` and `ValueError`),
/// `Invalid` -> `InvalidInputError` (`ValueError`).
pub fn to_py(e: Error) -> PyErr {
    let msg = e.to_string();
    match &e {
        Error::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            raise("MissingFileError", msg, PyOSError::new_err)
        }
        Error::Io { .. } => raise("FileError", msg, PyOSError::new_err),
        Error::Parse { .. } => raise("ParseError", msg, PyOSError::new_err),
        Error::Image { .. } => raise("ImageError", msg, PyOSError::new_err),
        Error::Invalid { .. } => raise("InvalidInputError", msg, PyValueError::new_err),
    }
}

/// A `RuntimeError` subclass (`openptv.errors.ComputationError`) for failed computations.
#[allow(dead_code)]
pub fn computation_error(msg: impl Into<String>) -> PyErr {
    raise("ComputationError", msg.into(), PyRuntimeError::new_err)
}
