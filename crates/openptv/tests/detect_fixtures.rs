//! Image preprocessing and detection against liboptv 0.3.2 on small seeded random images.
//! Reference values: `tools/gen_detect_fixtures.py` (optv's `preprocess_image`,
//! `target_recognition` + `TargetArray.sort_y()`), committed under
//! `tests/fixtures/detect/`; and py_bind's `frame/` target files (data/liboptv_fodder).

use std::path::{Path, PathBuf};

use openptv::detection::{sort_targets_y, targ_rec, TargRecOptions};
use openptv::formats::targets::read_targets;
use openptv::image_processing::{prepare_image, GreyImage, HighpassFilter};
use openptv::params::{Chfield, TargetParams};
use openptv::target::Target;

/// Centroids are computed with the same f64 operations as liboptv: agreement to the last
/// bit is expected; this bound (pixels) only absorbs the decimal round trip of the fixture.
const POSITION_TOL_PX: f64 = 1e-9;

fn fixture(name: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/detect")
        .join(name);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn nums<T: std::str::FromStr>(line: &str) -> Vec<T>
where
    T::Err: std::fmt::Debug,
{
    line.split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect()
}

fn read_image<'a>(lines: &mut impl Iterator<Item = &'a str>, w: usize, h: usize) -> GreyImage<u8> {
    let mut d = Vec::with_capacity(w * h);
    for _ in 0..h {
        d.extend(nums::<u8>(lines.next().unwrap()));
    }
    GreyImage::new(w, h, d).unwrap()
}

#[test]
fn highpass_equals_liboptv() {
    let text = fixture("highpass.txt");
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let mut n = 0;
    while let Some(head) = lines.next() {
        let v: Vec<usize> = nums(head.strip_prefix("case ").unwrap());
        let (w, h, dim, filt, ch) = (v[0], v[1], v[2], v[3], v[4]);
        let img = read_image(&mut lines, w, h);
        let want = read_image(&mut lines, w, h);
        let filter = if filt == 1 {
            HighpassFilter::Lowpass3
        } else {
            HighpassFilter::None
        };
        let got =
            prepare_image(&img, dim, &filter, Chfield::from_code(ch as i64).unwrap()).unwrap();
        assert_eq!(got, want, "case {head}");
        n += 1;
    }
    assert_eq!(n, 52);
}

#[test]
fn targ_rec_equals_liboptv() {
    let text = fixture("targets.txt");
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let mut n = 0;
    while let Some(head) = lines.next() {
        let v: Vec<i32> = nums(head.strip_prefix("case ").unwrap());
        let (w, h) = (v[0] as usize, v[1] as usize);
        let tpar = TargetParams {
            gvthres: vec![v[2]],
            discont: v[3],
            nnmin: v[4],
            nnmax: v[5],
            nxmin: v[6],
            nxmax: v[7],
            nymin: v[8],
            nymax: v[9],
            sumg_min: v[10],
            cr_sz: 0,
        };
        let img = read_image(&mut lines, w, h);
        let count: usize = lines
            .next()
            .unwrap()
            .strip_prefix("targets ")
            .unwrap()
            .parse()
            .unwrap();
        let want: Vec<Vec<f64>> = (0..count).map(|_| nums(lines.next().unwrap())).collect();
        let mut got = targ_rec(&img, &tpar, 0, &TargRecOptions::default()).unwrap();
        sort_targets_y(&mut got);
        assert_eq!(got.len(), count, "case {head}");
        for (g, w) in got.iter().zip(&want) {
            let ints = [g.pnr, g.n, g.nx, g.ny, g.sumg, g.tnr];
            let wints = [w[0], w[3], w[4], w[5], w[6], w[7]].map(|v| v as i32);
            assert_eq!(ints, wints, "case {head}");
            assert!(
                (g.x - w[1]).abs() <= POSITION_TOL_PX,
                "case {head}: x {} vs {}",
                g.x,
                w[1]
            );
            assert!(
                (g.y - w[2]).abs() <= POSITION_TOL_PX,
                "case {head}: y {} vs {}",
                g.y,
                w[2]
            );
        }
        n += 1;
    }
    assert_eq!(n, 10);
}

fn fodder(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/liboptv_fodder/frame")
        .join(name)
}

/// optv test_framebuf.py: `sort_y` of `cam1_reversed.0333_targets` equals
/// `cam1.0333_targets`.
#[test]
fn sort_y_restores_reversed_file() {
    let mut rev: Vec<Target> = read_targets(&fodder("cam1_reversed.0333_targets")).unwrap();
    let want = read_targets(&fodder("cam1.0333_targets")).unwrap();
    sort_targets_y(&mut rev);
    assert_eq!(rev, want);
}
