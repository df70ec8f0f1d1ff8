//! The particle image model and residual images.
//!
//! Model of camera `k` (grey values, pixel frame with pixel centres at `index + 0.5`):
//! `I_k(p) = bg_k + min(sat_k - bg_k, sum_i a_ik * exp(-|p - u_ik|^2 / (2 sigma_k^2)))`,
//! with `u_ik` the projection of particle `i` (pixels) and `a_ik` its peak amplitude in that
//! camera (grey values above the background). Overlaps are summed, saturation is clipped.
//! The residual is `R_k = I_k - bg_k - min(sat_k - bg_k, sum ...)`, signed.

use rayon::prelude::*;

use super::IprParticle;

/// The particle image model of one camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Gaussian standard deviation of a particle image, pixels.
    pub sigma: f64,
    /// Background grey value.
    pub background: f32,
    /// Largest grey value of the sensor (255 for 8 bits).
    pub saturation: f32,
    /// Half width of the window a particle image is evaluated in, pixels (>= 1).
    pub half: usize,
}

impl CameraModel {
    /// The largest model value above the background (grey values).
    pub fn headroom(&self) -> f32 {
        (self.saturation - self.background).max(0.0)
    }

    /// `exp(-(dx^2 + dy^2) / (2 (width sigma)^2))` for offsets in pixels; `width` scales
    /// the camera's sigma for one particle.
    #[inline]
    pub fn unit(&self, dx: f64, dy: f64, width: f64) -> f64 {
        let s = self.sigma * width;
        (-(dx * dx + dy * dy) / (2.0 * s * s)).exp()
    }

    /// The pixel index ranges `(i0..=i1, j0..=j1)` of the window around a projection
    /// `(u, v)` (pixels) of a particle of relative width `width`, clipped to the image;
    /// `None` when empty or not finite.
    pub fn window(&self, u: f64, v: f64, width: f64) -> Option<(usize, usize, usize, usize)> {
        if !(u.is_finite() && v.is_finite()) {
            return None;
        }
        let h = (self.half as f64 * width).ceil().max(1.0);
        let (cu, cv) = (u - 0.5, v - 0.5);
        let i0 = (cu - h).round().max(0.0);
        let i1 = (cu + h).round().min(self.width as f64 - 1.0);
        let j0 = (cv - h).round().max(0.0);
        let j1 = (cv + h).round().min(self.height as f64 - 1.0);
        if i0 > i1 || j0 > j1 {
            return None;
        }
        Some((i0 as usize, i1 as usize, j0 as usize, j1 as usize))
    }

    /// Whether a projection lies inside the image (pixels).
    pub fn sees(&self, u: f64, v: f64) -> bool {
        u.is_finite()
            && v.is_finite()
            && u >= 0.0
            && v >= 0.0
            && u < self.width as f64
            && v < self.height as f64
    }
}

/// Adds amplitude `amp` times the model's Gaussian of relative width `width` at `(u, v)`
/// into `canvas`.
pub fn stamp(canvas: &mut [f32], m: &CameraModel, u: f64, v: f64, amp: f64, width: f64) {
    let Some((i0, i1, j0, j1)) = m.window(u, v, width) else {
        return;
    };
    for j in j0..=j1 {
        let dy = j as f64 + 0.5 - v;
        let row = &mut canvas[j * m.width..(j + 1) * m.width];
        for (i, c) in row.iter_mut().enumerate().take(i1 + 1).skip(i0) {
            let dx = i as f64 + 0.5 - u;
            *c += (amp * m.unit(dx, dy, width)) as f32;
        }
    }
}

/// The unclipped sum of the particle images of camera `cam` (grey values above the
/// background), `width * height`, row-major.
pub fn render_sum(particles: &[IprParticle], cam: usize, m: &CameraModel) -> Vec<f32> {
    let mut canvas = vec![0.0f32; m.width * m.height];
    for p in particles {
        let [u, v] = p.pix[cam];
        let a = p.amp[cam];
        if a > 0.0 {
            stamp(&mut canvas, m, u, v, a, p.width);
        }
    }
    canvas
}

/// The residual image of one camera: `image - bg - min(headroom, rendering)`.
pub fn residual_camera(
    image: &[f32],
    particles: &[IprParticle],
    cam: usize,
    m: &CameraModel,
) -> Vec<f32> {
    let mut r = render_sum(particles, cam, m);
    let head = m.headroom();
    for (r, &i) in r.iter_mut().zip(image) {
        *r = i - m.background - r.min(head);
    }
    r
}

/// The residual images of all cameras (in parallel over cameras).
pub fn residuals(
    images: &[Vec<f32>],
    particles: &[IprParticle],
    models: &[CameraModel],
) -> Vec<Vec<f32>> {
    (0..images.len())
        .into_par_iter()
        .map(|k| residual_camera(&images[k], particles, k, &models[k]))
        .collect()
}

/// Renders particles as a full model image (`bg + min(headroom, sum)`), e.g. for tests.
pub fn render_image(particles: &[IprParticle], cam: usize, m: &CameraModel) -> Vec<f32> {
    let head = m.headroom();
    render_sum(particles, cam, m)
        .into_iter()
        .map(|s| m.background + s.min(head))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> CameraModel {
        CameraModel {
            width: 32,
            height: 24,
            sigma: 1.0,
            background: 10.0,
            saturation: 255.0,
            half: 4,
        }
    }

    fn particle(u: f64, v: f64, a: f64) -> IprParticle {
        IprParticle {
            pos: [0.0; 3],
            pix: vec![[u, v]],
            amp: vec![a],
            intensity: a,
            width: 1.0,
        }
    }

    /// Overlaps add; the sum is clipped at saturation; the residual of the image of a set of
    /// particles against the same set is zero (exact arithmetic of the same code path,
    /// tolerance 1e-4 grey values for f32 rounding).
    #[test]
    fn overlaps_sum_and_clip() {
        const TOL: f32 = 1e-4;
        let m = model();
        let ps = vec![particle(10.5, 8.5, 100.0), particle(11.5, 8.5, 100.0)];
        let sum = render_sum(&ps, 0, &m);
        let e1 = (-0.5f64).exp() as f32;
        assert!((sum[8 * 32 + 10] - (100.0 + 100.0 * e1)).abs() < TOL);
        let bright = vec![particle(10.5, 8.5, 200.0), particle(10.5, 8.5, 200.0)];
        let img = render_image(&bright, 0, &m);
        assert_eq!(img[8 * 32 + 10], 255.0);
        let r = residual_camera(&img, &bright, 0, &m);
        assert!(r.iter().all(|v| v.abs() < TOL));
    }
}
