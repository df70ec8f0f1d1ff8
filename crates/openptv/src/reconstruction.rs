//! 3D reconstruction: intersection of refracted rays (liboptv's `skew_midpoint` and
//! `point_position`).

use crate::camera::Calibration;
use crate::multimedia::ray_tracing;
use crate::params::MultimediaParams;
use crate::vec3::{add, cross, dot, norm, scale, sub, Vec3};

/// Midpoint of the shortest segment between two rays `v1 + s d1`, `v2 + t d2`, and its length
/// (mm). `None` for parallel rays.
pub fn skew_midpoint(v1: Vec3, d1: Vec3, v2: Vec3, d2: Vec3) -> Option<(Vec3, f64)> {
    let sp = sub(v2, v1);
    let perp = cross(d1, d2);
    let s = dot(perp, perp);
    if s == 0.0 {
        return None;
    }
    let on1 = add(v1, scale(d1, dot(perp, cross(sp, d2)) / s));
    let on2 = add(v2, scale(d2, dot(perp, cross(sp, d1)) / s));
    let mid = scale(add(on1, on2), 0.5);
    Some((mid, norm(sub(on1, on2))))
}

/// liboptv's `point_position`: the mean of the pairwise skew midpoints of the rays of the
/// cameras that see the point, and the mean skew distance (mm).
///
/// `flat[cam]` is the flat sensor position (mm) in camera `cam`, `None` where the camera has
/// no target. Returns `None` with fewer than 2 cameras or only parallel rays.
pub fn point_position(
    flat: &[Option<(f64, f64)>],
    cals: &[Calibration],
    mm: &MultimediaParams,
) -> Option<(Vec3, f64)> {
    let rays: Vec<_> = flat
        .iter()
        .zip(cals)
        .map(|(f, cal)| f.map(|(x, y)| ray_tracing(x, y, cal, mm)))
        .collect();
    let mut dtot = 0.0;
    let mut tot = [0.0; 3];
    let mut count = 0usize;
    for cam in 0..rays.len() {
        let Some(r1) = rays[cam] else { continue };
        for r2 in rays.iter().skip(cam + 1).flatten() {
            let (mid, dist) = skew_midpoint(r1.vertex, r1.dir, r2.vertex, r2.dir)?;
            dtot += dist;
            tot = add(tot, mid);
            count += 1;
        }
    }
    if count == 0 {
        return None;
    }
    Some((scale(tot, 1.0 / count as f64), dtot / count as f64))
}
