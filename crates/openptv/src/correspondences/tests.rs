//! Unit tests: the grid search equals liboptv's scan; clique selection rules on hand-made
//! pair lists. (Agreement with optv on real and synthetic scenes: `tests/correspondences.rs`.)

use super::candidates::*;
use super::cliques::Selection;
use super::*;
use crate::params::VolumeParams;

pub(super) fn vpar(eps0: f64) -> VolumeParams {
    VolumeParams {
        x_lay: [-40.0, 40.0],
        zmin_lay: [-20.0, -20.0],
        zmax_lay: [25.0, 25.0],
        cn: 0.02,
        cnx: 0.02,
        cny: 0.02,
        csumg: 0.02,
        eps0,
        corrmin: 33.0,
    }
}

/// Deterministic xorshift generator in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Random candidate edges `(cam a, cam b, i, j, corr, dist)` among `n` cameras of `m`
/// targets each: every pair `(a < b, i, j)` with probability `dens`, scored by `score`.
fn random_edges(
    rng: &mut Rng,
    n: usize,
    m: usize,
    dens: f64,
    mut score: impl FnMut(&mut Rng) -> (f64, f64),
) -> Vec<(usize, usize, usize, usize, f64, f64)> {
    let mut e = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            for i in 0..m {
                for j in 0..m {
                    if rng.next() < dens {
                        let (corr, dist) = score(rng);
                        e.push((a, b, i, j, corr, dist));
                    }
                }
            }
        }
    }
    e
}

fn scene(rng: &mut Rng, n: usize) -> (Vec<Target>, Vec<FlatCoord>) {
    let targets: Vec<Target> = (0..n)
        .map(|i| Target {
            pnr: i as i32,
            x: 0.0,
            y: 0.0,
            n: 5 + (rng.next() * 40.0) as i32,
            nx: 2 + (rng.next() * 6.0) as i32,
            ny: 2 + (rng.next() * 6.0) as i32,
            sumg: 100 + (rng.next() * 5000.0) as i32,
            tnr: -1,
        })
        .collect();
    let mut crd: Vec<FlatCoord> = (0..n)
        .map(|pnr| FlatCoord {
            pnr,
            // Coarse coordinates make exact ties and points on cell boundaries common.
            x: ((rng.next() * 16.0 - 8.0) * 50.0).round() / 50.0,
            y: ((rng.next() * 12.0 - 6.0) * 50.0).round() / 50.0,
        })
        .collect();
    sort_coords_x(&mut crd);
    (targets, crd)
}

const BOUNDS: SensorBounds = SensorBounds {
    xmin: -7.68,
    xmax: 7.68,
    ymin: -6.144,
    ymax: 6.144,
};

#[test]
fn grid_equals_liboptv_scan_on_random_segments() {
    let mut rng = Rng(0x9e3779b97f4a7c15);
    for &(n, eps0) in &[
        (50usize, 0.2),
        (2000, 0.2),
        (2000, 0.02),
        (5000, 0.05),
        (300, 1.0),
    ] {
        let (targets, crd) = scene(&mut rng, n);
        let v = vpar(eps0);
        let grid = CandidateGrid::new(&crd, &targets, eps0);
        let mut scratch = Vec::new();
        for q in 0..400 {
            let mut p = || (rng.next() * 20.0 - 10.0, rng.next() * 16.0 - 8.0);
            let (a, mut b) = (p(), p());
            match q % 5 {
                0 => b.0 = a.0,                   // vertical (liboptv's xb += 1e-10)
                1 => b.1 = a.1,                   // horizontal
                2 => b = (a.0 + 0.01, a.1 + 3.0), // steep
                _ => {}
            }
            let reference = targets[q % n];
            for max in [None, Some(3), Some(MAXCAND)] {
                let (mut s, mut g) = (Vec::new(), Vec::new());
                let os =
                    find_candidate(&crd, &targets, (a, b), &reference, &v, &BOUNDS, max, &mut s);
                let og = grid.find(
                    &crd,
                    (a, b),
                    &reference,
                    &v,
                    &BOUNDS,
                    max,
                    &mut g,
                    &mut scratch,
                );
                assert_eq!(os, og, "n {n} eps {eps0} q {q}");
                assert_eq!(s, g, "n {n} eps {eps0} q {q} max {max:?}");
            }
        }
    }
}

#[test]
fn segment_off_sensor_is_reported() {
    let mut rng = Rng(7);
    let (targets, crd) = scene(&mut rng, 10);
    let mut out = Vec::new();
    let seg = ((20.0, 0.0), (30.0, 1.0));
    let o = find_candidate(
        &crd,
        &targets,
        seg,
        &targets[0],
        &vpar(0.2),
        &BOUNDS,
        None,
        &mut out,
    );
    assert_eq!(o, SearchOutcome::OffSensor);
    assert!(out.is_empty());
}

/// Builds pair lists for `n` cameras from explicit candidate tuples
/// `(c1, c2, i, j, corr, dist)`.
fn lists(
    n: usize,
    counts: &[usize],
    edges: &[(usize, usize, usize, usize, f64, f64)],
) -> Vec<PairList> {
    let mut out = Vec::new();
    for (a, &count) in counts.iter().enumerate().take(n) {
        for b in a + 1..n {
            let mut l = PairList {
                start: vec![0],
                cands: Vec::new(),
                idx: Vec::new(),
            };
            for i in 0..count {
                let mut c: Vec<Candidate> = edges
                    .iter()
                    .filter(|e| e.0 == a && e.1 == b && e.2 == i)
                    .map(|e| Candidate {
                        index: e.3 as u32,
                        corr: e.4,
                        dist: e.5,
                    })
                    .collect();
                c.sort_by_key(|c| c.index);
                l.cands.extend(c);
                l.start.push(l.cands.len());
            }
            l.idx = l.cands.iter().map(|c| c.index).collect();
            out.push(l);
        }
    }
    out
}

#[test]
fn triplets_take_leftovers_and_pairs_need_unambiguous_lists() {
    // 3 cameras, 2 targets each. Target 0 forms a strong triplet; target 1 of cam 0 has two
    // candidates in cam 1 (ambiguous, no pair) while cam 1 target 1 - cam 2 target 1 is a
    // lone candidate (pair).
    let e = [
        (0, 1, 0, 0, 100.0, 0.1),
        (0, 2, 0, 0, 100.0, 0.1),
        (1, 2, 0, 0, 100.0, 0.1),
        (0, 1, 1, 0, 100.0, 0.1),
        (0, 1, 1, 1, 100.0, 0.1),
        (1, 2, 1, 1, 90.0, 0.5),
    ];
    let l = lists(3, &[2, 2, 2], &e);
    let mut s = Selection::new(3, &[2, 2, 2], Limits::LIBOPTV.max_cliques);
    s.run(&l, 33.0, false);
    assert_eq!(s.counts, vec![1, 1]);
    assert_eq!(s.accepted[0].p, vec![0, 0, 0]);
    assert!((s.accepted[0].corr - 1000.0).abs() < 1e-9);
    assert_eq!(s.accepted[1].p, vec![-1, 1, 1]);
    assert!((s.accepted[1].corr - 180.0).abs() < 1e-9);
    // allCam_flag: with 3 cameras only triplets.
    let mut s = Selection::new(3, &[2, 2, 2], None);
    s.run(&l, 33.0, true);
    assert_eq!(s.counts, vec![1, 0]);
}

#[test]
fn mask_search_equals_plain_search_on_random_lists() {
    // Random dense pair lists (ground truth: the plain depth-first search, liboptv's loop
    // order); some base lists longer than the 64-bit masks, so both paths mix in one run;
    // repeated scores make tie order visible.
    let mut rng = Rng(0x5eed);
    for &(n, m, dens) in &[
        (4usize, 40usize, 0.15),
        (3, 100, 0.7),
        (3, 60, 0.2),
        (5, 30, 0.3),
    ] {
        let counts = vec![m; n];
        let e = random_edges(&mut rng, n, m, dens, |rng| {
            let corr = (1.0 + (rng.next() * 4.0).floor()) * 100.0;
            let dist = 0.05 * (1.0 + (rng.next() * 3.0).floor());
            (corr, dist)
        });
        let l = lists(n, &counts, &e);
        let long = l.iter().any(|l| (0..m).any(|i| l.of(i).len() > 64));
        assert_eq!(long, m > 64, "n {n} m {m}");
        for all_cam in [false, true] {
            let mut a = Selection::new(n, &counts, Limits::LIBOPTV.max_cliques);
            let mut b = Selection::new(n, &counts, Limits::LIBOPTV.max_cliques);
            b.use_masks = false;
            a.run(&l, 33.0, all_cam);
            b.run(&l, 33.0, all_cam);
            assert!(a.counts[0] > 0);
            assert_eq!(a.counts, b.counts, "n {n} m {m}");
            assert_eq!(a.accepted, b.accepted, "n {n} m {m}");
        }
    }
}

#[test]
fn selection_in_rounds_equals_the_full_sort() {
    // Ground truth: the full sort of every candidate clique (liboptv's quicksort order,
    // `use_rounds = false`). Dense random lists give thousands of cliques per stage;
    // continuous scores (distinct: the rounds decide) and scores on a coarse lattice (ties:
    // the rounds must leave the stage to the full sort), exact lists and lists with a
    // distance bound (an exact oracle returning the list distance scaled by 1 + s, s from
    // 0 to far beyond the bound).
    let mut rng = Rng(0xc0ffee);
    let (mut decided, mut undecided) = (0, 0);
    for &(n, m, dens, coarse) in &[
        (4usize, 60usize, 0.3, false),
        (4, 60, 0.3, true),
        (3, 120, 0.25, false),
        (3, 120, 0.25, true),
        (4, 40, 0.5, false),
    ] {
        let counts = vec![m; n];
        let e = random_edges(&mut rng, n, m, dens, |rng| {
            if coarse {
                (
                    (1.0 + (rng.next() * 40.0).floor()) * 100.0,
                    0.05 * (1.0 + (rng.next() * 3.0).floor()),
                )
            } else {
                (100.0 + 4000.0 * rng.next(), 0.01 + 0.2 * rng.next())
            }
        });
        let l = lists(n, &counts, &e);
        for (dist_err, scale) in [(0.0, 0.0), (1e-9, 0.0), (1e-9, 1e-12), (1e-6, 1e-7)] {
            let exact = |c1: usize, i: usize, c2: usize, j: usize| {
                let list = &l[c1 * (2 * n - c1 - 1) / 2 + (c2 - c1 - 1)];
                list.find(i, j)
                    .map_or(f64::NAN, |p| list.of(i)[p].dist * (1.0 + scale))
            };
            let oracle: ExactDistFn = &exact;
            let mut a = Selection::new(n, &counts, Limits::LIBOPTV.max_cliques);
            let mut b = Selection::new(n, &counts, Limits::LIBOPTV.max_cliques);
            b.use_rounds = false;
            for s in [&mut a, &mut b] {
                s.dist_err = dist_err;
                s.run_with(&l, 33.0, false, (dist_err > 0.0).then_some(oracle));
            }
            assert_eq!(b.rounds_stages + b.rounds_undecided, 0);
            assert!(a.counts[0] > 0);
            // The rounds never doubt where the full check does not (they check a subset
            // of its neighbours); where neither doubts, the same cliques in the same order
            // (scores settled by the oracle in the full check may differ by their bound).
            assert!(!a.doubt || b.doubt);
            if dist_err == 0.0 {
                assert_eq!(a.doubt, b.doubt);
                assert_eq!(a.accepted, b.accepted, "n {n} m {m} {coarse}");
            }
            if !a.doubt && !b.doubt {
                assert_eq!(a.counts, b.counts, "n {n} m {m} {coarse} {dist_err}");
                assert_eq!(a.accepted.len(), b.accepted.len());
                for (x, y) in a.accepted.iter().zip(&b.accepted) {
                    assert_eq!(x.p, y.p, "n {n} m {m} {coarse} {dist_err}");
                    assert!((x.corr - y.corr).abs() <= 1e-6 * y.corr.abs());
                }
            }
            decided += a.rounds_stages;
            undecided += a.rounds_undecided;
        }
    }
    // Both outcomes occur (the test is not vacuous).
    assert!(decided > 4 && undecided > 2, "{decided} {undecided}");
}

#[test]
fn greedy_selection_prefers_the_better_score_and_respects_corrmin() {
    // 2 cameras: both cam-0 targets see only cam-1 target 0; the better pair wins.
    let e = [(0, 1, 0, 0, 50.0, 1.0), (0, 1, 1, 0, 80.0, 1.0)];
    let l = lists(2, &[2, 1], &e);
    let mut s = Selection::new(2, &[2, 1], None);
    s.run(&l, 33.0, false);
    assert_eq!(s.counts, vec![1]);
    assert_eq!(s.accepted[0].p, vec![1, 0]);
    let mut s = Selection::new(2, &[2, 1], None);
    s.run(&l, 80.0, false); // strictly greater required
    assert_eq!(s.counts, vec![0]);
}

#[test]
fn max_cliques_truncates_the_candidate_list() {
    let e = [(0, 1, 0, 0, 50.0, 1.0), (0, 1, 1, 1, 80.0, 1.0)];
    let l = lists(2, &[2, 2], &e);
    let mut s = Selection::new(2, &[2, 2], Some(1));
    s.run(&l, 33.0, false);
    assert_eq!(s.counts, vec![1]);
    assert_eq!(s.accepted[0].p, vec![0, 0]);
    assert_eq!(s.truncated_stages, 1);
}

#[test]
fn single_camera_every_target_is_a_clique_in_x_order() {
    // optv's single_cam_correspondence: 3x3 grid of targets -> 9 cliques (py_bind test).
    use crate::camera::{AddedPar, Calibration, Exterior, Interior};
    use crate::params::{Chfield, ControlParams, MultimediaParams};
    let cpar = ControlParams {
        num_cams: 1,
        img_base_names: vec!["img".into()],
        cal_img_base_names: vec!["cal".into()],
        hp_flag: false,
        all_cam_flag: false,
        tiff_flag: false,
        imx: 320,
        imy: 240,
        pix_x: 0.01,
        pix_y: 0.01,
        chfield: Chfield::Frame,
        mm: MultimediaParams::AIR,
    };
    let cal = Calibration::new(
        Exterior::new([0.0, 0.0, 100.0], 0.0, 0.0, 0.0),
        Interior {
            xh: 0.0,
            yh: 0.0,
            cc: 10.0,
        },
        [0.0, 0.0, 50.0],
        AddedPar {
            k1: 0.0,
            k2: 0.0,
            k3: 0.0,
            p1: 0.0,
            p2: 0.0,
            scx: 1.0,
            she: 0.0,
        },
    )
    .unwrap();
    let targets: Vec<Target> = (0..9)
        .map(|k| Target {
            pnr: k,
            x: 100.0 + 40.0 * (2 - k % 3) as f64,
            y: 80.0 + 40.0 * (k / 3) as f64,
            n: 9,
            nx: 3,
            ny: 3,
            sumg: 100,
            tnr: -1,
        })
        .collect();
    let flat = flat_coords(&targets, &cpar, &cal, MATCHED_COORDS_TOL_MM);
    let res = correspondences(
        &[&targets],
        &[&flat],
        std::slice::from_ref(&cal),
        &cpar,
        &vpar(0.2),
        &CorrespondenceOptions::default(),
    );
    assert_eq!(res.counts, vec![9]);
    let xs: Vec<f64> = res
        .cliques
        .iter()
        .map(|c| flat[c.flat[0].unwrap()].x)
        .collect();
    assert!(xs.windows(2).all(|w| w[0] <= w[1]));
}

/// test_cavity's experiment (parameters, calibrations).
fn cavity() -> crate::formats::experiment::Experiment {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
    crate::formats::experiment::Experiment::load(&dir).unwrap()
}

/// Runs match_pairs and correspondences guarded and exact on one scene and checks that the
/// candidate lists (indices, correlations; distances within the guard's bound) and the
/// cliques are the same. Returns the guarded run's epipolar fallbacks.
fn guarded_equals_exact(
    targets: &[Vec<Target>],
    flat: &[Vec<FlatCoord>],
    exp: &crate::formats::experiment::Experiment,
    vpar: &VolumeParams,
) -> usize {
    let t: Vec<&[Target]> = targets.iter().map(|t| t.as_slice()).collect();
    let f: Vec<&[FlatCoord]> = flat.iter().map(|f| f.as_slice()).collect();
    let opts = CorrespondenceOptions::default();
    let g = match_pairs(&t, &f, &exp.cals, &exp.control, vpar, &opts, true);
    let e = match_pairs(&t, &f, &exp.cals, &exp.control, vpar, &opts, false);
    assert!(g.dist_err > 0.0 && g.dist_err < 1e-8, "{}", g.dist_err);
    assert_eq!(e.dist_err, 0.0);
    assert_eq!(g.truncated, e.truncated);
    for (lg, le) in g.lists.iter().zip(&e.lists) {
        assert_eq!(lg.start, le.start);
        assert_eq!(lg.idx, le.idx);
        for (a, b) in lg.cands.iter().zip(&le.cands) {
            assert_eq!(a.corr.to_bits(), b.corr.to_bits());
            assert!(
                (a.dist - b.dist).abs() <= g.dist_err,
                "{} {}",
                a.dist,
                b.dist
            );
        }
    }
    let run = |epipolar| {
        let o = CorrespondenceOptions {
            epipolar,
            ..Default::default()
        };
        correspondences(&t, &f, &exp.cals, &exp.control, vpar, &o)
    };
    let (rg, re) = (
        run(EpipolarProjection::Guarded),
        run(EpipolarProjection::Exact),
    );
    assert_eq!(re.epipolar_fallbacks + re.selection_fallbacks, 0);
    assert_eq!(rg.counts, re.counts);
    assert!(rg.counts[0] > 0);
    assert_eq!(rg.cliques.len(), re.cliques.len());
    for (a, b) in rg.cliques.iter().zip(&re.cliques) {
        assert_eq!((&a.flat, &a.pnr), (&b.flat, &b.pnr));
        assert!((a.corr - b.corr).abs() <= 1e-8 * b.corr.abs());
    }
    g.fallbacks
}

/// liboptv's detected targets of test_cavity `frame` (reference_liboptv/detect), the first
/// `keep` per camera of cameras 1..=`cams`, and their flat coordinates.
fn cavity_frame(
    exp: &crate::formats::experiment::Experiment,
    frame: i32,
    keep: usize,
    cams: usize,
) -> (Vec<Vec<Target>>, Vec<Vec<FlatCoord>>) {
    let targets: Vec<Vec<Target>> = (1..=cams)
        .map(|c| {
            let p = exp
                .dir
                .join(format!("reference_liboptv/detect/cam{c}.{frame}_targets"));
            let mut t = crate::formats::targets::read_targets(&p).unwrap();
            t.truncate(keep);
            t
        })
        .collect();
    let flat: Vec<Vec<FlatCoord>> = targets
        .iter()
        .zip(&exp.cals)
        .map(|(t, c)| flat_coords(t, &exp.control, c, MATCHED_COORDS_TOL_MM))
        .collect();
    (targets, flat)
}

#[test]
fn guarded_epipolar_equals_exact_on_test_cavity() {
    // Ground truth: the exact (libm) projection, itself byte-identical to liboptv on these
    // frames (tests/sequence_test_cavity.rs).
    let exp = cavity();
    for frame in [10000, 10003] {
        let (targets, flat) = cavity_frame(&exp, frame, usize::MAX, 4);
        let fb = guarded_equals_exact(&targets, &flat, &exp, &exp.volume);
        assert!(fb < 10, "{fb} fallbacks");
    }
}

#[test]
fn selection_in_rounds_decides_every_large_test_cavity_stage() {
    // test_cavity frames 10000-10004 (liboptv's detected targets), guarded pair lists as
    // the default path builds them: every stage with enough cliques for the rounds is
    // decided by them (quadruplets and triplets), with the full sort's result (ground
    // truth: `use_rounds = false`), and no doubt is left.
    let exp = cavity();
    let (cpar, vpar) = (&exp.control, &exp.volume);
    for frame in 10000..=10004 {
        let (targets, flat) = cavity_frame(&exp, frame, usize::MAX, 4);
        let t: Vec<&[Target]> = targets.iter().map(|t| t.as_slice()).collect();
        let f: Vec<&[FlatCoord]> = flat.iter().map(|f| f.as_slice()).collect();
        let opts = CorrespondenceOptions::default();
        let pairs = match_pairs(&t, &f, &exp.cals, cpar, vpar, &opts, true);
        let exact = |c1: usize, i: usize, c2: usize, j: usize| {
            let Some(ray) = pairs.rays[c1][i].as_ref() else {
                return f64::NAN;
            };
            let seg = epi_segment(ray, &exp.cals[c2], cpar, vpar);
            let p = &flat[c2][j];
            candidates::exact_distance(seg, vpar.eps0, &pairs.bounds[c2], p.x, p.y)
                .unwrap_or(f64::NAN)
        };
        let counts: Vec<usize> = flat.iter().map(|f| f.len()).collect();
        let run = |rounds: bool| {
            let mut s = Selection::new(4, &counts, opts.limits.max_cliques);
            s.use_rounds = rounds;
            s.dist_err = pairs.dist_err;
            s.run_with(&pairs.lists, vpar.corrmin, cpar.all_cam_flag, Some(&exact));
            s
        };
        let (a, b) = (run(true), run(false));
        assert!(!a.doubt && !b.doubt, "frame {frame}");
        assert_eq!(
            (a.rounds_stages, a.rounds_undecided),
            (2, 0),
            "frame {frame}"
        );
        assert_eq!(a.counts, b.counts);
        assert!(a.counts[0] > 400, "{:?}", a.counts);
        let p = |s: &Selection| s.accepted.iter().map(|c| c.p.clone()).collect::<Vec<_>>();
        assert_eq!(p(&a), p(&b), "frame {frame}");
    }
}

#[test]
fn guarded_epipolar_equals_exact_on_random_scenes() {
    // Random particles in test_cavity's volume seen by its 4 cameras (exact projections plus
    // 1e-4 mm noise), as tools/bench_corresp.py's generator, at two band widths.
    let exp = cavity();
    let mut rng = Rng(0xc0ffee);
    for &(n, eps0) in &[(3000usize, 0.01), (1500, 0.05)] {
        let mut vpar = exp.volume;
        vpar.eps0 = eps0;
        let mut targets: Vec<Vec<Target>> = vec![Vec::new(); 4];
        let mut flat: Vec<Vec<FlatCoord>> = vec![Vec::new(); 4];
        for _ in 0..n {
            let p = [
                rng.next() * 80.0 - 40.0,
                rng.next() * 80.0 - 30.0,
                rng.next() * 45.0 - 20.0,
            ];
            let (size, sumg) = (
                6 + (rng.next() * 24.0) as i32,
                300 + (rng.next() * 2700.0) as i32,
            );
            for c in 0..4 {
                let (x, y) = flat_image_coord(p, &exp.cals[c], &exp.control.mm);
                let pnr = targets[c].len();
                targets[c].push(Target {
                    pnr: pnr as i32,
                    x: 0.0,
                    y: 0.0,
                    n: size,
                    nx: 4,
                    ny: 4,
                    sumg,
                    tnr: -1,
                });
                flat[c].push(FlatCoord {
                    pnr,
                    x: x + (rng.next() - 0.5) * 2e-4,
                    y: y + (rng.next() - 0.5) * 2e-4,
                });
            }
        }
        for f in flat.iter_mut() {
            // Shuffle (so that camera indices differ), then liboptv's x sort.
            for k in (1..f.len()).rev() {
                f.swap(k, (rng.next() * (k + 1) as f64) as usize);
            }
            sort_coords_x(f);
        }
        let fb = guarded_equals_exact(&targets, &flat, &exp, &vpar);
        assert!(fb < n / 100, "{fb} fallbacks");
    }
}

#[test]
fn guarded_search_falls_back_at_a_doubtful_test() {
    // One coordinate exactly at the band's edge distance (tol) from a horizontal segment:
    // with a bound of 1e-12 mm on the end points the test is undecidable -> None; 1 um
    // inside it is certain and gives the exact search's candidate.
    let targets: Vec<Target> = (0..2)
        .map(|i| Target {
            pnr: i,
            x: 0.0,
            y: 0.0,
            n: 10,
            nx: 3,
            ny: 3,
            sumg: 100,
            tnr: -1,
        })
        .collect();
    let v = vpar(0.25);
    let seg = ((-2.0, 1.0), (2.0, 1.0));
    for (y, doubtful) in [(1.25, true), (1.249999, false)] {
        let crd = vec![
            FlatCoord {
                pnr: 0,
                x: -3.0,
                y: 0.0,
            },
            FlatCoord { pnr: 1, x: 0.5, y },
        ];
        let grid = CandidateGrid::new(&crd, &targets, 0.25);
        let (mut out, mut scratch) = (Vec::new(), Vec::new());
        let got = grid.find_guarded(
            &crd,
            seg,
            1e-12,
            &targets[0],
            &v,
            &BOUNDS,
            None,
            &mut out,
            &mut scratch,
            &mut Vec::new(),
        );
        assert_eq!(got.is_none(), doubtful, "y {y}");
        if !doubtful {
            let mut exact = Vec::new();
            grid.find(
                &crd,
                seg,
                &targets[0],
                &v,
                &BOUNDS,
                None,
                &mut exact,
                &mut scratch,
            );
            assert_eq!(exact.len(), 1);
            assert_eq!(out, exact);
        }
    }
}

#[test]
fn doubtful_score_order_is_settled_exactly_or_flagged() {
    // Two pairs with equal fast scores (100 / 0.5): with a distance bound they are in doubt.
    // An exact oracle that separates them settles the order (the better one first); one
    // that confirms the tie flags the frame for the exact path (liboptv's tie order).
    let e = [(0, 1, 0, 0, 100.0, 0.5), (0, 1, 1, 1, 100.0, 0.5)];
    let l = lists(2, &[2, 2], &e);
    let separate = |_: usize, i: usize, _: usize, _: usize| if i == 1 { 0.4 } else { 0.5 };
    let tie = |_: usize, _: usize, _: usize, _: usize| 0.5;
    for (oracle, doubt) in [
        (&separate as ExactDistFn, false),
        (&tie as ExactDistFn, true),
    ] {
        let mut s = Selection::new(2, &[2, 2], None);
        s.dist_err = 1e-9;
        s.run_with(&l, 33.0, false, Some(oracle));
        assert_eq!(s.exact_scores, 2);
        assert_eq!(s.doubt, doubt);
        if !doubt {
            assert_eq!(s.accepted[0].p, vec![1, 1]);
            assert_eq!(s.accepted[0].corr, 250.0);
        }
    }
    // Without a bound (exact lists) nothing is checked.
    let mut s = Selection::new(2, &[2, 2], None);
    s.run(&l, 33.0, false);
    assert!(!s.doubt && s.exact_scores == 0);
}

type ExactDistFn<'a> = &'a (dyn Fn(usize, usize, usize, usize) -> f64 + Sync);

#[test]
fn reused_workspace_gives_the_fresh_result() {
    // One workspace through test_cavity frames of different sizes (full frames, a frame cut
    // to its first 300 targets per camera, 3 and 2 of its cameras), each compared with a
    // fresh workspace's result (ground truth: the unpooled computation): stale contents
    // of the reused buffers (grids, pair lists, clique buffers, mask states) would change
    // cliques, scores or counts.
    let exp = cavity();
    let mut ws = Workspace::default();
    for &(frame, keep, cams, exact) in &[
        (10000, usize::MAX, 4, false),
        (10001, 300, 4, false),
        (10002, usize::MAX, 3, true),
        (10003, usize::MAX, 4, false),
        (10004, 500, 2, false),
        (10000, usize::MAX, 4, true),
    ] {
        let (targets, flat) = cavity_frame(&exp, frame, keep, cams);
        let t: Vec<&[Target]> = targets.iter().map(|t| t.as_slice()).collect();
        let f: Vec<&[FlatCoord]> = flat.iter().map(|f| f.as_slice()).collect();
        let opts = CorrespondenceOptions {
            epipolar: if exact {
                EpipolarProjection::Exact
            } else {
                EpipolarProjection::Guarded
            },
            ..Default::default()
        };
        let cals = &exp.cals[..cams];
        let reused = correspondences_in(&t, &f, cals, &exp.control, &exp.volume, &opts, &mut ws);
        let fresh = correspondences_in(
            &t,
            &f,
            cals,
            &exp.control,
            &exp.volume,
            &opts,
            &mut Workspace::default(),
        );
        assert!(fresh.cliques.len() > 10, "frame {frame}");
        assert_eq!(reused, fresh, "frame {frame} keep {keep} cams {cams}");
    }
}

#[test]
fn batched_fast_segments_equal_one_pair_segments() {
    // Reference: `fast_epi_segment` (one pair of refraction iterations per ray), the form
    // the guarded search used before the batching; the batch must give bit-equal segments
    // and bounds, also around missing rays and in a short last group.
    let exp = cavity();
    let (_, flat) = cavity_frame(&exp, 10000, 203, 4);
    let (cpar, vpar) = (&exp.control, &exp.volume);
    let mut rays: Vec<Option<Ray>> = flat[0]
        .iter()
        .map(|f| Some(ray_tracing(f.x, f.y, &exp.cals[0], &cpar.mm)))
        .collect();
    for k in [0, 5, 6, 7, 100, 202] {
        rays[k] = None;
    }
    let mut out = Vec::new();
    let mut some = 0;
    for cal2 in &exp.cals[1..] {
        for len in [rays.len(), 1, 2, 3, 5, 9] {
            fast_epi_segments(&rays[..len], cal2, cpar, vpar, &mut out);
            assert_eq!(out.len(), len);
            for (ray, got) in rays[..len].iter().zip(&out) {
                let want = ray
                    .as_ref()
                    .and_then(|r| fast_epi_segment(r, cal2, cpar, vpar));
                let bits = |s: &Option<(Segment, f64)>| {
                    s.map(|(((a, b), (c, d)), e)| [a, b, c, d, e].map(f64::to_bits))
                };
                assert_eq!(bits(got), bits(&want));
                some += want.is_some() as usize;
            }
        }
    }
    // The comparison is not vacuous: most rays have a bounded fast segment.
    assert!(some > 500, "{some}");
}
