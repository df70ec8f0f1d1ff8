//! Epipolar geometry through refraction: liboptv's `epi_mm` and `epi_mm_2D`.

use crate::camera::Calibration;
use crate::multimedia::{move_along_ray, ray_tracing};
use crate::params::{ControlParams, MultimediaParams, VolumeParams};
use crate::projection::{flat_image_coord, point_to_pixel};
use crate::transforms::pixel_to_flat;
use crate::vec3::Vec3;

/// Depth limits (mm) of the observation volume at world x `x`: the trapezoid of
/// `criteria.par`, z-range interpolated linearly in x.
pub fn depth_limits(x: f64, vpar: &VolumeParams) -> (f64, f64) {
    let span = vpar.x_lay[1] - vpar.x_lay[0];
    let zmin =
        vpar.zmin_lay[0] + (x - vpar.x_lay[0]) * (vpar.zmin_lay[1] - vpar.zmin_lay[0]) / span;
    let zmax =
        vpar.zmax_lay[0] + (x - vpar.x_lay[0]) * (vpar.zmax_lay[1] - vpar.zmax_lay[0]) / span;
    (zmin, zmax)
}

/// The epipolar segment in camera 2 (flat mm) of the flat point `(x1, y1)` of camera 1:
/// the projections of the ray's points at the volume's minimum and maximum depth.
/// Returns `((x_at_zmin, y_at_zmin), (x_at_zmax, y_at_zmax))`.
pub fn epi_mm(
    x1: f64,
    y1: f64,
    cal1: &Calibration,
    cal2: &Calibration,
    mm: &MultimediaParams,
    vpar: &VolumeParams,
) -> ((f64, f64), (f64, f64)) {
    let ray = ray_tracing(x1, y1, cal1, mm);
    let (zmin, zmax) = depth_limits(ray.vertex[0], vpar);
    let a = flat_image_coord(move_along_ray(zmin, ray.vertex, ray.dir), cal2, mm);
    let b = flat_image_coord(move_along_ray(zmax, ray.vertex, ray.dir), cal2, mm);
    (a, b)
}

/// The 3D point of a single camera's flat point at mid-depth of the volume (`epi_mm_2D`).
pub fn epi_mm_2d(
    x: f64,
    y: f64,
    cal: &Calibration,
    mm: &MultimediaParams,
    vpar: &VolumeParams,
) -> Vec3 {
    let ray = ray_tracing(x, y, cal, mm);
    let (zmin, zmax) = depth_limits(ray.vertex[0], vpar);
    move_along_ray(0.5 * (zmin + zmax), ray.vertex, ray.dir)
}

/// optv's `epipolar_curve`: the pixel positions in camera 2 of `n` points on the ray of the
/// pixel point `(x, y)` (distorted, camera 1), at the depths of numpy's
/// `linspace(zmin_lay[0], zmax_lay[0], n)` (the first layer's z range, as optv), projected
/// through refraction and distortion. For a user drawing the curve: a particle seen at
/// `(x, y)` in camera 1 lies near this curve in camera 2.
pub fn epipolar_curve(
    (x, y): (f64, f64),
    cal1: &Calibration,
    cal2: &Calibration,
    cpar: &ControlParams,
    vpar: &VolumeParams,
    n: usize,
) -> Vec<(f64, f64)> {
    let (xf, yf) = pixel_to_flat(x, y, cpar, cal1, 1e-5);
    let ray = ray_tracing(xf, yf, cal1, &cpar.mm);
    let (z0, z1) = (vpar.zmin_lay[0], vpar.zmax_lay[0]);
    (0..n)
        .map(|i| {
            let z = linspace_at(z0, z1, n, i);
            point_to_pixel(move_along_ray(z, ray.vertex, ray.dir), cal2, cpar)
        })
        .collect()
}

/// Element `i` of numpy's `linspace(a, b, n)` (numpy's formula: `a + i*step`, last = `b`).
pub fn linspace_at(a: f64, b: f64, n: usize, i: usize) -> f64 {
    if n == 1 {
        return a;
    }
    if i == n - 1 {
        return b;
    }
    let step = (b - a) / (n - 1) as f64;
    a + i as f64 * step
}
