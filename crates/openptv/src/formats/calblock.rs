//! Calibration input files: the calibration body ("calblock",
//! spec section 4.3), `cal_ori.par`, `man_ori.par`, `man_ori.dat`, `sortgrid.par`
//! (sections 2.6-2.10). Writing `.ori`/`.addpar` lives in [`super::ori`].

use std::path::Path;

use super::tokens::{read_text, Tokens};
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

/// `dumbbell.par` (PyPTV): accepted length deviation (mm), dumbbell length (mm), gradient
/// step factor, penalty weight, frame stride, iterations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DumbbellPar {
    /// Frames whose reconstructed length deviates more than this (mm) are dropped.
    pub eps: f64,
    /// Dumbbell length, mm.
    pub scale: f64,
    /// Gradient-descent step factor (PyPTV legacy; unused here).
    pub gradient_descent: f64,
    /// Weight of the length term (PyPTV legacy; unused here).
    pub penalty_weight: f64,
    /// Frame stride.
    pub step: usize,
    /// Iterations.
    pub niter: usize,
}

/// Parses `dumbbell.par` (6 values).
pub fn parse_dumbbell_par(path: &Path, text: &str) -> Result<DumbbellPar> {
    let mut t = Tokens::new(path, text);
    let eps = t.next_f64("dumbbell_eps (accepted length deviation, mm)")?;
    let scale = t.next_f64("dumbbell_scale (dumbbell length, mm)")?;
    let gradient_descent = t.next_f64("dumbbell_gradient_descent")?;
    let penalty_weight = t.next_f64("dumbbell_penalty_weight")?;
    let line = t.line();
    let step = t.next_usize("dumbbell_step (frame stride, >= 1)")?;
    let niter = t.next_usize("dumbbell_niter (iterations)")?;
    if step == 0 || scale <= 0.0 {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line,
            expected: "a positive dumbbell length and frame stride".into(),
            found: format!("length {scale}, stride {step}"),
        });
    }
    Ok(DumbbellPar {
        eps,
        scale,
        gradient_descent,
        penalty_weight,
        step,
        niter,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dumbbell_par_of_test_cavity() {
        let d = parse_dumbbell_par(
            Path::new("dumbbell.par"),
            "3.000000\n25.000000\n0.050000\n1.000000\n1\n500\n",
        )
        .unwrap();
        assert_eq!((d.eps, d.scale, d.step, d.niter), (3.0, 25.0, 1, 500));
        assert!(parse_dumbbell_par(Path::new("d"), "3\n25\n0.05\n1\n0\n5\n").is_err());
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
}
