//! IPR tests with known truth, in test_cavity's four cameras (the repository's
//! `data/test_cavity`: refraction through a 6 mm window into water, Brown distortion).

use super::*;
use crate::formats::experiment::Experiment;
use crate::multimedia::{move_along_ray, ray_tracing};
use crate::score::{match_points, DEFAULT_TOLERANCE_MM};
use crate::synth::{self, SynthParams};
use crate::transforms::pixel_to_flat;
use crate::vec3::norm;
use std::path::PathBuf;

fn cavity() -> Experiment {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
    Experiment::load(&dir).expect("data/test_cavity loads")
}

/// Images of `particles` rendered with the IPR model itself (no noise).
fn model_images(parts: &[IprParticle], models: &[CameraModel]) -> Vec<Vec<f32>> {
    (0..models.len())
        .map(|k| residual::render_image(parts, k, &models[k]))
        .collect()
}

fn setup_for(exp: &Experiment, prm: &IprParams) -> IprSetup {
    let blank = vec![vec![20.0f32; exp.control.imx * exp.control.imy]; exp.cals.len()];
    IprSetup::new(&blank, &exp.cals, &exp.control, &exp.volume, prm).unwrap()
}

/// A single particle rendered through refraction, started 0.6 px (object space) off in
/// every axis, is shaken back to its true position. Truth by construction; tolerances:
/// 0.01 px in every camera and 0.001 mm in 3D (noise-free, model-exact images: only the
/// linearisation and the iteration count limit the accuracy), amplitude within 0.5 %.
#[test]
fn single_particle_shaken_back_through_refraction() {
    const TOL_PX: f64 = 0.01;
    const TOL_MM: f64 = 1e-3;
    const TOL_AMP: f64 = 0.005;
    let exp = cavity();
    let prm = IprParams {
        background: vec![20.0],
        ..IprParams::default()
    };
    let setup = setup_for(&exp, &prm);
    let truth = [4.0, 8.0, 3.0];
    let real = IprParticle::new(truth, 120.0, &exp.cals, &exp.control);
    let images = model_images(std::slice::from_ref(&real), &setup.models);
    let off = 0.6 * setup.mm_per_px;
    let start = [truth[0] + off, truth[1] - off, truth[2] + off];
    let mut parts = vec![IprParticle::new(start, 80.0, &exp.cals, &exp.control)];
    let moved: f64 = (0..4)
        .map(|k| {
            let (a, b) = (real.pix[k], parts[0].pix[k]);
            (a[0] - b[0]).hypot(a[1] - b[1])
        })
        .fold(0.0, f64::max);
    assert!(moved > 0.3, "the start is off by {moved} px only");
    shake_all(
        &mut parts,
        &images,
        &exp.cals,
        &exp.control,
        &setup,
        &prm,
        8,
    );
    let p = &parts[0];
    assert!(norm(sub(p.pos, truth)) < TOL_MM, "{:?} vs {truth:?}", p.pos);
    for k in 0..4 {
        let (a, b) = (real.pix[k], p.pix[k]);
        assert!((a[0] - b[0]).hypot(a[1] - b[1]) < TOL_PX, "camera {k}");
        assert!(
            (p.amp[k] - 120.0).abs() < TOL_AMP * 120.0,
            "amp {:?}",
            p.amp
        );
    }
}

/// A ghost at the crossing of two real particles' lines of sight (its image in camera 1 is
/// particle A's, in camera 2 particle B's, nothing in cameras 3 and 4) loses its intensity
/// under shaking and is removed; the real particles stay, within 0.01 mm of the truth.
#[test]
fn ghost_removed() {
    const TOL_MM: f64 = 0.01;
    let exp = cavity();
    let (cals, cpar) = (&exp.cals, &exp.control);
    let prm = IprParams {
        background: vec![20.0],
        ..IprParams::default()
    };
    let setup = setup_for(&exp, &prm);
    let ghost = [2.0, 5.0, 0.0];
    let behind = |cam: usize, dz: f64| {
        let (u, v) = point_to_pixel(ghost, &cals[cam], cpar);
        let (x, y) = pixel_to_flat(u, v, cpar, &cals[cam], 1e-9);
        let r = ray_tracing(x, y, &cals[cam], &cpar.mm);
        move_along_ray(ghost[2] + dz, r.vertex, r.dir)
    };
    let truth = vec![
        behind(0, 8.0),
        behind(1, -8.0),
        [-15.0, 0.0, 5.0],
        [12.0, 15.0, -6.0],
        [-5.0, 20.0, 10.0],
    ];
    let real: Vec<IprParticle> = truth
        .iter()
        .map(|&p| IprParticle::new(p, 100.0, cals, cpar))
        .collect();
    // the ghost really is on both particles' images in cameras 1 and 2
    let g = IprParticle::new(ghost, 100.0, cals, cpar);
    for (cam, r) in [(0, &real[0]), (1, &real[1])] {
        let d = (g.pix[cam][0] - r.pix[cam][0]).hypot(g.pix[cam][1] - r.pix[cam][1]);
        assert!(d < 0.05, "camera {cam}: {d} px");
    }
    let images = model_images(&real, &setup.models);
    let mut parts = real.clone();
    parts.push(g);
    shake_all(&mut parts, &images, cals, cpar, &setup, &prm, 6);
    remove_ghosts(&mut parts, &setup, &prm);
    assert_eq!(parts.len(), truth.len(), "{parts:?}");
    for (p, t) in parts.iter().zip(&truth) {
        assert!(norm(sub(p.pos, *t)) < TOL_MM);
    }
}

/// A dense synthetic frame (`synth`: per-particle brightness 60..220 and sigma 0.9..1.5 px,
/// background 20, noise sigma 2, 8-bit) is reconstructed with recall >= 0.95 and a ghost
/// fraction <= 0.05, scored as `openptv score` does (one-to-one matching within
/// `DEFAULT_TOLERANCE_MM`). Truth: the generated particle positions.
#[test]
fn dense_synthetic_scene() {
    const MIN_RECALL: f64 = 0.95;
    const MAX_GHOSTS: f64 = 0.05;
    const PARTICLES: usize = 3000;
    let exp = cavity();
    let (cals, cpar) = (&exp.cals, &exp.control);
    let sp = SynthParams::new(PARTICLES, 1, 7);
    let bounds = synth::observation_box(&exp.volume, cals, cpar).unwrap();
    let pos = synth::particle_paths(&sp, &bounds).unwrap().remove(0);
    let truth = synth::truth_frame(&pos, cals, cpar);
    let images: Vec<Vec<f32>> = (0..cals.len())
        .map(|k| {
            synth::render_camera(&truth, k, 0, cpar, &sp)
                .pixels
                .iter()
                .map(|&v| v as f32)
                .collect()
        })
        .collect();
    let res = run_ipr(&images, cals, cpar, &exp.volume, &IprParams::default()).unwrap();
    let pts: Vec<Vec3> = res.particles.iter().map(|p| p.pos).collect();
    let m = match_points(&pos, &pts, DEFAULT_TOLERANCE_MM);
    let recall = m.matched as f64 / pos.len() as f64;
    let ghosts = (pts.len() - m.matched) as f64 / pts.len().max(1) as f64;
    assert!(
        recall >= MIN_RECALL && ghosts <= MAX_GHOSTS,
        "recall {recall:.4}, ghosts {ghosts:.4}, loops {:?}",
        res.loops
    );
}

/// The result does not depend on the number of threads (Jacobi shaking, order-preserving
/// parallel collects, per-camera rendering): bitwise equal with 1 and 3 threads.
#[test]
fn deterministic_across_thread_counts() {
    let exp = cavity();
    let (cals, cpar) = (&exp.cals, &exp.control);
    let sp = SynthParams::new(300, 1, 3);
    let bounds = synth::observation_box(&exp.volume, cals, cpar).unwrap();
    let pos = synth::particle_paths(&sp, &bounds).unwrap().remove(0);
    let truth = synth::truth_frame(&pos, cals, cpar);
    let images: Vec<Vec<f32>> = (0..cals.len())
        .map(|k| {
            synth::render_camera(&truth, k, 0, cpar, &sp)
                .pixels
                .iter()
                .map(|&v| v as f32)
                .collect()
        })
        .collect();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_ipr(&images, cals, cpar, &exp.volume, &IprParams::default()).unwrap())
    };
    assert_eq!(run(1), run(3));
}
