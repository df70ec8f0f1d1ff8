//! `openptv postprocess` and `openptv plot` on test_cavity: the liboptv pipeline is run
//! first (`openptv run`, its results equal liboptv 0.3.2's) into a temporary folder, then the
//! plots are drawn and kept in target/plot-artifacts/ (PNG + SVG), and the filtered table
//! is checked against the raw export of the same trajectories.

use std::path::{Path, PathBuf};

mod common;
use common::{bin, ok};

fn run_cavity(out: &Path) {
    ok(bin()
        .args([
            "run",
            "data/test_cavity",
            "--first",
            "10000",
            "--last",
            "10004",
            "--out",
        ])
        .arg(out));
}

fn artifacts() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/plot-artifacts")
}

fn frames() -> [&'static str; 4] {
    ["--first", "10000", "--last", "10004"]
}

/// The three figures, as PNG of the requested size and SVG with their captions, from
/// central differences and from the fit (a cubic over the 5 frames, noise given: 5 frames
/// cannot measure it).
#[test]
fn plots_for_test_cavity() {
    let tmp = tempfile::tempdir().unwrap();
    run_cavity(tmp.path());
    let res = tmp.path().join("res");
    for (sub, extra) in [
        ("raw", vec![]),
        (
            "filtered",
            vec!["--filter", "--half-window", "2", "--noise", "0.02"],
        ),
    ] {
        let dir = artifacts().join(sub);
        let _ = std::fs::remove_dir_all(&dir);
        let said = ok(bin()
            .arg("plot")
            .arg(tmp.path())
            .args(frames())
            .arg("--results")
            .arg(&res)
            .arg("--out")
            .arg(&dir)
            .args(["--size", "1000,750"])
            .args(&extra));
        assert!(
            said.contains("trajectories") && said.contains("6 files"),
            "{said}"
        );
        for name in ["trajectories", "pdfs", "counts"] {
            let png = image::open(dir.join(format!("{name}.png")))
                .unwrap()
                .to_rgb8();
            assert_eq!(png.dimensions(), (1000, 750));
            // Drawn, not blank: many distinct colours.
            let mut colours: Vec<[u8; 3]> = png.pixels().map(|p| p.0).collect();
            colours.sort();
            colours.dedup();
            assert!(colours.len() > 20, "{name}: {} colours", colours.len());
            let svg = std::fs::read_to_string(dir.join(format!("{name}.svg"))).unwrap();
            assert!(svg.starts_with("<svg"), "{name}");
            let caption = match name {
                "trajectories" => "trajectories, frames 10000..10004",
                "pdfs" => "PDF of velocity",
                _ => "particles per frame",
            };
            assert!(svg.contains(caption), "{name}: no {caption:?}");
        }
        let svg = std::fs::read_to_string(dir.join("trajectories.svg")).unwrap();
        let method = if sub == "raw" {
            "central differences"
        } else {
            "order-3 fit over 5 frames"
        };
        assert!(svg.contains(method), "{sub}");
    }
    // A bad size is a usage error.
    let o = bin()
        .arg("plot")
        .arg(tmp.path())
        .args(["--size", "10,10"])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The filtered table holds every point of the raw export (same trajectories, frames, and
/// measured positions), the grid file has one value per bin, and without a noise value
/// 5 frames are reported as too short to measure it.
#[test]
fn postprocess_keeps_every_point() {
    let tmp = tempfile::tempdir().unwrap();
    run_cavity(tmp.path());
    let res = tmp.path().join("res");
    let raw = tmp.path().join("raw.csv");
    ok(bin()
        .arg("export")
        .arg(tmp.path())
        .args(frames())
        .arg("--results")
        .arg(&res)
        .arg("--out")
        .arg(&raw));
    let o = bin()
        .arg("postprocess")
        .arg(tmp.path())
        .args(frames())
        .arg("--results")
        .arg(&res)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("7 frames"), "{err}");
    let filt = tmp.path().join("f.csv");
    let grid = tmp.path().join("g.vtk");
    let said = ok(bin()
        .arg("postprocess")
        .arg(tmp.path())
        .args(frames())
        .arg("--results")
        .arg(&res)
        .args([
            "--half-window",
            "2",
            "--noise",
            "0.02",
            "--gradient-radius",
            "15",
        ])
        .args(["--grid=-60,-60,-60,60,60,60,3,3,3", "--out"])
        .arg(&filt)
        .arg("--grid-out")
        .arg(&grid));
    assert!(said.contains("order-3 fit over 5 frames"), "{said}");
    let rows = |p: &Path| -> Vec<Vec<String>> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(String::from).collect())
            .collect()
    };
    let (r, f) = (rows(&raw), rows(&filt));
    assert_eq!(r.len(), f.len());
    assert!(f.iter().all(|row| row.len() == 31));
    for (a, b) in r.iter().zip(&f) {
        assert_eq!(a[..2], b[..2], "trajectory and frame");
        // Measured position (x_raw, y_raw, z_raw) = the export's position.
        assert_eq!(a[2..5], b[11..14]);
    }
    let with_tensor = f.iter().filter(|row| row[30] != "0").count();
    assert!(
        with_tensor * 2 > f.len(),
        "{with_tensor} of {} with a gradient",
        f.len()
    );
    let vtk = std::fs::read_to_string(&grid).unwrap();
    assert!(vtk.contains("DIMENSIONS 4 4 4\nORIGIN -60 -60 -60\nSPACING 40 40 40\nCELL_DATA 27\n"));
    let count_lines = vtk
        .split("LOOKUP_TABLE default\n")
        .nth(1)
        .unwrap()
        .lines()
        .take_while(|l| !l.starts_with("VECTORS"))
        .count();
    assert_eq!(count_lines, 27);
}
