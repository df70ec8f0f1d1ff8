//! 2D peak finding on (residual) images, with sub-pixel positions.
//!
//! Pixel frame as everywhere in the crate: column `i` spans `[i, i + 1)`, its centre is at
//! `i + 0.5`; a peak at the centre of pixel `(i, j)` is reported at `(i + 0.5, j + 0.5)`.

/// A local maximum of an image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Sub-pixel x (column), pixels.
    pub x: f64,
    /// Sub-pixel y (row), pixels.
    pub y: f64,
    /// Value of the maximum pixel (grey values above the background).
    pub value: f32,
}

/// Offset (pixels, in `[-0.5, 0.5]`) of the vertex of the Gaussian (log-parabola) through
/// three samples `l, c, r` around a maximum `c`.
fn gauss_offset(l: f32, c: f32, r: f32) -> f64 {
    let floor = 1e-3_f64;
    let (l, c, r) = (
        (l as f64).max(floor).ln(),
        (c as f64).max(floor).ln(),
        (r as f64).max(floor).ln(),
    );
    let den = l - 2.0 * c + r;
    if den >= -1e-12 {
        return 0.0;
    }
    (0.5 * (l - r) / den).clamp(-0.5, 0.5)
}

/// The local maxima of `img` (`width x height`, row-major) with a value above `threshold`:
/// pixels greater than their right and lower neighbours and not smaller than their left and
/// upper ones (so a plateau of two gives one peak), one pixel away from the border. The
/// sub-pixel position is the 3-point Gaussian vertex per axis. Sorted by row, then column.
pub fn find_peaks(img: &[f32], width: usize, height: usize, threshold: f32) -> Vec<Peak> {
    let mut out = Vec::new();
    if width < 3 || height < 3 || img.len() < width * height {
        return out;
    }
    for j in 1..height - 1 {
        let row = j * width;
        for i in 1..width - 1 {
            let c = img[row + i];
            if c <= threshold {
                continue;
            }
            let up = row - width;
            let dn = row + width;
            // strictly greater than the "later" neighbours, >= the "earlier" ones
            if !(c >= img[row + i - 1]
                && c > img[row + i + 1]
                && c >= img[up + i - 1]
                && c >= img[up + i]
                && c >= img[up + i + 1]
                && c > img[dn + i - 1]
                && c > img[dn + i]
                && c > img[dn + i + 1])
            {
                continue;
            }
            let dx = gauss_offset(img[row + i - 1], c, img[row + i + 1]);
            let dy = gauss_offset(img[up + i], c, img[dn + i]);
            out.push(Peak {
                x: i as f64 + 0.5 + dx,
                y: j as f64 + 0.5 + dy,
                value: c,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sampled Gaussian's vertex is recovered exactly by the 3-point log-parabola (the log
    /// of a Gaussian is a parabola), up to float rounding: tolerance 1e-4 px.
    #[test]
    fn subpixel_gaussian_peak() {
        const TOL_PX: f64 = 1e-4;
        let (w, h) = (20, 16);
        let (x0, y0, s) = (9.3, 7.8, 1.2);
        let img: Vec<f32> = (0..w * h)
            .map(|k| {
                let (i, j) = ((k % w) as f64 + 0.5, (k / w) as f64 + 0.5);
                (100.0 * (-((i - x0).powi(2) + (j - y0).powi(2)) / (2.0 * s * s)).exp()) as f32
            })
            .collect();
        let p = find_peaks(&img, w, h, 10.0);
        assert_eq!(p.len(), 1);
        assert!(
            (p[0].x - x0).abs() < TOL_PX && (p[0].y - y0).abs() < TOL_PX,
            "{p:?}"
        );
    }

    /// A flat plateau of two equal pixels gives one peak, and values at the threshold none.
    #[test]
    fn plateau_and_threshold() {
        let (w, h) = (6, 5);
        let mut img = vec![0.0f32; w * h];
        img[2 * w + 2] = 50.0;
        img[2 * w + 3] = 50.0;
        assert_eq!(find_peaks(&img, w, h, 10.0).len(), 1);
        assert_eq!(find_peaks(&img, w, h, 50.0).len(), 0);
    }
}
