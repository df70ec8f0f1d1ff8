//! IPR benchmark on synthetic frames in test_cavity's four cameras: for each target density
//! (particles per pixel) a `synth` frame is generated and rendered, IPR reconstructs it, and
//! the result is scored against the truth as `openptv score` does (one-to-one matching within
//! `score::DEFAULT_TOLERANCE_MM`).
//!
//! Density: ppp = N / A, with A the mean over cameras of the area (pixels) of the convex
//! hull of the projected corners of the box the particles fill (`synth::observation_box`),
//! i.e. counted in the illuminated region, not the whole sensor.
//!
//! usage: cargo run --release --example bench_ipr -- [EXP_DIR] [PPP ...]
//! Time per frame: wall and CPU seconds of `run_ipr` alone (the machine is shared, so the
//! CPU time is the steadier figure).
//!
//! env:   SEED (default 1), REPEATS (timed IPR runs per density, median reported; default 1);
//!        parameter overrides IPR_OUTER, IPR_REDUCED, IPR_GHOST, IPR_TOL_MAX, IPR_SHAKES
//!        (`IprParams` fields outer_loops, reduced_loops, ghost_fraction, tol_max_px,
//!        shake_iterations)
use std::path::PathBuf;
use std::time::Instant;

use openptv::formats::experiment::Experiment;
use openptv::ipr::{run_ipr, IprParams};
use openptv::projection::point_to_pixel;
use openptv::score::{match_points, DEFAULT_TOLERANCE_MM};
use openptv::synth::{self, SynthParams};

/// CPU time (user + system) of this process so far, seconds, from `/proc/self/stat`
/// (clock ticks of 1/100 s); NaN where that file does not exist.
fn cpu_seconds() -> f64 {
    let Ok(s) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // fields after the command name in parentheses: utime is the 14th, stime the 15th
    let rest = s.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |i: usize| {
        f.get(i)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    (tick(11) + tick(12)) / 100.0
}

fn hull_area(mut pts: Vec<(f64, f64)>) -> f64 {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut h: Vec<(f64, f64)> = Vec::new();
    for pass in 0..2 {
        let start = h.len();
        let it: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in it {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], p) <= 0.0 {
                h.pop();
            }
            h.push(p);
        }
        h.pop();
    }
    let n = h.len();
    (0..n)
        .map(|i| {
            let (a, b) = (h[i], h[(i + 1) % n]);
            a.0 * b.1 - b.0 * a.1
        })
        .sum::<f64>()
        .abs()
        * 0.5
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let dir = if args.first().is_some_and(|a| a.parse::<f64>().is_err()) {
        PathBuf::from(args.remove(0))
    } else {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity")
    };
    let ppps: Vec<f64> = if args.is_empty() {
        vec![0.001, 0.004, 0.01, 0.05]
    } else {
        args.iter().map(|a| a.parse()).collect::<Result<_, _>>()?
    };
    let seed: u64 = std::env::var("SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let repeats: usize = std::env::var("REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1)
        .max(1);
    let exp = Experiment::load(&dir)?;
    let (cals, cpar) = (&exp.cals, &exp.control);
    let bounds = synth::observation_box(&exp.volume, cals, cpar)?;
    let corners: Vec<[f64; 3]> = (0..8)
        .map(|c| {
            std::array::from_fn(|k| {
                if c >> k & 1 == 1 {
                    bounds.hi[k]
                } else {
                    bounds.lo[k]
                }
            })
        })
        .collect();
    let area = cals
        .iter()
        .map(|cal| {
            hull_area(
                corners
                    .iter()
                    .map(|&p| point_to_pixel(p, cal, cpar))
                    .collect(),
            )
        })
        .sum::<f64>()
        / cals.len() as f64;
    let mut prm = IprParams::default();
    // overrides for parameter studies (documented in the usage above)
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f64>().ok());
    if let Some(v) = env("IPR_OUTER") {
        prm.outer_loops = v as usize;
    }
    if let Some(v) = env("IPR_REDUCED") {
        prm.reduced_loops = v as usize;
    }
    if let Some(v) = env("IPR_GHOST") {
        prm.ghost_fraction = v;
    }
    if let Some(v) = env("IPR_TOL_MAX") {
        prm.tol_max_px = v;
    }
    if let Some(v) = env("IPR_SHAKES") {
        prm.shake_iterations = v as usize;
    }
    println!(
        "IPR on {} ({} cameras {}x{}), illuminated area {:.0} px (mean over cameras), \
         {:.4} mm per object-space pixel, {} threads, seed {seed}, tolerance {} mm",
        dir.display(),
        cals.len(),
        cpar.imx,
        cpar.imy,
        area,
        openptv::ipr::mm_per_px(cals, cpar, &exp.volume),
        rayon::current_num_threads(),
        DEFAULT_TOLERANCE_MM
    );
    println!(
        "{:>7} {:>6} {:>6} {:>7} {:>7} {:>7} {:>5} {:>9} {:>9} {:>8} {:>8}  loops (tol px: candidates -> particles)",
        "ppp", "N", "Ns", "found", "recall", "ghosts", "near", "rms_mm", "rms_z_mm", "wall_s", "cpu_s"
    );
    for &ppp in &ppps {
        let n = (ppp * area).round() as usize;
        let sp = SynthParams::new(n, 1, seed);
        let pos = synth::particle_paths(&sp, &bounds)?.remove(0);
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
        let mut times = Vec::new();
        let mut cpu = Vec::new();
        let mut res = None;
        for _ in 0..repeats {
            let t0 = Instant::now();
            let c0 = cpu_seconds();
            res = Some(run_ipr(&images, cals, cpar, &exp.volume, &prm)?);
            times.push(t0.elapsed().as_secs_f64());
            cpu.push(cpu_seconds() - c0);
        }
        times.sort_by(f64::total_cmp);
        cpu.sort_by(f64::total_cmp);
        let res = res.unwrap();
        let pts: Vec<[f64; 3]> = res.particles.iter().map(|p| p.pos).collect();
        let m = match_points(&pos, &pts, DEFAULT_TOLERANCE_MM);
        let recall = m.matched as f64 / n.max(1) as f64;
        let ghosts = (pts.len() - m.matched) as f64 / pts.len().max(1) as f64;
        let rms = ((m.sq_err[0] + m.sq_err[1] + m.sq_err[2]) / m.matched.max(1) as f64).sqrt();
        // ghosts near a true particle (within 3 object-space pixels): near-duplicates
        let near_mm = 3.0 * openptv::ipr::mm_per_px(cals, cpar, &exp.volume);
        let near = (0..pts.len())
            .filter(|&i| m.point_to_truth[i].is_none())
            .filter(|&i| {
                pos.iter().any(|t| {
                    let d: f64 = (0..3).map(|k| (t[k] - pts[i][k]).powi(2)).sum();
                    d < near_mm * near_mm
                })
            })
            .count();
        let a = &sp.appearance;
        let sig = 0.5 * (a.sigma_min + a.sigma_max);
        let ns = ppp * std::f64::consts::FRAC_PI_4 * (4.0 * sig).powi(2);
        let loops: Vec<String> = res
            .loops
            .iter()
            .map(|l| format!("{:.2}:{}->{}", l.tol_px, l.candidates, l.particles))
            .collect();
        println!(
            "{:>7.4} {:>6} {:>6.3} {:>7} {:>7.4} {:>7.4} {:>5} {:>9.5} {:>9.5} {:>8.2} {:>8.2}  {}",
            ppp,
            n,
            ns,
            pts.len(),
            recall,
            ghosts,
            near,
            rms,
            (m.sq_err[2] / m.matched.max(1) as f64).sqrt(),
            times[times.len() / 2],
            cpu[cpu.len() / 2],
            loops.join(" ")
        );
    }
    Ok(())
}
