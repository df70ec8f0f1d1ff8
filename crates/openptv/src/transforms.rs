//! Coordinate transforms on the sensor: pixel <-> metric, and distorted metric <-> flat.
//!
//! Frames (liboptv's):
//! * **pixel**: origin at the top-left image corner, x right, y down; pixel column `j` spans
//!   `[j, j+1)`.
//! * **metric**: sensor mm, origin at the image centre, x right, y up.
//! * **flat**: metric with distortion removed and the principal point `(xh, yh)` subtracted:
//!   what an ideal pinhole camera at the calibrated pose sees.
//!
//! The distortion follows optv 0.3.2 (liboptv's 2025 `trafo.c`) by default; the calibration's
//! [`DistortionModel`] selects a consistent inverse or liboptv's classic (2016-2024) model
//! for `flat_to_dist` / `dist_to_flat`. The raw functions (`distort_*`, `correct_*`) work
//! on sensor mm without the principal point shift. See `docs/camera_model.md`.

use crate::camera::{AddedPar, Calibration, DistortionModel};
use crate::params::{Chfield, ControlParams};

/// Pixel (x right, y down) to metric sensor mm (x right, y up), liboptv's `pixel_to_metric`.
pub fn pixel_to_metric(x_pix: f64, y_pix: f64, cpar: &ControlParams) -> (f64, f64) {
    // liboptv's switch: codes other than 1 and 2 (see `Chfield::Other`) remap nothing.
    let y_p = match cpar.chfield {
        Chfield::Frame | Chfield::Other(_) => y_pix,
        Chfield::Odd => 2.0 * y_pix + 1.0,
        Chfield::Even => 2.0 * y_pix,
    };
    let x_m = (x_pix - cpar.imx as f64 / 2.) * cpar.pix_x;
    let y_m = (cpar.imy as f64 / 2. - y_p) * cpar.pix_y;
    (x_m, y_m)
}

/// Metric sensor mm to pixel, liboptv's `metric_to_pixel`.
pub fn metric_to_pixel(x_m: f64, y_m: f64, cpar: &ControlParams) -> (f64, f64) {
    let x_p = x_m / cpar.pix_x + cpar.imx as f64 / 2.;
    let y_p = cpar.imy as f64 / 2. - y_m / cpar.pix_y;
    let y_p = match cpar.chfield {
        Chfield::Frame | Chfield::Other(_) => y_p,
        Chfield::Odd => (y_p - 1.0) / 2.0,
        Chfield::Even => y_p / 2.0,
    };
    (x_p, y_p)
}

/// Brown + affine distortion of an undistorted sensor point (mm, principal point included),
/// optv 0.3.2's `distort_brown_affin`.
pub fn distort_brown_affine(x: f64, y: f64, ap: &AddedPar) -> (f64, f64) {
    let r = (x * x + y * y).sqrt();
    if r < 1e-10 {
        return (0.0, 0.0);
    }
    let r2 = r * r;
    let r4 = r2 * r2;
    let r6 = r4 * r2;
    let rad = 1.0 + ap.k1 * r2 + ap.k2 * r4 + ap.k3 * r6;
    let xd = x * rad + ap.p1 * (r2 + 2.0 * x * x) + 2.0 * ap.p2 * x * y;
    let yd = y * rad + ap.p2 * (r2 + 2.0 * y * y) + 2.0 * ap.p1 * x * y;
    let (sin_she, cos_she) = shear_sin_cos(ap.she);
    let x1 = ap.scx * (xd - sin_she * yd);
    let y1 = ap.scx * cos_she * yd;
    (x1, y1)
}

/// `(she.sin(), she.cos())`, without the libm calls for the usual `she = ±0`, where they
/// are exactly `(she, 1)` (sine keeps the zero's sign).
#[inline]
fn shear_sin_cos(she: f64) -> (f64, f64) {
    if she == 0.0 {
        (she, 1.0)
    } else {
        (she.sin(), she.cos())
    }
}

/// optv 0.3.2's `correct_brown_affin`: damped fixed-point inversion of
/// [`distort_brown_affine`] (at most 20 steps of 0.7 times the residual, stop when the step
/// is below 1e-8 of the radius). No principal point shift (raw sensor mm in and out).
pub fn correct_brown_affine(x: f64, y: f64, ap: &AddedPar) -> (f64, f64) {
    let (sin_she, cos_she) = (ap.she.sin(), ap.she.cos());
    let inv = 1.0 / ap.scx;
    let mut xq = x * inv;
    let mut yq = y * inv / cos_she;
    xq += yq * sin_she;
    for _ in 0..20 {
        let (xq_old, yq_old) = (xq, yq);
        let (xt, yt) = distort_brown_affine(xq, yq, ap);
        let dx = (x - xt) * inv;
        let dy = (y - yt) * inv;
        xq += dx * 0.7;
        yq += dy * 0.7;
        let change = ((xq - xq_old) * (xq - xq_old) + (yq - yq_old) * (yq - yq_old)).sqrt();
        let mag = (xq * xq + yq * yq).sqrt();
        if mag > 1e-10 && change / mag < 1e-8 {
            break;
        }
    }
    (xq, yq)
}

/// optv 0.3.2's `correct_brown_affine_exact`: at most 50 half steps toward the fixed point
/// `q = A^-1(x) - D(q)`, stopping when a full step is shorter than `tol` (sensor mm, an
/// absolute tolerance). `A^-1` is the *classic* affine inverse `((x + y sin she)/scx,
/// y/cos she)`, so with `scx != 1` the result misses the true inverse of
/// [`distort_brown_affine`] by about `(scx - 1) y` (see [`DistortionModel`]).
pub fn correct_brown_affine_exact_optv(x: f64, y: f64, ap: &AddedPar, tol: f64) -> (f64, f64) {
    if (x * x + y * y).sqrt() < 1e-10 {
        return (0.0, 0.0);
    }
    let (sin_she, cos_she) = (ap.she.sin(), ap.she.cos());
    let inv = 1.0 / ap.scx;
    let xt = (x + y * sin_she) * inv;
    let yt = y / cos_she;
    let mut xq = xt;
    let mut yq = yt;
    for _ in 0..50 {
        let r2 = xq * xq + yq * yq;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let rad = ap.k1 * r2 + ap.k2 * r4 + ap.k3 * r6;
        let dx = xq * rad + ap.p1 * (r2 + 2.0 * xq * xq) + 2.0 * ap.p2 * xq * yq;
        let dy = yq * rad + ap.p2 * (r2 + 2.0 * yq * yq) + 2.0 * ap.p1 * xq * yq;
        let ddx = (xt - dx) - xq;
        let ddy = (yt - dy) - yq;
        xq += 0.5 * ddx;
        yq += 0.5 * ddy;
        if (ddx * ddx + ddy * ddy).sqrt() < tol {
            break;
        }
    }
    (xq, yq)
}

/// Convergence of [`correct_brown_affine_newton`]: stop when a Newton step is below this
/// (sensor mm).
pub const NEWTON_STEP_TOL_MM: f64 = 1e-14;

/// The exact inverse of [`distort_brown_affine`], used by
/// [`DistortionModel::Optv032Consistent`]: the affine part `A(v) = scx (v_x - sin(she) v_y,
/// cos(she) v_y)` is inverted in closed form, `A^-1(x, y) = (x/scx + tan(she) y/scx, y/(scx
/// cos(she)))`, then the Brown part by Newton's method with its analytic Jacobian (at most
/// 30 steps, until a step is below [`NEWTON_STEP_TOL_MM`]). For distortions of real lenses
/// (|k1| r^2, |p| r well below 1) it converges quadratically in 3-5 steps, and
/// `distort(correct(x))` reproduces `x` to about 1e-15 mm.
pub fn correct_brown_affine_newton(x: f64, y: f64, ap: &AddedPar) -> (f64, f64) {
    if (x * x + y * y).sqrt() < 1e-10 {
        return (0.0, 0.0);
    }
    let (sin_she, cos_she) = (ap.she.sin(), ap.she.cos());
    // undo the affine part exactly
    let yd = y / (ap.scx * cos_she);
    let xd = x / ap.scx + sin_she * yd;
    // solve brown(q) = (xd, yd)
    let (mut qx, mut qy) = (xd, yd);
    for _ in 0..30 {
        let r2 = qx * qx + qy * qy;
        let rad = 1.0 + ap.k1 * r2 + ap.k2 * r2 * r2 + ap.k3 * r2 * r2 * r2;
        let drad = ap.k1 + 2.0 * ap.k2 * r2 + 3.0 * ap.k3 * r2 * r2; // d rad / d r2
        let fx = qx * rad + ap.p1 * (r2 + 2.0 * qx * qx) + 2.0 * ap.p2 * qx * qy - xd;
        let fy = qy * rad + ap.p2 * (r2 + 2.0 * qy * qy) + 2.0 * ap.p1 * qx * qy - yd;
        let jxx = rad + 2.0 * qx * qx * drad + 6.0 * ap.p1 * qx + 2.0 * ap.p2 * qy;
        let jxy = 2.0 * qx * qy * drad + 2.0 * ap.p1 * qy + 2.0 * ap.p2 * qx;
        let jyx = 2.0 * qx * qy * drad + 2.0 * ap.p2 * qx + 2.0 * ap.p1 * qy;
        let jyy = rad + 2.0 * qy * qy * drad + 6.0 * ap.p2 * qy + 2.0 * ap.p1 * qx;
        let det = jxx * jyy - jxy * jyx;
        if det == 0.0 || !det.is_finite() {
            break;
        }
        let sx = (jyy * fx - jxy * fy) / det;
        let sy = (jxx * fy - jyx * fx) / det;
        qx -= sx;
        qy -= sy;
        if (sx * sx + sy * sy).sqrt() < NEWTON_STEP_TOL_MM {
            break;
        }
    }
    (qx, qy)
}

/// The classic (liboptv 2016-2024, 3DPTV, openptv-python) `distort_brown_affin`: the y
/// decentering term uses the already distorted x, and `scx` scales x only:
/// `x1 = scx x' - sin(she) y'`, `y1 = cos(she) y'`. Used by [`DistortionModel::Classic`].
pub fn distort_brown_affine_classic(x: f64, y: f64, ap: &AddedPar) -> (f64, f64) {
    let r = (x * x + y * y).sqrt();
    if r == 0.0 {
        return (x, y);
    }
    let radial = ap.k1 * r * r + ap.k2 * r * r * r * r + ap.k3 * r * r * r * r * r * r;
    let xd = x + x * radial + ap.p1 * (r * r + 2.0 * x * x) + 2.0 * ap.p2 * x * y;
    let yd = y + y * radial + ap.p2 * (r * r + 2.0 * y * y) + 2.0 * ap.p1 * xd * y;
    let (sin_she, cos_she) = shear_sin_cos(ap.she);
    (ap.scx * xd - sin_she * yd, cos_she * yd)
}

/// The classic `correct_brown_affine_exact`: fixed-point iteration on the radius with a
/// divergence limiter, stopping when the radius changes by less than `tol` **relative** (at
/// most 201 passes), then one more step. `tol = 100000` gives the classic
/// `correct_brown_affin` (a single pass). Used by [`DistortionModel::Classic`].
pub fn correct_brown_affine_exact_classic(x: f64, y: f64, ap: &AddedPar, tol: f64) -> (f64, f64) {
    if x == 0.0 && y == 0.0 {
        return (0.0, 0.0);
    }
    let (sin_she, cos_she) = (ap.she.sin(), ap.she.cos());
    let radial = |r: f64| ap.k1 * r * r + ap.k2 * r * r * r * r + ap.k3 * r * r * r * r * r * r;
    let mut rq = (x * x + y * y).sqrt();
    let (mut xq, mut yq) = (x, y);
    let mut r;
    let mut itnum = 0;
    loop {
        r = rq;
        xq = (x + yq * sin_she) / ap.scx
            - xq * radial(r)
            - ap.p1 * (r * r + 2.0 * xq * xq)
            - 2.0 * ap.p2 * xq * yq;
        yq = y / cos_she - yq * radial(r) - ap.p2 * (r * r + 2.0 * yq * yq) - 2.0 * ap.p1 * xq * yq;
        rq = (xq * xq + yq * yq).sqrt();
        if rq > 1.2 * r {
            rq = 0.5 * r;
        }
        itnum += 1;
        if !((rq - r).abs() / r > tol && itnum < 201) {
            break;
        }
    }
    r = rq;
    let x1 = (x + yq * sin_she) / ap.scx
        - xq * radial(r)
        - ap.p1 * (r * r + 2.0 * xq * xq)
        - 2.0 * ap.p2 * xq * yq;
    let y1 = y / cos_she - yq * radial(r) - ap.p2 * (r * r + 2.0 * yq * yq) - 2.0 * ap.p1 * xq * yq;
    (x1, y1)
}

/// Flat (undistorted, principal point removed) to distorted metric, liboptv's `flat_to_dist`.
pub fn flat_to_dist(x_flat: f64, y_flat: f64, cal: &Calibration) -> (f64, f64) {
    let (x, y) = (x_flat + cal.int.xh, y_flat + cal.int.yh);
    match cal.model {
        DistortionModel::Classic => distort_brown_affine_classic(x, y, &cal.added),
        _ => distort_brown_affine(x, y, &cal.added),
    }
}

/// Distorted metric to flat, liboptv's `dist_to_flat(x, y, cal, tol)`: undistort, then
/// subtract the principal point. With [`DistortionModel::Optv032`] this is optv 0.3.2's
/// `correct_brown_affine_exact` and `tol` is its absolute step tolerance (sensor mm; liboptv
/// callers use 1e-5, the legacy tracker 1e4 = a single half step). With
/// [`DistortionModel::Optv032Consistent`] it is [`correct_brown_affine_newton`] and `tol`
/// is not used. With [`DistortionModel::Classic`] it is
/// [`correct_brown_affine_exact_classic`] and `tol` is a relative radius change.
pub fn dist_to_flat(x_dist: f64, y_dist: f64, cal: &Calibration, tol: f64) -> (f64, f64) {
    let (fx, fy) = match cal.model {
        DistortionModel::Optv032 => {
            correct_brown_affine_exact_optv(x_dist, y_dist, &cal.added, tol)
        }
        DistortionModel::Optv032Consistent => {
            correct_brown_affine_newton(x_dist, y_dist, &cal.added)
        }
        DistortionModel::Classic => {
            correct_brown_affine_exact_classic(x_dist, y_dist, &cal.added, tol)
        }
    };
    (fx - cal.int.xh, fy - cal.int.yh)
}

/// Pixel to flat in one call: [`pixel_to_metric`] then [`dist_to_flat`].
pub fn pixel_to_flat(
    x_pix: f64,
    y_pix: f64,
    cpar: &ControlParams,
    cal: &Calibration,
    tol: f64,
) -> (f64, f64) {
    let (xm, ym) = pixel_to_metric(x_pix, y_pix, cpar);
    dist_to_flat(xm, ym, cal, tol)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::AddedPar;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn zero_shear_shortcut_is_exact(
            x in -20.0f64..20.0, y in -20.0f64..20.0,
            k1 in -1e-3f64..1e-3, p1 in -1e-3f64..1e-3, scx in 0.9f64..1.1,
            negative_zero in any::<bool>(),
        ) {
            let she = if negative_zero { -0.0 } else { 0.0 };
            let ap = AddedPar { k1, k2: k1 * 1e-3, k3: 0.0, p1, p2: -p1, scx, she };
            // The formulas as written before the shortcut, with libm's sin / cos.
            let r = (x * x + y * y).sqrt();
            let r2 = r * r;
            let (r4, r6) = (r2 * r2, r2 * r2 * r2);
            let rad = 1.0 + ap.k1 * r2 + ap.k2 * r4 + ap.k3 * r6;
            let xd = x * rad + ap.p1 * (r2 + 2.0 * x * x) + 2.0 * ap.p2 * x * y;
            let yd = y * rad + ap.p2 * (r2 + 2.0 * y * y) + 2.0 * ap.p1 * x * y;
            let want = (ap.scx * (xd - she.sin() * yd), ap.scx * she.cos() * yd);
            let got = distort_brown_affine(x, y, &ap);
            prop_assert_eq!((got.0.to_bits(), got.1.to_bits()), (want.0.to_bits(), want.1.to_bits()));
            let radial = ap.k1 * r * r + ap.k2 * r * r * r * r + ap.k3 * r * r * r * r * r * r;
            let xd = x + x * radial + ap.p1 * (r * r + 2.0 * x * x) + 2.0 * ap.p2 * x * y;
            let yd = y + y * radial + ap.p2 * (r * r + 2.0 * y * y) + 2.0 * ap.p1 * xd * y;
            let want = (ap.scx * xd - she.sin() * yd, she.cos() * yd);
            let got = distort_brown_affine_classic(x, y, &ap);
            prop_assert_eq!((got.0.to_bits(), got.1.to_bits()), (want.0.to_bits(), want.1.to_bits()));
        }
    }
}
