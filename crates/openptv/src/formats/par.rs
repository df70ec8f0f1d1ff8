//! Readers and writers of liboptv's `parameters/*.par` files.
//!
//! Values are whitespace separated (one per line by convention); trailing extra values are
//! ignored, as liboptv's `fscanf` readers ignore them. Unlike liboptv, a missing, malformed or
//! non-finite value is an error naming the file, the line and the expected field.
//!
//! Writers (`format_*` give the text, `write_*` write it atomically) put one value a line,
//! numbers in Rust's shortest round-trip form (`6`, `0.012`), so reading a written file gives
//! back exactly the same values. The files only PyPTV reads (`cal_ori.par`, `man_ori.par`,
//! `dumbbell.par`, ...) live in [`super::pyptv_par`] and are re-exported here.

use std::path::Path;

pub use super::pyptv_par::*;

use super::atomic::write_atomic;
use super::tokens::{read_text, Tokens};
use crate::error::{Error, Result};
use crate::params::{
    Chfield, ControlParams, MultimediaParams, OrientParams, SequenceParams, TargetParams,
    TrackParams, VolumeParams,
};

/// Parses `ptv.par` content (`1 + 2*num_cams + 12` values).
pub fn parse_control_par(path: &Path, text: &str) -> Result<ControlParams> {
    let mut t = Tokens::new(path, text);
    let num_cams = t.next_usize("num_cams (number of cameras)")?;
    if num_cams == 0 {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line: 1,
            expected: "num_cams >= 1".into(),
            found: "0".into(),
        });
    }
    // Capacity bounded by the text: a huge num_cams must not allocate before it fails
    // (each camera takes two tokens, each at least 2 bytes with its separator).
    let mut img = Vec::with_capacity(num_cams.min(text.len() / 4));
    let mut cal = Vec::with_capacity(num_cams.min(text.len() / 4));
    for cam in 1..=num_cams {
        img.push(
            t.next_str(&format!("image name of camera {cam}"))?
                .to_string(),
        );
        cal.push(
            t.next_str(&format!("calibration base name of camera {cam}"))?
                .to_string(),
        );
    }
    let hp_flag = t.next_flag("hp_flag (0/1)")?;
    let all_cam_flag = t.next_flag("allCam_flag (0/1)")?;
    let tiff_flag = t.next_flag("tiff_flag (0/1)")?;
    let line = t.line();
    let imx = t.next_usize("imx (image width, pixels)")?;
    let imy = t.next_usize("imy (image height, pixels)")?;
    let pix_x = t.next_f64("pix_x (pixel pitch, mm)")?;
    let pix_y = t.next_f64("pix_y (pixel pitch, mm)")?;
    let chline = t.line();
    // liboptv reads any int and uses it as it is (see `Chfield::Other`); `openptv check`
    // reports a code other than 0, 1, 2.
    let code = t.next_i64("chfield (0, 1 or 2)")?;
    let chfield = Chfield::from_code(code).ok_or_else(|| Error::Parse {
        path: path.to_path_buf(),
        line: chline,
        expected: "chfield (a C int: 0, 1 or 2)".into(),
        found: code.to_string(),
    })?;
    let n1 = t.next_f64("n1 (refractive index, camera side)")?;
    let n2 = t.next_f64("n2 (refractive index, window)")?;
    let n3 = t.next_f64("n3 (refractive index, object side)")?;
    let d = t.next_f64("d (window thickness, mm)")?;
    let cpar = ControlParams {
        num_cams,
        img_base_names: img,
        cal_img_base_names: cal,
        hp_flag,
        all_cam_flag,
        tiff_flag,
        imx,
        imy,
        pix_x,
        pix_y,
        chfield,
        mm: MultimediaParams { n1, n2, n3, d },
    };
    cpar.validate().map_err(|e| Error::Parse {
        path: path.to_path_buf(),
        line,
        expected: "valid control parameters".into(),
        found: e.to_string(),
    })?;
    Ok(cpar)
}

/// Reads `ptv.par`.
pub fn read_control_par(path: &Path) -> Result<ControlParams> {
    parse_control_par(path, &read_text(path)?)
}

/// Parses `sequence.par` content: `num_cams` base names, then first and last frame.
pub fn parse_sequence_par(path: &Path, text: &str, num_cams: usize) -> Result<SequenceParams> {
    let mut t = Tokens::new(path, text);
    let mut names = Vec::with_capacity(num_cams.min(text.len() / 2));
    for cam in 1..=num_cams {
        names.push(
            t.next_str(&format!("image base name of camera {cam}"))?
                .to_string(),
        );
    }
    let first = t.next_i32("first frame number")?;
    let line = t.line();
    let last = t.next_i32("last frame number")?;
    if last < first {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line,
            expected: format!("last frame >= first frame ({first})"),
            found: last.to_string(),
        });
    }
    Ok(SequenceParams {
        img_base_names: names,
        first,
        last,
    })
}

/// Reads `sequence.par`.
pub fn read_sequence_par(path: &Path, num_cams: usize) -> Result<SequenceParams> {
    parse_sequence_par(path, &read_text(path)?, num_cams)
}

/// Parses `criteria.par` content (12 values).
pub fn parse_volume_par(path: &Path, text: &str) -> Result<VolumeParams> {
    let mut t = Tokens::new(path, text);
    let x0 = t.next_f64("X_lay[0] (mm)")?;
    let zmin0 = t.next_f64("Zmin_lay[0] (mm)")?;
    let zmax0 = t.next_f64("Zmax_lay[0] (mm)")?;
    let x1 = t.next_f64("X_lay[1] (mm)")?;
    let zmin1 = t.next_f64("Zmin_lay[1] (mm)")?;
    let zmax1 = t.next_f64("Zmax_lay[1] (mm)")?;
    let cnx = t.next_f64("cnx (min x-size ratio)")?;
    let cny = t.next_f64("cny (min y-size ratio)")?;
    let cn = t.next_f64("cn (min pixel-count ratio)")?;
    let csumg = t.next_f64("csumg (min grey-sum ratio)")?;
    let corrmin = t.next_f64("corrmin (min correlation)")?;
    let eps0 = t.next_f64("eps0 (epipolar band half-width, mm)")?;
    Ok(VolumeParams {
        x_lay: [x0, x1],
        zmin_lay: [zmin0, zmin1],
        zmax_lay: [zmax0, zmax1],
        cn,
        cnx,
        cny,
        csumg,
        eps0,
        corrmin,
    })
}

/// Reads `criteria.par`.
pub fn read_volume_par(path: &Path) -> Result<VolumeParams> {
    parse_volume_par(path, &read_text(path)?)
}

/// Parses `track.par` content (9 values; extra lines ignored).
pub fn parse_track_par(path: &Path, text: &str) -> Result<TrackParams> {
    let mut t = Tokens::new(path, text);
    Ok(TrackParams {
        dvxmin: t.next_f64("dvxmin (mm/frame)")?,
        dvxmax: t.next_f64("dvxmax (mm/frame)")?,
        dvymin: t.next_f64("dvymin (mm/frame)")?,
        dvymax: t.next_f64("dvymax (mm/frame)")?,
        dvzmin: t.next_f64("dvzmin (mm/frame)")?,
        dvzmax: t.next_f64("dvzmax (mm/frame)")?,
        dangle: t.next_f64("dangle (gon)")?,
        dacc: t.next_f64("dacc (mm/frame^2)")?,
        add: t.next_flag("add (0/1)")?,
    })
}

/// Reads `track.par`.
pub fn read_track_par(path: &Path) -> Result<TrackParams> {
    parse_track_par(path, &read_text(path)?)
}

/// Parses `targ_rec.par` / `detect_plate.par` content (13 integers).
pub fn parse_target_par(path: &Path, text: &str) -> Result<TargetParams> {
    let mut t = Tokens::new(path, text);
    let mut gvthres = Vec::with_capacity(4);
    for cam in 1..=4 {
        gvthres.push(t.next_i32(&format!("grey threshold of camera {cam}"))?);
    }
    Ok(TargetParams {
        gvthres,
        discont: t.next_i32("discont (max grey discontinuity)")?,
        nnmin: t.next_i32("nnmin (min pixel count)")?,
        nnmax: t.next_i32("nnmax (max pixel count)")?,
        nxmin: t.next_i32("nxmin (min x size, pixels)")?,
        nxmax: t.next_i32("nxmax (max x size, pixels)")?,
        nymin: t.next_i32("nymin (min y size, pixels)")?,
        nymax: t.next_i32("nymax (max y size, pixels)")?,
        sumg_min: t.next_i32("sumg_min (min grey sum)")?,
        cr_sz: t.next_i32("cr_sz (cross size)")?,
    })
}

/// Reads `targ_rec.par` or `detect_plate.par`.
pub fn read_target_par(path: &Path) -> Result<TargetParams> {
    parse_target_par(path, &read_text(path)?)
}

/// Parses `orient.par` content (12 integers).
pub fn parse_orient_par(path: &Path, text: &str) -> Result<OrientParams> {
    let mut t = Tokens::new(path, text);
    Ok(OrientParams {
        useflag: t.next_i32("useflag (0..3)")?,
        ccflag: t.next_flag("ccflag (0/1)")?,
        xhflag: t.next_flag("xhflag (0/1)")?,
        yhflag: t.next_flag("yhflag (0/1)")?,
        k1flag: t.next_flag("k1flag (0/1)")?,
        k2flag: t.next_flag("k2flag (0/1)")?,
        k3flag: t.next_flag("k3flag (0/1)")?,
        p1flag: t.next_flag("p1flag (0/1)")?,
        p2flag: t.next_flag("p2flag (0/1)")?,
        scxflag: t.next_flag("scxflag (0/1)")?,
        sheflag: t.next_flag("sheflag (0/1)")?,
        interfflag: t.next_flag("interfflag (0/1)")?,
    })
}

/// Reads `orient.par`.
pub fn read_orient_par(path: &Path) -> Result<OrientParams> {
    parse_orient_par(path, &read_text(path)?)
}

/// Reads a file holding one integer (`sortgrid.par`, `pft_version.par`).
pub fn read_single_int(path: &Path, expected: &str) -> Result<i64> {
    let text = read_text(path)?;
    Tokens::new(path, &text).next_i64(expected)
}

/// One value a line, newline-terminated (the layout liboptv's and PyPTV's writers use).
pub(crate) fn lines<I, T>(values: I) -> String
where
    I: IntoIterator<Item = T>,
    T: std::fmt::Display,
{
    let mut s = String::new();
    for v in values {
        s.push_str(&v.to_string());
        s.push('\n');
    }
    s
}

/// 0/1 of a flag, as liboptv writes it.
pub(crate) fn flag(b: bool) -> i32 {
    i32::from(b)
}

/// `ptv.par` text of `c`.
pub fn format_control_par(c: &ControlParams) -> String {
    let mut v: Vec<String> = vec![c.num_cams.to_string()];
    for (img, cal) in c.img_base_names.iter().zip(&c.cal_img_base_names) {
        v.push(img.clone());
        v.push(cal.clone());
    }
    v.extend([
        flag(c.hp_flag).to_string(),
        flag(c.all_cam_flag).to_string(),
        flag(c.tiff_flag).to_string(),
        c.imx.to_string(),
        c.imy.to_string(),
        c.pix_x.to_string(),
        c.pix_y.to_string(),
        c.chfield.code().to_string(),
        c.mm.n1.to_string(),
        c.mm.n2.to_string(),
        c.mm.n3.to_string(),
        c.mm.d.to_string(),
    ]);
    lines(v)
}

/// Writes `ptv.par` atomically.
pub fn write_control_par(path: &Path, c: &ControlParams) -> Result<()> {
    write_atomic(path, format_control_par(c).as_bytes())
}

/// `sequence.par` text of `s`.
pub fn format_sequence_par(s: &SequenceParams) -> String {
    let mut v = s.img_base_names.clone();
    v.push(s.first.to_string());
    v.push(s.last.to_string());
    lines(v)
}

/// Writes `sequence.par` atomically.
pub fn write_sequence_par(path: &Path, s: &SequenceParams) -> Result<()> {
    write_atomic(path, format_sequence_par(s).as_bytes())
}

/// `criteria.par` text of `v`.
pub fn format_volume_par(v: &VolumeParams) -> String {
    lines([
        v.x_lay[0],
        v.zmin_lay[0],
        v.zmax_lay[0],
        v.x_lay[1],
        v.zmin_lay[1],
        v.zmax_lay[1],
        v.cnx,
        v.cny,
        v.cn,
        v.csumg,
        v.corrmin,
        v.eps0,
    ])
}

/// Writes `criteria.par` atomically.
pub fn write_volume_par(path: &Path, v: &VolumeParams) -> Result<()> {
    write_atomic(path, format_volume_par(v).as_bytes())
}

/// `track.par` text of `t`.
pub fn format_track_par(t: &TrackParams) -> String {
    let mut s = lines([
        t.dvxmin, t.dvxmax, t.dvymin, t.dvymax, t.dvzmin, t.dvzmax, t.dangle, t.dacc,
    ]);
    s.push_str(&lines([flag(t.add)]));
    s
}

/// Writes `track.par` atomically.
pub fn write_track_par(path: &Path, t: &TrackParams) -> Result<()> {
    write_atomic(path, format_track_par(t).as_bytes())
}

/// `targ_rec.par` / `detect_plate.par` text of `t` (13 integers). The file always holds 4
/// grey thresholds; `gvthres` must have at most 4 (missing ones are written as 0).
pub fn format_target_par(t: &TargetParams) -> Result<String> {
    if t.gvthres.len() > 4 {
        return Err(Error::invalid(
            "gvthres",
            format!(
                "targ_rec.par / detect_plate.par hold 4 grey thresholds, got {}",
                t.gvthres.len()
            ),
        ));
    }
    let mut v: Vec<i32> = (0..4)
        .map(|i| t.gvthres.get(i).copied().unwrap_or(0))
        .collect();
    v.extend([
        t.discont, t.nnmin, t.nnmax, t.nxmin, t.nxmax, t.nymin, t.nymax, t.sumg_min, t.cr_sz,
    ]);
    Ok(lines(v))
}

/// Writes `targ_rec.par` or `detect_plate.par` atomically.
pub fn write_target_par(path: &Path, t: &TargetParams) -> Result<()> {
    write_atomic(path, format_target_par(t)?.as_bytes())
}

/// `orient.par` text of `o`.
pub fn format_orient_par(o: &OrientParams) -> String {
    let mut v = vec![o.useflag];
    v.extend(
        [
            o.ccflag,
            o.xhflag,
            o.yhflag,
            o.k1flag,
            o.k2flag,
            o.k3flag,
            o.p1flag,
            o.p2flag,
            o.scxflag,
            o.sheflag,
            o.interfflag,
        ]
        .map(flag),
    );
    lines(v)
}

/// Writes `orient.par` atomically.
pub fn write_orient_par(path: &Path, o: &OrientParams) -> Result<()> {
    write_atomic(path, format_orient_par(o).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    const PTV: &str = "4\nimg/cam1.10002\ncal/cam1.tif\nimg/cam2.10002\ncal/cam2.tif\n\
        img/cam3.10002\ncal/cam3.tif\nimg/cam4.10002\ncal/cam4.tif\n1\n0\n1\n1280\n1024\n\
        0.012\n0.012\n0\n1\n1.33\n1.46\n6\n";

    /// Found by the fuzz test (tests/fuzz_corpus/ptv_par/crash__num_cams_4294967296):
    /// `Vec::with_capacity(num_cams)` asked for 103 GB and aborted the process.
    #[test]
    fn huge_num_cams_is_an_error_not_an_allocation() {
        let text = PTV.replacen('4', "4294967296", 1);
        let e = parse_control_par(Path::new("ptv.par"), &text).unwrap_err();
        assert!(e.to_string().contains("ptv.par"), "{e}");
        let e = parse_sequence_par(Path::new("sequence.par"), "a\n1\n2\n", usize::MAX);
        assert!(e.is_err());
    }

    #[test]
    fn reads_test_cavity_ptv_par() {
        let c = parse_control_par(Path::new("ptv.par"), PTV).unwrap();
        assert_eq!(c.num_cams, 4);
        assert_eq!(c.cal_img_base_names[3], "cal/cam4.tif");
        assert_eq!((c.imx, c.imy), (1280, 1024));
        assert_eq!(c.mm.n2, 1.33);
        assert_eq!(c.mm.d, 6.0);
        assert!(c.hp_flag && !c.all_cam_flag);
    }

    #[test]
    fn truncated_ptv_par_names_file_line_and_field() {
        let text: String = PTV.lines().take(19).map(|l| format!("{l}\n")).collect();
        let e = parse_control_par(Path::new("p/ptv.par"), &text)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "p/ptv.par:20: expected n3 (refractive index, object side), found end of file"
        );
    }

    #[test]
    fn non_numeric_and_nan_ptv_par() {
        let bad = PTV.replace("\n1280\n", "\n12x0\n");
        let e = parse_control_par(Path::new("ptv.par"), &bad)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("ptv.par:13: expected imx"), "{e}");
        let nan = PTV.replace("\n0.012\n0\n", "\nNaN\n0\n");
        let e = parse_control_par(Path::new("ptv.par"), &nan)
            .unwrap_err()
            .to_string();
        assert!(e.contains("ptv.par:16: expected pix_y"), "{e}");
    }

    #[test]
    fn reads_criteria_and_track() {
        let v = parse_volume_par(
            Path::new("c"),
            "-40\n-20\n25\n40\n-20\n25\n0.02\n0.02\n0.02\n0.02\n33\n0.2\n",
        )
        .unwrap();
        assert_eq!(v.x_lay, [-40.0, 40.0]);
        assert_eq!(v.zmax_lay, [25.0, 25.0]);
        assert_eq!(v.eps0, 0.2);
        assert_eq!(v.corrmin, 33.0);
        let t = parse_track_par(
            Path::new("t"),
            "-15.5\n15.5\n-15.5\n15.5\n-15.5\n15.5\n100\n2.8\n1\n",
        )
        .unwrap();
        assert_eq!(t.dangle, 100.0);
        assert!(t.add);
    }

    #[test]
    fn sequence_par_rejects_reversed_range() {
        let e = parse_sequence_par(Path::new("s"), "a\nb\n5\n4\n", 2).unwrap_err();
        assert!(e.to_string().starts_with("s:4: expected last frame"));
    }

    #[test]
    fn writers_round_trip_exactly() {
        let p = Path::new("x");
        let c = parse_control_par(p, PTV).unwrap();
        assert_eq!(parse_control_par(p, &format_control_par(&c)).unwrap(), c);
        let s = parse_sequence_par(p, "img/cam1.%d\nb\n10001\n10004\n", 2).unwrap();
        assert_eq!(
            parse_sequence_par(p, &format_sequence_par(&s), 2).unwrap(),
            s
        );
        let v =
            parse_volume_par(p, "-40\n-20\n25\n40\n-20\n25\n0.1\n0.2\n0.3\n0.4\n33\n0.2").unwrap();
        let text = format_volume_par(&v);
        assert_eq!(parse_volume_par(p, &text).unwrap(), v);
        assert!(text.starts_with("-40\n-20\n25\n40\n"), "{text}");
        let t = parse_track_par(p, "-1.5\n1.5\n-2\n2\n-3\n3\n110\n0.1\n1\n").unwrap();
        assert_eq!(parse_track_par(p, &format_track_par(&t)).unwrap(), t);
        let fields = "1\n2\n3\n4\n5\n6\n7\n8\n9\n10\n11\n12\n13\n";
        let g = parse_target_par(p, fields).unwrap();
        assert_eq!(format_target_par(&g).unwrap(), fields);
        let o = parse_orient_par(p, "3 1 0 1 0 1 0 1 0 1 0 1").unwrap();
        assert_eq!(parse_orient_par(p, &format_orient_par(&o)).unwrap(), o);
    }

    #[test]
    fn any_chfield_code_is_read_and_written_as_liboptv() {
        // liboptv's fodder control.par holds 17; any C int is read and kept.
        let p = Path::new("x");
        for (code, want) in [
            ("17", Chfield::Other(17)),
            ("-1", Chfield::Other(-1)),
            ("2", Chfield::Even),
        ] {
            let text = PTV.replace("\n0.012\n0\n1\n", &format!("\n0.012\n{code}\n1\n"));
            let c = parse_control_par(p, &text).unwrap();
            assert_eq!(c.chfield, want, "{code}");
            let written = format_control_par(&c);
            assert!(written.contains(&format!("\n{code}\n")), "{written}");
            assert_eq!(parse_control_par(p, &written).unwrap(), c);
        }
        let big = PTV.replace("\n0.012\n0\n1\n", "\n0.012\n4294967296\n1\n");
        let e = parse_control_par(p, &big).unwrap_err().to_string();
        assert!(e.starts_with("x:17: expected chfield (a C int"), "{e}");
    }

    #[test]
    fn target_par_refuses_more_than_four_thresholds() {
        let mut g = parse_target_par(Path::new("x"), "1 2 3 4 5 6 7 8 9 10 11 12 13").unwrap();
        g.gvthres.push(5);
        assert!(format_target_par(&g).is_err());
    }
}
