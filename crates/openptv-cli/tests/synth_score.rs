//! End-to-end: `openptv synth` writes a loadable experiment whose ground truth, written as
//! results, scores perfectly with `openptv score`; and the error paths of both.

use std::path::{Path, PathBuf};

use openptv::formats::experiment::Experiment;
use openptv::formats::results::{format_links, result_name, write_rt_is, LinkRecord, RtIsRecord};
use openptv::formats::truth::{read_truth, truth_path};

mod common;
use common::{bin, ok};

/// Writes the truth of frames `first..=last` as perfect `rt_is` / `ptv_is` results: each
/// particle's row is its id, so links join equal rows.
fn truth_as_results(exp: &Path, res: &Path, first: i32, last: i32) {
    for f in first..=last {
        let t = read_truth(&truth_path(&exp.join("truth"), f)).unwrap();
        let rt: Vec<RtIsRecord> = t
            .iter()
            .map(|p| RtIsRecord {
                pos: p.pos,
                p: vec![-1; p.pix.len()],
            })
            .collect();
        write_rt_is(&res.join(result_name("rt_is", f)), &rt).unwrap();
        let links: Vec<LinkRecord> = t
            .iter()
            .enumerate()
            .map(|(i, p)| LinkRecord {
                prev: if f > first { i as i32 } else { -1 },
                next: if f < last { i as i32 } else { -2 },
                pos: p.pos,
                prio: 4,
            })
            .collect();
        let text = format_links(links.len() as i64, &links, false);
        std::fs::write(res.join(result_name("ptv_is", f)), text).unwrap();
    }
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn synth_from_test_cavity_then_score_truth() {
    let dir = tempfile::tempdir().unwrap();
    let exp = dir.path().join("exp");
    ok(bin().args([
        "synth",
        exp.to_str().unwrap(),
        "--particles",
        "40",
        "--frames",
        "3",
    ]));
    let e = Experiment::load(&exp).unwrap();
    assert_eq!(e.control.num_cams, 4);
    assert_eq!((e.sequence.first, e.sequence.last), (10000, 10002));
    // The calibration files are test_cavity's, byte for byte.
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
    assert_eq!(
        std::fs::read(exp.join("cal/cam3.tif.ori")).unwrap(),
        std::fs::read(src.join("cal/cam3.tif.ori")).unwrap()
    );
    for cam in 0..4 {
        // No file extension (liboptv's naming): the format is guessed from the content.
        let img = image::ImageReader::open(e.image_path(cam, 10002))
            .unwrap()
            .with_guessed_format()
            .unwrap();
        assert_eq!(img.format(), Some(image::ImageFormat::Tiff));
        let img = img.decode().unwrap().to_luma8();
        assert_eq!(img.dimensions(), (1280, 1024));
    }
    let res = dir.path().join("res");
    truth_as_results(&exp, &res, 10000, 10002);
    let out = dir.path().join("s.json");
    let text = ok(bin().args([
        "score",
        exp.to_str().unwrap(),
        "--results",
        res.to_str().unwrap(),
        "--json",
        out.to_str().unwrap(),
    ]));
    assert!(text.contains("recall 1.0000"), "{text}");
    let s = &json(&out)["scores"];
    assert_eq!(s["matched"], 120);
    assert_eq!(s["ghost_fraction"], 0.0);
    // rt_is keeps 3 decimals: errors up to 0.0005 mm per axis.
    assert!(s["rms_mm"].as_f64().unwrap() < 0.0009);
    assert_eq!(s["links"]["correct"], 80);
    assert_eq!(s["links"]["precision"], 1.0);
    assert_eq!(s["links"]["recall"], 1.0);
}

#[test]
fn generated_rigs_load_and_are_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    for (rig, cams, size) in [("ring4", 4, (1280, 1024)), ("plane3", 3, (256, 256))] {
        let a = dir.path().join(format!("{rig}_a"));
        let b = dir.path().join(format!("{rig}_b"));
        for p in [&a, &b] {
            ok(bin().args([
                "synth",
                p.to_str().unwrap(),
                "--rig",
                rig,
                "--particles",
                "30",
                "--frames",
                "2",
                "--seed",
                "4",
            ]));
        }
        let e = Experiment::load(&a).unwrap();
        assert_eq!(e.control.num_cams, cams);
        assert_eq!((e.control.imx, e.control.imy), size);
        let rel = "img/cam1.10001";
        assert_eq!(
            std::fs::read(a.join(rel)).unwrap(),
            std::fs::read(b.join(rel)).unwrap()
        );
        let t = read_truth(&truth_path(&a.join("truth"), 10001)).unwrap();
        assert_eq!(t.len(), 30);
        assert!(t.iter().all(|p| p.pix.len() == cams));
    }
}

#[test]
fn refuses_a_non_empty_output_folder() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("keep.txt"), b"mine").unwrap();
    let o = bin()
        .args(["synth", dir.path().to_str().unwrap(), "--particles", "5"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("not empty"));
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn score_names_a_missing_result_file() {
    let dir = tempfile::tempdir().unwrap();
    let exp = dir.path().join("exp");
    ok(bin().args([
        "synth",
        exp.to_str().unwrap(),
        "--rig",
        "plane3",
        "--particles",
        "5",
        "--frames",
        "2",
    ]));
    let o = bin()
        .args(["score", exp.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("res/rt_is.10000"), "{err}");
}

/// `--realistic`: the images carry test_cavity's static background (the per-pixel minimum
/// of its frames, shrunk 4 x and centre-cropped to the plane3 rig's 256 x 256), not a flat one: the
/// minimum over the synthetic frames is within a few grey values of it (noise sigma 2, a
/// few particles), while it departs from any flat level by far more; the settings are
/// recorded in truth/synth.json.
#[test]
fn realistic_images_carry_the_real_background() {
    use openptv::formats::image::read_image_sized;
    use openptv::synth::realistic::{fit_background, static_background};
    let dir = tempfile::tempdir().unwrap();
    let exp = dir.path().join("r");
    ok(bin().args([
        "synth",
        exp.to_str().unwrap(),
        "--rig",
        "plane3",
        "--particles",
        "40",
        "--frames",
        "4",
        "--realistic",
    ]));
    let read = |p: PathBuf, w, h| {
        read_image_sized(&p, w, h)
            .unwrap()
            .into_u8_pyptv()
            .into_data()
    };
    let cavity = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity/img");
    let real: Vec<Vec<u8>> = (10000..10005)
        .map(|f| read(cavity.join(format!("cam1.{f}")), 1280, 1024))
        .collect();
    let refs: Vec<&[u8]> = real.iter().map(|v| v.as_slice()).collect();
    let want = fit_background(
        &static_background(&refs, 1280, 1024).unwrap(),
        1280,
        1024,
        256,
        256,
    );
    let ours: Vec<Vec<u8>> = (10000..10004)
        .map(|f| read(exp.join(format!("img/cam1.{f}")), 256, 256))
        .collect();
    let refs: Vec<&[u8]> = ours.iter().map(|v| v.as_slice()).collect();
    let got = static_background(&refs, 256, 256).unwrap();
    let n = got.len() as f64;
    let mad = got
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs() as f64)
        .sum::<f64>()
        / n;
    let mean = want.iter().map(|&v| v as f64).sum::<f64>() / n;
    let spread = want.iter().map(|&v| (v as f64 - mean).abs()).sum::<f64>() / n;
    assert!(
        mad < 4.0,
        "mean |synthetic minimum - real background| {mad}"
    );
    assert!(
        spread > 2.0 * mad,
        "the real background is nearly flat here: {spread}"
    );
    let meta = json(&exp.join("truth/synth.json"));
    assert_eq!(meta["realistic"]["max_aspect"], 2.5);
}
