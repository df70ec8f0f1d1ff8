//! Tests of the synthetic experiment on test_cavity's cameras (the repository's
//! `data/test_cavity`): ground truth is by construction, checked without any detection.

use super::*;
use crate::formats::experiment::Experiment;
use std::path::PathBuf;

fn cavity() -> Experiment {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
    Experiment::load(&dir).expect("data/test_cavity loads")
}

/// A lone particle, rendered without noise on each camera, has the intensity-weighted
/// centroid of its pixel centres at the projected pixel position of the truth. Tolerance: 8-bit rounding of a
/// spot with peak >= 54 moves the centroid by < 0.02 px.
#[test]
fn particle_renders_at_its_projection() {
    const TOL_PX: f64 = 0.02;
    let exp = cavity();
    let mut p = SynthParams::new(1, 1, 99);
    p.noise = Noise {
        background: 0.0,
        sigma: 0.0,
    };
    for pos in [[0.0, 10.0, 0.0], [-25.3, 30.1, 17.7], [31.0, -12.5, -15.2]] {
        let truth = truth_frame(&[pos], &exp.cals, &exp.control);
        for cam in 0..exp.control.num_cams {
            let img = render_camera(&truth, cam, 0, &exp.control, &p);
            let [tx, ty] = truth[0].pix[cam];
            let (cx, cy) = (tx.round() as usize, ty.round() as usize);
            let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
            for j in cy - 8..=cy + 8 {
                for i in cx - 8..=cx + 8 {
                    let w = img.pixels[j * img.width + i] as f64;
                    sw += w;
                    sx += w * i as f64;
                    sy += w * j as f64;
                }
            }
            assert!(sw > 0.0);
            // Pixel centres are at index + 0.5 (liboptv's detection reports the same).
            let (mx, my) = (sx / sw + 0.5, sy / sw + 0.5);
            assert!(
                (mx - tx).abs() < TOL_PX && (my - ty).abs() < TOL_PX,
                "cam {cam}: centroid ({mx}, {my}) truth ({tx}, {ty})"
            );
            // Nothing else was drawn.
            let lit = img.pixels.iter().filter(|&&v| v > 0).count();
            assert!(lit < 17 * 17, "{lit} pixels lit");
        }
    }
}

/// The box lies in criteria.par's volume, every particle of every frame stays in it and
/// projects inside every image; particles move (speed bound respected).
#[test]
fn paths_stay_in_the_volume_and_in_view() {
    let exp = cavity();
    let b = observation_box(&exp.volume, &exp.cals, &exp.control).unwrap();
    assert!(b.lo[0] >= -40.0 && b.hi[0] <= 40.0 && b.lo[2] >= -20.0 && b.hi[2] <= 25.0);
    assert!(b.size()[1] > 20.0, "y extent {:?}", b);
    let p = SynthParams::new(300, 6, 5);
    let paths = particle_paths(&p, &b).unwrap();
    assert_eq!(paths.len(), 6);
    let mut moved = 0.0f64;
    for f in 0..6 {
        for (i, &q) in paths[f].iter().enumerate() {
            assert!(b.contains(q));
            if f > 0 {
                let d = crate::vec3::norm(crate::vec3::sub(q, paths[f - 1][i]));
                assert!(d <= p.max_speed * (1.0 + 1e-6), "step {d} mm");
                moved = moved.max(d);
            }
        }
        for t in truth_frame(&paths[f], &exp.cals, &exp.control) {
            for &[x, y] in &t.pix {
                assert!(x > 0.0 && y > 0.0 && x < 1279.0 && y < 1023.0);
            }
        }
    }
    assert!(moved > 0.5 * p.max_speed, "max step {moved}");
}

/// Same seed, same experiment; another seed, other positions and images.
#[test]
fn deterministic_from_the_seed() {
    let exp = cavity();
    let b = observation_box(&exp.volume, &exp.cals, &exp.control).unwrap();
    let run = |seed| {
        let p = SynthParams::new(50, 2, seed);
        let paths = particle_paths(&p, &b).unwrap();
        let t = truth_frame(&paths[1], &exp.cals, &exp.control);
        (paths, render_camera(&t, 2, 1, &exp.control, &p))
    };
    let (a, ia) = run(11);
    let (b2, ib) = run(11);
    let (c, ic) = run(12);
    assert_eq!(a, b2);
    assert_eq!(ia, ib);
    assert_ne!(a, c);
    assert_ne!(ia, ic);
}

/// A volume no camera sees, an empty volume and bad parameters are errors.
#[test]
fn invalid_inputs_are_errors() {
    let exp = cavity();
    let mut far = exp.volume;
    far.x_lay = [5000.0, 5100.0];
    assert!(observation_box(&far, &exp.cals, &exp.control).is_err());
    let mut empty = exp.volume;
    empty.zmin_lay = [30.0, 30.0];
    assert!(observation_box(&empty, &exp.cals, &exp.control).is_err());
    let b = observation_box(&exp.volume, &exp.cals, &exp.control).unwrap();
    let mut p = SynthParams::new(10, 0, 1);
    assert!(particle_paths(&p, &b).is_err());
    p.frames = 2;
    p.appearance.sigma_min = 0.0;
    assert!(particle_paths(&p, &b).is_err());
    p.appearance.sigma_min = 1.0;
    p.max_speed = f64::NAN;
    assert!(particle_paths(&p, &b).is_err());
}
