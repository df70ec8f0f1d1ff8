//! Synthetic experiments with ground truth: particles carried by a smooth divergence-free
//! flow through an experiment's observation volume, projected through its cameras (with
//! refraction and distortion, [`crate::projection::point_to_pixel`]) and rendered as
//! Gaussian particle images with noise. Everything is in memory and reproducible from a
//! seed; writing an experiment folder is the command line's job.
//!
//! * [`flow`]: the velocity field and RK4 path integration (world mm, mm/frame);
//! * [`realistic`]: camera-like images (real static backgrounds, focus, elliptic spots);
//! * [`render`]: Gaussian spots, background, noise, saturation (pixels, grey values);
//! * [`rng`]: the seeded generator.

pub mod flow;
pub mod realistic;
pub mod render;
pub mod rng;

use crate::camera::Calibration;
use crate::error::{Error, Result};
use crate::params::{ControlParams, VolumeParams};
use crate::projection::point_to_pixel;
use crate::vec3::Vec3;
use flow::{Box3, CellFlow};
use render::{GreyImage, Noise, Spot};
use rng::SplitMix64;

/// How particle images look: per particle a peak grey value and a Gaussian width drawn
/// uniformly from the ranges, then per camera varied by a factor `1 + u * cam_jitter`,
/// `u` uniform in `[-1, 1)` (particles scatter differently toward different cameras).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Appearance {
    /// Smallest peak grey value above the background.
    pub peak_min: f64,
    /// Largest peak grey value above the background.
    pub peak_max: f64,
    /// Smallest Gaussian standard deviation, pixels.
    pub sigma_min: f64,
    /// Largest Gaussian standard deviation, pixels.
    pub sigma_max: f64,
    /// Relative per-camera variation of peak and width (0 = identical in all cameras).
    pub cam_jitter: f64,
}

impl Default for Appearance {
    /// Peaks 60..220 grey values, sigma 0.9..1.5 px (spots ~4-7 px across, as in
    /// test_cavity's images), 10 % per-camera variation.
    fn default() -> Self {
        Appearance {
            peak_min: 60.0,
            peak_max: 220.0,
            sigma_min: 0.9,
            sigma_max: 1.5,
            cam_jitter: 0.1,
        }
    }
}

/// Parameters of a synthetic run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SynthParams {
    /// Number of particles (all present in every frame).
    pub particles: usize,
    /// Number of frames.
    pub frames: usize,
    /// Seed of every random choice (positions, appearance, noise).
    pub seed: u64,
    /// Largest particle speed in the volume, mm/frame.
    pub max_speed: f64,
    /// RK4 steps per frame.
    pub substeps: usize,
    /// Particle image appearance.
    pub appearance: Appearance,
    /// Image background and noise.
    pub noise: Noise,
}

impl SynthParams {
    /// Defaults for `particles` particles over `frames` frames: speed 1.5 mm/frame, 4 RK4
    /// steps per frame, [`Appearance::default`], background 20, noise sigma 2 grey values.
    pub fn new(particles: usize, frames: usize, seed: u64) -> Self {
        SynthParams {
            particles,
            frames,
            seed,
            max_speed: 1.5,
            substeps: 4,
            appearance: Appearance::default(),
            noise: Noise {
                background: 20.0,
                sigma: 2.0,
            },
        }
    }

    /// Checks the ranges.
    pub fn validate(&self) -> Result<()> {
        let a = &self.appearance;
        if self.frames == 0 {
            return Err(Error::invalid("frames", "at least one frame is required"));
        }
        if !(self.max_speed >= 0.0 && self.max_speed.is_finite()) {
            return Err(Error::invalid("max_speed", "must be a finite speed >= 0"));
        }
        if !(a.peak_min >= 0.0 && a.peak_max >= a.peak_min && a.peak_max.is_finite()) {
            return Err(Error::invalid("peak", "need 0 <= peak_min <= peak_max"));
        }
        if !(a.sigma_min > 0.0 && a.sigma_max >= a.sigma_min && a.sigma_max.is_finite()) {
            return Err(Error::invalid("sigma", "need 0 < sigma_min <= sigma_max"));
        }
        if !(0.0..1.0).contains(&a.cam_jitter) {
            return Err(Error::invalid("cam_jitter", "must be in [0, 1)"));
        }
        if !(self.noise.sigma >= 0.0 && self.noise.background.is_finite()) {
            return Err(Error::invalid(
                "noise",
                "need a finite background, sigma >= 0",
            ));
        }
        Ok(())
    }
}

/// A particle of the ground truth in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthParticle {
    /// Identity, the same in every frame (0-based).
    pub id: u64,
    /// Position, world mm.
    pub pos: Vec3,
    /// Per camera: the projected position, pixels (may lie outside the image).
    pub pix: Vec<[f64; 2]>,
}

// Stream keys of the generator (any distinct constants).
const KEY_POSITIONS: u64 = 1;
const KEY_APPEARANCE: u64 = 2;
const KEY_NOISE: u64 = 3;

/// Fraction of each extent of `criteria.par`'s volume left free at every side.
pub const VOLUME_INSET: f64 = 0.02;
/// Projected particles keep at least this distance from the image border, pixels.
pub const IMAGE_MARGIN_PX: f64 = 8.0;

fn inside(p: (f64, f64), cpar: &ControlParams) -> bool {
    let m = IMAGE_MARGIN_PX;
    p.0.is_finite()
        && p.1.is_finite()
        && p.0 >= m
        && p.1 >= m
        && p.0 <= cpar.imx as f64 - 1.0 - m
        && p.1 <= cpar.imy as f64 - 1.0 - m
}

/// The box particles fill: x and z from `criteria.par` (the part of its volume between
/// both layers' z limits, inset by [`VOLUME_INSET`]); y, which `criteria.par` does not
/// bound, is the longest range (1 mm steps over +-1000 mm) whose x-z slices project inside
/// every camera's image with [`IMAGE_MARGIN_PX`], cut to the x extent around its centre.
pub fn observation_box(
    vpar: &VolumeParams,
    cals: &[Calibration],
    cpar: &ControlParams,
) -> Result<Box3> {
    let xlo = vpar.x_lay[0].min(vpar.x_lay[1]);
    let xhi = vpar.x_lay[0].max(vpar.x_lay[1]);
    let zlo = vpar.zmin_lay[0].max(vpar.zmin_lay[1]);
    let zhi = vpar.zmax_lay[0].min(vpar.zmax_lay[1]);
    if !(xhi > xlo && zhi > zlo) {
        return Err(Error::invalid(
            "criteria.par",
            "the observation volume is empty (X_lay or Zmin/Zmax)",
        ));
    }
    let (dx, dz) = (VOLUME_INSET * (xhi - xlo), VOLUME_INSET * (zhi - zlo));
    let (xlo, xhi, zlo, zhi) = (xlo + dx, xhi - dx, zlo + dz, zhi - dz);
    let visible = |y: f64| {
        [xlo, xhi].iter().all(|&x| {
            [zlo, zhi].iter().all(|&z| {
                cals.iter()
                    .all(|c| inside(point_to_pixel([x, y, z], c, cpar), cpar))
            })
        })
    };
    let (mut best, mut run_start) = (None::<(i32, i32)>, None::<i32>);
    for y in -1000..=1001 {
        let vis = y <= 1000 && visible(y as f64);
        match (vis, run_start) {
            (true, None) => run_start = Some(y),
            (false, Some(s)) => {
                if best.is_none_or(|(a, b)| y - 1 - s > b - a) {
                    best = Some((s, y - 1));
                }
                run_start = None;
            }
            _ => {}
        }
    }
    let Some((ya, yb)) = best.filter(|(a, b)| b > a) else {
        return Err(Error::invalid(
            "cameras",
            "no part of criteria.par's observation volume is seen by every camera",
        ));
    };
    let half = 0.5 * ((yb - ya) as f64).min(xhi - xlo);
    let yc = 0.5 * (ya + yb) as f64;
    Ok(Box3 {
        lo: [xlo, yc - half, zlo],
        hi: [xhi, yc + half, zhi],
    })
}

/// Particles carried by the flow, one frame at a time (memory for one frame only).
#[derive(Debug, Clone)]
pub struct Particles {
    flow: CellFlow,
    substeps: usize,
    positions: Vec<Vec3>,
}

impl Particles {
    /// `params.particles` particles placed uniformly at random in `bounds`, in the
    /// [`CellFlow`] filling `bounds` with the largest speed `params.max_speed`.
    pub fn new(params: &SynthParams, bounds: &Box3) -> Result<Self> {
        params.validate()?;
        let mut rng = SplitMix64::from_keys(params.seed, &[KEY_POSITIONS]);
        let positions = (0..params.particles)
            .map(|_| std::array::from_fn(|k| rng.uniform(bounds.lo[k], bounds.hi[k])))
            .collect();
        Ok(Particles {
            flow: CellFlow::new(*bounds, params.max_speed),
            substeps: params.substeps,
            positions,
        })
    }

    /// Positions in the current frame, world mm; particle `i` has id `i`.
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// Advances every particle by one frame.
    pub fn step(&mut self) {
        let (flow, n) = (self.flow, self.substeps);
        for p in &mut self.positions {
            *p = flow.advance_frame(*p, n);
        }
    }
}

/// Particle positions (world mm) in every frame, indexed `[frame][particle]`: the frames
/// of [`Particles`].
pub fn particle_paths(params: &SynthParams, bounds: &Box3) -> Result<Vec<Vec<Vec3>>> {
    let mut p = Particles::new(params, bounds)?;
    let mut out = Vec::with_capacity(params.frames);
    out.push(p.positions().to_vec());
    for _ in 1..params.frames {
        p.step();
        out.push(p.positions().to_vec());
    }
    Ok(out)
}

/// The ground truth of one frame: each position with its id (the index) and its
/// projection into every camera.
pub fn truth_frame(
    positions: &[Vec3],
    cals: &[Calibration],
    cpar: &ControlParams,
) -> Vec<TruthParticle> {
    positions
        .iter()
        .enumerate()
        .map(|(i, &pos)| TruthParticle {
            id: i as u64,
            pos,
            pix: cals
                .iter()
                .map(|c| {
                    let (x, y) = point_to_pixel(pos, c, cpar);
                    [x, y]
                })
                .collect(),
        })
        .collect()
}

/// The spots of `truth` on camera `cam` (0-based), with each particle's appearance drawn
/// from the seed, its id and the camera (the same in every frame).
pub fn spots(truth: &[TruthParticle], cam: usize, params: &SynthParams) -> Vec<Spot> {
    let a = &params.appearance;
    truth
        .iter()
        .map(|t| {
            let mut base = SplitMix64::from_keys(params.seed, &[KEY_APPEARANCE, t.id]);
            let peak = base.uniform(a.peak_min, a.peak_max);
            let sigma = base.uniform(a.sigma_min, a.sigma_max);
            let mut cr = SplitMix64::from_keys(params.seed, &[KEY_APPEARANCE, t.id, cam as u64]);
            let fp = 1.0 + a.cam_jitter * cr.uniform(-1.0, 1.0);
            let fs = 1.0 + a.cam_jitter * cr.uniform(-1.0, 1.0);
            let [x, y] = t.pix[cam];
            Spot {
                x,
                y,
                peak: peak * fp,
                sigma: sigma * fs,
            }
        })
        .collect()
}

/// The image of camera `cam` (0-based) in frame `frame` (0-based index of the run): the
/// `cpar.imx x cpar.imy` rendering of [`spots`] with the run's noise.
pub fn render_camera(
    truth: &[TruthParticle],
    cam: usize,
    frame: usize,
    cpar: &ControlParams,
    params: &SynthParams,
) -> GreyImage {
    let mut rng = SplitMix64::from_keys(params.seed, &[KEY_NOISE, cam as u64, frame as u64]);
    render::render(
        cpar.imx,
        cpar.imy,
        &spots(truth, cam, params),
        &params.noise,
        &mut rng,
    )
}

#[cfg(test)]
mod tests;
