//! Tests against ground truth: trajectories of the synthetic Taylor-Green cell flow
//! ([`crate::synth::flow::CellFlow`], analytic velocity and gradient, divergence-free) with
//! Gaussian position noise, and exact polynomials.

use super::filter::flags;
use super::*;
use crate::synth::flow::{Box3, CellFlow};
use crate::synth::rng::SplitMix64;
use crate::synth::{particle_paths, SynthParams};
use crate::trajectories::{Trajectory, TrajectoryPoint};
use crate::vec3::Vec3;

fn traj(id: usize, first: i32, pos: &[Vec3]) -> Trajectory {
    Trajectory {
        id,
        points: pos
            .iter()
            .enumerate()
            .map(|(k, p)| TrajectoryPoint {
                frame: first + k as i32,
                row: 0,
                pos: *p,
            })
            .collect(),
    }
}

/// A synthetic sequence: the true paths of `openptv synth`'s flow (particles, frames) and
/// the same with Gaussian noise of `sigma` mm per component.
struct Synthetic {
    flow: CellFlow,
    truth: Vec<Vec<Vec3>>,
    noisy: Vec<Trajectory>,
}

fn synthetic(particles: usize, frames: usize, sigma: f64, seed: u64) -> Synthetic {
    let bounds = Box3 {
        lo: [-40.0, -40.0, -20.0],
        hi: [40.0, 40.0, 20.0],
    };
    let params = SynthParams::new(particles, frames, seed);
    let flow = CellFlow::new(bounds, params.max_speed);
    let paths = particle_paths(&params, &bounds).unwrap();
    let truth: Vec<Vec<Vec3>> = (0..particles)
        .map(|p| paths.iter().map(|f| f[p]).collect())
        .collect();
    let mut rng = SplitMix64::new(seed ^ 0x5eed);
    let noisy = truth
        .iter()
        .enumerate()
        .map(|(id, path)| {
            let pos: Vec<Vec3> = path
                .iter()
                .map(|p| std::array::from_fn(|c| p[c] + sigma * rng.normal()))
                .collect();
            traj(id, 0, &pos)
        })
        .collect();
    Synthetic { flow, truth, noisy }
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

/// Acceptance (issue 24): on the synthetic cell flow with noise 0.05 mm, the filtered
/// velocity's RMS error (against the analytic velocity at the true position) is below half
/// the raw central differences' with the window chosen from the measured noise; the
/// measured noise is the true one within 10 %; the acceleration error drops likewise.
#[test]
fn filtered_velocity_beats_central_differences() {
    const SIGMA_MM: f64 = 0.05;
    let s = synthetic(400, 60, SIGMA_MM, 11);
    let tracks: Vec<Track> = s.noisy.iter().map(Track::from_trajectory).collect();
    let noise = estimate_noise(&tracks).unwrap();
    assert!((noise / SIGMA_MM - 1.0).abs() < 0.1, "noise {noise}");
    let h = choose_half_window(&tracks, 3, noise, 10);
    let params = FilterParams {
        half_window: h,
        order: 3,
        noise,
        outlier_sigmas: Some(5.0),
    };
    let filtered = filter_trajectories(&tracks, &params).unwrap();
    let (mut e_raw, mut e_fil, mut a_raw, mut a_fil) = (vec![], vec![], vec![], vec![]);
    let mut outliers = 0;
    for ((t, f), truth) in s.noisy.iter().zip(&filtered).zip(&s.truth) {
        let d = t.derivatives();
        for (k, p) in f.points.iter().enumerate() {
            let v = s.flow.velocity(truth[k]);
            let g = s.flow.gradient(truth[k]);
            let a: Vec3 = std::array::from_fn(|i| (0..3).map(|j| g[i][j] * v[j]).sum());
            for c in 0..3 {
                e_raw.push(d.vel[k][c] - v[c]);
                e_fil.push(p.vel[c] - v[c]);
                a_raw.push(d.acc[k][c] - a[c]);
                a_fil.push(p.acc[c] - a[c]);
            }
            outliers += usize::from(p.flags & flags::OUTLIER != 0);
        }
    }
    let (vr, vf, ar, af) = (rms(&e_raw), rms(&e_fil), rms(&a_raw), rms(&a_fil));
    eprintln!(
        "noise {noise:.4} mm (true {SIGMA_MM}), h {h}: velocity RMS error raw {vr:.5}, \
         filtered {vf:.5} mm/frame (ratio {:.3}); acceleration raw {ar:.5}, filtered {af:.5} \
         mm/frame^2 (ratio {:.3}); {outliers} outliers flagged",
        vf / vr,
        af / ar
    );
    assert!(vf < 0.5 * vr, "velocity: filtered {vf} vs raw {vr}");
    assert!(af < 0.5 * ar, "acceleration: filtered {af} vs raw {ar}");
    // Gaussian noise: a 5-sigma 3D outlier is rare (P ~ 1e-5 per point).
    assert!(
        outliers <= 5,
        "{outliers} outliers flagged in Gaussian noise"
    );
}

/// Acceptance (issue 24): velocity gradients from neighbours within 8 mm on the filtered
/// synthetic cell flow, against the analytic gradient: RMS error per tensor reported and
/// bounded, divergence near zero (RMS divergence a small fraction of the tensor's norm).
#[test]
fn gradients_match_the_analytic_flow() {
    const SIGMA_MM: f64 = 0.02;
    let s = synthetic(3000, 21, SIGMA_MM, 5);
    let tracks: Vec<Track> = s.noisy.iter().map(Track::from_trajectory).collect();
    let noise = estimate_noise(&tracks).unwrap();
    let params = FilterParams {
        half_window: choose_half_window(&tracks, 3, noise, 10),
        order: 3,
        noise,
        outlier_sigmas: None,
    };
    let filtered = filter_trajectories(&tracks, &params).unwrap();
    let gp = GradientParams {
        radius: 8.0,
        min_points: 10,
    };
    let grads = velocity_gradients(&filtered, &gp).unwrap();
    let (mut err2, mut ref2, mut div, mut n, mut missing) = (0.0, 0.0, vec![], 0usize, 0usize);
    let mut rel_div = vec![];
    for ((g, truth), f) in grads.iter().zip(&s.truth).zip(&filtered) {
        for (k, gk) in g.iter().enumerate() {
            let Some(gk) = gk else {
                missing += 1;
                continue;
            };
            let exact = s.flow.gradient(truth[k]);
            for i in 0..3 {
                for j in 0..3 {
                    err2 += (gk.grad[i][j] - exact[i][j]).powi(2);
                    ref2 += exact[i][j].powi(2);
                }
            }
            div.push(gk.div);
            rel_div.push(gk.rel_div);
            n += 1;
            assert_eq!(f.points[k].frame, k as i32);
        }
    }
    let err = (err2 / n as f64).sqrt();
    let norm = (ref2 / n as f64).sqrt();
    let div_rms = rms(&div);
    let mut rd = rel_div.clone();
    rd.sort_by(f64::total_cmp);
    eprintln!(
        "gradient on {n} points ({missing} without a tensor): RMS error {err:.3e} 1/frame per \
         tensor (Frobenius), RMS analytic norm {norm:.3e} (relative {:.3}); RMS divergence \
         {div_rms:.3e} 1/frame ({:.3} of the norm); median relative divergence {:.3}",
        err / norm,
        div_rms / norm,
        rd[rd.len() / 2]
    );
    assert!(missing * 20 < n, "{missing} of {n} without a tensor");
    assert!(err < 0.25 * norm, "gradient error {err} vs norm {norm}");
    assert!(div_rms < 0.1 * norm, "divergence {div_rms} vs norm {norm}");
}

/// A cubic path is fitted exactly (position, velocity, acceleration, jerk) everywhere,
/// the track's ends and a track shorter than the window included.
#[test]
fn cubic_is_exact() {
    let c = [
        [1.0, -2.0, 0.5],
        [0.3, 0.1, -0.2],
        [0.01, -0.02, 0.005],
        [1e-3, 2e-4, -5e-4],
    ];
    let at = |t: f64, d: usize| -> Vec3 {
        std::array::from_fn(|k| match d {
            0 => c[0][k] + c[1][k] * t + c[2][k] * t * t + c[3][k] * t * t * t,
            1 => c[1][k] + 2.0 * c[2][k] * t + 3.0 * c[3][k] * t * t,
            2 => 2.0 * c[2][k] + 6.0 * c[3][k] * t,
            _ => 6.0 * c[3][k],
        })
    };
    for len in [5usize, 9, 30] {
        let pos: Vec<Vec3> = (0..len).map(|t| at(t as f64, 0)).collect();
        let tr = Track::from_trajectory(&traj(0, 100, &pos));
        let f = filter_trajectory(&tr, &FilterParams::default()).unwrap();
        for (t, p) in f.points.iter().enumerate() {
            assert_eq!(p.frame, 100 + t as i32);
            for (d, got) in [p.pos, p.vel, p.acc, p.jerk].into_iter().enumerate() {
                let want = at(t as f64, d);
                for k in 0..3 {
                    assert!((got[k] - want[k]).abs() < 1e-9, "len {len} t {t} d {d}");
                }
            }
            assert_eq!(p.flags, 0);
        }
    }
    // Two points: a line, order reduced and flagged.
    let tr = Track::from_trajectory(&traj(3, 0, &[[0.0; 3], [1.0, 2.0, 3.0]]));
    let f = filter_trajectory(&tr, &FilterParams::default()).unwrap();
    assert!((0..3).all(|k| (f.points[0].vel[k] - [1.0, 2.0, 3.0][k]).abs() < 1e-12));
    assert!(f.points.iter().all(|p| p.flags == flags::REDUCED));
}

/// A spike of 1 mm on a straight path with noise 0.01 mm is flagged, kept with its raw
/// position, and its filtered position is on the path; its neighbours are not flagged.
#[test]
fn outlier_flagged_not_dropped() {
    let mut pos: Vec<Vec3> = (0..25).map(|t| [0.5 * t as f64, 0.0, 0.0]).collect();
    pos[12][1] += 1.0;
    let tr = Track::from_trajectory(&traj(0, 0, &pos));
    let params = FilterParams {
        half_window: 4,
        order: 3,
        noise: 0.01,
        outlier_sigmas: Some(5.0),
    };
    let f = filter_trajectory(&tr, &params).unwrap();
    assert_eq!(f.points.len(), 25);
    for (t, p) in f.points.iter().enumerate() {
        assert_eq!(p.flags & flags::OUTLIER != 0, t == 12, "t {t}");
        assert!(p.pos[1].abs() < 1e-9, "t {t}: {:?}", p.pos);
        assert!((p.vel[0] - 0.5).abs() < 1e-9);
    }
    assert_eq!(f.points[12].raw, Some(pos[12]));
    assert!((f.points[12].residual - 1.0).abs() < 1e-9);
    // Without the test, the spike pulls its neighbours.
    let plain = filter_trajectory(
        &tr,
        &FilterParams {
            outlier_sigmas: None,
            ..params
        },
    )
    .unwrap();
    assert!(plain.points[11].pos[1].abs() > 0.05);
}

/// Two pieces of one straight path with frames 10 and 11 missing are bridged into one track
/// whose gap points lie on the path and are flagged; with a small radius or max_gap 1 they
/// stay split; a third trajectory far away is never joined.
#[test]
fn gaps_bridged_or_split() {
    let path = |t: i32| -> Vec3 { [t as f64, 2.0 * t as f64, 0.0] };
    let a: Vec<Vec3> = (0..10).map(path).collect();
    let b: Vec<Vec3> = (12..25).map(path).collect();
    let far: Vec<Vec3> = (12..20).map(|t| [t as f64, 100.0, 0.0]).collect();
    let trajs = vec![traj(0, 0, &a), traj(1, 12, &b), traj(2, 12, &far)];
    let vp = ValidateParams {
        max_gap: 2,
        bridge_radius: 0.5,
        ..Default::default()
    };
    let tracks = bridge_gaps(&trajs, &vp).unwrap();
    assert_eq!(tracks.len(), 2);
    assert_eq!(tracks[0].sources, vec![0, 1]);
    assert_eq!(tracks[0].pos.len(), 25);
    assert!(tracks[0].pos[10].is_none() && tracks[0].pos[11].is_none());
    let f = filter_trajectory(&tracks[0], &FilterParams::default()).unwrap();
    for t in [10usize, 11] {
        assert_eq!(f.points[t].flags & flags::BRIDGED, flags::BRIDGED);
        let want = path(t as i32);
        assert!((0..3).all(|k| (f.points[t].pos[k] - want[k]).abs() < 1e-9));
        assert!(f.points[t].residual.is_nan());
    }
    for vp in [
        ValidateParams {
            bridge_radius: 1e-3,
            ..vp
        },
        ValidateParams { max_gap: 1, ..vp },
    ] {
        let mut nudged = trajs.clone();
        nudged[1].points[0].pos[0] += 0.01;
        assert_eq!(bridge_gaps(&nudged, &vp).unwrap().len(), 3);
    }
    let bad = ValidateParams {
        bridge_radius: 0.0,
        ..vp
    };
    assert!(bridge_gaps(&trajs, &bad)
        .unwrap_err()
        .to_string()
        .contains("radius"));
}

/// Limits flag exactly the points above them: a path accelerating at 0.1 mm/frame² for
/// t >= 10 (and jerk where the acceleration switches on).
#[test]
fn acceleration_and_jerk_limits() {
    let pos: Vec<Vec3> = (0..30)
        .map(|t| {
            let t = t as f64;
            let s = (t - 10.0).max(0.0);
            [t + 0.05 * s * s, 0.0, 0.0]
        })
        .collect();
    let tr = Track::from_trajectory(&traj(0, 0, &pos));
    let mut f = vec![filter_trajectory(&tr, &FilterParams::default()).unwrap()];
    let vp = ValidateParams {
        max_acc: Some(0.05),
        ..Default::default()
    };
    let n = flag_limits(&mut f, &vp);
    // Far from the switch the fit is exact: 0 before, 0.1 after.
    for p in &f[0].points {
        let flagged = p.flags & flags::ACC_LIMIT != 0;
        if p.frame <= 4 {
            assert!(!flagged, "{}", p.frame);
        }
        if p.frame >= 16 {
            assert!(flagged, "{}", p.frame);
        }
    }
    assert!(n >= 14, "{n}");
    let mut g = f.clone();
    let jerky = flag_limits(
        &mut g,
        &ValidateParams {
            max_jerk: Some(1e-3),
            ..Default::default()
        },
    );
    assert!(jerky > 0 && jerky < 15, "{jerky}");
    assert!(g[0].points[0].flags & flags::JERK_LIMIT == 0);
}

/// Binning: known samples into a 2 x 1 x 1 grid give the mean, sample standard deviation
/// and count; points outside the box or the frame range are not counted.
#[test]
fn grid_statistics() {
    let mk = |frame: i32, x: f64, u: f64| FilteredPoint {
        frame,
        raw: None,
        pos: [x, 0.5, 0.5],
        vel: [u, 0.0, -u],
        acc: [0.0; 3],
        jerk: [0.0; 3],
        residual: f64::NAN,
        flags: 0,
    };
    let t = FilteredTrajectory {
        id: 0,
        points: vec![
            mk(0, 0.2, 1.0),
            mk(1, 0.4, 3.0),
            mk(2, 1.5, 7.0),
            mk(3, 5.0, 9.0),
            mk(9, 0.3, 100.0),
        ],
    };
    let spec = GridSpec {
        lo: [0.0; 3],
        hi: [2.0, 1.0, 1.0],
        n: [2, 1, 1],
    };
    let g = bin_velocities(&[t], &spec, 0, 5).unwrap();
    assert_eq!(g.count, vec![2, 1]);
    assert_eq!(g.mean[0], [2.0, 0.0, -2.0]);
    assert!((g.rms[0][0] - 2f64.sqrt()).abs() < 1e-12);
    assert_eq!(g.mean[1], [7.0, 0.0, -7.0]);
    assert_eq!(g.rms[1], [0.0; 3]);
    assert_eq!(spec.centre([1, 0, 0]), [1.5, 0.5, 0.5]);
    let bad = GridSpec {
        n: [0, 1, 1],
        ..spec
    };
    assert!(bin_velocities(&[], &bad, 0, 1).is_err());
}

/// The gradient of an exactly linear field is recovered, with its vorticity, strain and
/// divergence.
#[test]
fn linear_field_gradient_exact() {
    let a = [[0.1, -0.3, 0.05], [0.2, 0.05, 0.0], [0.0, 0.1, -0.15]];
    let mut rng = SplitMix64::new(3);
    let mut trajs = Vec::new();
    for id in 0..50 {
        let x: Vec3 = std::array::from_fn(|_| rng.uniform(-3.0, 3.0));
        let u: Vec3 = std::array::from_fn(|i| 1.0 + (0..3).map(|j| a[i][j] * x[j]).sum::<f64>());
        trajs.push(FilteredTrajectory {
            id,
            points: vec![FilteredPoint {
                frame: 0,
                raw: Some(x),
                pos: x,
                vel: u,
                acc: [0.0; 3],
                jerk: [0.0; 3],
                residual: 0.0,
                flags: 0,
            }],
        });
    }
    let g = velocity_gradients(
        &trajs,
        &GradientParams {
            radius: 4.0,
            min_points: 8,
        },
    )
    .unwrap();
    let mut seen = 0;
    for gp in g.iter().flatten().flatten() {
        for i in 0..3 {
            for j in 0..3 {
                assert!((gp.grad[i][j] - a[i][j]).abs() < 1e-9);
            }
        }
        assert!((gp.div - 0.0).abs() < 1e-9);
        assert!((gp.vorticity[2] - 0.5).abs() < 1e-9);
        assert!((gp.strain[0][1] + 0.05).abs() < 1e-9);
        seen += 1;
    }
    assert!(seen > 10, "{seen}");
    assert!(velocity_gradients(
        &trajs,
        &GradientParams {
            radius: 0.0,
            min_points: 8
        }
    )
    .is_err());
}

/// The window choice follows the signal: straight noisy paths take the largest window, a
/// fast oscillation (period 12 frames, amplitude 5 mm) a small one.
#[test]
fn window_follows_the_signal() {
    const SIGMA_MM: f64 = 0.05;
    let mut rng = SplitMix64::new(9);
    let mut lines = Vec::new();
    let mut waves = Vec::new();
    for id in 0..50 {
        let line: Vec<Vec3> = (0..60)
            .map(|t| {
                std::array::from_fn(|c| 0.7 * t as f64 * (c + 1) as f64 + SIGMA_MM * rng.normal())
            })
            .collect();
        let wave: Vec<Vec3> = (0..60)
            .map(|t| {
                let s = 5.0 * (std::f64::consts::TAU * t as f64 / 12.0 + id as f64).sin();
                std::array::from_fn(|c| s * (c + 1) as f64 / 3.0 + SIGMA_MM * rng.normal())
            })
            .collect();
        lines.push(Track::from_trajectory(&traj(id, 0, &line)));
        waves.push(Track::from_trajectory(&traj(id, 0, &wave)));
    }
    let n_line = estimate_noise(&lines).unwrap();
    assert!((n_line / SIGMA_MM - 1.0).abs() < 0.1, "{n_line}");
    assert_eq!(choose_half_window(&lines, 3, n_line, 10), 10);
    let h = choose_half_window(&waves, 3, SIGMA_MM, 10);
    assert!(h <= 3, "wave window {h}");
}
