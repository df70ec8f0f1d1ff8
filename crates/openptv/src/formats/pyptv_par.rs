//! The parameter files that only PyPTV (and its calibration GUI) reads: `cal_ori.par`,
//! `man_ori.par`, `man_ori.dat`, `sortgrid.par`, `dumbbell.par`, `shaking.par`,
//! `examine.par`, `multi_planes.par`, `unsharp_mask.par`, `pft_version.par` and the
//! `masking.json` of PyPTV <= 0.3 (liboptv spec §2.6-2.17, PyPTV spec §1.15).
//!
//! Each file has a plain struct, a `parse_*`/`read_*` reader and a `format_*`/`write_*`
//! writer; a written file reads back to the same values. Values a legacy file cannot hold
//! (PyPTV 0.4 YAML-only keys such as `unsharp_mask.flag`) are fields with PyPTV's defaults;
//! [`super::parameter_set`] keeps them in a side file.

use std::path::Path;

use super::atomic::write_atomic;
use super::par::{flag, lines};
use super::tokens::{read_text, Tokens};
use crate::error::{Error, Result};

/// Number of tokens of a text (for files whose length depends on the camera count).
fn count_tokens(text: &str) -> usize {
    text.split_ascii_whitespace().count()
}

/// `cal_ori.par`: calibration body and per-camera calibration image / `.ori` names.
#[derive(Debug, Clone, PartialEq)]
pub struct CalOriParams {
    /// Calibration body file (`id X Y Z` lines, mm).
    pub fixp_name: String,
    /// Per camera slot: calibration image (`---` = none). PyPTV keeps 4 slots even with
    /// fewer cameras, so this may be longer than `num_cams`.
    pub img_cal_name: Vec<String>,
    /// Per camera slot: `.ori` file the calibration writes.
    pub img_ori: Vec<String>,
    /// "Images have headers" (unused).
    pub tiff_flag: bool,
    /// Pair flag (unused).
    pub pair_flag: bool,
    /// Interlace code (unused).
    pub chfield: i32,
    /// PyPTV 0.4 YAML only: split the calibration image into 4 views (default false).
    pub cal_splitter: bool,
}

/// Parses `cal_ori.par`: fixp name, (image, ori) pairs, tiff flag, pair flag, chfield. The
/// number of pairs follows from the number of values (PyPTV writes 4 even for 2 cameras).
pub fn parse_cal_ori_par(path: &Path, text: &str) -> Result<CalOriParams> {
    let n = count_tokens(text);
    let mut t = Tokens::new(path, text);
    if n < 6 || (n - 4) % 2 != 0 {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line: 1,
            expected: "a calibration body name, one (image, .ori) name pair per camera, \
                       tiff_flag, pair_flag, chfield"
                .into(),
            found: format!("{n} values"),
        });
    }
    let fixp_name = t.next_str("calibration body file name")?.to_string();
    let mut img_cal_name = Vec::new();
    let mut img_ori = Vec::new();
    for cam in 1..=(n - 4) / 2 {
        img_cal_name.push(
            t.next_str(&format!("calibration image of camera {cam}"))?
                .to_string(),
        );
        img_ori.push(
            t.next_str(&format!(".ori name of camera {cam}"))?
                .to_string(),
        );
    }
    Ok(CalOriParams {
        fixp_name,
        img_cal_name,
        img_ori,
        tiff_flag: t.next_flag("tiff_flag (0/1)")?,
        pair_flag: t.next_flag("pair_flag (0/1)")?,
        chfield: t.next_i32("chfield (0, 1 or 2)")?,
        cal_splitter: false,
    })
}

/// Reads `cal_ori.par`.
pub fn read_cal_ori_par(path: &Path) -> Result<CalOriParams> {
    parse_cal_ori_par(path, &read_text(path)?)
}

/// `cal_ori.par` text (`cal_splitter` has no place in the file).
pub fn format_cal_ori_par(c: &CalOriParams) -> String {
    let mut v = vec![c.fixp_name.clone()];
    for (img, ori) in c.img_cal_name.iter().zip(&c.img_ori) {
        v.push(img.clone());
        v.push(ori.clone());
    }
    v.push(flag(c.tiff_flag).to_string());
    v.push(flag(c.pair_flag).to_string());
    v.push(c.chfield.to_string());
    lines(v)
}

/// Writes `cal_ori.par` atomically.
pub fn write_cal_ori_par(path: &Path, c: &CalOriParams) -> Result<()> {
    if c.img_cal_name.len() != c.img_ori.len() {
        return Err(Error::invalid(
            "cal_ori",
            "as many .ori names as calibration images are required",
        ));
    }
    write_atomic(path, format_cal_ori_par(c).as_bytes())
}

/// `man_ori.par`: per camera the 1-based row numbers (in the calibration body file) of the
/// 4 points clicked for the raw orientation, flat (4 per camera slot; PyPTV writes 16).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ManOriParams {
    /// Row numbers, 4 per camera slot.
    pub nr: Vec<i32>,
}

/// Parses `man_ori.par` (a multiple of 4 integers).
pub fn parse_man_ori_par(path: &Path, text: &str) -> Result<ManOriParams> {
    let n = count_tokens(text);
    let mut t = Tokens::new(path, text);
    if n == 0 || n % 4 != 0 {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line: 1,
            expected: "4 point numbers per camera".into(),
            found: format!("{n} values"),
        });
    }
    let mut nr = Vec::with_capacity(n);
    for i in 0..n {
        nr.push(t.next_i32(&format!(
            "point number {} of camera {}",
            i % 4 + 1,
            i / 4 + 1
        ))?);
    }
    Ok(ManOriParams { nr })
}

/// Reads `man_ori.par`.
pub fn read_man_ori_par(path: &Path) -> Result<ManOriParams> {
    parse_man_ori_par(path, &read_text(path)?)
}

/// `man_ori.par` text.
pub fn format_man_ori_par(m: &ManOriParams) -> String {
    lines(&m.nr)
}

/// Writes `man_ori.par` atomically.
pub fn write_man_ori_par(path: &Path, m: &ManOriParams) -> Result<()> {
    write_atomic(path, format_man_ori_par(m).as_bytes())
}

/// `man_ori.dat`: per camera the pixel positions `[x, y]` of the 4 clicked points
/// (PyPTV 0.4 YAML: `man_ori_coordinates`).
#[derive(Debug, Clone, PartialEq)]
pub struct ManOriCoordinates {
    /// Per camera: 4 points `[x, y]`, pixels.
    pub cameras: Vec<[[f64; 2]; 4]>,
}

/// Parses `man_ori.dat` (lines `x y`, 4 per camera).
pub fn parse_man_ori_dat(path: &Path, text: &str) -> Result<ManOriCoordinates> {
    let n = count_tokens(text);
    let mut t = Tokens::new(path, text);
    if n == 0 || n % 8 != 0 {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line: 1,
            expected: "4 lines \"x y\" (pixels) per camera".into(),
            found: format!("{n} values"),
        });
    }
    let mut cameras = Vec::new();
    for cam in 1..=n / 8 {
        let mut pts = [[0.0; 2]; 4];
        for (k, p) in pts.iter_mut().enumerate() {
            p[0] = t.next_f64(&format!("x of point {} of camera {cam} (pixel)", k + 1))?;
            p[1] = t.next_f64(&format!("y of point {} of camera {cam} (pixel)", k + 1))?;
        }
        cameras.push(pts);
    }
    Ok(ManOriCoordinates { cameras })
}

/// Reads `man_ori.dat`.
pub fn read_man_ori_dat(path: &Path) -> Result<ManOriCoordinates> {
    parse_man_ori_dat(path, &read_text(path)?)
}

/// `man_ori.dat` text (`x y` a line).
pub fn format_man_ori_dat(m: &ManOriCoordinates) -> String {
    let mut s = String::new();
    for cam in &m.cameras {
        for p in cam {
            s.push_str(&format!("{} {}\n", p[0], p[1]));
        }
    }
    s
}

/// Writes `man_ori.dat` atomically.
pub fn write_man_ori_dat(path: &Path, m: &ManOriCoordinates) -> Result<()> {
    write_atomic(path, format_man_ori_dat(m).as_bytes())
}

/// `sortgrid.par`: search radius (pixels) matching projected calibration points to targets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SortgridParams {
    /// Search radius, pixels.
    pub radius: i32,
}

/// Parses `sortgrid.par`.
pub fn parse_sortgrid_par(path: &Path, text: &str) -> Result<SortgridParams> {
    Ok(SortgridParams {
        radius: Tokens::new(path, text).next_i32("radius (pixels)")?,
    })
}

/// Reads `sortgrid.par`.
pub fn read_sortgrid_par(path: &Path) -> Result<SortgridParams> {
    parse_sortgrid_par(path, &read_text(path)?)
}

/// `sortgrid.par` text.
pub fn format_sortgrid_par(s: &SortgridParams) -> String {
    lines([s.radius])
}

/// Writes `sortgrid.par` atomically.
pub fn write_sortgrid_par(path: &Path, s: &SortgridParams) -> Result<()> {
    write_atomic(path, format_sortgrid_par(s).as_bytes())
}

/// `dumbbell.par`: dumbbell calibration settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DumbbellParams {
    /// Accepted length error, mm.
    pub eps: f64,
    /// True dumbbell length, mm.
    pub scale: f64,
    /// Gradient step factor (legacy, unused).
    pub gradient_descent: f64,
    /// Weight of the length residual.
    pub penalty_weight: f64,
    /// Frame stride.
    pub step: i32,
    /// Iterations (legacy, unused).
    pub niter: i32,
    /// PyPTV 0.4 YAML only: 1-based camera held fixed, 0 = automatic (optional key).
    pub fixed_camera: Option<i32>,
}

/// Parses `dumbbell.par` (eps, scale, gradient, penalty, step, niter).
pub fn parse_dumbbell_par(path: &Path, text: &str) -> Result<DumbbellParams> {
    let mut t = Tokens::new(path, text);
    Ok(DumbbellParams {
        eps: t.next_f64("dumbbell_eps (mm)")?,
        scale: t.next_f64("dumbbell_scale (dumbbell length, mm)")?,
        gradient_descent: t.next_f64("dumbbell_gradient_descent")?,
        penalty_weight: t.next_f64("dumbbell_penalty_weight")?,
        step: t.next_i32("dumbbell_step (frames)")?,
        niter: t.next_i32("dumbbell_niter (iterations)")?,
        fixed_camera: None,
    })
}

/// Reads `dumbbell.par`.
pub fn read_dumbbell_par(path: &Path) -> Result<DumbbellParams> {
    parse_dumbbell_par(path, &read_text(path)?)
}

/// `dumbbell.par` text (`fixed_camera` has no place in the file).
pub fn format_dumbbell_par(d: &DumbbellParams) -> String {
    let mut s = lines([d.eps, d.scale, d.gradient_descent, d.penalty_weight]);
    s.push_str(&lines([d.step, d.niter]));
    s
}

/// Writes `dumbbell.par` atomically.
pub fn write_dumbbell_par(path: &Path, d: &DumbbellParams) -> Result<()> {
    write_atomic(path, format_dumbbell_par(d).as_bytes())
}

/// `shaking.par`: frames and limits of the calibration refinement from tracked particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShakingParams {
    /// First frame used.
    pub first_frame: i32,
    /// Last frame used.
    pub last_frame: i32,
    /// Maximum number of points (unused by PyPTV).
    pub max_num_points: i32,
    /// Maximum number of frames (unused by PyPTV).
    pub max_num_frames: i32,
}

/// Parses `shaking.par` (first, last, max points, max frames).
pub fn parse_shaking_par(path: &Path, text: &str) -> Result<ShakingParams> {
    let mut t = Tokens::new(path, text);
    Ok(ShakingParams {
        first_frame: t.next_i32("shaking_first_frame")?,
        last_frame: t.next_i32("shaking_last_frame")?,
        max_num_points: t.next_i32("shaking_max_num_points")?,
        max_num_frames: t.next_i32("shaking_max_num_frames")?,
    })
}

/// Reads `shaking.par`.
pub fn read_shaking_par(path: &Path) -> Result<ShakingParams> {
    parse_shaking_par(path, &read_text(path)?)
}

/// `shaking.par` text.
pub fn format_shaking_par(s: &ShakingParams) -> String {
    lines([
        s.first_frame,
        s.last_frame,
        s.max_num_points,
        s.max_num_frames,
    ])
}

/// Writes `shaking.par` atomically.
pub fn write_shaking_par(path: &Path, s: &ShakingParams) -> Result<()> {
    write_atomic(path, format_shaking_par(s).as_bytes())
}

/// `examine.par`: multi-plane calibration flags.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExamineParams {
    /// Save `.crd`/`.fix` point sets after orientation.
    pub examine_flag: bool,
    /// Combine multi-plane calibrations.
    pub combine_flag: bool,
}

/// Parses `examine.par` (Examine_Flag, Combine_Flag).
pub fn parse_examine_par(path: &Path, text: &str) -> Result<ExamineParams> {
    let mut t = Tokens::new(path, text);
    Ok(ExamineParams {
        examine_flag: t.next_flag("Examine_Flag (0/1)")?,
        combine_flag: t.next_flag("Combine_Flag (0/1)")?,
    })
}

/// Reads `examine.par`.
pub fn read_examine_par(path: &Path) -> Result<ExamineParams> {
    parse_examine_par(path, &read_text(path)?)
}

/// `examine.par` text.
pub fn format_examine_par(e: &ExamineParams) -> String {
    lines([flag(e.examine_flag), flag(e.combine_flag)])
}

/// Writes `examine.par` atomically.
pub fn write_examine_par(path: &Path, e: &ExamineParams) -> Result<()> {
    write_atomic(path, format_examine_par(e).as_bytes())
}

/// `multi_planes.par`: base names of the calibration-plane point sets.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MultiPlanesParams {
    /// One base name per plane (`<name><cam>.tif.fix` / `.crd`).
    pub plane_name: Vec<String>,
}

/// Parses `multi_planes.par` (count, then that many names).
pub fn parse_multi_planes_par(path: &Path, text: &str) -> Result<MultiPlanesParams> {
    let mut t = Tokens::new(path, text);
    let n = t.next_usize("n_planes (number of planes)")?;
    let mut plane_name = Vec::with_capacity(n.min(1000));
    for k in 1..=n {
        plane_name.push(t.next_str(&format!("name of plane {k}"))?.to_string());
    }
    Ok(MultiPlanesParams { plane_name })
}

/// Reads `multi_planes.par`.
pub fn read_multi_planes_par(path: &Path) -> Result<MultiPlanesParams> {
    parse_multi_planes_par(path, &read_text(path)?)
}

/// `multi_planes.par` text.
pub fn format_multi_planes_par(m: &MultiPlanesParams) -> String {
    let mut s = lines([m.plane_name.len()]);
    s.push_str(&lines(&m.plane_name));
    s
}

/// Writes `multi_planes.par` atomically.
pub fn write_multi_planes_par(path: &Path, m: &MultiPlanesParams) -> Result<()> {
    write_atomic(path, format_multi_planes_par(m).as_bytes())
}

/// `unsharp_mask.par`: unsharp-mask pre-filter (unused by PyPTV's processing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnsharpMaskParams {
    /// Mask size, pixels (the one value of the legacy file).
    pub size: i32,
    /// PyPTV 0.4 YAML only: filter on (default false).
    pub flag: bool,
    /// PyPTV 0.4 YAML only: strength (default 1.0).
    pub strength: f64,
}

impl UnsharpMaskParams {
    /// PyPTV's default `flag`.
    pub const DEFAULT_FLAG: bool = false;
    /// PyPTV's default `strength`.
    pub const DEFAULT_STRENGTH: f64 = 1.0;
}

/// Parses `unsharp_mask.par` (one integer: the size).
pub fn parse_unsharp_mask_par(path: &Path, text: &str) -> Result<UnsharpMaskParams> {
    Ok(UnsharpMaskParams {
        size: Tokens::new(path, text).next_i32("unsharp mask size (pixels)")?,
        flag: UnsharpMaskParams::DEFAULT_FLAG,
        strength: UnsharpMaskParams::DEFAULT_STRENGTH,
    })
}

/// Reads `unsharp_mask.par`.
pub fn read_unsharp_mask_par(path: &Path) -> Result<UnsharpMaskParams> {
    parse_unsharp_mask_par(path, &read_text(path)?)
}

/// `unsharp_mask.par` text (the size only).
pub fn format_unsharp_mask_par(u: &UnsharpMaskParams) -> String {
    lines([u.size])
}

/// Writes `unsharp_mask.par` atomically.
pub fn write_unsharp_mask_par(path: &Path, u: &UnsharpMaskParams) -> Result<()> {
    write_atomic(path, format_unsharp_mask_par(u).as_bytes())
}

/// `pft_version.par`: where the sequence gets its targets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PftVersionParams {
    /// 0: detect targets in the images; 1: read existing `_targets` files.
    pub existing_target: i32,
}

/// Parses `pft_version.par`.
pub fn parse_pft_version_par(path: &Path, text: &str) -> Result<PftVersionParams> {
    Ok(PftVersionParams {
        existing_target: Tokens::new(path, text).next_i32("Existing_Target (0/1)")?,
    })
}

/// Reads `pft_version.par`.
pub fn read_pft_version_par(path: &Path) -> Result<PftVersionParams> {
    parse_pft_version_par(path, &read_text(path)?)
}

/// `pft_version.par` text.
pub fn format_pft_version_par(p: &PftVersionParams) -> String {
    lines([p.existing_target])
}

/// Writes `pft_version.par` atomically.
pub fn write_pft_version_par(path: &Path, p: &PftVersionParams) -> Result<()> {
    write_atomic(path, format_pft_version_par(p).as_bytes())
}

/// `masking.json` (PyPTV <= 0.3; YAML `masking:`): background subtraction before highpass.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaskingParams {
    /// Subtract a background image.
    pub mask_flag: bool,
    /// Background image name pattern.
    pub mask_base_name: String,
}

/// Parses `masking.json`.
pub fn parse_masking_json(path: &Path, text: &str) -> Result<MaskingParams> {
    serde_json::from_str(text).map_err(|e| Error::Parse {
        path: path.to_path_buf(),
        line: e.line().max(1),
        expected: "a JSON object {\"mask_flag\": bool, \"mask_base_name\": string}".into(),
        found: e.to_string(),
    })
}

/// Reads `masking.json`.
pub fn read_masking_json(path: &Path) -> Result<MaskingParams> {
    parse_masking_json(path, &read_text(path)?)
}

/// `masking.json` text.
pub fn format_masking_json(m: &MaskingParams) -> String {
    let mut s = serde_json::to_string(m).expect("MaskingParams serialises");
    s.push('\n');
    s
}

/// Writes `masking.json` atomically.
pub fn write_masking_json(path: &Path, m: &MaskingParams) -> Result<()> {
    write_atomic(path, format_masking_json(m).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("x.par")
    }

    #[test]
    fn cal_ori_pairs_follow_the_value_count() {
        // test_cavity's file (4 cameras) and c_tests/track's (4 slots with ptv.par's 2 cameras).
        let text = "cal/target.txt\ncal/cam1.tif\ncal/cam1.tif.ori\ncal/cam2.tif\n\
                    cal/cam2.tif.ori\n1\n0\n0\n";
        let c = parse_cal_ori_par(p(), text).unwrap();
        assert_eq!(c.img_ori, ["cal/cam1.tif.ori", "cal/cam2.tif.ori"]);
        assert!(c.tiff_flag && !c.pair_flag);
        assert_eq!(format_cal_ori_par(&c), text);
        let e = parse_cal_ori_par(p(), "a b c d 1 0 0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("one (image, .ori) name pair per camera"), "{e}");
    }

    #[test]
    fn man_ori_and_dat() {
        let m = parse_man_ori_par(p(), "3\n5\n72\n73\n1\n5\n71\n73\n").unwrap();
        assert_eq!(m.nr.len(), 8);
        assert_eq!(parse_man_ori_par(p(), &format_man_ori_par(&m)).unwrap(), m);
        assert!(parse_man_ori_par(p(), "1 2 3").is_err());
        let text = "1009.000000 608.000000\r\n979.5 335\r\n246 620\r\n235 344\r\n";
        let d = parse_man_ori_dat(p(), text).unwrap();
        assert_eq!(d.cameras[0][1], [979.5, 335.0]);
        assert_eq!(parse_man_ori_dat(p(), &format_man_ori_dat(&d)).unwrap(), d);
        let e = parse_man_ori_dat(p(), "1 2\n3 4\n5 6\n7 x\n").unwrap_err();
        assert!(
            e.to_string().starts_with("x.par:4: expected y of point 4"),
            "{e}"
        );
    }

    #[test]
    fn small_files_round_trip() {
        let d =
            parse_dumbbell_par(p(), "3.000000\n25.000000\n0.050000\n1.000000\n1\n500\n").unwrap();
        assert_eq!((d.scale, d.niter), (25.0, 500));
        assert_eq!(format_dumbbell_par(&d), "3\n25\n0.05\n1\n1\n500\n");
        let s = parse_shaking_par(p(), "10000 10004 10 5").unwrap();
        assert_eq!(parse_shaking_par(p(), &format_shaking_par(&s)).unwrap(), s);
        let e = parse_examine_par(p(), "0\n1\n").unwrap();
        assert!(e.combine_flag && !e.examine_flag);
        assert_eq!(format_examine_par(&e), "0\n1\n");
        let m = parse_multi_planes_par(p(), "3\r\nimg/a\r\nimg/b\r\nimg/c").unwrap();
        assert_eq!(format_multi_planes_par(&m), "3\nimg/a\nimg/b\nimg/c\n");
        let e = parse_multi_planes_par(p(), "3\nimg/a\n")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "x.par:3: expected name of plane 2, found end of file");
        assert_eq!(parse_unsharp_mask_par(p(), "12").unwrap().size, 12);
        assert_eq!(parse_sortgrid_par(p(), "20").unwrap().radius, 20);
        assert_eq!(
            parse_pft_version_par(p(), "1\n").unwrap().existing_target,
            1
        );
    }

    #[test]
    fn masking_json() {
        let m =
            parse_masking_json(p(), r#"{"mask_flag": false, "mask_base_name": "---"}"#).unwrap();
        assert_eq!(m.mask_base_name, "---");
        assert_eq!(
            parse_masking_json(p(), &format_masking_json(&m)).unwrap(),
            m
        );
        let e = parse_masking_json(p(), r#"{"mask_flag": false, "mask": "x"}"#).unwrap_err();
        assert!(e.to_string().contains("unknown field `mask`"), "{e}");
    }
}
