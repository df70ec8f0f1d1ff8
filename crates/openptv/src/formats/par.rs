//! Readers for liboptv's `parameters/*.par` files.
//!
//! Values are whitespace separated (one per line by convention); trailing extra values are
//! ignored, as liboptv's `fscanf` readers ignore them. Unlike liboptv, a missing, malformed or
//! non-finite value is an error naming the file, the line and the expected field.

use std::path::Path;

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
    let mut img = Vec::with_capacity(num_cams);
    let mut cal = Vec::with_capacity(num_cams);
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
    let code = t.next_i64("chfield (0, 1 or 2)")?;
    let chfield = Chfield::from_code(code).ok_or_else(|| Error::Parse {
        path: path.to_path_buf(),
        line: chline,
        expected: "chfield (0, 1 or 2)".into(),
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
    let mut names = Vec::with_capacity(num_cams);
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

#[cfg(test)]
mod tests {
    use super::*;

    const PTV: &str = "4\nimg/cam1.10002\ncal/cam1.tif\nimg/cam2.10002\ncal/cam2.tif\n\
        img/cam3.10002\ncal/cam3.tif\nimg/cam4.10002\ncal/cam4.tif\n1\n0\n1\n1280\n1024\n\
        0.012\n0.012\n0\n1\n1.33\n1.46\n6\n";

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
}
