//! Shaking: refining one particle's position (world mm) and per-camera amplitudes (grey
//! values) against the residual images, by Gauss-Newton on the local linearisation of the
//! projection.
//!
//! For particle `i` and camera `k` the augmented image is `A_k = clamp(R_k + a_ik g_ik, 0,
//! headroom)` on a window around the projection (its own light added back to the residual).
//! The projection is linearised as `u_k(X + d) = u_k(X) + J_k d`, `J_k` (pixels per mm) by
//! central differences of [`point_to_pixel`] (refraction and distortion included). Each
//! iteration fits the amplitudes in closed form (`a_k = sum A g / sum g^2`) and takes a
//! damped Gauss-Newton step on `d` for the cost `sum_k sum_window (A - min(headroom, a g))^2`,
//! with the step limited to [`super::IprParams::max_step_px`] in every camera and accepted
//! only when the cost decreases.

use super::residual::CameraModel;
use super::{IprParams, IprParticle};
use crate::camera::Calibration;
use crate::params::ControlParams;
use crate::projection::point_to_pixel;
use crate::vec3::Vec3;

/// What a shake reads: cameras, models and the current residual images.
#[derive(Debug)]
pub struct ShakeContext<'a> {
    /// Calibrations, one per camera.
    pub cals: &'a [Calibration],
    /// `ptv.par` (image size, pixel pitch, media).
    pub cpar: &'a ControlParams,
    /// Particle image models, one per camera.
    pub models: &'a [CameraModel],
    /// Residual images (grey values above the background, signed), one per camera.
    pub residuals: &'a [Vec<f32>],
    /// Parameters.
    pub params: &'a IprParams,
}

/// Per column (or row) of a window: the offset from the centre (pixels) and the Gaussian
/// factor.
type Factors = Vec<(f64, f64)>;

/// One camera's data of a shake: the augmented window and the linearised projection.
struct CamWin {
    cam: usize,
    /// First column and row of the window, and its width.
    i0: usize,
    j0: usize,
    w: usize,
    /// Augmented values, row-major over the window.
    a: Vec<f64>,
    u0: [f64; 2],
    jac: [[f64; 3]; 2],
    sigma2: f64,
    head: f64,
}

impl CamWin {
    fn centre(&self, d: Vec3) -> (f64, f64) {
        let j = &self.jac;
        (
            self.u0[0] + j[0][0] * d[0] + j[0][1] * d[1] + j[0][2] * d[2],
            self.u0[1] + j[1][0] * d[0] + j[1][1] * d[1] + j[1][2] * d[2],
        )
    }

    fn h(&self) -> usize {
        self.a.len() / self.w
    }

    /// The separable Gaussian factors at centre `(u, v)`: per column `(x - u, g_x)`, per
    /// row `(y - v, g_y)`.
    fn factors(&self, u: f64, v: f64, sigma2: f64) -> (Factors, Factors) {
        let s = 1.0 / (2.0 * sigma2);
        let gx = (0..self.w)
            .map(|i| {
                let dx = (self.i0 + i) as f64 + 0.5 - u;
                (dx, (-dx * dx * s).exp())
            })
            .collect();
        let gy = (0..self.h())
            .map(|j| {
                let dy = (self.j0 + j) as f64 + 0.5 - v;
                (dy, (-dy * dy * s).exp())
            })
            .collect();
        (gx, gy)
    }

    /// Closed-form amplitude at centre `(u, v)`: least squares over unsaturated pixels.
    fn amplitude(&self, u: f64, v: f64) -> f64 {
        self.amplitude_w(u, v, self.sigma2)
    }

    fn amplitude_w(&self, u: f64, v: f64, sigma2: f64) -> f64 {
        let (gx, gy) = self.factors(u, v, sigma2);
        let (mut sag, mut sgg) = (0.0, 0.0);
        let sat = self.head - 0.5;
        for (j, &(_, fy)) in gy.iter().enumerate() {
            let row = &self.a[j * self.w..(j + 1) * self.w];
            for (&a, &(_, fx)) in row.iter().zip(&gx) {
                if a >= sat {
                    continue;
                }
                let g = fx * fy;
                sag += a * g;
                sgg += g * g;
            }
        }
        if sgg > 0.0 {
            (sag / sgg).max(0.0)
        } else {
            0.0
        }
    }

    fn cost(&self, u: f64, v: f64, amp: f64) -> f64 {
        self.cost_w(u, v, amp, self.sigma2)
    }

    fn cost_w(&self, u: f64, v: f64, amp: f64, sigma2: f64) -> f64 {
        let (gx, gy) = self.factors(u, v, sigma2);
        let mut c = 0.0;
        for (j, &(_, fy)) in gy.iter().enumerate() {
            let row = &self.a[j * self.w..(j + 1) * self.w];
            for (&a, &(_, fx)) in row.iter().zip(&gx) {
                let m = (amp * fx * fy).min(self.head);
                c += (a - m) * (a - m);
            }
        }
        c
    }
}

/// Relative step of the width search of one shake.
const WIDTH_STEP: f64 = 0.08;

/// Central-difference Jacobian of the projection (pixels per mm) and the projection.
fn linearise(
    pos: Vec3,
    cal: &Calibration,
    cpar: &ControlParams,
    h: f64,
) -> ([f64; 2], [[f64; 3]; 2]) {
    let (u, v) = point_to_pixel(pos, cal, cpar);
    let mut jac = [[0.0; 3]; 2];
    for a in 0..3 {
        let mut p = pos;
        let mut m = pos;
        p[a] += h;
        m[a] -= h;
        let (up, vp) = point_to_pixel(p, cal, cpar);
        let (um, vm) = point_to_pixel(m, cal, cpar);
        jac[0][a] = (up - um) / (2.0 * h);
        jac[1][a] = (vp - vm) / (2.0 * h);
    }
    ([u, v], jac)
}

fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if d.is_nan() || d.abs() <= 1e-300 || !d.is_finite() {
        return None;
    }
    let mut x = [0.0; 3];
    for (c, xc) in x.iter_mut().enumerate() {
        let mut m = a;
        for r in 0..3 {
            m[r][c] = b[r];
        }
        *xc = det(m) / d;
    }
    Some(x)
}

/// The intensity of a particle from its per-camera amplitudes: the mean over the cameras
/// that see it, leaving out the brightest when at least 3 see it (a ghost is usually
/// backed by one bright real particle image). Grey values.
pub fn intensity(amp: &[f64], seen: &[bool]) -> f64 {
    let vals: Vec<f64> = amp
        .iter()
        .zip(seen)
        .filter(|(_, &s)| s)
        .map(|(&a, _)| a)
        .collect();
    if vals.is_empty() {
        return 0.0;
    }
    let sum: f64 = vals.iter().sum();
    if vals.len() >= 3 {
        let max = vals.iter().cloned().fold(f64::MIN, f64::max);
        (sum - max) / (vals.len() - 1) as f64
    } else {
        sum / vals.len() as f64
    }
}

/// Shakes one particle: returns its refined copy (position, projections, amplitudes,
/// intensity). Cameras whose image does not contain the projection get amplitude 0.
pub fn shake_particle(p: &IprParticle, ctx: &ShakeContext) -> IprParticle {
    let n = ctx.models.len();
    let prm = ctx.params;
    let mut wins: Vec<CamWin> = Vec::with_capacity(n);
    for k in 0..n {
        let m = &ctx.models[k];
        let [u, v] = p.pix[k];
        if !m.sees(u, v) {
            continue;
        }
        let Some((i0, i1, j0, j1)) = m.window(u, v, p.width.max(1.0)) else {
            continue;
        };
        let head = m.headroom() as f64;
        let r = &ctx.residuals[k];
        let mut a = Vec::with_capacity((i1 - i0 + 1) * (j1 - j0 + 1));
        for j in j0..=j1 {
            let y = j as f64 + 0.5;
            for i in i0..=i1 {
                let x = i as f64 + 0.5;
                let own = p.amp[k] * m.unit(x - u, y - v, p.width);
                a.push((r[j * m.width + i] as f64 + own).clamp(0.0, head));
            }
        }
        let (u0, jac) = linearise(p.pos, &ctx.cals[k], ctx.cpar, prm.fd_step_mm);
        wins.push(CamWin {
            cam: k,
            i0,
            j0,
            w: i1 - i0 + 1,
            a,
            u0,
            jac,
            sigma2: (m.sigma * p.width).powi(2),
            head,
        });
    }
    let mut out = p.clone();
    if wins.len() < 2 {
        out.amp.iter_mut().for_each(|a| *a = 0.0);
        out.intensity = 0.0;
        return out;
    }
    let mut d = [0.0f64; 3];
    let mut amps: Vec<f64> = wins.iter().map(|w| p.amp[w.cam]).collect();
    let total_cost = |d: Vec3, amps: &[f64]| -> f64 {
        wins.iter()
            .zip(amps)
            .map(|(w, &a)| {
                let (u, v) = w.centre(d);
                w.cost(u, v, a)
            })
            .sum()
    };
    for _ in 0..prm.gn_iterations {
        for (w, a) in wins.iter().zip(amps.iter_mut()) {
            let (u, v) = w.centre(d);
            *a = w.amplitude(u, v);
        }
        // normal equations of the position step
        let mut hm = [[0.0f64; 3]; 3];
        let mut b = [0.0f64; 3];
        for (w, &amp) in wins.iter().zip(&amps) {
            let (u, v) = w.centre(d);
            let (gx, gy) = w.factors(u, v, w.sigma2);
            for (j, &(dy, fy)) in gy.iter().enumerate() {
                let row = &w.a[j * w.w..(j + 1) * w.w];
                for (&a, &(dx, fx)) in row.iter().zip(&gx) {
                    let m = amp * fx * fy;
                    if m >= w.head {
                        continue;
                    }
                    let f = m / w.sigma2;
                    let (du, dv) = (f * dx, f * dy);
                    let grad: [f64; 3] =
                        std::array::from_fn(|c| du * w.jac[0][c] + dv * w.jac[1][c]);
                    let r = a - m;
                    for r1 in 0..3 {
                        b[r1] += grad[r1] * r;
                        for c in 0..3 {
                            hm[r1][c] += grad[r1] * grad[c];
                        }
                    }
                }
            }
        }
        for (k, row) in hm.iter_mut().enumerate() {
            row[k] *= 1.0 + prm.lm_damping;
        }
        let Some(mut step) = solve3(hm, b) else { break };
        let max_px = wins
            .iter()
            .map(|w| {
                let j = &w.jac;
                let du = j[0][0] * step[0] + j[0][1] * step[1] + j[0][2] * step[2];
                let dv = j[1][0] * step[0] + j[1][1] * step[1] + j[1][2] * step[2];
                du.hypot(dv)
            })
            .fold(0.0, f64::max);
        if max_px > prm.max_step_px {
            let s = prm.max_step_px / max_px;
            step.iter_mut().for_each(|v| *v *= s);
        }
        let c0 = total_cost(d, &amps);
        let mut accepted = false;
        for _ in 0..4 {
            let trial = [d[0] + step[0], d[1] + step[1], d[2] + step[2]];
            if total_cost(trial, &amps) < c0 {
                d = trial;
                accepted = true;
                break;
            }
            step.iter_mut().for_each(|v| *v *= 0.5);
        }
        if !accepted {
            break;
        }
    }
    // the image width: a 3-point parabola in the relative width, amplitudes re-fitted
    let [wlo, whi] = prm.width_range;
    if whi > wlo {
        let cost_w = |wd: f64| -> f64 {
            wins.iter()
                .map(|w| {
                    let (u, v) = w.centre(d);
                    let s2 = w.sigma2 * (wd / p.width).powi(2);
                    let a = w.amplitude_w(u, v, s2);
                    w.cost_w(u, v, a, s2)
                })
                .sum()
        };
        let (w0, dw) = (p.width, WIDTH_STEP * p.width);
        let (cm, c0, cp) = (cost_w(w0 - dw), cost_w(w0), cost_w(w0 + dw));
        let den = cm - 2.0 * c0 + cp;
        let mut best = (c0, w0);
        let vertex = if den > 0.0 {
            w0 + 0.5 * dw * (cm - cp) / den
        } else if cm < cp {
            w0 - 2.0 * dw
        } else {
            w0 + 2.0 * dw
        };
        let vertex = vertex.clamp(w0 - 2.0 * dw, w0 + 2.0 * dw).clamp(wlo, whi);
        for (c, wd) in [(cm, w0 - dw), (cp, w0 + dw), (cost_w(vertex), vertex)] {
            if c < best.0 && (wlo..=whi).contains(&wd) {
                best = (c, wd);
            }
        }
        out.width = best.1;
        for w in wins.iter_mut() {
            w.sigma2 *= (out.width / p.width).powi(2);
        }
    }
    out.pos = [p.pos[0] + d[0], p.pos[1] + d[1], p.pos[2] + d[2]];
    let mut seen = vec![false; n];
    for k in 0..n {
        let (u, v) = point_to_pixel(out.pos, &ctx.cals[k], ctx.cpar);
        out.pix[k] = [u, v];
        out.amp[k] = 0.0;
    }
    for w in &wins {
        let [u, v] = out.pix[w.cam];
        if !ctx.models[w.cam].sees(u, v) {
            continue;
        }
        let cf = w.amplitude(u, v);
        let old = p.amp[w.cam];
        // geometric mean with the previous amplitude damps Jacobi oscillations of neighbours
        out.amp[w.cam] = if old > 0.0 { (old * cf).sqrt() } else { cf };
        seen[w.cam] = true;
    }
    out.intensity = intensity(&out.amp, &seen);
    out
}
