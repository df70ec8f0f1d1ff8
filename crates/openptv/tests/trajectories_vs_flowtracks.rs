//! Trajectories from liboptv's links, against flowtracks.
//!
//! Reference: data/test_cavity/reference_flowtracks/trajectories.csv, written by
//! `tools/gen_flowtracks_fixture.py` with flowtracks 1.8.0 (the package PyPTV uses to show
//! and export trajectories) from liboptv 0.3.2's backward-pass `ptv_is` files of test_cavity,
//! frames 10000-10004. flowtracks gives positions in metres and forward-difference velocities
//! per frame (zero at a trajectory's last point); openptv-rs keeps mm and uses central
//! differences, so the test converts: same ids, same points, same positions, and our forward
//! differences equal flowtracks' velocities.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use openptv::pipeline::export::load_trajectories;

fn cavity() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity")
}

/// trajid -> [(frame, pos m, vel m/frame)].
type Reference = BTreeMap<usize, Vec<(i32, [f64; 3], [f64; 3])>>;

fn reference() -> Reference {
    let text =
        std::fs::read_to_string(cavity().join("reference_flowtracks/trajectories.csv")).unwrap();
    let mut out = Reference::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let v: Vec<f64> = f[2..].iter().map(|x| x.parse().unwrap()).collect();
        out.entry(f[0].parse().unwrap()).or_default().push((
            f[1].parse().unwrap(),
            [v[0], v[1], v[2]],
            [v[3], v[4], v[5]],
        ));
    }
    out
}

#[test]
fn same_trajectories_as_flowtracks_on_test_cavity() {
    let want = reference();
    let res = cavity().join("reference_liboptv/backward");
    let got = load_trajectories(&res, 10000, 10004, 1).unwrap();
    // flowtracks loses the one-point trajectories of the first frame (it files them but
    // never yields them): 584 rows of ptv_is.10000 have no link in either direction. Every
    // other trajectory is the same.
    assert_eq!(want.len(), 2748);
    let (extra, common): (Vec<_>, Vec<_>) = got.iter().partition(|t| !want.contains_key(&t.id));
    assert_eq!(extra.len(), 584);
    assert!(extra
        .iter()
        .all(|t| t.len() == 1 && t.points[0].frame == 10000));
    assert_eq!(common.len(), want.len());
    for t in common {
        let w = &want[&t.id];
        assert_eq!(t.len(), w.len(), "trajectory {}", t.id);
        for (k, (p, (frame, pos, vel))) in t.points.iter().zip(w).enumerate() {
            assert_eq!(p.frame, *frame, "trajectory {} point {k}", t.id);
            for c in 0..3 {
                assert!(
                    (p.pos[c] / 1000.0 - pos[c]).abs() < 1e-15,
                    "{} {k} {c}",
                    t.id
                );
                let fwd = match t.points.get(k + 1) {
                    Some(n) => (n.pos[c] - p.pos[c]) / 1000.0,
                    None => 0.0,
                };
                assert!(
                    (fwd - vel[c]).abs() < 1e-12,
                    "{} {k} {c}: {fwd} {}",
                    t.id,
                    vel[c]
                );
            }
        }
    }
    // The length filter keeps ids.
    let long = load_trajectories(&res, 10000, 10004, 2).unwrap();
    assert_eq!(long.len(), want.values().filter(|w| w.len() >= 2).count());
    assert!(long
        .iter()
        .all(|t| t.len() >= 2 && t.len() == want[&t.id].len()));
}

/// A link that does not point back is an error naming the files' folder and the rows.
#[test]
fn broken_link_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let src = cavity().join("reference_liboptv/backward");
    for f in [10000, 10001] {
        let name = format!("ptv_is.{f}");
        std::fs::copy(src.join(&name), dir.path().join(&name)).unwrap();
    }
    let p = dir.path().join("ptv_is.10001");
    let text = std::fs::read_to_string(&p).unwrap();
    // Cut the back link of the first row that has one.
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let k = (1..lines.len())
        .find(|&k| lines[k].split_whitespace().next().unwrap() != "-1")
        .unwrap();
    let rest: Vec<&str> = lines[k].split_whitespace().skip(1).collect();
    lines[k] = format!("  -1 {}", rest.join(" "));
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    let e = load_trajectories(dir.path(), 10000, 10001, 1)
        .unwrap_err()
        .to_string();
    assert!(e.contains("but row") && e.contains("has prev -1"), "{e}");
    assert!(e.contains(&dir.path().display().to_string()), "{e}");
    // A missing file names it.
    let e = load_trajectories(dir.path(), 10000, 10002, 1)
        .unwrap_err()
        .to_string();
    assert!(e.contains("ptv_is.10002"), "{e}");
}
