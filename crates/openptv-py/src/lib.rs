//! `openptv._openptv`: the compiled half of the `openptv` Python package.
//!
//! Thin bindings of the core crate: the optv-compatible classes live in the pure-Python
//! package (`python/openptv/`) and hand plain numbers and numpy arrays to the functions here.
//! Layouts of the flat value arrays shared with Python are documented in [`convert`].
//! Core errors become exceptions of `openptv.errors` (subclasses of `OSError`, `ValueError`
//! or `RuntimeError`) carrying the core's message; long loops run without the GIL.

use pyo3::prelude::*;

mod calib;
mod convert;
mod corresp;
mod dense;
mod detect;
mod distributed;
mod geometry;
mod io;
mod track;

/// The extension module.
#[pymodule]
fn _openptv(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    calib::register(m)?;
    corresp::register(m)?;
    dense::register(m)?;
    detect::register(m)?;
    distributed::register(m)?;
    geometry::register(m)?;
    io::register(m)?;
    track::register(m)?;
    Ok(())
}
