//! Particle images that look like a camera's, not like round Gaussians on a flat floor
//! (issue 19, scope 6):
//!
//! * **static background** per camera taken from a real experiment's images (walls,
//!   windows, reflections, hot pixels): the per-pixel minimum over its frames
//!   ([`static_background`]), which keeps what does not move and drops the particles;
//!   fitted to the synthetic image size by an integer shrink, a centre crop or mirror
//!   tiling ([`fit_background`]);
//! * **per-camera focus**: each camera's in-focus spot width is drawn from
//!   [`Realism::focus_sigma_px`] (test_cavity's four cameras measure 1.08 / 1.33 / 0.80 /
//!   0.92 px, `docs/stb.md`), and spots blur away from the focal plane: width
//!   `sigma * sqrt(1 + (dz / dof)^2)` with `dz` the distance from the plane of best focus
//!   (the volume centre's distance from the camera) and `dof` the depth of the volume as
//!   the camera sees it;
//! * **brightness**: log-normal per particle (most spots dim, a few saturate), scattering
//!   varying per camera, and the same light spread over a blurred spot (peak falls with
//!   the square of the blur);
//! * **elliptic spots** of random elongation and direction.
//!
//! Everything is drawn from the run's seed (reproducible); nothing here reads files.

use super::render::{accumulate_elliptic, finish, EllipticSpot, GreyImage};
use super::rng::SplitMix64;
use super::{flow::Box3, SynthParams, TruthParticle};
use crate::camera::Calibration;
use crate::params::ControlParams;
use crate::vec3::{norm, sub};

// Stream keys of the generator (distinct from synth's own).
const KEY_CAMERA: u64 = 11;
const KEY_PARTICLE: u64 = 12;
const KEY_NOISE: u64 = 13;

/// How far the images depart from [`super::Appearance`]'s round spots.
#[derive(Debug, Clone, PartialEq)]
pub struct Realism {
    /// Per camera, the static background (`imx * imy` grey values, row-major); empty =
    /// the flat background of [`SynthParams::noise`].
    pub backgrounds: Vec<Vec<f32>>,
    /// Per camera, the plane of best focus ([`focus_planes`]); a camera without one is
    /// in focus everywhere.
    pub focus: Vec<Focus>,
    /// Range of the in-focus spot width (Gaussian sigma) of each camera, pixels.
    pub focus_sigma_px: [f64; 2],
    /// Log-normal spread of the particles' sizes (sigma of ln size).
    pub size_log_sigma: f64,
    /// Median peak grey value above the background of an in-focus spot.
    pub peak_median: f64,
    /// Log-normal spread of the particles' brightness (sigma of ln peak).
    pub peak_log_sigma: f64,
    /// Relative per-camera variation of a particle's brightness (scattering angle).
    pub peak_cam_jitter: f64,
    /// Largest ratio of the major to the minor axis of a spot.
    pub max_aspect: f64,
}

impl Default for Realism {
    /// Focus 0.8-1.35 px (test_cavity's measured range), sizes +-15 %, peaks median 45
    /// grey (5-95 %: 17-120) with 30 % per-camera variation, elongation up to 2.5 (test_cavity's spots are often streaks), no
    /// background images, no depth of field.
    fn default() -> Self {
        Realism {
            backgrounds: Vec::new(),
            focus: Vec::new(),
            focus_sigma_px: [0.8, 1.35],
            size_log_sigma: 0.15,
            peak_median: 45.0,
            peak_log_sigma: 0.6,
            peak_cam_jitter: 0.3,
            max_aspect: 2.5,
        }
    }
}

/// The plane of best focus of a camera: distance (mm) from the projection centre to the
/// volume's centre, and the depth of field `dof` (mm), the spread of the distances of the
/// volume's corners (so the nearest and farthest particles blur by at most ~12 %).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Focus {
    /// Distance of best focus, mm.
    pub distance: f64,
    /// Distance from it at which the spot width grows by sqrt(2), mm.
    pub dof: f64,
}

/// [`Focus`] of every camera for particles in `bounds`.
pub fn focus_planes(bounds: &Box3, cals: &[Calibration]) -> Vec<Focus> {
    cals.iter()
        .map(|c| {
            let cam = c.ext.position();
            let centre: [f64; 3] = std::array::from_fn(|k| 0.5 * (bounds.lo[k] + bounds.hi[k]));
            let ds: Vec<f64> = (0..8)
                .map(|m| {
                    let p: [f64; 3] = std::array::from_fn(|k| {
                        if m >> k & 1 == 1 {
                            bounds.hi[k]
                        } else {
                            bounds.lo[k]
                        }
                    });
                    norm(sub(p, cam))
                })
                .collect();
            let (lo, hi) = ds
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, b), &d| (a.min(d), b.max(d)));
            Focus {
                distance: norm(sub(centre, cam)),
                dof: (hi - lo).max(1e-6),
            }
        })
        .collect()
}

/// The elliptic spots of `truth` on camera `cam` (0-based) with calibration `cal`.
pub fn realistic_spots(
    truth: &[TruthParticle],
    cam: usize,
    cal: &Calibration,
    params: &SynthParams,
    realism: &Realism,
) -> Vec<EllipticSpot> {
    let r = realism;
    let mut cr = SplitMix64::from_keys(params.seed, &[KEY_CAMERA, cam as u64]);
    let cam_sigma = cr.uniform(r.focus_sigma_px[0], r.focus_sigma_px[1]);
    let cam_pos = cal.ext.position();
    truth
        .iter()
        .map(|t| {
            let mut pr = SplitMix64::from_keys(params.seed, &[KEY_PARTICLE, t.id]);
            let size = (r.size_log_sigma * pr.normal()).exp();
            let light = r.peak_median * (r.peak_log_sigma * pr.normal()).exp();
            let mut pc = SplitMix64::from_keys(params.seed, &[KEY_PARTICLE, t.id, cam as u64]);
            let scatter = 1.0 + r.peak_cam_jitter * pc.uniform(-1.0, 1.0);
            let dz = r
                .focus
                .get(cam)
                .map_or(0.0, |f| (norm(sub(t.pos, cam_pos)) - f.distance) / f.dof);
            let blur = (1.0 + dz * dz).sqrt();
            let sigma = cam_sigma * size * blur;
            let aspect = 1.0 + (r.max_aspect - 1.0) * pc.next_f64().powi(2);
            let angle = pc.uniform(0.0, std::f64::consts::PI);
            let [x, y] = t.pix[cam];
            EllipticSpot {
                x,
                y,
                // The same light over a larger spot: the peak falls with the blurred area.
                peak: light * scatter / (blur * blur),
                sigma_major: sigma * aspect.sqrt(),
                sigma_minor: sigma / aspect.sqrt(),
                angle,
            }
        })
        .collect()
}

/// The realistic image of camera `cam` in frame `frame` (0-based index of the run).
pub fn render_camera_realistic(
    truth: &[TruthParticle],
    cam: usize,
    frame: usize,
    cal: &Calibration,
    cpar: &ControlParams,
    params: &SynthParams,
    realism: &Realism,
) -> GreyImage {
    let (w, h) = (cpar.imx, cpar.imy);
    let mut canvas = vec![0.0f64; w * h];
    let spots = realistic_spots(truth, cam, cal, params, realism);
    accumulate_elliptic(&mut canvas, w, h, &spots);
    let mut rng = SplitMix64::from_keys(params.seed, &[KEY_NOISE, cam as u64, frame as u64]);
    let bg = realism
        .backgrounds
        .get(cam)
        .filter(|b| b.len() == w * h)
        .map(|b| b.as_slice());
    finish(w, h, canvas, &params.noise, bg, &mut rng)
}

/// Per-pixel minimum of `frames` (each `width * height` grey values, row-major): what
/// stays in every frame (the static background), without the moving particles. The
/// minimum of `n` noisy samples sits below the mean background by about the noise times
/// the expected minimum of `n` standard normals (1.16 for 5 frames).
///
/// Returns `None` for no frames or frames of another size.
pub fn static_background(frames: &[&[u8]], width: usize, height: usize) -> Option<Vec<f32>> {
    let first = frames.first()?;
    if frames.iter().any(|f| f.len() != width * height) {
        return None;
    }
    let mut out: Vec<f32> = first.iter().map(|&v| v as f32).collect();
    for f in &frames[1..] {
        for (o, &v) in out.iter_mut().zip(f.iter()) {
            *o = o.min(v as f32);
        }
    }
    Some(out)
}

/// `bg` (`w x h`) fitted to `to_w x to_h`: where it is at least twice as large in both
/// directions, first shrunk by the largest integer factor `k` that keeps it at least as
/// large (mean of `k x k` blocks, so a small image still shows the walls and reflections
/// of the whole view); then a centre crop where it is larger, mirror tiling where it is
/// smaller (no seams).
pub fn fit_background(bg: &[f32], w: usize, h: usize, to_w: usize, to_h: usize) -> Vec<f32> {
    if w == 0 || h == 0 || bg.len() != w * h {
        return vec![0.0; to_w * to_h];
    }
    let k = (w / to_w.max(1)).min(h / to_h.max(1)).max(1);
    let (w, h, bg) = if k > 1 {
        let (sw, sh) = (w / k, h / k);
        let mut small = vec![0.0f32; sw * sh];
        for j in 0..sh {
            for i in 0..sw {
                let mut s = 0.0f64;
                for y in j * k..(j + 1) * k {
                    for x in i * k..(i + 1) * k {
                        s += bg[y * w + x] as f64;
                    }
                }
                small[j * sw + i] = (s / (k * k) as f64) as f32;
            }
        }
        (sw, sh, small)
    } else {
        (w, h, bg.to_vec())
    };
    let off = |from: usize, to: usize| from.saturating_sub(to) / 2;
    let (ox, oy) = (off(w, to_w), off(h, to_h));
    // Mirror index into 0..n: 0 1 .. n-1 n-1 .. 1 0 0 1 ...
    let mirror = |i: usize, n: usize| {
        let p = i % (2 * n);
        if p < n {
            p
        } else {
            2 * n - 1 - p
        }
    };
    let mut out = Vec::with_capacity(to_w * to_h);
    for j in 0..to_h {
        let sj = mirror(j + oy, h);
        for i in 0..to_w {
            out.push(bg[sj * w + mirror(i + ox, w)]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn background_is_the_per_pixel_minimum_and_fits_any_size() {
        let a = [5u8, 9, 3, 7];
        let b = [6u8, 2, 4, 7];
        let bg = static_background(&[&a, &b], 2, 2).unwrap();
        assert_eq!(bg, vec![5.0, 2.0, 3.0, 7.0]);
        assert!(static_background(&[&a, &b[..3]], 2, 2).is_none());
        // Crop of a 4 x 1 row to 2 x 1: the centre.
        assert_eq!(
            fit_background(&[1.0, 2.0, 3.0, 4.0], 4, 1, 2, 1),
            vec![2.0, 3.0]
        );
        // Mirror tiling of 2 x 1 to 5 x 1.
        assert_eq!(
            fit_background(&[1.0, 2.0], 2, 1, 5, 1),
            vec![1.0, 2.0, 2.0, 1.0, 1.0]
        );
    }
}
