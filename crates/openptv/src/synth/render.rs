//! Particle images: Gaussian spots summed on a background, with Gaussian noise, 8-bit.
//!
//! Pixel frame (liboptv's, as [`crate::projection::point_to_pixel`]): column `i` spans
//! `[i, i + 1)`, its centre is at `i + 0.5`; liboptv's detection reports the weighted mean
//! of the pixel indices plus 0.5. A spot at `(x, y)` adds
//! `peak * exp(-((i + 0.5 - x)^2 + (j + 0.5 - y)^2) / (2 sigma^2))` to pixel `(i, j)`, so the
//! intensity-weighted mean of its pixel centres is `(x, y)`.

use super::rng::SplitMix64;

/// One particle image on one camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spot {
    /// Centre x (column), pixels.
    pub x: f64,
    /// Centre y (row), pixels.
    pub y: f64,
    /// Peak grey value above the background (before saturation).
    pub peak: f64,
    /// Standard deviation of the Gaussian, pixels.
    pub sigma: f64,
}

/// Background and noise of the rendered images.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Constant background grey value.
    pub background: f64,
    /// Standard deviation of the additive Gaussian noise, grey values.
    pub sigma: f64,
}

/// Spots are evaluated out to this many standard deviations (the Gaussian is below
/// `exp(-4^2 / 2) = 3.4e-4` of its peak there, under half a grey value for peaks < 1000).
pub const SPOT_RADIUS_SIGMAS: f64 = 4.0;

/// An 8-bit grey image, row-major.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GreyImage {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `width * height` grey values, row by row from the top.
    pub pixels: Vec<u8>,
}

/// Adds `spots` into a float canvas (`width * height`, row-major).
pub fn accumulate(canvas: &mut [f64], width: usize, height: usize, spots: &[Spot]) {
    for s in spots {
        if !(s.sigma > 0.0 && s.peak.is_finite() && s.x.is_finite() && s.y.is_finite()) {
            continue;
        }
        let r = SPOT_RADIUS_SIGMAS * s.sigma;
        // Pixel centres are at index + 0.5.
        let (cx, cy) = (s.x - 0.5, s.y - 0.5);
        let x0 = (cx - r).floor().max(0.0);
        let x1 = (cx + r).ceil().min(width as f64 - 1.0);
        let y0 = (cy - r).floor().max(0.0);
        let y1 = (cy + r).ceil().min(height as f64 - 1.0);
        if x0 > x1 || y0 > y1 {
            continue;
        }
        let inv = 1.0 / (2.0 * s.sigma * s.sigma);
        let (x0, x1, y0, y1) = (x0 as usize, x1 as usize, y0 as usize, y1 as usize);
        let gx: Vec<f64> = (x0..=x1)
            .map(|i| (-(i as f64 - cx).powi(2) * inv).exp())
            .collect();
        for j in y0..=y1 {
            let gy = s.peak * (-(j as f64 - cy).powi(2) * inv).exp();
            let row = &mut canvas[j * width + x0..=j * width + x1];
            for (c, g) in row.iter_mut().zip(&gx) {
                *c += gy * g;
            }
        }
    }
}

/// An elliptic Gaussian particle image (defocus, astigmatism, aberrations, motion blur):
/// `peak * exp(-(u^2 / sigma_major^2 + v^2 / sigma_minor^2) / 2)` with `u`, `v` the offsets
/// along and across the major axis. Same pixel frame as [`Spot`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EllipticSpot {
    /// Centre x (column), pixels.
    pub x: f64,
    /// Centre y (row), pixels.
    pub y: f64,
    /// Peak grey value above the background (before saturation).
    pub peak: f64,
    /// Standard deviation along the major axis, pixels.
    pub sigma_major: f64,
    /// Standard deviation along the minor axis, pixels (<= `sigma_major`).
    pub sigma_minor: f64,
    /// Direction of the major axis, rad from +x (image columns) towards +y (rows, down).
    pub angle: f64,
}

/// Adds elliptic `spots` into a float canvas (`width * height`, row-major), each out to
/// [`SPOT_RADIUS_SIGMAS`] major-axis standard deviations.
pub fn accumulate_elliptic(
    canvas: &mut [f64],
    width: usize,
    height: usize,
    spots: &[EllipticSpot],
) {
    for s in spots {
        if !(s.sigma_minor > 0.0
            && s.sigma_major >= s.sigma_minor
            && s.peak.is_finite()
            && s.x.is_finite()
            && s.y.is_finite()
            && s.angle.is_finite())
        {
            continue;
        }
        let r = SPOT_RADIUS_SIGMAS * s.sigma_major;
        let (cx, cy) = (s.x - 0.5, s.y - 0.5);
        let x0 = (cx - r).floor().max(0.0);
        let x1 = (cx + r).ceil().min(width as f64 - 1.0);
        let y0 = (cy - r).floor().max(0.0);
        let y1 = (cy + r).ceil().min(height as f64 - 1.0);
        if x0 > x1 || y0 > y1 {
            continue;
        }
        let (c, sn) = (s.angle.cos(), s.angle.sin());
        let (ia, ib) = (
            1.0 / (s.sigma_major * s.sigma_major),
            1.0 / (s.sigma_minor * s.sigma_minor),
        );
        for j in y0 as usize..=y1 as usize {
            let dy = j as f64 - cy;
            for i in x0 as usize..=x1 as usize {
                let dx = i as f64 - cx;
                let (u, v) = (c * dx + sn * dy, -sn * dx + c * dy);
                canvas[j * width + i] += s.peak * (-0.5 * (u * u * ia + v * v * ib)).exp();
            }
        }
    }
}

/// Renders `spots` on a `width x height` image: spots summed, background and noise added
/// (noise drawn from `rng`, row by row), rounded and saturated to `0..=255`.
pub fn render(
    width: usize,
    height: usize,
    spots: &[Spot],
    noise: &Noise,
    rng: &mut SplitMix64,
) -> GreyImage {
    let mut canvas = vec![0.0f64; width * height];
    accumulate(&mut canvas, width, height, spots);
    finish(width, height, canvas, noise, None, rng)
}

/// The 8-bit image of a canvas of particle light: plus the background (`background`, one
/// grey value per pixel, when given; else `noise.background`) and the noise (drawn from
/// `rng`, row by row), rounded and saturated to `0..=255`.
///
/// Panics if `background` is given with a length other than `width * height`.
pub fn finish(
    width: usize,
    height: usize,
    canvas: Vec<f64>,
    noise: &Noise,
    background: Option<&[f32]>,
    rng: &mut SplitMix64,
) -> GreyImage {
    if let Some(b) = background {
        assert_eq!(b.len(), width * height, "background of another image size");
    }
    let pixels = canvas
        .iter()
        .enumerate()
        .map(|(k, &v)| {
            let n = if noise.sigma > 0.0 {
                noise.sigma * rng.normal()
            } else {
                0.0
            };
            let bg = background.map_or(noise.background, |b| b[k] as f64);
            (v + bg + n).round().clamp(0.0, 255.0) as u8
        })
        .collect();
    GreyImage {
        width,
        height,
        pixels,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Intensity-weighted mean of the pixel centres (index + 0.5) above `floor` in a window.
    fn centroid(img: &GreyImage, cx: usize, cy: usize, half: usize, floor: f64) -> (f64, f64) {
        let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for j in cy - half..=cy + half {
            for i in cx - half..=cx + half {
                let w = (img.pixels[j * img.width + i] as f64 - floor).max(0.0);
                sw += w;
                sx += w * i as f64;
                sy += w * j as f64;
            }
        }
        (sx / sw + 0.5, sy / sw + 0.5)
    }

    /// A noise-free spot's centroid is its centre: the sampled Gaussian's centroid is exact
    /// to < 1e-6 px for sigma >= 1; rounding to 8 bits moves it by < 0.01 px (peak 200).
    #[test]
    fn spot_centroid_is_its_centre() {
        const TOL_PX: f64 = 0.01;
        let noise = Noise {
            background: 0.0,
            sigma: 0.0,
        };
        let mut rng = SplitMix64::new(1);
        for &(x, y, sigma) in &[(20.3, 17.8, 1.0), (31.71, 12.05, 1.4), (15.5, 15.5, 2.0)] {
            let spot = Spot {
                x,
                y,
                peak: 200.0,
                sigma,
            };
            let img = render(48, 32, &[spot], &noise, &mut rng);
            let (mx, my) = centroid(&img, x.round() as usize, y.round() as usize, 9, 0.0);
            assert!(
                (mx - x).abs() < TOL_PX && (my - y).abs() < TOL_PX,
                "{mx} {my}"
            );
        }
    }

    /// Overlaps add up and saturate at 255; the background and noise have the requested
    /// level and spread (sample of 64k pixels: mean within 0.05, sd within 0.05).
    #[test]
    fn overlap_saturation_and_noise() {
        let noise = Noise {
            background: 0.0,
            sigma: 0.0,
        };
        let mut rng = SplitMix64::new(2);
        let a = Spot {
            x: 10.0,
            y: 10.0,
            peak: 100.0,
            sigma: 1.0,
        };
        let one = render(21, 21, &[a], &noise, &mut rng);
        let two = render(21, 21, &[a, a], &noise, &mut rng);
        let four = render(21, 21, &[a, a, a, a], &noise, &mut rng);
        // Spot at (10, 10): the four pixels around that corner get 100 exp(-0.25).
        let v = (100.0 * (-0.25f64).exp()).round() as u8;
        assert_eq!(one.pixels[9 * 21 + 9], v);
        assert_eq!(one.pixels[10 * 21 + 10], v);
        assert_eq!(
            two.pixels[10 * 21 + 10],
            (200.0 * (-0.25f64).exp()).round() as u8
        );
        assert_eq!(four.pixels[10 * 21 + 10], 255); // 4 x 77.9 saturates
        let noise = Noise {
            background: 30.0,
            sigma: 3.0,
        };
        let flat = render(256, 256, &[], &noise, &mut rng);
        let n = flat.pixels.len() as f64;
        let mean = flat.pixels.iter().map(|&p| p as f64).sum::<f64>() / n;
        let var = flat
            .pixels
            .iter()
            .map(|&p| (p as f64 - mean).powi(2))
            .sum::<f64>()
            / n;
        assert!((mean - 30.0).abs() < 0.05, "mean {mean}");
        // Rounding adds 1/12 grey^2 of variance.
        assert!(
            (var.sqrt() - (9.0f64 + 1.0 / 12.0).sqrt()).abs() < 0.05,
            "sd {}",
            var.sqrt()
        );
    }

    /// An elliptic spot: centroid at its centre, second moments along / across its axis
    /// equal to the two sigmas (noise-free float canvas, sums over 4 sigma: within 1 %).
    #[test]
    fn elliptic_spot_moments() {
        let (w, h) = (64, 64);
        let s = EllipticSpot {
            x: 30.3,
            y: 33.8,
            peak: 100.0,
            sigma_major: 3.0,
            sigma_minor: 1.2,
            angle: 0.6,
        };
        let mut c = vec![0.0; w * h];
        accumulate_elliptic(&mut c, w, h, &[s]);
        let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for j in 0..h {
            for i in 0..w {
                let v = c[j * w + i];
                sw += v;
                sx += v * (i as f64 + 0.5);
                sy += v * (j as f64 + 0.5);
            }
        }
        let (mx, my) = (sx / sw, sy / sw);
        assert!(
            (mx - s.x).abs() < 1e-3 && (my - s.y).abs() < 1e-3,
            "{mx} {my}"
        );
        let (mut su, mut sv) = (0.0, 0.0);
        for j in 0..h {
            for i in 0..w {
                let (dx, dy) = (i as f64 + 0.5 - mx, j as f64 + 0.5 - my);
                let u = s.angle.cos() * dx + s.angle.sin() * dy;
                let v = -s.angle.sin() * dx + s.angle.cos() * dy;
                su += c[j * w + i] * u * u;
                sv += c[j * w + i] * v * v;
            }
        }
        let (a, b) = ((su / sw).sqrt(), (sv / sw).sqrt());
        assert!(
            (a / 3.0 - 1.0).abs() < 0.01 && (b / 1.2 - 1.0).abs() < 0.01,
            "{a} {b}"
        );
    }

    /// Spots partly or wholly outside the image are cropped, not a panic.
    #[test]
    fn spots_off_the_edge() {
        let noise = Noise {
            background: 0.0,
            sigma: 0.0,
        };
        let mut rng = SplitMix64::new(3);
        let spots = [
            Spot {
                x: -1.0,
                y: 5.0,
                peak: 100.0,
                sigma: 1.0,
            },
            Spot {
                x: 500.0,
                y: -300.0,
                peak: 100.0,
                sigma: 1.0,
            },
        ];
        let img = render(10, 10, &spots, &noise, &mut rng);
        // Pixel (0, 4) has its centre at (0.5, 4.5): d^2 = 1.5^2 + 0.5^2 = 2.5 px^2.
        assert_eq!(img.pixels[4 * 10], (100.0 * (-1.25f64).exp()).round() as u8);
        // Pixels with 100 exp(-d^2 / 2) >= 0.5, i.e. d^2 <= 2 ln 200 = 10.6, in columns
        // 0, 1, 2 (dx = 1.5, 2.5, 3.5 from x = -1; dy = 0.5, 1.5, ... from y = 5):
        // dx 1.5: dy^2 <= 8.35, |dy| <= 2.5, 6 rows; dx 2.5: dy^2 <= 4.35, 4 rows;
        // dx 3.5: 12.25 > 10.6, none.
        assert_eq!(img.pixels.iter().filter(|&&p| p > 0).count(), 10);
    }
}
