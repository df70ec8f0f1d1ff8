//! Iterative Particle Reconstruction (IPR) on liboptv's camera model: a per-frame 3D
//! reconstructor for dense seeding (Wieneke 2013; design notes in `stb_ipr.md`).
//!
//! One outer loop, on residual images `R_k = I_k - bg_k - render(particles)`:
//! 1. 2D peaks of each `R_k` ([`peaks::find_peaks`], sub-pixel);
//! 2. candidates from a camera subset with an epipolar search and a one-to-one pruning
//!    ([`triangulate`]); the 2D tolerance grows by [`IprParams::tol_growth`] per loop;
//! 3. **all** particles (old and new) are shaken [`IprParams::shake_iterations`] times, each
//!    time against residuals re-rendered from the current estimates (Jacobi,
//!    [`shake::shake_particle`]);
//! 4. ghosts (intensity below [`IprParams::ghost_fraction`] of the median), particles seen
//!    by fewer than 2 cameras and duplicates are removed.
//!
//! The loops first use all cameras ([`IprParams::outer_loops`]), then every subset with one
//! camera left out ([`IprParams::reduced_loops`] each), for particles hidden in one image.
//!
//! Image model ([`residual`]): a per-camera isotropic Gaussian of width
//! [`IprParams::sigma_px`], each particle rendered with its own amplitude per camera,
//! overlaps summed, saturation clipped. Units: positions world mm, image quantities pixels
//! and grey values.

pub mod model;
pub mod peaks;
pub mod residual;
pub mod shake;
pub mod triangulate;

use rayon::prelude::*;

use crate::camera::Calibration;
use crate::error::{Error, Result};
use crate::params::{ControlParams, VolumeParams};
use crate::projection::point_to_pixel;
use crate::vec3::{sub, Vec3};
use residual::CameraModel;
use shake::ShakeContext;
use triangulate::{CameraPeaks, PeakGrid};

/// Parameters of IPR. Defaults suit 8-bit images with particle images of sigma ~1.2 px.
#[derive(Debug, Clone, PartialEq)]
pub struct IprParams {
    /// Gaussian sigma of the particle images per camera, pixels; one value is used for
    /// every camera. Default `[1.2]`.
    pub sigma_px: Vec<f64>,
    /// Window half width of a particle image (render and shake), in sigmas. Default 3.
    pub window_sigmas: f64,
    /// Background grey value per camera (one value: all cameras); empty = the median of
    /// each image. Default empty.
    pub background: Vec<f32>,
    /// Largest grey value of the sensor. Default 255.
    pub saturation: f32,
    /// 2D peak threshold, grey values above the background. Default 15.
    pub peak_threshold: f32,
    /// Per camera 2D peak thresholds (grey values above the background); empty: every
    /// camera uses [`IprParams::peak_threshold`]. Default empty.
    pub peak_thresholds: Vec<f32>,
    /// Outer loops with all cameras. Default 6.
    pub outer_loops: usize,
    /// Outer loops per reduced subset (one camera left out). Default 2.
    pub reduced_loops: usize,
    /// Shake iterations (residual re-render + shake of every particle) per outer loop.
    /// Default 4.
    pub shake_iterations: usize,
    /// Gauss-Newton iterations inside one shake. Default 2.
    pub gn_iterations: usize,
    /// Levenberg-Marquardt damping of the diagonal (relative). Default 1e-3.
    pub lm_damping: f64,
    /// Largest position step of one Gauss-Newton iteration in any camera, pixels.
    /// Default 0.5.
    pub max_step_px: f64,
    /// Range of the per-particle image width (relative to the camera's sigma) fitted by
    /// the shake; `[1, 1]` disables the fit. Default `[0.7, 1.4]`.
    pub width_range: [f64; 2],
    /// Finite-difference step of the projection Jacobian, world mm. Default 0.05 (about
    /// one pixel in test_cavity): liboptv's refraction solve stops at a 1e-3 mm radius
    /// change, so the projection has steps of up to ~0.01 px that a smaller step would
    /// amplify into the Jacobian.
    pub fd_step_mm: f64,
    /// Epipolar and re-projection tolerance of the first loop, pixels. Default 0.5.
    pub tol_px: f64,
    /// Growth factor of the 2D tolerance per loop. Default 1.3.
    pub tol_growth: f64,
    /// Largest 2D tolerance, pixels. Default 1.2.
    pub tol_max_px: f64,
    /// 3D tolerance (mean skew distance of a match), in pixels of object-space size at the
    /// volume centre (see [`IprSetup::mm_per_px`]). Default 1.0.
    pub tol_3d_px: f64,
    /// Ghost threshold: a particle whose intensity is below this fraction of the median
    /// intensity is removed. Default 0.3.
    pub ghost_fraction: f64,
    /// Duplicates: particles closer than this (pixels of object-space size) are merged
    /// into the brighter one. Default 2.
    pub duplicate_px: f64,
}

impl Default for IprParams {
    fn default() -> Self {
        IprParams {
            sigma_px: vec![1.2],
            window_sigmas: 3.0,
            background: Vec::new(),
            saturation: 255.0,
            peak_threshold: 15.0,
            peak_thresholds: Vec::new(),
            outer_loops: 6,
            reduced_loops: 2,
            shake_iterations: 4,
            gn_iterations: 2,
            lm_damping: 1e-3,
            max_step_px: 0.5,
            width_range: [0.7, 1.4],
            fd_step_mm: 0.05,
            tol_px: 0.5,
            tol_growth: 1.3,
            tol_max_px: 1.2,
            tol_3d_px: 1.0,
            ghost_fraction: 0.3,
            duplicate_px: 2.0,
        }
    }
}

/// A reconstructed particle.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IprParticle {
    /// Position, world mm.
    pub pos: Vec3,
    /// Per camera: projection, pixels.
    pub pix: Vec<[f64; 2]>,
    /// Per camera: peak amplitude of the particle image, grey values above the background
    /// (0 where the camera does not see it).
    pub amp: Vec<f64>,
    /// Intensity used for ghost removal ([`shake::intensity`]), grey values.
    pub intensity: f64,
    /// Width of the particle images relative to each camera's sigma (1 = the model's).
    pub width: f64,
}

impl IprParticle {
    /// A particle at `pos` with the same amplitude in every camera.
    pub fn new(pos: Vec3, amp: f64, cals: &[Calibration], cpar: &ControlParams) -> Self {
        IprParticle {
            pos,
            pix: cals
                .iter()
                .map(|c| {
                    let (u, v) = point_to_pixel(pos, c, cpar);
                    [u, v]
                })
                .collect(),
            amp: vec![amp; cals.len()],
            intensity: amp,
            width: 1.0,
        }
    }
}

/// Per outer loop: what it did.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopStats {
    /// Cameras of the loop's subset.
    pub cameras: Vec<usize>,
    /// 2D tolerance used, pixels.
    pub tol_px: f64,
    /// 2D peaks found (all cameras of the subset).
    pub peaks: usize,
    /// Candidates after pruning.
    pub candidates: usize,
    /// Particles after ghost and duplicate removal.
    pub particles: usize,
}

/// The IPR result of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct IprResult {
    /// The particles.
    pub particles: Vec<IprParticle>,
    /// One entry per outer loop.
    pub loops: Vec<LoopStats>,
}

/// The fixed setup of a frame: image models and the object-space pixel size.
#[derive(Debug, Clone, PartialEq)]
pub struct IprSetup {
    /// One image model per camera.
    pub models: Vec<CameraModel>,
    /// Object-space size of one pixel at the volume centre (mean over cameras), mm.
    pub mm_per_px: f64,
}

/// The median of an image's values, from a histogram of integer bins (grey values).
pub fn median_background(img: &[f32], saturation: f32) -> f32 {
    let nb = saturation.max(1.0) as usize + 1;
    let mut hist = vec![0usize; nb];
    for &v in img {
        hist[(v.max(0.0) as usize).min(nb - 1)] += 1;
    }
    let half = img.len() / 2;
    let mut acc = 0;
    for (b, &h) in hist.iter().enumerate() {
        acc += h;
        if acc > half {
            return b as f32;
        }
    }
    0.0
}

fn per_cam<T: Copy>(v: &[T], k: usize, default: T) -> T {
    match v.len() {
        0 => default,
        1 => v[0],
        _ => v.get(k).copied().unwrap_or(default),
    }
}

impl IprSetup {
    /// Checks the inputs and builds the models: `images[k]` is camera `k`'s image,
    /// `cpar.imx * cpar.imy` grey values row by row.
    pub fn new(
        images: &[Vec<f32>],
        cals: &[Calibration],
        cpar: &ControlParams,
        vpar: &VolumeParams,
        prm: &IprParams,
    ) -> Result<Self> {
        let n = cals.len();
        if n < 2 || images.len() != n {
            return Err(Error::invalid(
                "ipr",
                "need at least 2 cameras and one image per calibration",
            ));
        }
        if let Some(k) = images.iter().position(|i| i.len() != cpar.imx * cpar.imy) {
            return Err(Error::invalid(
                "ipr",
                format!(
                    "image of camera {} is not {} x {}",
                    k + 1,
                    cpar.imx,
                    cpar.imy
                ),
            ));
        }
        if prm.sigma_px.iter().any(|s| !(*s > 0.0 && s.is_finite())) {
            return Err(Error::invalid("sigma_px", "must be finite and > 0"));
        }
        let models = (0..n)
            .map(|k| {
                let sigma = per_cam(&prm.sigma_px, k, 1.2);
                let background = match prm.background.len() {
                    0 => median_background(&images[k], prm.saturation),
                    _ => per_cam(&prm.background, k, 0.0),
                };
                CameraModel {
                    width: cpar.imx,
                    height: cpar.imy,
                    sigma,
                    background,
                    saturation: prm.saturation,
                    half: (prm.window_sigmas * sigma).ceil().max(1.0) as usize,
                }
            })
            .collect();
        Ok(IprSetup {
            models,
            mm_per_px: mm_per_px(cals, cpar, vpar),
        })
    }
}

/// Object-space size (mm) of one pixel at the centre of the observation volume: the mean
/// over cameras and the three axes of 1 / |d pixel / d X|.
pub fn mm_per_px(cals: &[Calibration], cpar: &ControlParams, vpar: &VolumeParams) -> f64 {
    let x = 0.5 * (vpar.x_lay[0] + vpar.x_lay[1]);
    let (zlo, zhi) = crate::epipolar::depth_limits(x, vpar);
    let c = [x, 0.0, 0.5 * (zlo + zhi)];
    let h = 0.1;
    let mut acc = 0.0;
    let mut cnt = 0;
    for cal in cals {
        let p0 = point_to_pixel(c, cal, cpar);
        for a in 0..3 {
            let mut q = c;
            q[a] += h;
            let p1 = point_to_pixel(q, cal, cpar);
            let d = (p1.0 - p0.0).hypot(p1.1 - p0.1) / h;
            if d > 1e-9 && d.is_finite() {
                acc += d;
                cnt += 1;
            }
        }
    }
    if cnt == 0 {
        1.0
    } else {
        cnt as f64 / acc
    }
}

/// Shakes every particle `iterations` times against residuals re-rendered each time.
pub fn shake_all(
    particles: &mut Vec<IprParticle>,
    images: &[Vec<f32>],
    cals: &[Calibration],
    cpar: &ControlParams,
    setup: &IprSetup,
    prm: &IprParams,
    iterations: usize,
) {
    for _ in 0..iterations {
        let res = residual::residuals(images, particles, &setup.models);
        let ctx = ShakeContext {
            cals,
            cpar,
            models: &setup.models,
            residuals: &res,
            params: prm,
        };
        *particles = particles
            .par_iter()
            .map(|p| shake::shake_particle(p, &ctx))
            .collect();
    }
}

/// Removes ghosts (intensity below `ghost_fraction` of the median, or seen by fewer than 2
/// cameras) and duplicates (closer than `duplicate_px` object-space pixels: the brighter is
/// kept). Order of the survivors: as in the input.
pub fn remove_ghosts(particles: &mut Vec<IprParticle>, setup: &IprSetup, prm: &IprParams) {
    let seen = |p: &IprParticle| {
        (0..p.pix.len())
            .filter(|&k| setup.models[k].sees(p.pix[k][0], p.pix[k][1]))
            .count()
    };
    let mut ints: Vec<f64> = particles.iter().map(|p| p.intensity).collect();
    ints.sort_by(f64::total_cmp);
    let median = if ints.is_empty() {
        0.0
    } else {
        ints[ints.len() / 2]
    };
    let thr = prm.ghost_fraction * median;
    let alive: Vec<bool> = particles
        .iter()
        .map(|p| p.intensity > thr && p.intensity > 0.0 && seen(p) >= 2)
        .collect();
    // duplicates: a hash grid of cell = the merge distance
    let dmin = prm.duplicate_px * setup.mm_per_px;
    let mut keep = alive.clone();
    if dmin > 0.0 {
        use std::collections::HashMap;
        let cell = |p: Vec3| -> [i64; 3] { std::array::from_fn(|k| (p[k] / dmin).floor() as i64) };
        let mut order: Vec<usize> = (0..particles.len()).filter(|&i| alive[i]).collect();
        order.sort_by(|&a, &b| {
            particles[b]
                .intensity
                .total_cmp(&particles[a].intensity)
                .then(a.cmp(&b))
        });
        let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
        for i in order {
            let p = particles[i].pos;
            let c = cell(p);
            let mut dup = false;
            'n: for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        if let Some(v) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                            for &j in v {
                                let d = sub(p, particles[j].pos);
                                if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < dmin * dmin {
                                    dup = true;
                                    break 'n;
                                }
                            }
                        }
                    }
                }
            }
            if dup {
                keep[i] = false;
            } else {
                grid.entry(c).or_default().push(i);
            }
        }
    }
    let mut it = keep.into_iter();
    particles.retain(|_| it.next().unwrap_or(false));
}

/// The camera subsets of the outer loops: all cameras `outer_loops` times, then each
/// subset with one camera left out `reduced_loops` times (only with 4 or more cameras;
/// with 3, two-camera matches are mostly ghosts at density).
pub fn loop_subsets(n: usize, prm: &IprParams) -> Vec<Vec<usize>> {
    let all: Vec<usize> = (0..n).collect();
    let mut out = vec![all.clone(); prm.outer_loops];
    if n >= 4 {
        for _ in 0..prm.reduced_loops {
            for drop in 0..n {
                out.push(all.iter().copied().filter(|&k| k != drop).collect());
            }
        }
    }
    out
}

/// Runs IPR on one frame: `images[k]` is camera `k`'s image (`cpar.imx * cpar.imy` grey
/// values, row-major), `cals[k]` its calibration, `vpar` bounds the depth of the search.
pub fn run_ipr(
    images: &[Vec<f32>],
    cals: &[Calibration],
    cpar: &ControlParams,
    vpar: &VolumeParams,
    prm: &IprParams,
) -> Result<IprResult> {
    let setup = IprSetup::new(images, cals, cpar, vpar, prm)?;
    let n = cals.len();
    let mut particles: Vec<IprParticle> = Vec::new();
    let mut loops = Vec::new();
    let tol_mm = prm.tol_3d_px * setup.mm_per_px;
    for (li, subset) in loop_subsets(n, prm).into_iter().enumerate() {
        let tol_px = (prm.tol_px * prm.tol_growth.powi(li as i32)).min(prm.tol_max_px);
        let res = residual::residuals(images, &particles, &setup.models);
        let pk: Vec<Vec<peaks::Peak>> = (0..n)
            .into_par_iter()
            .map(|k| {
                if !subset.contains(&k) {
                    return Vec::new();
                }
                let thr = prm
                    .peak_thresholds
                    .get(k)
                    .copied()
                    .unwrap_or(prm.peak_threshold);
                peaks::find_peaks(&res[k], cpar.imx, cpar.imy, thr)
            })
            .collect();
        let grids: Vec<PeakGrid> = pk
            .iter()
            .map(|p| PeakGrid::new(p, cpar.imx, cpar.imy))
            .collect();
        let cams: Vec<Option<CameraPeaks>> = (0..n)
            .map(|k| {
                subset
                    .contains(&k)
                    .then(|| CameraPeaks::new(&pk[k], &grids[k], &cals[k], cpar))
            })
            .collect();
        let all = triangulate::matches(&cams, &subset, cals, cpar, vpar, tol_px, tol_mm);
        let counts: Vec<usize> = pk.iter().map(|p| p.len()).collect();
        let cands = triangulate::prune(all, &counts);
        let ncand = cands.len();
        for c in cands {
            // start from the mean peak value of its peaks
            let (mut s, mut m) = (0.0, 0);
            for (pc, p) in pk.iter().zip(&c.peaks) {
                if let Some(i) = *p {
                    s += pc[i].value as f64;
                    m += 1;
                }
            }
            let amp = if m > 0 { s / m as f64 } else { 0.0 };
            particles.push(IprParticle::new(c.pos, amp, cals, cpar));
        }
        shake_all(
            &mut particles,
            images,
            cals,
            cpar,
            &setup,
            prm,
            prm.shake_iterations,
        );
        remove_ghosts(&mut particles, &setup, prm);
        loops.push(LoopStats {
            cameras: subset,
            tol_px,
            peaks: counts.iter().sum(),
            candidates: ncand,
            particles: particles.len(),
        });
    }
    // a final re-shake of everything after the last removal
    shake_all(&mut particles, images, cals, cpar, &setup, prm, 2);
    remove_ghosts(&mut particles, &setup, prm);
    Ok(IprResult { particles, loops })
}

#[cfg(test)]
mod tests;
