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

/// A synthetic sequence in test_cavity (`synth`'s default appearance and noise, seed 5,
/// largest speed 0.3 mm/frame ~ 2.3 px): the truth per frame and the images.
fn synth_sequence(
    exp: &Experiment,
    n: usize,
    nframes: usize,
) -> (Vec<Vec<synth::TruthParticle>>, Vec<Vec<Vec<f32>>>) {
    let (cals, cpar) = (&exp.cals, &exp.control);
    let mut sp = SynthParams::new(n, nframes, 5);
    sp.max_speed = 0.3;
    let bounds = synth::observation_box(&exp.volume, cals, cpar).unwrap();
    let paths = synth::particle_paths(&sp, &bounds).unwrap();
    let truth: Vec<_> = paths
        .iter()
        .map(|p| synth::truth_frame(p, cals, cpar))
        .collect();
    let frames = truth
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
    (truth, frames)
}

/// `openptv score`'s scores of the tracks (rows and links as written to `ptv_is`) over
/// the frames of `truth`.
fn score_tracks(tracks: &[Track], truth: &[Vec<synth::TruthParticle>]) -> crate::score::Scores {
    let rows = frame_rows(tracks, truth.len());
    let links: Vec<LinkFrame> = rows
        .iter()
        .map(|r| LinkFrame {
            pos: r.iter().map(|x| x.pos).collect(),
            prev: r.iter().map(|x| x.prev).collect(),
            next: r.iter().map(|x| x.next).collect(),
        })
        .collect();
    let inputs: Vec<FrameInput> = (0..truth.len())
        .map(|f| FrameInput {
            frame: f as i32,
            truth: &truth[f],
            points: &links[f].pos,
            links: Some(&links[f]),
        })
        .collect();
    score(&inputs, DEFAULT_TOLERANCE_MM).unwrap()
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
    let (truth, frames) = synth_sequence(&exp, 1200, 6);
    let (cals, cpar) = (&exp.cals, &exp.control);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_stb(&frames, cals, cpar, &exp.volume, &StbParams::default()).unwrap())
    };
    let res = run(2);
    let s = score_tracks(&res.tracks, &truth);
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

fn dummy_track(start: usize, xs: &[f64]) -> Track {
    Track {
        start,
        particles: xs
            .iter()
            .map(|&x| IprParticle {
                pos: [x, 0.0, 0.0],
                pix: Vec::new(),
                amp: Vec::new(),
                intensity: 1.0,
                width: 1.0,
            })
            .collect(),
        active: false,
    }
}

/// Window cut and time reversal of the later passes, by hand: a track over frames 1-4 of
/// a 6-frame sequence cut to frames 3-5 keeps its points 3 and 4 and is active when it
/// covers the frame the pass continues from; reversed (t -> 5 - t) it starts at 1 with
/// its points in reverse order; reversing twice is the identity.
#[test]
fn pass_window_and_reversal() {
    let tracks = vec![
        dummy_track(1, &[1.0, 2.0, 3.0, 4.0]),
        dummy_track(0, &[10.0, 11.0]),
        dummy_track(4, &[24.0, 25.0]),
    ];
    let w = window_tracks(&tracks, 3, 5, 3);
    assert_eq!(w.len(), 2, "the track over frames 0-1 has no point in 3-5");
    assert_eq!((w[0].start, w[0].active), (3, true));
    assert_eq!(w[0].positions(), vec![[3.0, 0.0, 0.0], [4.0, 0.0, 0.0]]);
    assert_eq!((w[1].start, w[1].active), (4, false));
    let w2 = window_tracks(&tracks, 0, 2, 2);
    assert_eq!((w2[0].start, w2[0].len(), w2[0].active), (1, 2, true));
    assert_eq!((w2[1].start, w2[1].len(), w2[1].active), (0, 2, false));
    let r = reverse_tracks(w.clone(), 6);
    assert_eq!((r[0].start, r[0].end()), (1, 2));
    assert_eq!(r[0].positions(), vec![[4.0, 0.0, 0.0], [3.0, 0.0, 0.0]]);
    assert_eq!((r[1].start, r[1].end()), (0, 1));
    assert_eq!(reverse_tracks(r, 6), w);
}

/// Two passes (forward, then STB backward in time from the last 3 frames) on a denser
/// synthetic sequence (4 000 particles ~ 0.0055 ppp, 8 frames; truth: the generated
/// paths) keep the bars of the one-pass test (recall >= 0.97, ghosts <= 0.02, link
/// precision >= 0.98), recall at least the one pass's over all frames and in the first
/// frame (where the forward pass has only its start-up), and are deterministic (1 and 2
/// threads bitwise equal).
#[test]
fn second_pass_backward_in_time() {
    let exp = cavity();
    let (truth, frames) = synth_sequence(&exp, 4000, 8);
    let run = |passes: usize, threads: usize| {
        let prm = StbParams {
            passes,
            pass_window: 3,
            ..StbParams::default()
        };
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_stb(&frames, &exp.cals, &exp.control, &exp.volume, &prm).unwrap())
    };
    let one = run(1, 2);
    let two = run(2, 2);
    assert_eq!(two.passes.len(), 1);
    assert_eq!(two.passes[0].len(), 5);
    assert_eq!(
        two.passes[0][0].frame, 4,
        "pass 2 starts below the window (frames 5-7)"
    );
    assert_eq!(two.passes[0][4].frame, 0);
    let (s1, s2) = (
        score_tracks(&one.tracks, &truth),
        score_tracks(&two.tracks, &truth),
    );
    let l2 = s2.links.as_ref().unwrap();
    assert!(
        s2.recall >= 0.97 && s2.ghost_fraction <= 0.02 && l2.precision >= 0.98,
        "two passes: recall {:.4} ghosts {:.4} link precision {:.4}",
        s2.recall,
        s2.ghost_fraction,
        l2.precision
    );
    assert!(s2.recall >= s1.recall, "{} < {}", s2.recall, s1.recall);
    let (f1, f2) = (&s1.per_frame[0], &s2.per_frame[0]);
    assert!(
        f2.matched >= f1.matched,
        "frame 0: {} < {} matched",
        f2.matched,
        f1.matched
    );
    assert_eq!(two.tracks, run(2, 1).tracks);
}
