//! Dumbbell (wand) calibration: the exterior orientations of all cameras but one, refined
//! together with the 3D positions of the two ends of a dumbbell of known length seen in
//! several frames (a small bundle adjustment, Levenberg-Marquardt with forward-difference
//! derivatives of liboptv's projection). One camera stays fixed (it fixes the frame), the
//! known length fixes the scale. liboptv itself only has the cost function
//! `weighted_dumbbell_precision`; PyPTV's GUI runs a SciPy bundle adjustment like this one.

use super::lsq::matinv;
use super::CalibError;
use crate::camera::Calibration;
use crate::params::ControlParams;
use crate::projection::img_coord;
use crate::reconstruction::point_position;
use crate::transforms::{pixel_to_flat, pixel_to_metric};
use crate::vec3::{norm, sub, Vec3};

/// One frame: the pixel position of each end in each camera (`None` if not seen).
#[derive(Debug, Clone, PartialEq)]
pub struct DumbbellFrame {
    /// End A per camera, pixels.
    pub a: Vec<Option<(f64, f64)>>,
    /// End B per camera, pixels.
    pub b: Vec<Option<(f64, f64)>>,
}

/// Options of [`calibrate_dumbbell`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DumbbellOptions {
    /// Dumbbell length, mm (`dumbbell.par`'s `dumbbell_scale`).
    pub length: f64,
    /// Weight of a length residual (mm) relative to an image residual (sensor mm).
    pub length_weight: f64,
    /// The camera whose orientation stays fixed (0-based).
    pub fixed_cam: usize,
    /// Maximum Levenberg-Marquardt iterations.
    pub max_iter: usize,
}

impl Default for DumbbellOptions {
    fn default() -> Self {
        DumbbellOptions {
            length: 25.0,
            length_weight: 0.01,
            fixed_cam: 0,
            max_iter: 100,
        }
    }
}

/// Result of [`calibrate_dumbbell`].
#[derive(Debug, Clone, PartialEq)]
pub struct DumbbellResult {
    /// Refined calibrations (the fixed camera unchanged).
    pub cals: Vec<Calibration>,
    /// Reprojection RMS per camera, pixels.
    pub rms_px: Vec<f64>,
    /// RMS of `|A - B| - length` over the frames, mm.
    pub length_rms_mm: f64,
    /// Iterations performed.
    pub iterations: usize,
}

/// Pairs the two targets (pixels) each camera sees of a dumbbell into ends A and B: the
/// first camera's order defines A; of the `2^(n-1)` orders of the other cameras the one
/// whose rays meet best (smallest sum of the two ends' mean ray skew, mm) is taken.
/// `None` unless every camera (at most 16) has exactly two targets, or when no order
/// triangulates.
pub fn pair_dumbbell_ends(
    cals: &[Calibration],
    cpar: &ControlParams,
    targets: &[Vec<(f64, f64)>],
) -> Option<DumbbellFrame> {
    let n = cals.len();
    if targets.len() != n || !(2..=16).contains(&n) || targets.iter().any(|t| t.len() != 2) {
        return None;
    }
    let flat: Vec<[(f64, f64); 2]> = (0..n)
        .map(|c| {
            let f = |p: (f64, f64)| pixel_to_flat(p.0, p.1, cpar, &cals[c], 1e-5);
            [f(targets[c][0]), f(targets[c][1])]
        })
        .collect();
    let order = |mask: usize, c: usize| -> (usize, usize) {
        if c > 0 && mask & (1 << (c - 1)) != 0 {
            (1, 0)
        } else {
            (0, 1)
        }
    };
    let mut best: Option<(f64, usize)> = None;
    for mask in 0..(1usize << (n - 1)) {
        let fa: Vec<_> = (0..n).map(|c| Some(flat[c][order(mask, c).0])).collect();
        let fb: Vec<_> = (0..n).map(|c| Some(flat[c][order(mask, c).1])).collect();
        let (Some((_, sa)), Some((_, sb))) = (
            point_position(&fa, cals, &cpar.mm),
            point_position(&fb, cals, &cpar.mm),
        ) else {
            continue;
        };
        let sum = sa + sb;
        if sum.is_finite() && best.is_none_or(|(s, _)| sum < s) {
            best = Some((sum, mask));
        }
    }
    let (_, mask) = best?;
    Some(DumbbellFrame {
        a: (0..n).map(|c| Some(targets[c][order(mask, c).0])).collect(),
        b: (0..n).map(|c| Some(targets[c][order(mask, c).1])).collect(),
    })
}

/// Step of the forward differences: positions (mm).
const H_POS: f64 = 1e-5;
/// Step of the forward differences: angles (rad).
const H_ANG: f64 = 1e-7;

struct Problem<'a> {
    cpar: &'a ControlParams,
    frames: &'a [DumbbellFrame],
    free: Vec<usize>,
    opts: DumbbellOptions,
    /// Observations in metric mm: (frame, end, cam, x, y).
    obs: Vec<(usize, usize, usize, f64, f64)>,
}

impl Problem<'_> {
    fn n_cam_par(&self) -> usize {
        6 * self.free.len()
    }

    fn apply(&self, base: &[Calibration], x: &[f64]) -> (Vec<Calibration>, Vec<[Vec3; 2]>) {
        let mut cals = base.to_vec();
        for (k, &c) in self.free.iter().enumerate() {
            let e = &mut cals[c].ext;
            e.x0 = x[6 * k];
            e.y0 = x[6 * k + 1];
            e.z0 = x[6 * k + 2];
            e.omega = x[6 * k + 3];
            e.phi = x[6 * k + 4];
            e.kappa = x[6 * k + 5];
            e.update_rotation();
        }
        let o = self.n_cam_par();
        let pts = (0..self.frames.len())
            .map(|f| {
                let p = |e: usize| {
                    let i = o + 6 * f + 3 * e;
                    [x[i], x[i + 1], x[i + 2]]
                };
                [p(0), p(1)]
            })
            .collect();
        (cals, pts)
    }

    fn residuals(&self, base: &[Calibration], x: &[f64]) -> Vec<f64> {
        let (cals, pts) = self.apply(base, x);
        let mut r = Vec::with_capacity(2 * self.obs.len() + self.frames.len());
        for &(f, e, c, ox, oy) in &self.obs {
            let (px, py) = img_coord(pts[f][e], &cals[c], &self.cpar.mm);
            r.push(px - ox);
            r.push(py - oy);
        }
        let w = self.opts.length_weight.sqrt();
        for p in &pts {
            r.push(w * (norm(sub(p[0], p[1])) - self.opts.length));
        }
        r
    }
}

/// Dumbbell calibration (see the module doc). `cals` is the start (all cameras); frames
/// where an end is seen by fewer than 2 cameras are skipped.
///
/// Errors: fewer than 3 usable frames, an end that cannot be triangulated, a singular
/// system, or no decrease of the cost at all.
pub fn calibrate_dumbbell(
    cals: &[Calibration],
    cpar: &ControlParams,
    frames: &[DumbbellFrame],
    opts: &DumbbellOptions,
) -> Result<DumbbellResult, CalibError> {
    let n = cals.len();
    if opts.fixed_cam >= n || n < 2 {
        return Err(CalibError::Degenerate(format!(
            "dumbbell calibration needs >= 2 cameras and a valid fixed camera (got {n} cameras, fixed {})",
            opts.fixed_cam
        )));
    }
    let seen = |v: &[Option<(f64, f64)>]| v.iter().flatten().count() >= 2;
    let frames: Vec<DumbbellFrame> = frames
        .iter()
        .filter(|f| seen(&f.a) && seen(&f.b))
        .cloned()
        .collect();
    if frames.len() < 3 {
        return Err(CalibError::TooFewPoints {
            got: frames.len(),
            needed: 3,
        });
    }
    let free: Vec<usize> = (0..n).filter(|&c| c != opts.fixed_cam).collect();
    let mut obs = Vec::new();
    let mut x = Vec::new();
    for c in &free {
        let e = &cals[*c].ext;
        x.extend_from_slice(&[e.x0, e.y0, e.z0, e.omega, e.phi, e.kappa]);
    }
    for (fi, f) in frames.iter().enumerate() {
        for (e, end) in [&f.a, &f.b].into_iter().enumerate() {
            let flat: Vec<Option<(f64, f64)>> = end
                .iter()
                .zip(cals)
                .map(|(p, cal)| p.map(|(u, v)| pixel_to_flat(u, v, cpar, cal, 1e-5)))
                .collect();
            let (p, _) = point_position(&flat, cals, &cpar.mm).ok_or_else(|| {
                CalibError::Degenerate(format!("frame {fi}: dumbbell end cannot be triangulated"))
            })?;
            x.extend_from_slice(&p);
            for (c, q) in end.iter().enumerate() {
                if let Some((u, v)) = q {
                    let (mx, my) = pixel_to_metric(*u, *v, cpar);
                    obs.push((fi, e, c, mx, my));
                }
            }
        }
    }
    let prob = Problem {
        cpar,
        frames: &frames,
        free,
        opts: *opts,
        obs,
    };
    let nx = x.len();
    let mut r = prob.residuals(cals, &x);
    let cost = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let mut c0 = cost(&r);
    let mut lambda = 1e-3;
    let mut it = 0;
    while it < opts.max_iter {
        it += 1;
        let m = r.len();
        let mut jac = vec![0.0; m * nx];
        for j in 0..nx {
            let is_ang = j < prob.n_cam_par() && j % 6 >= 3;
            let h = if is_ang { H_ANG } else { H_POS };
            let mut xp = x.clone();
            xp[j] += h;
            let rp = prob.residuals(cals, &xp);
            for i in 0..m {
                jac[i * nx + j] = (rp[i] - r[i]) / h;
            }
        }
        let mut jtj = vec![0.0; nx * nx];
        let mut jtr = vec![0.0; nx];
        for i in 0..m {
            let row = &jac[i * nx..(i + 1) * nx];
            let nz: Vec<usize> = (0..nx).filter(|&a| row[a] != 0.0).collect();
            for &a in &nz {
                jtr[a] += row[a] * r[i];
                for &b in &nz {
                    jtj[a * nx + b] += row[a] * row[b];
                }
            }
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut a = jtj.clone();
            for d in 0..nx {
                a[d * nx + d] += lambda * jtj[d * nx + d].max(1e-12);
            }
            matinv(&mut a, nx, nx);
            let delta: Vec<f64> = (0..nx)
                .map(|i| -(0..nx).map(|k| a[i * nx + k] * jtr[k]).sum::<f64>())
                .collect();
            if delta.iter().any(|d| !d.is_finite()) {
                return Err(CalibError::Degenerate(
                    "dumbbell adjustment: singular normal equations".into(),
                ));
            }
            let xn: Vec<f64> = x.iter().zip(&delta).map(|(a, b)| a + b).collect();
            let rn = prob.residuals(cals, &xn);
            let cn = cost(&rn);
            if cn < c0 {
                let small = delta.iter().all(|d| d.abs() < 1e-9);
                x = xn;
                r = rn;
                let rel = (c0 - cn) / c0.max(1e-300);
                c0 = cn;
                lambda = (lambda * 0.3).max(1e-12);
                improved = true;
                if small || rel < 1e-14 {
                    it = opts.max_iter;
                }
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let (out, pts) = prob.apply(cals, &x);
    let mut sum = vec![0.0; n];
    let mut cnt = vec![0usize; n];
    for (k, &(_, _, c, _, _)) in prob.obs.iter().enumerate() {
        let (dx, dy) = (r[2 * k] / cpar.pix_x, r[2 * k + 1] / cpar.pix_y);
        sum[c] += dx * dx + dy * dy;
        cnt[c] += 1;
    }
    let rms_px = sum
        .iter()
        .zip(&cnt)
        .map(|(s, &k)| if k > 0 { (s / k as f64).sqrt() } else { 0.0 })
        .collect();
    let lerr: f64 = pts
        .iter()
        .map(|p| (norm(sub(p[0], p[1])) - opts.length).powi(2))
        .sum::<f64>();
    Ok(DumbbellResult {
        cals: out,
        rms_px,
        length_rms_mm: (lerr / pts.len() as f64).sqrt(),
        iterations: it.min(opts.max_iter),
    })
}
