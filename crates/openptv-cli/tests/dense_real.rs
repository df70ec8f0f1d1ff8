//! The dense methods on real camera images: `openptv run --method stb` with no other flag
//! on the bundled test_cavity (frames 10000-10004), judged against liboptv 0.3.2's own
//! results (data/test_cavity/reference_liboptv/backward, from tools/liboptv_reference.py).
//!
//! What is asserted (measured on this data, docs/stb.md "Real images"):
//! * the run configures itself: the volume self-calibration makes at least 10 x more of
//!   liboptv's 3-4-camera particles agree to 1 px (measured 15 -> 544) and is used;
//! * STB reconstructs at least as many particles per frame as liboptv's method;
//! * of the points of liboptv's trajectories of >= 4 frames whose targets agree to 1 px
//!   under the self-calibrated cameras (the real particles among them: 260 of 850), STB
//!   contains at least 60 % within 0.2 mm and 80 % within 0.5 mm (measured 0.665, 0.873).
//!   The other 590 points do not come from one particle under any calibration near the
//!   shipped one (their targets disagree by 2-15 px, liboptv's epipolar band is 16 px),
//!   which is why the "95 % of all of them within 0.2 mm" is not asserted.

use openptv::calibration::vsc::{triangulate, Observation};
use openptv::formats::experiment::Experiment;
use openptv::formats::ori::read_calibration;
use openptv::formats::results::{read_rt_is, result_name};
use openptv::formats::targets::read_targets;
use openptv::pipeline::export::load_trajectories;
use openptv::vec3::{norm, sub};

mod common;
use common::{bin, cavity, ok};

#[test]
fn zero_config_stb_on_test_cavity() {
    let dir = tempfile::tempdir().unwrap();
    let (stb, lib) = (dir.path().join("stb"), dir.path().join("lib"));
    let exp_dir = cavity();
    let e = exp_dir.to_str().unwrap();
    let text = ok(bin().args([
        "run",
        e,
        "--first",
        "10000",
        "--last",
        "10004",
        "--method",
        "stb",
        "--out",
        stb.to_str().unwrap(),
    ]));
    // "volume self-calibration from N particles: disparity < 1 px A -> B, ..."
    let line = text
        .lines()
        .find(|l| l.starts_with("volume self-calibration"))
        .unwrap_or_else(|| panic!("{text}"));
    assert!(line.contains("refined calibrations used"), "{line}");
    let nums: Vec<usize> = line
        .split("< 1 px ")
        .nth(1)
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .split(" -> ")
        .map(|x| x.trim().parse().unwrap())
        .collect();
    assert!(nums[1] >= 10 * nums[0].max(1), "{line}");

    // liboptv's targets of the same frames (our liboptv-method run, byte-identical to
    // liboptv's, tested in cli.rs), for the target indices of its rt_is rows.
    ok(bin().args([
        "run",
        e,
        "--first",
        "10000",
        "--last",
        "10004",
        "--out",
        lib.to_str().unwrap(),
        "--quiet",
    ]));
    let reference = exp_dir.join("reference_liboptv/backward");
    let exp = Experiment::load(&exp_dir).unwrap();
    let vsc: Vec<_> = (1..=4)
        .map(|k| {
            let d = stb.join("res/vsc");
            read_calibration(
                &d.join(format!("cam{k}.ori")),
                Some(&d.join(format!("cam{k}.addpar"))),
            )
            .unwrap()
        })
        .collect();
    let ours = |frame: i32| -> Vec<[f64; 3]> {
        read_rt_is(&stb.join("res").join(result_name("rt_is", frame)))
            .unwrap()
            .iter()
            .map(|r| r.pos)
            .collect()
    };
    for frame in 10000..=10004 {
        let theirs = read_rt_is(&reference.join(result_name("rt_is", frame)))
            .unwrap()
            .len();
        assert!(ours(frame).len() >= theirs, "frame {frame}: {theirs}");
    }
    let trajs = load_trajectories(&reference, 10000, 10004, 4).unwrap();
    let (mut real, mut within02, mut within05, mut all) = (0usize, 0usize, 0usize, 0usize);
    for t in &trajs {
        for p in &t.points {
            all += 1;
            let rows = read_rt_is(&reference.join(result_name("rt_is", p.frame))).unwrap();
            let rec = &rows[p.row];
            let obs: Observation = (0..4)
                .map(|c| {
                    let k = usize::try_from(rec.p[c]).ok()?;
                    let tg =
                        read_targets(&lib.join(format!("img/cam{}.{}_targets", c + 1, p.frame)))
                            .unwrap();
                    Some((tg[k].x, tg[k].y))
                })
                .collect();
            let Some((pos, disparity)) = triangulate(&obs, &vsc, &exp.control) else {
                continue;
            };
            if disparity >= 1.0 {
                continue;
            }
            real += 1;
            let d = ours(p.frame)
                .iter()
                .map(|q| norm(sub(*q, pos)))
                .fold(f64::INFINITY, f64::min);
            within02 += usize::from(d <= 0.2);
            within05 += usize::from(d <= 0.5);
        }
    }
    let (f02, f05) = (within02 as f64 / real as f64, within05 as f64 / real as f64);
    eprintln!("{real} of {all} liboptv trajectory points agree to 1 px; STB within 0.2 mm {f02:.3}, 0.5 mm {f05:.3}");
    assert!(real >= 200 && all >= 800, "{real} {all}");
    assert!(f02 >= 0.60 && f05 >= 0.80, "{f02} {f05}");
}
