//! `openptv export` on liboptv 0.3.2's backward-pass results of test_cavity
//! (data/test_cavity/reference_liboptv/backward): the CSV's trajectories equal flowtracks
//! 1.8.0's (data/test_cavity/reference_flowtracks/trajectories.csv, from
//! tools/gen_flowtracks_fixture.py; flowtracks works in metres), the VTK and ParaView
//! layouts hold the same points, and the inputs are left untouched.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{cavity, copy_dir};

fn export(exp: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_openptv"))
        .arg("export")
        .arg(exp)
        .args(["--first", "10000", "--last", "10004"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn export_matches_flowtracks_in_three_layouts() {
    let exp = tempfile::tempdir().unwrap();
    let c = cavity();
    copy_dir(&c.join("parameters"), &exp.path().join("parameters"));
    copy_dir(
        &c.join("reference_liboptv/backward"),
        &exp.path().join("res"),
    );
    let inputs: Vec<(PathBuf, Vec<u8>)> = std::fs::read_dir(exp.path().join("res"))
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            (p.clone(), std::fs::read(&p).unwrap())
        })
        .collect();

    // flowtracks: trajid -> [(frame, pos in m)], trajectories of 2 frames or more.
    let text = std::fs::read_to_string(c.join("reference_flowtracks/trajectories.csv")).unwrap();
    let mut want: BTreeMap<usize, Vec<(i32, [f64; 3])>> = BTreeMap::new();
    for l in text.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let p: Vec<f64> = f[2..5].iter().map(|x| x.parse().unwrap()).collect();
        want.entry(f[0].parse().unwrap())
            .or_default()
            .push((f[1].parse().unwrap(), [p[0], p[1], p[2]]));
    }
    want.retain(|_, v| v.len() >= 2);

    let o = export(exp.path(), &["--frame-rate", "50"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(exp.path().join("res/trajectories.csv")).unwrap();
    let mut got: BTreeMap<usize, Vec<(i32, [f64; 3])>> = BTreeMap::new();
    let mut n_rows = 0;
    for l in csv.lines().skip(1) {
        let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(f.len(), 11, "{l}");
        got.entry(f[0] as usize)
            .or_default()
            .push((f[1] as i32, [f[2], f[3], f[4]]));
        n_rows += 1;
    }
    assert_eq!(got.len(), want.len());
    for (id, w) in &want {
        let g = &got[id];
        assert_eq!(g.len(), w.len(), "trajectory {id}");
        for ((gf, gp), (wf, wp)) in g.iter().zip(w) {
            assert_eq!(gf, wf);
            for k in 0..3 {
                assert!((gp[k] / 1000.0 - wp[k]).abs() < 1e-15, "{id} {gf}");
            }
        }
    }
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains(&format!(
            "{} trajectories of at least 2 frames ({n_rows} points",
            want.len()
        )),
        "{stdout}"
    );
    assert!(stdout.contains("mm/s^2 at 50 frames/s"), "{stdout}");

    let o = export(exp.path(), &["--format", "vtk"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let vtk = std::fs::read_to_string(exp.path().join("res/trajectories.vtk")).unwrap();
    assert!(vtk.contains(&format!("\nPOINTS {n_rows} double\n")));
    assert!(vtk.contains(&format!("\nLINES {} {}\n", want.len(), want.len() + n_rows)));

    let pv = exp.path().join("pv");
    let o = export(
        exp.path(),
        &["--format", "paraview", "--out", pv.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut pv_rows = 0;
    for frame in 10000..=10004 {
        let t = std::fs::read_to_string(pv.join(format!("ptv_{frame:05}.txt"))).unwrap();
        assert!(t.starts_with("particle,x,y,z,dx,dy,dz\n"));
        pv_rows += t.lines().count() - 1;
    }
    assert_eq!(pv_rows, n_rows);

    for (p, bytes) in inputs {
        assert_eq!(std::fs::read(&p).unwrap(), bytes, "{} changed", p.display());
    }
}

#[test]
fn export_errors_name_the_problem() {
    let exp = tempfile::tempdir().unwrap();
    let c = cavity();
    copy_dir(&c.join("parameters"), &exp.path().join("parameters"));
    // No results yet: bad input naming the first missing file.
    let o = export(exp.path(), &[]);
    assert_eq!(o.status.code(), Some(3));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("res/ptv_is.10000"), "{err}");
    let o = export(exp.path(), &["--min-len", "0"]);
    assert_eq!(o.status.code(), Some(2));
    let o = export(exp.path(), &["--frame-rate", "-3"]);
    assert_eq!(o.status.code(), Some(2));
    // With both ends given no parameters are read: a reversed range is a usage error
    // even in a folder without them.
    let bare = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_openptv"))
        .arg("export")
        .arg(bare.path())
        .args(["--first", "5", "--last", "3"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--first 5 is after --last 3"));
}
