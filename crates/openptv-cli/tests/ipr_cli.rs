//! End-to-end: `openptv synth` (test_cavity's cameras) then `openptv ipr` writes rt_is files
//! that `openptv score` scores against the generated truth; and a bad frame range fails.

use openptv::formats::results::{read_rt_is, result_name};

mod common;
use common::{assert_bad_frame_range_fails, bin, ok, score, synth};

/// 300 particles (about 0.0004 ppp in test_cavity's illuminated region): IPR finds at
/// least 95 % of them with at most 5 % ghosts (the bars of the core's dense-scene test),
/// scored by `openptv score`; every camera column of rt_is is -1.
#[test]
fn synth_then_ipr_then_score() {
    const MIN_RECALL: f64 = 0.95;
    const MAX_GHOSTS: f64 = 0.05;
    let dir = tempfile::tempdir().unwrap();
    let exp = dir.path().join("exp");
    let out = dir.path().join("ipr");
    synth(&exp, &["--particles", "300", "--frames", "1"]);
    let text = ok(bin().args(["ipr", exp.to_str().unwrap(), "--out", out.to_str().unwrap()]));
    assert!(text.contains("particles"), "{text}");
    let first = std::fs::read_dir(&out).unwrap().count();
    assert_eq!(first, 1);
    let name = std::fs::read_dir(&out)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .file_name();
    let frame: i32 = name
        .to_str()
        .unwrap()
        .trim_start_matches("rt_is.")
        .parse()
        .unwrap();
    let recs = read_rt_is(&out.join(result_name("rt_is", frame))).unwrap();
    assert!(recs.iter().all(|r| r.p.iter().all(|&p| p == -1)));
    let s = score(&exp, &out, &dir.path().join("score.json"));
    let recall = s["recall"].as_f64().unwrap();
    let ghosts = s["ghost_fraction"].as_f64().unwrap();
    assert!(
        recall >= MIN_RECALL && ghosts <= MAX_GHOSTS,
        "{recall} {ghosts}"
    );
}

#[test]
fn ipr_bad_frame_range_fails() {
    assert_bad_frame_range_fails("ipr");
}
