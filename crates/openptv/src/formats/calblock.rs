//! Calibration input files and calibration output: the calibration body ("calblock",
//! spec section 4.3), `cal_ori.par`, `man_ori.par`, `man_ori.dat`, `sortgrid.par`
//! (sections 2.6-2.10), and writing `.ori`/`.addpar`
//! (4.1, 4.2) atomically with a backup of the previous files.

use std::path::{Path, PathBuf};

use super::atomic::write_atomic_with_backup;
use super::tokens::{read_text, Tokens};
use crate::camera::{AddedPar, Calibration};
use crate::error::{Error, Result};
use crate::vec3::Vec3;

/// One point of the calibration body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalPoint {
    /// The id column of the file (liboptv ignores it: points are identified by row).
    pub id: i32,
    /// Position, world mm.
    pub pos: Vec3,
}

/// Parses a calibration body file: lines `id X Y Z` (mm). liboptv stops at the first line
/// that does not parse; here a malformed non-empty line is an error naming it.
pub fn parse_calblock(path: &Path, text: &str) -> Result<Vec<CalPoint>> {
    let mut pts = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let mut t = Tokens::new(path, line);
        let fix_line = |e: Error| match e {
            Error::Parse {
                path,
                expected,
                found,
                ..
            } => Error::Parse {
                path,
                line: ln + 1,
                expected,
                found,
            },
            e => e,
        };
        let id = t.next_i32("point id (integer)").map_err(fix_line)?;
        let x = t.next_f64("X (mm)").map_err(fix_line)?;
        let y = t.next_f64("Y (mm)").map_err(fix_line)?;
        let z = t.next_f64("Z (mm)").map_err(fix_line)?;
        pts.push(CalPoint { id, pos: [x, y, z] });
    }
    if pts.is_empty() {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line: 1,
            expected: "calibration points `id X Y Z`".into(),
            found: "an empty file".into(),
        });
    }
    Ok(pts)
}

/// Reads a calibration body file.
pub fn read_calblock(path: &Path) -> Result<Vec<CalPoint>> {
    parse_calblock(path, &read_text(path)?)
}

/// `cal_ori.par`: the calibration body file, then per camera the calibration image and the
/// `.ori` it writes, then `tiff_flag`, `pair_flag`, `chfield`.
#[derive(Debug, Clone, PartialEq)]
pub struct CalOriParams {
    /// Calibration body file (relative to the experiment folder).
    pub fixp_name: String,
    /// Calibration image per camera.
    pub img_names: Vec<String>,
    /// `.ori` file per camera (the `.addpar` replaces "ori" by "addpar", as PyPTV).
    pub ori_names: Vec<String>,
    /// TIFF flag (unused).
    pub tiff_flag: bool,
    /// Pair flag (unused).
    pub pair_flag: bool,
    /// Interlace code (unused by calibration).
    pub chfield: i32,
}

impl CalOriParams {
    /// The `.addpar` name of camera `cam`: PyPTV's rule, "ori" replaced by "addpar" in the
    /// `.ori` name's extension.
    pub fn addpar_name(&self, cam: usize) -> String {
        let o = &self.ori_names[cam];
        match o.strip_suffix(".ori") {
            Some(stem) => format!("{stem}.addpar"),
            None => o.replace("ori", "addpar"),
        }
    }
}

/// Parses `cal_ori.par`.
pub fn parse_cal_ori_par(path: &Path, text: &str, num_cams: usize) -> Result<CalOriParams> {
    let mut t = Tokens::new(path, text);
    let fixp_name = t.next_str("calibration body file name")?.to_string();
    let mut img_names = Vec::new();
    let mut ori_names = Vec::new();
    for cam in 1..=num_cams {
        img_names.push(
            t.next_str(&format!("calibration image of camera {cam}"))?
                .to_string(),
        );
        ori_names.push(
            t.next_str(&format!(".ori file of camera {cam}"))?
                .to_string(),
        );
    }
    Ok(CalOriParams {
        fixp_name,
        img_names,
        ori_names,
        tiff_flag: t.next_flag("tiff_flag (0/1)")?,
        pair_flag: t.next_flag("pair_flag (0/1)")?,
        chfield: t.next_i32("chfield (0, 1 or 2)")?,
    })
}

/// Reads `cal_ori.par`.
pub fn read_cal_ori_par(path: &Path, num_cams: usize) -> Result<CalOriParams> {
    parse_cal_ori_par(path, &read_text(path)?, num_cams)
}

/// Parses `man_ori.par`: 4 one-based calibration-body row numbers per camera.
pub fn parse_man_ori_par(path: &Path, text: &str, num_cams: usize) -> Result<Vec<[usize; 4]>> {
    let mut t = Tokens::new(path, text);
    let mut out = Vec::with_capacity(num_cams);
    for cam in 1..=num_cams {
        let mut nr = [0usize; 4];
        for (k, v) in nr.iter_mut().enumerate() {
            let line = t.line();
            *v = t.next_usize(&format!(
                "row number of manual point {} of camera {cam}",
                k + 1
            ))?;
            if *v == 0 {
                return Err(Error::Parse {
                    path: path.to_path_buf(),
                    line,
                    expected: "a 1-based row number of the calibration body".into(),
                    found: "0".into(),
                });
            }
        }
        out.push(nr);
    }
    Ok(out)
}

/// Parses `man_ori.dat`: 4 pixel positions `x y` per camera, in `man_ori.par` order.
pub fn parse_man_ori_dat(path: &Path, text: &str, num_cams: usize) -> Result<Vec<[(f64, f64); 4]>> {
    let mut t = Tokens::new(path, text);
    let mut out = Vec::with_capacity(num_cams);
    for cam in 1..=num_cams {
        let mut p = [(0.0, 0.0); 4];
        for (k, v) in p.iter_mut().enumerate() {
            let x = t.next_f64(&format!(
                "x (pixels) of manual point {} of camera {cam}",
                k + 1
            ))?;
            let y = t.next_f64(&format!(
                "y (pixels) of manual point {} of camera {cam}",
                k + 1
            ))?;
            *v = (x, y);
        }
        out.push(p);
    }
    Ok(out)
}

/// liboptv's `read_man_ori_fix` on parsed data: the calibration-body points of the given
/// 1-based row numbers (matched by row position, not by the id column).
pub fn man_ori_fix(calblock: &[CalPoint], rows: &[usize; 4]) -> Result<[Vec3; 4]> {
    let mut out = [[0.0; 3]; 4];
    for (o, &r) in out.iter_mut().zip(rows) {
        *o = calblock
            .get(r.wrapping_sub(1))
            .ok_or_else(|| {
                Error::invalid(
                    "man_ori.par",
                    format!(
                        "row {r} does not exist in the calibration body ({} points)",
                        calblock.len()
                    ),
                )
            })?
            .pos;
    }
    Ok(out)
}

/// Reads `sortgrid.par`: the search radius in pixels (a positive integer).
pub fn read_sortgrid_par(path: &Path) -> Result<f64> {
    let text = read_text(path)?;
    let mut t = Tokens::new(path, &text);
    let line = t.line();
    let r = t.next_i64("search radius (pixels, integer)")?;
    if r <= 0 {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line,
            expected: "a positive search radius (pixels)".into(),
            found: r.to_string(),
        });
    }
    Ok(r as f64)
}

/// The `.ori` text exactly as liboptv's `write_ori` formats it.
pub fn format_ori(cal: &Calibration) -> String {
    let e = &cal.ext;
    let mut s = format!(
        "{:11.8} {:11.8} {:11.8}\n    {:10.8}  {:10.8}  {:10.8}\n\n",
        e.x0, e.y0, e.z0, e.omega, e.phi, e.kappa
    );
    for row in &e.dm {
        s += &format!("    {:10.7} {:10.7} {:10.7}\n", row[0], row[1], row[2]);
    }
    s += &format!(
        "\n    {:8.4} {:8.4}\n    {:8.4}\n",
        cal.int.xh, cal.int.yh, cal.int.cc
    );
    s += &format!(
        "\n    {:20.15} {:20.15}  {:20.15}\n",
        cal.glass[0], cal.glass[1], cal.glass[2]
    );
    s
}

/// The `.addpar` text as liboptv writes it (7 values `%.8f`, no trailing newline).
pub fn format_addpar(a: &AddedPar) -> String {
    format!(
        "{:.8} {:.8} {:.8} {:.8} {:.8} {:.8} {:.8}",
        a.k1, a.k2, a.k3, a.p1, a.p2, a.scx, a.she
    )
}

/// The backup name of `path`: `path` + `.bck` (PyPTV's convention, as
/// [`super::atomic::write_atomic_with_backup`] makes it).
pub fn backup_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".bck");
    PathBuf::from(s)
}

/// Writes a calibration's `.ori` and `.addpar`. Existing files are first copied to their
/// [`backup_path`]; each file is written atomically. Returns the backups made.
pub fn write_calibration(cal: &Calibration, ori: &Path, addpar: &Path) -> Result<Vec<PathBuf>> {
    let backups = [ori, addpar]
        .iter()
        .filter(|p| p.exists())
        .map(|p| backup_path(p))
        .collect();
    write_atomic_with_backup(ori, format_ori(cal).as_bytes())?;
    write_atomic_with_backup(addpar, format_addpar(&cal.added).as_bytes())?;
    Ok(backups)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Exterior, Interior};
    use crate::formats::ori::{parse_addpar, parse_ori};

    /// The example of spec section 4.1 (py_bind/test/testing_fodder/calibration/cam1.tif.ori),
    /// byte for byte as liboptv writes it.
    const ORI_EXAMPLE: &str = "105.26320000 102.74580000 403.88220000\n    -0.23832910  0.24428100  0.05525770\n\n     0.9688305 -0.0535899  0.2418587\n    -0.0033422  0.9734041  0.2290704\n    -0.2477021 -0.2227388  0.9428845\n\n     -2.4742   3.2567\n    100.0000\n\n       0.000100000000000    0.000010000000000   150.000000000000000\n";

    #[test]
    fn ori_round_trip_is_byte_exact() {
        let (ext, int, glass) = parse_ori(Path::new("cam1.tif.ori"), ORI_EXAMPLE).unwrap();
        let cal = Calibration::new(ext, int, glass, AddedPar::default()).unwrap();
        assert_eq!(format_ori(&cal), ORI_EXAMPLE);
        let a = AddedPar {
            k1: 1e-3,
            scx: 1.0016,
            she: -0.0008,
            ..AddedPar::default()
        };
        let t = format_addpar(&a);
        assert_eq!(
            t,
            "0.00100000 0.00000000 0.00000000 0.00000000 0.00000000 1.00160000 -0.00080000"
        );
        assert_eq!(parse_addpar(Path::new("a"), &t).unwrap(), a);
    }

    #[test]
    fn calblock_errors_name_line() {
        let p = Path::new("cal/target.txt");
        let pts = parse_calblock(p, "1 -40 -25 8\r\n2 -40 -15 0\n\n").unwrap();
        assert_eq!(pts.len(), 2);
        assert_eq!(pts[1].pos, [-40.0, -15.0, 0.0]);
        let e = parse_calblock(p, "1 0 0 0\n2 0 x 0\n")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "cal/target.txt:2: expected Y (mm) (a finite number), found \"x\""
        );
        assert!(parse_calblock(p, "\n").is_err());
    }

    #[test]
    fn man_ori_rows_by_position() {
        let cb: Vec<CalPoint> = (0..5)
            .map(|i| CalPoint {
                id: 100 + i,
                pos: [i as f64, 0.0, 0.0],
            })
            .collect();
        let f = man_ori_fix(&cb, &[1, 2, 4, 5]).unwrap();
        assert_eq!(f[2], [3.0, 0.0, 0.0]);
        assert!(man_ori_fix(&cb, &[1, 2, 4, 6]).is_err());
        let m = parse_man_ori_par(Path::new("m"), "1 2\n3 4\n5 6 7 8\n", 2).unwrap();
        assert_eq!(m[1], [5, 6, 7, 8]);
        let e = parse_man_ori_par(Path::new("m"), "1 2 3\n", 1).unwrap_err();
        assert!(e
            .to_string()
            .starts_with("m:2: expected row number of manual point 4"));
    }

    #[test]
    fn atomic_write_with_backup() {
        let d = tempfile::tempdir().unwrap();
        let ori = d.path().join("cam1.tif.ori");
        let add = d.path().join("cam1.tif.addpar");
        std::fs::write(&ori, "old").unwrap();
        let cal = Calibration::new(
            Exterior::new([1.0, 2.0, 3.0], 0.1, 0.2, 0.3),
            Interior {
                xh: 0.0,
                yh: 0.0,
                cc: 50.0,
            },
            [0.0, 0.0, 10.0],
            AddedPar::default(),
        )
        .unwrap();
        let b = write_calibration(&cal, &ori, &add).unwrap();
        assert_eq!(b, vec![backup_path(&ori)]);
        assert_eq!(std::fs::read_to_string(backup_path(&ori)).unwrap(), "old");
        let (ext, _, _) = parse_ori(&ori, &std::fs::read_to_string(&ori).unwrap()).unwrap();
        assert_eq!(ext.x0, 1.0);
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 3);
    }
}
