//! The particle image model calibrated from the images (the optical transfer function
//! idea of Schanz et al. 2013, reduced to what the IPR renderer models): per camera the
//! Gaussian width of the particle images, their ellipticity and orientation, their peak
//! brightness, and the background noise that sets the 2D peak threshold.
//!
//! Input: one preprocessed camera image (the grey values the detection sees, see
//! `pipeline::detect::preprocess_image`) and the targets detected in it. Only *isolated*
//! targets are used (no other target within [`ModelOptions::isolation_px`]), whose
//! brightest pixel is neither saturated nor dimmer than [`ModelOptions::min_peak_snr`]
//! times the noise. Their width follows from the three-point log-parabola through the
//! brightest pixel along x, y and both diagonals: for a Gaussian of covariance `C`,
//! `ln I(p - d) - 2 ln I(p) + ln I(p + d) = -d^T C^-1 d` exactly (the renderer samples the
//! Gaussian at pixel centres, as this estimate assumes). Per camera the medians of the
//! three inverse-covariance entries over the spots give the model; pixels, grey values.

use crate::target::Target;

/// Options of the estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelOptions {
    /// A target is isolated when no other target's centre lies within this distance,
    /// pixels. Default 8.
    pub isolation_px: f64,
    /// Smallest peak of a spot used, in noise standard deviations. Default 8.
    pub min_peak_snr: f64,
    /// Fewest spots for an estimate; with fewer, [`estimate_camera_model`] returns
    /// `None`. Default 10.
    pub min_spots: usize,
}

impl Default for ModelOptions {
    fn default() -> Self {
        ModelOptions {
            isolation_px: 8.0,
            min_peak_snr: 8.0,
            min_spots: 10,
        }
    }
}

/// The particle image model of one camera measured from its image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraImageModel {
    /// Background grey value (the mode of the grey values, [`background_noise`]).
    pub background: f32,
    /// Standard deviation of the background noise, grey values ([`background_noise`]).
    pub noise: f64,
    /// Isotropic Gaussian width, pixels: the median over the spots of the width of the
    /// isotropic Gaussian that fits each spot best (least squares over a 7 x 7 window),
    /// the model IPR renders and shakes. Real particle images have a sharp core and a
    /// wider foot, so this is wider than the core's curvature below.
    pub sigma: f64,
    /// Principal widths (major >= minor) of the spots' cores (the log-parabola through
    /// the brightest pixel), pixels.
    pub sigma_major: f64,
    /// See [`CameraImageModel::sigma_major`].
    pub sigma_minor: f64,
    /// Direction of the major axis, radians from the pixel x axis towards +y (image down).
    pub angle: f64,
    /// Median peak of the spots above the background, grey values.
    pub peak_median: f64,
    /// Spots the estimate used.
    pub spots: usize,
}

/// Half width of the window of the least-squares width fit, pixels.
const FIT_HALF: i64 = 3;

/// The width of the isotropic Gaussian centred at `(ux, uy)` (pixels) that fits the
/// values `at(i, j)` of the window of half width `half` around pixel `(ci, cj)` best in
/// the least-squares sense (amplitude in closed form), searched over 0.4 .. 4 px in
/// steps of 0.01 px. `None` when the best width is at the search's edge.
fn fit_sigma(
    at: &dyn Fn(i64, i64) -> f64,
    ci: i64,
    cj: i64,
    ux: f64,
    uy: f64,
    half: i64,
) -> Option<f64> {
    let mut px = Vec::with_capacity(((2 * half + 1) * (2 * half + 1)) as usize);
    for j in cj - half..=cj + half {
        for i in ci - half..=ci + half {
            let (dx, dy) = (i as f64 + 0.5 - ux, j as f64 + 0.5 - uy);
            px.push((dx * dx + dy * dy, at(i, j)));
        }
    }
    let cost = |s: f64| {
        let k = -0.5 / (s * s);
        let (mut gg, mut gv, mut vv) = (0.0, 0.0, 0.0);
        for &(r2, v) in &px {
            let g = (k * r2).exp();
            gg += g * g;
            gv += g * v;
            vv += v * v;
        }
        vv - gv * gv / gg
    };
    let (lo, hi, step): (f64, f64, f64) = (0.4, 4.0, 0.01);
    let steps = ((hi - lo) / step).round() as usize;
    let mut best = (f64::INFINITY, 0usize);
    for k in 0..=steps {
        let c = cost(lo + k as f64 * step);
        if c < best.0 {
            best = (c, k);
        }
    }
    (best.1 > 0 && best.1 < steps).then_some(lo + best.1 as f64 * step)
}

/// The median of `v` (sorted in place); `None` for an empty slice.
fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Background and robust noise of an image; grey values. The background is the mode of
/// the grey values (a histogram of 0.25-grey bins), which particle light does not move
/// even where particles cover most pixels. The noise is read off the side of the mode
/// that particles do not reach: `median(mode - v | v < mode) / 0.6745` from the values
/// below the mode when at least 10 % lie there; otherwise (an image whose negative half
/// was clipped to 0 by the highpass) from the values above it, as the deviation quantile
/// that is the 75th percentile of a symmetric distribution.
pub fn background_noise(img: &[f32]) -> (f32, f64) {
    if img.is_empty() {
        return (0.0, 0.0);
    }
    // Subsample large images: the statistics need ~10^5 pixels.
    let step = (img.len() / 200_000).max(1);
    let mut v: Vec<f64> = img
        .iter()
        .step_by(step)
        .map(|&x| f64::from(x))
        .filter(|x| x.is_finite())
        .collect();
    if v.is_empty() {
        return (0.0, 0.0);
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    let (lo, hi) = (q(0.005), q(0.995));
    let bin = 0.25;
    let nb = (((hi - lo) / bin).floor() as usize + 1).min(1 << 20);
    let mut hist = vec![0usize; nb];
    for &x in &v {
        if x >= lo && x <= hi {
            hist[(((x - lo) / bin) as usize).min(nb - 1)] += 1;
        }
    }
    let top = (0..nb)
        .max_by_key(|&k| (hist[k], std::cmp::Reverse(k)))
        .unwrap_or(0);
    // The mode: the mean of the values in the fullest bin.
    let (mut sum, mut cnt) = (0.0, 0usize);
    for &x in &v {
        if x >= lo + top as f64 * bin && x < lo + (top + 1) as f64 * bin {
            sum += x;
            cnt += 1;
        }
    }
    let mut mode = if cnt > 0 { sum / cnt as f64 } else { q(0.5) };
    // A clipped image (the highpass sets every negative value to 0): at least 10 % of
    // the values sit exactly at the minimum; the background is that value and nothing
    // lies below it.
    let at_min = v.iter().take_while(|&&x| x == v[0]).count();
    if at_min * 10 >= v.len() {
        mode = v[0];
    }
    let below: Vec<f64> = v
        .iter()
        .filter(|&&x| x < mode - 1e-9)
        .map(|&x| mode - x)
        .collect();
    let noise = if below.len() * 10 >= v.len() {
        let mut b = below;
        median(&mut b).unwrap_or(0.0) / 0.6745
    } else {
        let up: Vec<f64> = v
            .iter()
            .filter(|&&x| x > mode + 1e-9)
            .map(|&x| x - mode)
            .collect();
        let frac_above = up.len() as f64 / v.len() as f64;
        if frac_above <= 0.0 {
            0.0
        } else {
            let qq = (1.0 - 0.25 / frac_above).clamp(0.0, 1.0);
            up[((up.len() - 1) as f64 * qq).round() as usize] / 0.6745
        }
    };
    (mode as f32, noise)
}

/// Estimates one camera's particle image model from its preprocessed image (`width x
/// height`, row-major grey values) and the targets detected in it; `saturation` is the
/// sensor's largest value. `None` when fewer than [`ModelOptions::min_spots`] spots
/// qualify.
pub fn estimate_camera_model(
    img: &[f32],
    width: usize,
    height: usize,
    saturation: f32,
    targets: &[Target],
    opts: &ModelOptions,
) -> Option<CameraImageModel> {
    if img.len() != width * height || width < 5 || height < 5 {
        return None;
    }
    let (bg, noise) = background_noise(img);
    let min_peak = (opts.min_peak_snr * noise).max(1.0);
    let iso2 = opts.isolation_px * opts.isolation_px;
    // Targets sorted by x for the isolation test.
    let mut order: Vec<usize> = (0..targets.len()).collect();
    order.sort_by(|&a, &b| targets[a].x.total_cmp(&targets[b].x));
    let (mut ia, mut ib, mut ic, mut peaks) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut fits = Vec::new();
    let at = |i: i64, j: i64| f64::from(img[j as usize * width + i as usize]) - f64::from(bg);
    for (oi, &t) in order.iter().enumerate() {
        let (x, y) = (targets[t].x, targets[t].y);
        let isolated = |range: &mut dyn Iterator<Item = &usize>| {
            for &o in range {
                let dx = targets[o].x - x;
                if dx * dx > iso2 {
                    return true;
                }
                let dy = targets[o].y - y;
                if dx * dx + dy * dy < iso2 {
                    return false;
                }
            }
            true
        };
        if !isolated(&mut order[oi + 1..].iter()) || !isolated(&mut order[..oi].iter().rev()) {
            continue;
        }
        // The brightest pixel within 1 px of the centroid.
        let (ci, cj) = ((x - 0.5).round() as i64, (y - 0.5).round() as i64);
        let mut best: Option<(i64, i64, f64)> = None;
        for j in cj - 1..=cj + 1 {
            for i in ci - 1..=ci + 1 {
                if i < FIT_HALF + 1
                    || j < FIT_HALF + 1
                    || i >= width as i64 - FIT_HALF - 1
                    || j >= height as i64 - FIT_HALF - 1
                {
                    continue;
                }
                let v = at(i, j);
                if best.is_none_or(|b| v > b.2) {
                    best = Some((i, j, v));
                }
            }
        }
        let Some((i, j, p)) = best else { continue };
        if p < min_peak || f64::from(img[j as usize * width + i as usize]) >= f64::from(saturation)
        {
            continue;
        }
        // Second log-differences along x, y and the diagonals (d^T C^-1 d).
        let lp = |di: i64, dj: i64| -> Option<f64> {
            let (a, b) = (at(i - di, j - dj), at(i + di, j + dj));
            if a <= 0.0 || b <= 0.0 || a >= p || b >= p {
                return None;
            }
            Some(2.0 * p.ln() - a.ln() - b.ln())
        };
        let (Some(qx), Some(qy), Some(qd), Some(qe)) = (lp(1, 0), lp(0, 1), lp(1, 1), lp(1, -1))
        else {
            continue;
        };
        // The isotropic Gaussian that fits the spot best (least squares over the window,
        // amplitude in closed form, centre at the log-parabola vertices).
        let (ux, uy) = (
            i as f64 + 0.5 + 0.5 * (at(i + 1, j).ln() - at(i - 1, j).ln()) / qx,
            j as f64 + 0.5 + 0.5 * (at(i, j + 1).ln() - at(i, j - 1).ln()) / qy,
        );
        if let Some(sg) = fit_sigma(&at, i, j, ux, uy, FIT_HALF) {
            fits.push(sg);
        }
        // C^-1 = [[a, b], [b, c]]: qx = a, qy = c, qd = a + 2b + c, qe = a - 2b + c.
        ia.push(qx);
        ic.push(qy);
        ib.push((qd - qe) / 4.0);
        peaks.push(p);
    }
    if ia.len() < opts.min_spots {
        return None;
    }
    let spots = ia.len();
    let (a, b, c) = (median(&mut ia)?, median(&mut ib)?, median(&mut ic)?);
    // Eigenvalues of the inverse covariance: the principal widths are 1 / sqrt.
    let tr = a + c;
    let disc = ((a - c) * (a - c) / 4.0 + b * b).sqrt();
    let (l_small, l_big) = (tr / 2.0 - disc, tr / 2.0 + disc);
    if !(l_small > 0.0 && l_big.is_finite()) {
        return None;
    }
    let (sigma_major, sigma_minor) = (1.0 / l_small.sqrt(), 1.0 / l_big.sqrt());
    // The major axis is the eigenvector of the smaller eigenvalue of C^-1.
    let angle = 0.5 * (2.0 * b).atan2(a - c) + std::f64::consts::FRAC_PI_2;
    let angle = (angle + std::f64::consts::PI) % std::f64::consts::PI;
    let sigma = if fits.len() >= opts.min_spots {
        median(&mut fits)?
    } else {
        (sigma_major * sigma_minor).sqrt()
    };
    Some(CameraImageModel {
        background: bg,
        noise,
        sigma,
        sigma_major,
        sigma_minor,
        angle,
        peak_median: median(&mut peaks)?,
        spots,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An image of elliptic Gaussian spots (covariance from principal widths and angle) on
    /// a background with a deterministic pseudo-noise, and their targets.
    fn scene(sx: f64, sy: f64, theta: f64, noise: f64) -> (Vec<f32>, Vec<Target>) {
        let (w, h) = (400usize, 300usize);
        let mut img = vec![0f32; w * h];
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64) / ((1u64 << 53) as f64)
        };
        for v in img.iter_mut() {
            // Sum of 12 uniforms - 6: approximately standard normal.
            let g: f64 = (0..12).map(|_| rnd()).sum::<f64>() - 6.0;
            *v = (20.0 + noise * g) as f32;
        }
        let (c, s) = (theta.cos(), theta.sin());
        let mut targets = Vec::new();
        for k in 0..120 {
            let x = 20.0 + (k % 12) as f64 * 31.0 + 0.3 * rnd();
            let y = 20.0 + (k / 12) as f64 * 27.0 + 0.3 * rnd();
            let amp = 80.0 + 100.0 * rnd();
            for j in 0..h {
                for i in 0..w {
                    let (dx, dy) = (i as f64 + 0.5 - x, j as f64 + 0.5 - y);
                    if dx.abs() > 8.0 || dy.abs() > 8.0 {
                        continue;
                    }
                    let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
                    let e = u * u / (2.0 * sx * sx) + v * v / (2.0 * sy * sy);
                    img[j * w + i] += (amp * (-e).exp()) as f32;
                }
            }
            targets.push(Target {
                pnr: k,
                x,
                y,
                n: 9,
                nx: 3,
                ny: 3,
                sumg: 900,
                tnr: -1,
            });
        }
        (img, targets)
    }

    #[test]
    fn round_spots_give_their_width() {
        let (img, t) = scene(1.6, 1.6, 0.0, 0.0);
        let m = estimate_camera_model(&img, 400, 300, 255.0, &t, &ModelOptions::default()).unwrap();
        assert_eq!(m.spots, 120);
        assert!((m.sigma - 1.6).abs() < 0.006, "{m:?}");
        assert!((m.sigma_major - m.sigma_minor).abs() < 1e-6);
        assert!((m.background - 20.0).abs() < 0.01, "{m:?}");
    }

    #[test]
    fn elliptic_spots_give_axes_and_orientation() {
        let (img, t) = scene(2.2, 1.1, 0.5, 0.0);
        let m = estimate_camera_model(&img, 400, 300, 255.0, &t, &ModelOptions::default()).unwrap();
        assert!((m.sigma_major - 2.2).abs() < 1e-6, "{m:?}");
        assert!((m.sigma_minor - 1.1).abs() < 1e-6, "{m:?}");
        assert!((m.angle - 0.5).abs() < 1e-6, "{m:?}");
    }

    #[test]
    fn noise_is_measured_and_widths_stay_close() {
        let (img, t) = scene(1.5, 1.5, 0.0, 2.0);
        let m = estimate_camera_model(&img, 400, 300, 255.0, &t, &ModelOptions::default()).unwrap();
        // Read off below the mode, where the spots' light does not reach.
        assert!((m.noise - 2.0).abs() < 0.15, "{m:?}");
        assert!((m.background - 20.0).abs() < 0.3, "{m:?}");
        assert!((m.sigma - 1.5).abs() < 0.08, "{m:?}");
        // Crowded targets are not isolated: nothing to estimate from.
        let crowded: Vec<Target> = t
            .iter()
            .flat_map(|&a| {
                let mut b = a;
                b.x += 3.0;
                [a, b]
            })
            .collect();
        assert!(
            estimate_camera_model(&img, 400, 300, 255.0, &crowded, &ModelOptions::default())
                .is_none()
        );
    }

    #[test]
    fn noise_of_a_clipped_image() {
        // Half the pixels clipped to 0 (a highpassed image): the upper half still gives
        // the noise.
        let mut seed = 7u64;
        let img: Vec<f32> = (0..100_000)
            .map(|_| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
                let g: f64 = (0..12)
                    .map(|_| {
                        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
                        ((seed >> 11) as f64) / ((1u64 << 53) as f64)
                    })
                    .sum::<f64>()
                    - 6.0;
                (3.0 * g).max(0.0) as f32
            })
            .collect();
        let (bg, noise) = background_noise(&img);
        assert!(bg.abs() < 0.5, "{bg}");
        assert!((noise - 3.0).abs() < 0.3, "{noise}");
    }
}
