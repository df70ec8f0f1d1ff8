//! `.ori` (exterior + interior orientation, glass vector) and `.addpar` (distortion) files.
//!
//! Reading is free-format, as liboptv's `read_ori`: 6 values (x0 y0 z0 omega phi kappa),
//! 9 values of the rotation matrix (ignored: it is recomputed from the angles), 3 values
//! (xh yh cc), 3 values (glass vector).

use std::path::Path;

use super::tokens::{read_text, Tokens};
use crate::camera::{AddedPar, Calibration, Exterior, Interior};
use crate::error::{Error, Result};

/// Parses `.ori` content into exterior, interior and glass.
pub fn parse_ori(path: &Path, text: &str) -> Result<(Exterior, Interior, [f64; 3])> {
    let mut t = Tokens::new(path, text);
    let x0 = t.next_f64("x0 (projection centre, mm)")?;
    let y0 = t.next_f64("y0 (projection centre, mm)")?;
    let z0 = t.next_f64("z0 (projection centre, mm)")?;
    let omega = t.next_f64("omega (rad)")?;
    let phi = t.next_f64("phi (rad)")?;
    let kappa = t.next_f64("kappa (rad)")?;
    for i in 0..9 {
        t.next_f64(&format!(
            "rotation matrix element ({}, {})",
            i / 3 + 1,
            i % 3 + 1
        ))?;
    }
    let xh = t.next_f64("xh (principal point, mm)")?;
    let yh = t.next_f64("yh (principal point, mm)")?;
    let cc = t.next_f64("cc (principal distance, mm)")?;
    let gx = t.next_f64("glass vector x (mm)")?;
    let gy = t.next_f64("glass vector y (mm)")?;
    let gz = t.next_f64("glass vector z (mm)")?;
    Ok((
        Exterior::new([x0, y0, z0], omega, phi, kappa),
        Interior { xh, yh, cc },
        [gx, gy, gz],
    ))
}

/// Parses `.addpar` content (7 values `k1 k2 k3 p1 p2 scx she`).
pub fn parse_addpar(path: &Path, text: &str) -> Result<AddedPar> {
    let mut t = Tokens::new(path, text);
    Ok(AddedPar {
        k1: t.next_f64("k1 (radial distortion)")?,
        k2: t.next_f64("k2 (radial distortion)")?,
        k3: t.next_f64("k3 (radial distortion)")?,
        p1: t.next_f64("p1 (decentering)")?,
        p2: t.next_f64("p2 (decentering)")?,
        scx: t.next_f64("scx (affine x scale)")?,
        she: t.next_f64("she (shear, rad)")?,
    })
}

/// Reads a calibration from an `.ori` and an `.addpar` file.
///
/// liboptv falls back to no distortion when the `.addpar` cannot be opened; here a missing
/// `.addpar` is an error unless `addpar` is `None` (then no distortion is used).
pub fn read_calibration(ori: &Path, addpar: Option<&Path>) -> Result<Calibration> {
    let (ext, int, glass) = parse_ori(ori, &read_text(ori)?)?;
    let added = match addpar {
        Some(p) => parse_addpar(p, &read_text(p)?)?,
        None => AddedPar::default(),
    };
    Calibration::new(ext, int, glass, added).map_err(|e| Error::Parse {
        path: ori.to_path_buf(),
        line: 1,
        expected: "a usable calibration".into(),
        found: e.to_string(),
    })
}
