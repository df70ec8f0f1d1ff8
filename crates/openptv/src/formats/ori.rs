//! `.ori` (exterior + interior orientation, glass vector) and `.addpar` (distortion) files.
//!
//! Reading is free-format, as liboptv's `read_ori`: 6 values (x0 y0 z0 omega phi kappa),
//! 9 values of the rotation matrix (ignored: it is recomputed from the angles), 3 values
//! (xh yh cc), 3 values (glass vector). Anything after the 21st value is ignored, as
//! liboptv does.
//!
//! Writing reproduces liboptv's `write_ori` byte for byte (C `printf` formats, see
//! `docs/formats.md`): [`format_ori`], [`format_addpar`], and [`write_calibration`], which
//! writes both files atomically and keeps a `.bck` copy of a file it replaces.

use std::path::{Path, PathBuf};

use super::atomic::write_atomic_with_backup;
use super::tokens::{read_text, Tokens};
use crate::camera::{AddedPar, Calibration, Exterior, Interior};
use crate::error::{Error, Result};

/// Parses `.ori` content into exterior, interior and glass.
///
/// Errors name the file, the line and the value expected: a missing, non-numeric or
/// non-finite value, or values after the 21st (liboptv ignores those; a file with more
/// numbers than the format is not an `.ori` we can trust). `cc == 0` is read, as liboptv
/// reads it (`openptv check` reports it).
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
    expect_end(&mut t, "end of file after the glass vector (21 values)")?;
    Ok((
        Exterior::new([x0, y0, z0], omega, phi, kappa),
        Interior { xh, yh, cc },
        [gx, gy, gz],
    ))
}

/// Parses `.addpar` content (7 values `k1 k2 k3 p1 p2 scx she`); `scx` must not be 0 and
/// `cos(she)` not 0 (the correction divides by both), nothing may follow `she`.
pub fn parse_addpar(path: &Path, text: &str) -> Result<AddedPar> {
    let mut t = Tokens::new(path, text);
    let k1 = t.next_f64("k1 (radial distortion, mm^-2)")?;
    let k2 = t.next_f64("k2 (radial distortion, mm^-4)")?;
    let k3 = t.next_f64("k3 (radial distortion, mm^-6)")?;
    let p1 = t.next_f64("p1 (decentering, mm^-1)")?;
    let p2 = t.next_f64("p2 (decentering, mm^-1)")?;
    let scx_line = t.line();
    let scx = t.next_f64("scx (affine x scale)")?;
    let she_line = t.line();
    let she = t.next_f64("she (shear, rad)")?;
    let bad = |line, expected: &str, v: f64| Error::Parse {
        path: path.to_path_buf(),
        line,
        expected: expected.into(),
        found: v.to_string(),
    };
    if scx == 0.0 {
        return Err(bad(scx_line, "scx (affine x scale) != 0", scx));
    }
    if she.cos() == 0.0 {
        return Err(bad(she_line, "she (shear, rad) with cos(she) != 0", she));
    }
    expect_end(&mut t, "end of file after she (7 values)")?;
    Ok(AddedPar {
        k1,
        k2,
        k3,
        p1,
        p2,
        scx,
        she,
    })
}

fn expect_end(t: &mut Tokens<'_>, expected: &str) -> Result<()> {
    if t.is_empty() {
        return Ok(());
    }
    let line = t.line();
    let found = t.next_str(expected)?;
    Err(Error::Parse {
        path: t.path().to_path_buf(),
        line,
        expected: expected.into(),
        found: format!("{found:?}"),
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
    // every value was checked above (finite, scx != 0, cos(she) != 0)
    Calibration::new(ext, int, glass, added).map_err(|e| Error::Parse {
        path: ori.to_path_buf(),
        line: 1,
        expected: "a usable calibration".into(),
        found: e.to_string(),
    })
}

/// The `.ori` text of a calibration in liboptv's `write_ori` layout:
///
/// ```text
/// "%11.8f %11.8f %11.8f\n    %10.8f  %10.8f  %10.8f\n\n"   x0 y0 z0 / omega phi kappa
/// "    %10.7f %10.7f %10.7f\n" x 3                           rotation matrix rows
/// "\n    %8.4f %8.4f\n    %8.4f\n"                          xh yh / cc
/// "\n    %20.15f %20.15f  %20.15f\n"                        glass vector
/// ```
///
/// The rotation matrix written is `cal.ext.dm` (kept in sync with the angles).
/// Rust's `{:w.p}` and C's `%w.pf` both round the exact binary value half-to-even and keep
/// the sign of a negative value that rounds to zero, so the bytes agree.
pub fn format_ori(cal: &Calibration) -> String {
    let e = &cal.ext;
    let mut s = format!(
        "{:11.8} {:11.8} {:11.8}\n    {:10.8}  {:10.8}  {:10.8}\n\n",
        e.x0, e.y0, e.z0, e.omega, e.phi, e.kappa
    );
    for row in &e.dm {
        s.push_str(&format!(
            "    {:10.7} {:10.7} {:10.7}\n",
            row[0], row[1], row[2]
        ));
    }
    s.push_str(&format!(
        "\n    {:8.4} {:8.4}\n    {:8.4}\n",
        cal.int.xh, cal.int.yh, cal.int.cc
    ));
    s.push_str(&format!(
        "\n    {:20.15} {:20.15}  {:20.15}\n",
        cal.glass[0], cal.glass[1], cal.glass[2]
    ));
    s
}

/// The `.addpar` text in liboptv's layout: `"%.8f %.8f %.8f %.8f %.8f %.8f %.8f"`
/// (`k1 k2 k3 p1 p2 scx she`), without a trailing newline.
pub fn format_addpar(ap: &AddedPar) -> String {
    format!(
        "{:.8} {:.8} {:.8} {:.8} {:.8} {:.8} {:.8}",
        ap.k1, ap.k2, ap.k3, ap.p1, ap.p2, ap.scx, ap.she
    )
}

/// Writes `cal` to an `.ori` and an `.addpar` file (liboptv's `write_calibration`), each
/// atomically; an existing file is first copied to `<name>.bck`. Returns the backups made.
///
/// Note the precision of the format: positions keep 8 decimals, angles 8, the principal
/// point and distance only 4 and the distortion parameters 8, so a written calibration
/// read back differs from the one in memory by up to half a unit in the last place written.
pub fn write_calibration(cal: &Calibration, ori: &Path, addpar: &Path) -> Result<Vec<PathBuf>> {
    let mut backups = Vec::new();
    backups.extend(write_atomic_with_backup(ori, format_ori(cal).as_bytes())?);
    backups.extend(write_atomic_with_backup(
        addpar,
        format_addpar(&cal.added).as_bytes(),
    )?);
    Ok(backups)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The example of `../shared/spec/liboptv.md` section 4.1: liboptv wrote this file
    /// (`py_bind/test/testing_fodder/calibration/cam1.tif.ori`).
    const LIBOPTV_ORI: &str = "105.26320000 102.74580000 403.88220000
    -0.23832910  0.24428100  0.05525770

     0.9688305 -0.0535899  0.2418587
    -0.0033422  0.9734041  0.2290704
    -0.2477021 -0.2227388  0.9428845

     -2.4742   3.2567
    100.0000

       0.000100000000000    0.000010000000000   150.000000000000000
";

    #[test]
    fn ori_text_round_trips_byte_for_byte() {
        let p = Path::new("cam1.tif.ori");
        let (ext, int, glass) = parse_ori(p, LIBOPTV_ORI).unwrap();
        let cal = Calibration::new(ext, int, glass, AddedPar::default()).unwrap();
        assert_eq!(format_ori(&cal), LIBOPTV_ORI);
    }

    #[test]
    fn write_calibration_backs_up_what_it_replaces() {
        let dir = tempfile::tempdir().unwrap();
        let (o, a) = (
            dir.path().join("cam1.tif.ori"),
            dir.path().join("cam1.tif.addpar"),
        );
        let p = Path::new("cam1.tif.ori");
        let (ext, int, glass) = parse_ori(p, LIBOPTV_ORI).unwrap();
        let mut cal = Calibration::new(ext, int, glass, AddedPar::default()).unwrap();
        assert!(write_calibration(&cal, &o, &a).unwrap().is_empty());
        let first_ori = std::fs::read_to_string(&o).unwrap();
        cal.int.cc = 101.0;
        let backups = write_calibration(&cal, &o, &a).unwrap();
        assert_eq!(
            backups,
            vec![
                dir.path().join("cam1.tif.ori.bck"),
                dir.path().join("cam1.tif.addpar.bck")
            ]
        );
        assert_eq!(std::fs::read_to_string(&backups[0]).unwrap(), first_ori);
        assert!(std::fs::read_to_string(&o).unwrap().contains("101.0000"));
    }

    #[test]
    fn addpar_format_and_negative_zero() {
        let ap = AddedPar {
            k1: -1e-12,
            she: -0.00080426,
            scx: 1.00160514,
            ..AddedPar::default()
        };
        assert_eq!(
            format_addpar(&ap),
            "-0.00000000 0.00000000 0.00000000 0.00000000 0.00000000 1.00160514 -0.00080426"
        );
    }
}
