//! STB tests with known truth in test_cavity's four cameras (refraction through a window
//! into water, Brown distortion).

use super::*;
use crate::formats::experiment::Experiment;
use crate::ipr::residual::render_image;
use crate::score::{score, FrameInput, LinkFrame, DEFAULT_TOLERANCE_MM};
use crate::synth::{self, SynthParams};
use std::path::PathBuf;

fn cavity() -> Experiment {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
    Experiment::load(&dir).expect("data/test_cavity loads")
}

fn params() -> StbParams {
    let mut p = StbParams::default();
    p.ipr.background = vec![20.0];
    p.residual_ipr.background = vec![20.0];
    p
}

/// A track of 4 points under uniform acceleration; returns the tracks and the true next
/// position.
fn accelerating_track(exp: &Experiment, x0: Vec3, amp: f64) -> (Track, Vec3) {
    let (v, a) = ([0.3, -0.2, 0.1], [0.01, 0.02, -0.015]);
    let at = |t: f64| -> Vec3 { std::array::from_fn(|k| x0[k] + v[k] * t + 0.5 * a[k] * t * t) };
    let particles = (0..4)
        .map(|i| IprParticle::new(at(i as f64), amp, &exp.cals, &exp.control))
        .collect();
    (
        Track {
            start: 0,
            particles,
            active: true,
        },
        at(4.0),
    )
}

fn model_images(parts: &[IprParticle], exp: &Experiment, prm: &StbParams) -> Vec<Vec<f32>> {
    let blank = vec![vec![20.0f32; exp.control.imx * exp.control.imy]; exp.cals.len()];
    let setup = IprSetup::new(&blank, &exp.cals, &exp.control, &exp.volume, &prm.ipr).unwrap();
    (0..exp.cals.len())
        .map(|k| render_image(parts, k, &setup.models[k]))
        .collect()
}

/// A long track is predicted, and the prediction is shaken onto the particle's true
/// position through refraction, although the particle in the images is 0.8 object-space
/// px off the prediction (a random-acceleration kick). Truth by construction (noise-free
/// model images); tolerance 1e-3 mm (the IPR shake's own accuracy on such images).
#[test]
fn prediction_shaken_back_to_truth_through_refraction() {
    const TOL_MM: f64 = 1e-3;
    let exp = cavity();
    let prm = params();
    let (tr, next) = accelerating_track(&exp, [3.0, 6.0, 2.0], 120.0);
    let px = crate::ipr::mm_per_px(&exp.cals, &exp.control, &exp.volume);
    let kick = 0.8 * px / 3f64.sqrt();
    let truth = [next[0] + kick, next[1] - kick, next[2] + kick];
    let real = IprParticle::new(truth, 120.0, &exp.cals, &exp.control);
    let images = model_images(&[real], &exp, &prm);
    let mut tracks = vec![tr];
    let st = forward_frame(
        &mut tracks,
        &mut None,
        4,
        &images,
        &exp.cals,
        &exp.control,
        &exp.volume,
        &prm,
    )
    .unwrap();
    assert_eq!((st.predicted, st.lost, st.started), (1, 0, 0), "{st:?}");
    assert_eq!(tracks.len(), 1);
    let p = tracks[0].at(4).expect("extended");
    assert!(norm(sub(p.pos, truth)) < TOL_MM, "{:?} vs {truth:?}", p.pos);
}

/// A ghost track (its predicted particle has no light in the images: it was a
/// coincidence of other particles' images) ends, while a real track beside it goes on.
#[test]
fn ghost_track_ends() {
    let exp = cavity();
    let prm = params();
    let (real, next) = accelerating_track(&exp, [3.0, 6.0, 2.0], 120.0);
    let (ghost, _) = accelerating_track(&exp, [-10.0, -4.0, -3.0], 120.0);
    let images = model_images(
        &[IprParticle::new(next, 120.0, &exp.cals, &exp.control)],
        &exp,
        &prm,
    );
    let mut tracks = vec![real, ghost];
    let st = forward_frame(
        &mut tracks,
        &mut None,
        4,
        &images,
        &exp.cals,
        &exp.control,
        &exp.volume,
        &prm,
    )
    .unwrap();
    assert_eq!((st.predicted, st.lost), (2, 1), "{st:?}");
    assert_eq!(tracks[0].len(), 5);
    assert!(!tracks[1].active && tracks[1].len() == 4);
    assert!(norm(sub(tracks[0].at(4).unwrap().pos, next)) < 1e-3);
}

/// The rows of `frame_rows` link each track's consecutive points (prev/next rows).
#[test]
fn frame_rows_link_tracks() {
    let exp = cavity();
    let p = |x: f64| IprParticle::new([x, 0.0, 0.0], 100.0, &exp.cals, &exp.control);
    let tracks = vec![
        Track {
            start: 0,
            particles: vec![p(0.0), p(1.0)],
            active: false,
        },
        Track {
            start: 1,
            particles: vec![p(5.0), p(6.0)],
            active: false,
        },
    ];
    let rows = frame_rows(&tracks, 3);
    assert_eq!(rows[0].len(), 1);
    assert_eq!((rows[0][0].prev, rows[0][0].next), (-1, 0));
    assert_eq!((rows[1][0].prev, rows[1][0].next), (0, -2));
    assert_eq!((rows[1][1].prev, rows[1][1].next), (-1, 0));
    assert_eq!(
        (rows[2][0].prev, rows[2][0].next, rows[2][0].track),
        (1, -2, 1)
    );
}

/// A synthetic sequence (`synth`'s default appearance and noise, 1 200 particles, 6 frames,
/// largest speed 0.3 mm/frame ~ 2.3 px) is tracked: recall >= 0.97, ghosts <= 0.02, link
/// precision >= 0.98, scored as `openptv score` does. Truth: the generated paths.
/// Bitwise the same with 1 and 2 threads.
#[test]
fn synthetic_sequence_tracked() {
    const MIN_RECALL: f64 = 0.97;
    const MAX_GHOSTS: f64 = 0.02;
    const MIN_LINK_PRECISION: f64 = 0.98;
    let exp = cavity();
    let (cals, cpar) = (&exp.cals, &exp.control);
    let mut sp = SynthParams::new(1200, 6, 5);
    sp.max_speed = 0.3;
    let bounds = synth::observation_box(&exp.volume, cals, cpar).unwrap();
    let paths = synth::particle_paths(&sp, &bounds).unwrap();
    let truth: Vec<_> = paths
        .iter()
        .map(|p| synth::truth_frame(p, cals, cpar))
        .collect();
    let frames: Vec<Vec<Vec<f32>>> = truth
        .iter()
        .enumerate()
        .map(|(f, tr)| {
            (0..cals.len())
                .map(|k| {
                    synth::render_camera(tr, k, f, cpar, &sp)
                        .pixels
                        .iter()
                        .map(|&v| v as f32)
                        .collect()
                })
                .collect()
        })
        .collect();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_stb(&frames, cals, cpar, &exp.volume, &StbParams::default()).unwrap())
    };
    let res = run(2);
    let rows = frame_rows(&res.tracks, frames.len());
    let links: Vec<LinkFrame> = rows
        .iter()
        .map(|r| LinkFrame {
            pos: r.iter().map(|x| x.pos).collect(),
            prev: r.iter().map(|x| x.prev).collect(),
            next: r.iter().map(|x| x.next).collect(),
        })
        .collect();
    let inputs: Vec<FrameInput> = (0..frames.len())
        .map(|f| FrameInput {
            frame: f as i32,
            truth: &truth[f],
            points: &links[f].pos,
            links: Some(&links[f]),
        })
        .collect();
    let s = score(&inputs, DEFAULT_TOLERANCE_MM).unwrap();
    let l = s.links.as_ref().unwrap();
    assert!(
        s.recall >= MIN_RECALL
            && s.ghost_fraction <= MAX_GHOSTS
            && l.precision >= MIN_LINK_PRECISION,
        "recall {:.4} ghosts {:.4} link precision {:.4}; {:?} {:?}",
        s.recall,
        s.ghost_fraction,
        l.precision,
        res.frames,
        res.backward
    );
    assert_eq!(res.tracks, run(1).tracks);
}

/// The tolerance ellipsoid: equal half axes are the sphere test; unequal ones accept
/// (d_x/a)^2 + (d_y/b)^2 + (d_z/c)^2 <= 1. Values by hand.
#[test]
fn tolerance_ellipsoid() {
    assert!(within_tol([0.3, 0.4, 0.0], [0.5; 3]));
    assert!(!within_tol([0.3, 0.41, 0.0], [0.5; 3]));
    // 0.1 / 0.2 squared = 0.25, 0.6 / 0.8 squared = 0.5625: sum 0.8125 inside
    assert!(within_tol([0.1, 0.0, 0.6], [0.2, 0.2, 0.8]));
    // 0.15 / 0.2 squared = 0.5625 + 0.5625 > 1: outside, although |d| < 0.8
    assert!(!within_tol([0.15, 0.0, 0.6], [0.2, 0.2, 0.8]));
}

/// The spread is 1.4826 x the median absolute offset per axis (the standard deviation
/// for Gaussian offsets); under 50 offsets there is none; the scaled tolerance never
/// falls below the base and is the base sphere when disabled.
#[test]
fn spread_and_scaled_tolerance() {
    let offs: Vec<Vec3> = (0..101)
        .map(|i| {
            let u = (i as f64 - 50.0) / 50.0; // -1..1, median |u| = 0.5
            [0.1 * u, 0.2 * u, 1.0 * u]
        })
        .collect();
    let s = robust_spread(&offs).unwrap();
    for (a, want) in [0.05, 0.1, 0.5].iter().enumerate() {
        assert!((s[a] - 1.4826 * want).abs() < 1e-12, "{s:?}");
    }
    assert_eq!(robust_spread(&offs[..49]), None);
    let t = scaled_tol(0.3, 3.0, Some(s));
    assert_eq!(t[0], 0.3);
    assert!((t[1] - 0.3f64.max(3.0 * 1.4826 * 0.1)).abs() < 1e-12);
    assert!((t[2] - 3.0 * 1.4826 * 0.5).abs() < 1e-12);
    assert_eq!(scaled_tol(0.3, 0.0, Some(s)), [0.3; 3]);
    assert_eq!(scaled_tol(0.3, 3.0, None), [0.3; 3]);
}
