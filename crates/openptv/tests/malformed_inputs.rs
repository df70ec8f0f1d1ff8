//! Malformed `.ori`, `.addpar` and `ptv.par` files: each gives an error that names the file,
//! the line and what was expected (never a panic, never a silently wrong value).
//!
//! The good contents are test_cavity's cam1 files (`data/test_cavity`); each test breaks
//! one thing in a copy written to a temporary folder.

use std::path::{Path, PathBuf};

use openptv::formats::ori::read_calibration;
use openptv::formats::par::read_control_par;
use openptv::Error;

const GOOD_ORI: &str = "80.99604910 13.12987158 -569.75623117
    -56.54108642  2.97742655  56.53124852

    -0.9864053 -0.0171842  0.1634297
    -0.0161790  0.9998411  0.0074793
    -0.1635323  0.0047335 -0.9865266

      0.0000   0.0000
     70.0000

       0.000000000000000    0.000000000000000  -125.000000000000000
";
const GOOD_ADDPAR: &str =
    "0.00000000 0.00000000 0.00000000 0.00000000 0.00000000 1.00000000 0.00000000";
const GOOD_PTV: &str = "4\nimg/cam1.10002\ncal/cam1.tif\nimg/cam2.10002\ncal/cam2.tif\n\
img/cam3.10002\ncal/cam3.tif\nimg/cam4.10002\ncal/cam4.tif\n1\n0\n1\n1280\n1024\n0.012\n0.012\n\
0\n1\n1.33\n1.46\n6\n";

struct Files {
    _dir: tempfile::TempDir,
    ori: PathBuf,
    addpar: PathBuf,
    ptv: PathBuf,
}

fn files(ori: &str, addpar: &str, ptv: &str) -> Files {
    let dir = tempfile::tempdir().unwrap();
    let f = Files {
        ori: dir.path().join("cam1.tif.ori"),
        addpar: dir.path().join("cam1.tif.addpar"),
        ptv: dir.path().join("ptv.par"),
        _dir: dir,
    };
    std::fs::write(&f.ori, ori).unwrap();
    std::fs::write(&f.addpar, addpar).unwrap();
    std::fs::write(&f.ptv, ptv).unwrap();
    f
}

fn cal_err(f: &Files) -> Error {
    read_calibration(&f.ori, Some(&f.addpar)).unwrap_err()
}

/// The error is a parse error of `file` at `line`, expecting something that mentions
/// `expected`; its message shows all three.
fn assert_parse(e: Error, file: &Path, line: usize, expected: &str) {
    let msg = e.to_string();
    match e {
        Error::Parse {
            path,
            line: l,
            expected: x,
            ..
        } => {
            assert_eq!(path, file, "{msg}");
            assert_eq!(l, line, "{msg}");
            assert!(x.contains(expected), "{msg}");
            assert!(msg.starts_with(&format!("{}:{line}: expected", file.display())));
        }
        other => panic!("not a parse error: {other}"),
    }
}

fn replace_line(text: &str, line: usize, new: &str) -> String {
    text.lines()
        .enumerate()
        .map(|(i, l)| if i + 1 == line { new } else { l })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn good_files_read() {
    let f = files(GOOD_ORI, GOOD_ADDPAR, GOOD_PTV);
    assert_eq!(
        read_calibration(&f.ori, Some(&f.addpar)).unwrap().int.cc,
        70.0
    );
    assert_eq!(read_control_par(&f.ptv).unwrap().num_cams, 4);
}

// ------------------------------------------------------------------------------ .ori

#[test]
fn ori_truncated() {
    // cut after the principal point: cc (line 9) is missing
    let text: String = GOOD_ORI.lines().take(8).collect::<Vec<_>>().join("\n");
    let f = files(&text, GOOD_ADDPAR, GOOD_PTV);
    assert_parse(cal_err(&f), &f.ori, 9, "cc (principal distance");
}

#[test]
fn ori_non_numeric() {
    let text = replace_line(GOOD_ORI, 2, "    -56.54108642  2.97742655  kappa");
    let f = files(&text, GOOD_ADDPAR, GOOD_PTV);
    assert_parse(cal_err(&f), &f.ori, 2, "kappa (rad) (a finite number)");
}

#[test]
fn ori_nan() {
    let text = replace_line(GOOD_ORI, 11, "    nan 0.0 -125.0");
    let f = files(&text, GOOD_ADDPAR, GOOD_PTV);
    assert_parse(
        cal_err(&f),
        &f.ori,
        11,
        "glass vector x (mm) (a finite number)",
    );
}

#[test]
fn ori_wrong_count() {
    // a 22nd value
    let text = format!("{GOOD_ORI}  1.0\n");
    let f = files(&text, GOOD_ADDPAR, GOOD_PTV);
    assert_parse(cal_err(&f), &f.ori, 12, "21 values");
    // and a row of the rotation matrix with 2 values only: the values shift by one and the
    // file ends before the glass vector's z
    let text = replace_line(GOOD_ORI, 4, "    -0.9864053 -0.0171842");
    let f = files(&text, GOOD_ADDPAR, GOOD_PTV);
    assert_parse(cal_err(&f), &f.ori, 12, "glass vector z");
}

#[test]
fn ori_zero_principal_distance_is_read_as_liboptv() {
    // liboptv (and optv) read and use cc = 0; `openptv check` reports it.
    let text = replace_line(GOOD_ORI, 9, "     0.0000");
    let f = files(&text, GOOD_ADDPAR, GOOD_PTV);
    let cal = read_calibration(&f.ori, Some(&f.addpar)).unwrap();
    assert_eq!(cal.int.cc, 0.0);
}

#[test]
fn ori_missing_file() {
    let f = files(GOOD_ORI, GOOD_ADDPAR, GOOD_PTV);
    let missing = f.ori.with_file_name("cam9.tif.ori");
    let e = read_calibration(&missing, Some(&f.addpar)).unwrap_err();
    assert!(
        matches!(&e, Error::Io { path, .. } if *path == missing),
        "{e}"
    );
    assert!(e.to_string().contains("cam9.tif.ori"), "{e}");
}

// ------------------------------------------------------------------------------ .addpar

#[test]
fn addpar_truncated() {
    let f = files(GOOD_ORI, "0 0 0 0 0 1", GOOD_PTV);
    assert_parse(cal_err(&f), &f.addpar, 2, "she (shear, rad)");
}

#[test]
fn addpar_non_numeric() {
    let f = files(GOOD_ORI, "0 0 0 0 0\nx 0", GOOD_PTV);
    assert_parse(
        cal_err(&f),
        &f.addpar,
        2,
        "scx (affine x scale) (a finite number)",
    );
}

#[test]
fn addpar_nan() {
    let f = files(GOOD_ORI, "NaN 0 0 0 0 1 0", GOOD_PTV);
    assert_parse(cal_err(&f), &f.addpar, 1, "k1 (radial distortion");
}

#[test]
fn addpar_wrong_count() {
    let f = files(GOOD_ORI, "0 0 0 0 0 1 0\n0\n", GOOD_PTV);
    assert_parse(cal_err(&f), &f.addpar, 2, "7 values");
}

#[test]
fn addpar_zero_scale() {
    let f = files(GOOD_ORI, "0 0 0 0 0 0 0", GOOD_PTV);
    assert_parse(cal_err(&f), &f.addpar, 1, "scx (affine x scale) != 0");
}

#[test]
fn addpar_missing_file() {
    let f = files(GOOD_ORI, GOOD_ADDPAR, GOOD_PTV);
    let missing = f.addpar.with_file_name("nope.addpar");
    let e = read_calibration(&f.ori, Some(&missing)).unwrap_err();
    assert!(
        matches!(&e, Error::Io { path, .. } if *path == missing),
        "{e}"
    );
    assert!(e.to_string().contains("nope.addpar"), "{e}");
}

// ------------------------------------------------------------------------------ ptv.par

#[test]
fn ptv_par_truncated() {
    // ends after n3: the glass thickness d (line 21) is missing
    let text: String = GOOD_PTV.lines().take(20).collect::<Vec<_>>().join("\n");
    let f = files(GOOD_ORI, GOOD_ADDPAR, &text);
    let e = read_control_par(&f.ptv).unwrap_err();
    assert_parse(e, &f.ptv, 21, "d (window thickness, mm)");
}

#[test]
fn ptv_par_non_numeric() {
    let text = replace_line(GOOD_PTV, 13, "1280x1024");
    let f = files(GOOD_ORI, GOOD_ADDPAR, &text);
    let e = read_control_par(&f.ptv).unwrap_err();
    assert_parse(e, &f.ptv, 13, "imx (image width");
}

#[test]
fn ptv_par_nan() {
    let text = replace_line(GOOD_PTV, 15, "nan");
    let f = files(GOOD_ORI, GOOD_ADDPAR, &text);
    let e = read_control_par(&f.ptv).unwrap_err();
    assert_parse(e, &f.ptv, 15, "pix_x (pixel pitch, mm) (a finite number)");
}

#[test]
fn ptv_par_wrong_count() {
    // says 4 cameras but names only 3: the flags are taken as names and the reader stops
    // at the first value that cannot be what the format wants there
    let text = GOOD_PTV.replacen("img/cam4.10002\ncal/cam4.tif\n", "", 1);
    let f = files(GOOD_ORI, GOOD_ADDPAR, &text);
    let e = read_control_par(&f.ptv).unwrap_err();
    assert_parse(
        e,
        &f.ptv,
        13,
        "imx (image width, pixels) (a non-negative integer)",
    );
}

#[test]
fn ptv_par_missing_file() {
    let f = files(GOOD_ORI, GOOD_ADDPAR, GOOD_PTV);
    let missing = f.ptv.with_file_name("missing_ptv.par");
    let e = read_control_par(&missing).unwrap_err();
    assert!(
        matches!(&e, Error::Io { path, .. } if *path == missing),
        "{e}"
    );
    assert!(e.to_string().contains("missing_ptv.par"), "{e}");
}
