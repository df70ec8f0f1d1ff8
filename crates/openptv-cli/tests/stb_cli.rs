//! End-to-end: `openptv synth` (test_cavity's cameras, a time-resolved sequence) then
//! `openptv stb` writes rt_is, ptv_is, trajectories.csv and stb_frames.csv that `openptv
//! score` scores against the generated truth; and a bad frame range fails.

mod common;
use common::{assert_bad_frame_range_fails, bin, ok, score, synth};

/// 300 particles over 6 frames at 0.3 mm/frame (~2 px): STB finds at least 97 % of the
/// particles with at most 2 % ghosts and links with precision >= 0.98, scored by `openptv
/// score` against synth's truth; every trajectory point is an rt_is row of its frame.
#[test]
fn synth_then_stb_then_score() {
    const MIN_RECALL: f64 = 0.97;
    const MAX_GHOSTS: f64 = 0.02;
    const MIN_LINK_PRECISION: f64 = 0.98;
    let dir = tempfile::tempdir().unwrap();
    let exp = dir.path().join("exp");
    let out = dir.path().join("stb");
    synth(
        &exp,
        &["--particles", "300", "--frames", "6", "--speed", "0.3"],
    );
    let text = ok(bin().args(["stb", exp.to_str().unwrap(), "--out", out.to_str().unwrap()]));
    assert!(text.contains("tracks over 6 frames"), "{text}");
    let traj = std::fs::read_to_string(out.join("trajectories.csv")).unwrap();
    assert!(traj.starts_with("track,frame,x,y,z\n"));
    let rows: usize = (10000..10006)
        .map(|f| {
            openptv::formats::results::read_rt_is(&out.join(format!("rt_is.{f}")))
                .unwrap()
                .len()
        })
        .sum();
    assert_eq!(traj.lines().count() - 1, rows);
    let frames = std::fs::read_to_string(out.join("stb_frames.csv")).unwrap();
    assert_eq!(frames.lines().count(), 7);
    let s = score(&exp, &out, &dir.path().join("score.json"));
    let recall = s["recall"].as_f64().unwrap();
    let ghosts = s["ghost_fraction"].as_f64().unwrap();
    let lp = s["links"]["precision"].as_f64().unwrap();
    assert!(
        recall >= MIN_RECALL && ghosts <= MAX_GHOSTS && lp >= MIN_LINK_PRECISION,
        "{recall} {ghosts} {lp}"
    );
}

/// Recall and ghost fraction of the results in `res`, scored by `openptv score`.
fn scores(exp: &std::path::Path, res: &std::path::Path, json: &std::path::Path) -> (f64, f64) {
    let s = score(exp, res, json);
    (
        s["recall"].as_f64().unwrap(),
        s["ghost_fraction"].as_f64().unwrap(),
    )
}

/// The 3-camera one-plane rig (parallel epipolar lines, positions noisy along the depth)
/// at 1 200 particles over 12 frames: STB with the dense settings (linear prediction,
/// tolerances scaled to the measured error, 6 residual IPR loops, tracks predicted from
/// 2 points) recalls more and keeps fewer ghosts than single-frame IPR on the same images
/// (docs/stb.md: 0.71 / 0.09 against 0.59 / 0.27), scored by `openptv score` against
/// synth's truth. Before these settings STB recalled 0.24 here.
#[test]
fn plane3_dense_stb_beats_ipr() {
    let dir = tempfile::tempdir().unwrap();
    let exp = dir.path().join("exp");
    synth(
        &exp,
        &[
            "--rig",
            "plane3",
            "--particles",
            "1200",
            "--frames",
            "12",
            "--speed",
            "0.3",
        ],
    );
    let (ipr, stb) = (dir.path().join("ipr"), dir.path().join("stb"));
    ok(bin().args(["ipr", exp.to_str().unwrap(), "--out", ipr.to_str().unwrap()]));
    ok(bin().args([
        "stb",
        exp.to_str().unwrap(),
        "--out",
        stb.to_str().unwrap(),
        "--fit-degree",
        "1",
        "--tol-sigmas",
        "3",
        "--residual-loops",
        "6",
        "--long-len",
        "2",
    ]));
    let (ri, gi) = scores(&exp, &ipr, &dir.path().join("ipr.json"));
    let (rs, gs) = scores(&exp, &stb, &dir.path().join("stb.json"));
    assert!(rs > ri + 0.05 && gs < gi, "stb {rs} {gs} ipr {ri} {gi}");
}

#[test]
fn stb_bad_frame_range_fails() {
    assert_bad_frame_range_fails("stb");
}
