//! The image splitter on PyPTV's own splitter experiment (data/pyptv_test_splitter: one
//! 1024 x 1024 sensor, four 512 x 512 views). References: PyPTV 0.4.3's splitter plugins
//! (`ext_sequence_splitter`, `ext_tracker_splitter` through `pyptv_batch_plugins.run_batch`)
//! on optv 0.3.2, and optv 0.3.2's calibration of the split views, written by
//! tools/gen_splitter_fixtures.py into data/pyptv_test_splitter/reference_pyptv.

use std::path::{Path, PathBuf};

use openptv::calibration::{calibrate_plate, OrientOptions};
use openptv::formats::calblock::{read_cal_ori_par, read_calblock, read_sortgrid_par};
use openptv::formats::experiment::{read_view, Experiment};
use openptv::formats::image::{read_image, split_view, Image};
use openptv::formats::ori::read_calibration;
use openptv::formats::par::{read_control_par, read_orient_par, read_target_par};
use openptv::image_processing::{prepare_image, HighpassFilter, PYPTV_HIGHPASS_SIZE};
use openptv::pipeline::detect::{detect_in_image, DetectOptions};
use openptv::pipeline::run::{run_pipeline, PipelineOptions};

const FIRST: i32 = 1000001;
const LAST: i32 = 1000005;

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/pyptv_test_splitter")
}

fn reference() -> PathBuf {
    dir().join("reference_pyptv")
}

/// Runs detection, correspondences and forward tracking (the plugins' steps) into a temp
/// folder and compares every reference file byte for byte.
fn pipeline_equals_pyptv(exp: &Experiment) {
    let out = tempfile::tempdir().unwrap();
    let opts = PipelineOptions {
        skip_backward: true,
        ..Default::default()
    };
    run_pipeline(exp, Some(FIRST), Some(LAST), out.path(), &opts, &|_| {}).unwrap();
    let mut n = 0;
    for sub in ["img", "res"] {
        for e in std::fs::read_dir(reference().join(sub)).unwrap() {
            let want = e.unwrap().path();
            let rel = Path::new(sub).join(want.file_name().unwrap());
            let got = std::fs::read(out.path().join(&rel))
                .unwrap_or_else(|e| panic!("{}: not written ({e})", rel.display()));
            assert!(
                got == std::fs::read(&want).unwrap(),
                "{} differs from PyPTV's",
                rel.display()
            );
            n += 1;
        }
    }
    // 4 views x 5 frames of _targets, rt_is + ptv_is + added x 5 frames.
    assert_eq!(n, 4 * 5 + 3 * 5);
}

#[test]
fn yaml_splitter_run_equals_pyptv_splitter_plugins() {
    let exp = Experiment::load_with_params(&dir(), &dir().join("parameters_Run1.yaml")).unwrap();
    assert!(exp.splitter && exp.cal_splitter);
    assert_eq!(
        exp.target_bases(),
        ["img/cam1.", "img/cam2.", "img/cam3.", "img/cam4."]
    );
    pipeline_equals_pyptv(&exp);
}

#[test]
fn par_folder_with_splitter_equals_pyptv_splitter_plugins() {
    let mut exp = Experiment::load(&dir()).unwrap();
    assert!(!exp.splitter);
    // Without the splitter the 1024 x 1024 image does not fit ptv.par's 512 x 512.
    let e = exp.read_camera_image(0, FIRST).unwrap_err().to_string();
    assert!(
        e.contains("C001H001S0001000001.tif") && e.contains("--splitter"),
        "{e}"
    );
    exp.splitter = true;
    pipeline_equals_pyptv(&exp);
}

#[test]
fn views_are_pyptvs_quadrants_in_its_order() {
    let path = dir().join("img/C001H001S0001000001.tif");
    let Image::U8(whole) = read_image(&path).unwrap() else {
        panic!("8-bit image expected")
    };
    // Camera 1..4: top-left, top-right, bottom-right, bottom-left (order [0, 1, 3, 2]).
    let origin = [(0, 0), (512, 0), (512, 512), (0, 512)];
    for (cam, (x0, y0)) in origin.into_iter().enumerate() {
        let Image::U8(v) = read_view(&path, cam, true, 512, 512).unwrap() else {
            panic!()
        };
        assert_eq!((v.width(), v.height()), (512, 512));
        for (y, x) in [(0, 0), (17, 300), (511, 511), (256, 3)] {
            assert_eq!(
                v.get(x, y),
                whole.get(x0 + x, y0 + y),
                "cam {cam} ({x}, {y})"
            );
        }
    }
    assert!(split_view(&Image::U8(whole), 4).is_err());
    // A file of the wrong size names the file and the size a splitter image needs.
    let e = read_view(&path, 0, true, 500, 500).unwrap_err().to_string();
    assert!(
        e.contains("C001H001S0001000001.tif") && e.contains("1000 x 1000"),
        "{e}"
    );
}

/// `ext x0 y0 z0 omega phi kappa` and `shipped ...` of a calibration fixture.
fn ext_lines(path: &Path) -> ([f64; 6], [f64; 6]) {
    let text = std::fs::read_to_string(path).unwrap();
    let get = |key: &str| -> [f64; 6] {
        let l = text
            .lines()
            .find(|l| l.split_whitespace().next() == Some(key))
            .unwrap();
        let v: Vec<f64> = l
            .split_whitespace()
            .skip(1)
            .map(|v| v.parse().unwrap())
            .collect();
        v.try_into().unwrap()
    };
    (get("ext"), get("shipped"))
}

/// Calibrates the four views of the split calibration image from the shipped .ori, as
/// `openptv calibrate --splitter [--as-pyptv-gui]`, and compares with liboptv's result
/// (`flow`: "par" = PyPTV's batch highpass + sortgrid.par's radius; "pyptv_gui" = the
/// calibration window's 3x3 lowpass + radius 25).
fn calibrate_views(flow: &str, lowpass: bool) {
    let d = dir();
    let p = d.join("parameters");
    let cpar = read_control_par(&p.join("ptv.par")).unwrap();
    let calori = read_cal_ori_par(&p.join("cal_ori.par"), 4).unwrap();
    let tpar = read_target_par(&p.join("detect_plate.par")).unwrap();
    let flags = read_orient_par(&p.join("orient.par")).unwrap();
    let eps = if lowpass {
        25.0
    } else {
        read_sortgrid_par(&p.join("sortgrid.par")).unwrap()
    };
    let fix: Vec<_> = read_calblock(&d.join(&calori.fixp_name))
        .unwrap()
        .iter()
        .map(|p| p.pos)
        .collect();
    let (mut ours_pos, mut ours_ang) = (0f64, 0f64);
    let (mut lib_pos, mut lib_ang) = (0f64, 0f64);
    for cam in 0..4 {
        let img = read_view(&d.join(&calori.img_names[0]), cam, true, 512, 512)
            .unwrap()
            .into_u8_pyptv();
        let det = if lowpass {
            let hp = prepare_image(
                &img,
                PYPTV_HIGHPASS_SIZE,
                &HighpassFilter::Lowpass3,
                cpar.chfield,
            )
            .unwrap();
            let plain = openptv::params::ControlParams {
                hp_flag: false,
                ..cpar.clone()
            };
            detect_in_image(&hp, None, &plain, &tpar, cam, &DetectOptions::default())
        } else {
            detect_in_image(&img, None, &cpar, &tpar, cam, &DetectOptions::default())
        }
        .unwrap();
        let start = read_calibration(
            &d.join(&calori.ori_names[cam]),
            Some(&d.join(calori.addpar_name(cam))),
        )
        .unwrap();
        let r = calibrate_plate(
            &start,
            &cpar,
            &fix,
            &det,
            eps,
            &flags,
            &OrientOptions::default(),
        )
        .unwrap();
        let e = &r.orient.cal.ext;
        let got = [e.x0, e.y0, e.z0, e.omega, e.phi, e.kappa];
        let (liboptv, shipped) =
            ext_lines(&reference().join(format!("calibration/{flow}_cam{}.txt", cam + 1)));
        for i in 0..6 {
            // Same result as liboptv's full_calibration (to rounding of the adjustment).
            let tol = if i < 3 { 1e-6 } else { 1e-9 };
            assert!(
                (got[i] - liboptv[i]).abs() < tol,
                "{flow} cam{} parameter {i}: ours {} liboptv {}",
                cam + 1,
                got[i],
                liboptv[i]
            );
            let (o, l) = ((got[i] - shipped[i]).abs(), (liboptv[i] - shipped[i]).abs());
            if i < 3 {
                (ours_pos, lib_pos) = (ours_pos.max(o), lib_pos.max(l));
            } else {
                (ours_ang, lib_ang) = (ours_ang.max(o), lib_ang.max(l));
            }
        }
    }
    // Reproduction of the shipped .ori: ours within liboptv's own.
    assert!(ours_pos <= lib_pos + 1e-6 && ours_ang <= lib_ang + 1e-9);
    eprintln!(
        "{flow}: shipped .ori reproduced within {ours_pos:.3e} mm, {ours_ang:.3e} rad \
         (liboptv: {lib_pos:.3e} mm, {lib_ang:.3e} rad)"
    );
}

#[test]
fn split_calibration_image_as_pyptv_batch_equals_liboptv() {
    calibrate_views("par", false);
}

#[test]
fn split_calibration_image_as_pyptv_gui_equals_liboptv() {
    calibrate_views("pyptv_gui", true);
}
