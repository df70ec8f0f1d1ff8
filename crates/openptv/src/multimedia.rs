//! Refraction through a flat window (air | glass | water), liboptv's `multimed.c` and
//! `ray_tracing.c`.
//!
//! The window's object-side surface passes through the tip of the glass vector `g`
//! (world mm), normal `g/|g|`; its camera-side surface is `d` mm further toward the camera.
//! Rays from pixels are traced in closed form ([`ray_tracing`]); projecting a 3D point needs
//! liboptv's radial fixed-point iteration ([`multimed_r_nlay`]).

use crate::camera::{Calibration, Exterior};
use crate::params::MultimediaParams;
use crate::vec3::{add, dot, norm, scale, sub, unit, Vec3};

/// A point and camera transformed into the window-aligned 2D radial frame of
/// [`trans_cam_point`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlassFrame {
    /// Camera height above the window's camera-side surface plus `d`, along the glass
    /// normal, mm (liboptv's `ex_t.z0`; `ex_t.x0 = ex_t.y0 = 0`).
    pub cam_z: f64,
    /// The point in the radial frame: (radial distance, 0, height above the object-side
    /// surface), mm.
    pub pos_t: Vec3,
    /// Foot of the point on the object-side surface, world mm.
    pub cross_p: Vec3,
    /// Foot of the camera on the camera-side surface, world mm.
    pub cross_c: Vec3,
}

/// liboptv's `trans_Cam_Point`.
pub fn trans_cam_point(ex: &Exterior, mm: &MultimediaParams, glass: Vec3, pos: Vec3) -> GlassFrame {
    let n = norm(glass);
    let cam = ex.position();
    let dist_cam_glas = dot(cam, glass) / n - n - mm.d;
    let dist_point_glas = dot(pos, glass) / n - n;
    let cross_c = sub(cam, scale(glass, dist_cam_glas / n));
    let cross_p = sub(pos, scale(glass, dist_point_glas / n));
    let temp = sub(cross_p, sub(cross_c, scale(glass, mm.d / n)));
    GlassFrame {
        cam_z: dist_cam_glas + mm.d,
        pos_t: [norm(temp), 0.0, dist_point_glas],
        cross_p,
        cross_c,
    }
}

/// liboptv's `back_trans_Point`: a point of the radial frame back to world mm.
pub fn back_trans_point(
    pos_t: Vec3,
    mm: &MultimediaParams,
    glass: Vec3,
    cross_p: Vec3,
    cross_c: Vec3,
) -> Vec3 {
    let n = norm(glass);
    let after_glass = sub(cross_c, scale(glass, mm.d / n));
    let temp = sub(cross_p, after_glass);
    let nve = norm(temp);
    let mut pos = sub(after_glass, scale(glass, -pos_t[2] / n));
    if nve > 0.0 {
        pos = sub(pos, scale(temp, -pos_t[0] / nve));
    }
    pos
}

/// liboptv's `multimed_r_nlay`: the radial scale factor that moves `pos` (in the frame whose
/// camera sits at `(cam_x, cam_y, cam_z)`) to where an all-air camera would see it.
///
/// Iterates on the radius until it changes by at most 0.001 mm; returns 1.0 (no refraction)
/// when the media are all air, and — liboptv's rule, kept for compatibility — when 40
/// iterations are reached.
pub fn multimed_r_nlay(cam: Vec3, mm: &MultimediaParams, pos: Vec3) -> f64 {
    if mm.n1 == 1.0 && mm.n2 == 1.0 && mm.n3 == 1.0 {
        return 1.0;
    }
    let (x, y, z) = (pos[0], pos[1], pos[2]);
    let zout = z;
    let r = ((x - cam[0]) * (x - cam[0]) + (y - cam[1]) * (y - cam[1])).sqrt();
    let mut rq = r;
    let mut it = 0;
    loop {
        let beta1 = (rq / (cam[2] - z)).atan();
        let sin_beta1 = beta1.sin(); // liboptv evaluates it twice, same value
        let beta2 = (sin_beta1 * mm.n1 / mm.n2).asin();
        let beta3 = (sin_beta1 * mm.n1 / mm.n3).asin();
        let rbeta = (cam[2] - mm.d) * beta1.tan() - zout * beta3.tan() + mm.d * beta2.tan();
        let rdiff = r - rbeta;
        rq += rdiff;
        it += 1;
        if !(rdiff.abs() > 0.001 && it < 40) {
            break;
        }
    }
    if it >= 40 {
        return 1.0;
    }
    if r != 0.0 {
        rq / r
    } else {
        1.0
    }
}

/// Moves along a ray `vertex + t*dir` to height `z` (liboptv's `move_along_ray`).
pub fn move_along_ray(z: f64, vertex: Vec3, dir: Vec3) -> Vec3 {
    [
        vertex[0] + (z - vertex[2]) * dir[0] / dir[2],
        vertex[1] + (z - vertex[2]) * dir[1] / dir[2],
        z,
    ]
}

/// A ray in the object medium: start on the window's object-side surface (world mm) and
/// unit direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Where the ray leaves the window, world mm.
    pub vertex: Vec3,
    /// Unit direction in the object medium.
    pub dir: Vec3,
}

/// liboptv's `ray_tracing`: the ray of a **flat** sensor point (mm) through the window.
pub fn ray_tracing(x_flat: f64, y_flat: f64, cal: &Calibration, mm: &MultimediaParams) -> Ray {
    let ex = &cal.ext;
    let u0 = unit([x_flat, y_flat, -cal.int.cc]);
    let start_dir = crate::vec3::mat_vec(&ex.dm, u0);
    let primary = ex.position();
    let glass_dir = unit(cal.glass);
    let c = norm(cal.glass) + mm.d;
    let dist_cam_glass = dot(glass_dir, primary) - c;
    let d1 = -dist_cam_glass / dot(glass_dir, start_dir);
    let xb = add(primary, scale(start_dir, d1));
    // into the glass
    let n = dot(start_dir, glass_dir);
    let tmp1 = scale(glass_dir, n);
    let bp = unit(sub(start_dir, tmp1));
    let p = (1.0 - n * n).sqrt() * mm.n1 / mm.n2;
    let ng = -(1.0 - p * p).sqrt();
    let tmp2 = scale(glass_dir, ng);
    let a2 = add(scale(bp, p), tmp2);
    let d2 = mm.d / dot(glass_dir, a2).abs();
    let x = add(xb, scale(a2, d2));
    // into the water
    let n = dot(a2, glass_dir);
    let bp = unit(sub(a2, tmp2));
    let p = (1.0 - n * n).sqrt() * mm.n2 / mm.n3;
    let n = -(1.0 - p * p).sqrt();
    let out = add(scale(bp, p), scale(glass_dir, n));
    Ray {
        vertex: x,
        dir: out,
    }
}
