//! 3D world point to image: liboptv's `imgcoord.c` (`flat_image_coord`, `img_coord`) and
//! `point_to_pixel`.

use crate::camera::Calibration;
use crate::multimedia::{back_trans_point, multimed_r_nlay, trans_cam_point};
use crate::params::{ControlParams, MultimediaParams};
use crate::transforms::{flat_to_dist, metric_to_pixel};
use crate::vec3::{sub, Vec3};

/// Projects a world point (mm) to **flat** sensor coordinates (mm) through the window.
pub fn flat_image_coord(pos: Vec3, cal: &Calibration, mm: &MultimediaParams) -> (f64, f64) {
    let gf = trans_cam_point(&cal.ext, mm, cal.glass, pos);
    let f = multimed_r_nlay([0.0, 0.0, gf.cam_z], mm, gf.pos_t);
    let pos_t = [gf.pos_t[0] * f, gf.pos_t[1] * f, gf.pos_t[2]];
    let q = back_trans_point(pos_t, mm, cal.glass, gf.cross_p, gf.cross_c);
    let dm = &cal.ext.dm;
    let d = sub(q, cal.ext.position());
    let deno = dm[0][2] * d[0] + dm[1][2] * d[1] + dm[2][2] * d[2];
    let x = -cal.int.cc * (dm[0][0] * d[0] + dm[1][0] * d[1] + dm[2][0] * d[2]) / deno;
    let y = -cal.int.cc * (dm[0][1] * d[0] + dm[1][1] * d[1] + dm[2][1] * d[2]) / deno;
    (x, y)
}

/// Projects a world point (mm) to **distorted metric** sensor coordinates (mm),
/// liboptv's `img_coord`.
pub fn img_coord(pos: Vec3, cal: &Calibration, mm: &MultimediaParams) -> (f64, f64) {
    let (x, y) = flat_image_coord(pos, cal, mm);
    flat_to_dist(x, y, cal)
}

/// Projects a world point (mm) to pixel coordinates, liboptv's `point_to_pixel`.
pub fn point_to_pixel(pos: Vec3, cal: &Calibration, cpar: &ControlParams) -> (f64, f64) {
    let (x, y) = img_coord(pos, cal, &cpar.mm);
    metric_to_pixel(x, y, cpar)
}
