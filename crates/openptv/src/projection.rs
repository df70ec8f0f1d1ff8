//! 3D world point to image: liboptv's `imgcoord.c` (`flat_image_coord`, `img_coord`) and
//! `point_to_pixel`.

use crate::camera::Calibration;
use crate::multimedia::{
    multimed_r_nlay, multimed_r_nlay_fast_lanes, GlassCam, GlassFrame, GlassRadial,
};
use crate::params::{Chfield, ControlParams, MultimediaParams};
use crate::transforms::{flat_to_dist, metric_to_pixel};
use crate::vec3::{sub, Vec3};

/// Projects a world point (mm) to **flat** sensor coordinates (mm) through the window.
///
/// This is the reference (liboptv's libm arithmetic); [`flat_image_coord_fast`] is the
/// guarded fast variant.
pub fn flat_image_coord(pos: Vec3, cal: &Calibration, mm: &MultimediaParams) -> (f64, f64) {
    let gc = GlassCam::new(&cal.ext, mm, cal.glass);
    let (gf, radial) = gc.frame(pos);
    let f = multimed_r_nlay([0.0, 0.0, gf.cam_z], mm, gf.pos_t);
    finish_flat(&gc, gf, &radial, f, cal).0
}

/// From the radial factor to flat mm (shared by the exact and the fast projection, so both
/// do the same arithmetic after [`multimed_r_nlay`]); also returns `(cc + max(|x|, |y|)) /
/// |deno|`, which bounds how much a displacement of 1 mm of the refracted point moves the
/// flat point (mm/mm).
///
/// `gc` is `cal`'s [`GlassCam`] and `gf`, `radial` its [`GlassCam::frame`] of the point
/// (liboptv's `back_trans_Point` with the camera constants and the point's radial vector
/// reused, the same values).
#[inline]
fn finish_flat(
    gc: &GlassCam,
    gf: GlassFrame,
    radial: &GlassRadial,
    f: f64,
    cal: &Calibration,
) -> ((f64, f64), f64) {
    let pos_t = [gf.pos_t[0] * f, gf.pos_t[1] * f, gf.pos_t[2]];
    let q = gc.back(pos_t, radial);
    let dm = &cal.ext.dm;
    let d = sub(q, cal.ext.position());
    let deno = dm[0][2] * d[0] + dm[1][2] * d[1] + dm[2][2] * d[2];
    let x = -cal.int.cc * (dm[0][0] * d[0] + dm[1][0] * d[1] + dm[2][0] * d[2]) / deno;
    let y = -cal.int.cc * (dm[0][1] * d[0] + dm[1][1] * d[1] + dm[2][1] * d[2]) / deno;
    let gain = (cal.int.cc.abs() + x.abs().max(y.abs())) / deno.abs();
    ((x, y), gain)
}

/// Bound (pixels, per coordinate) on the difference between [`point_to_pixel_fast`] and
/// [`point_to_pixel`] whenever the fast one returns a value. The actual differences are
/// around 1e-11 px (tests: `fast_projection_*`); callers guard every decision by this bound.
pub const FAST_PX_BOUND: f64 = 1e-7;

/// Bound (mm on the flat sensor, per coordinate) on the difference between
/// [`flat_image_coord_fast`] and [`flat_image_coord`] whenever the fast one returns a
/// value (1e-7 px of 5 um pixels; the actual differences are ~1e-13 mm).
pub const FAST_FLAT_BOUND_MM: f64 = 5e-10;

/// [`flat_image_coord`] with [`multimed_r_nlay_fast`] (no libm in the refraction
/// iteration): the flat position (mm) within [`FAST_FLAT_BOUND_MM`] per coordinate of the
/// exact one, or `None` where that cannot be guaranteed (then call [`flat_image_coord`]).
/// The all-air case is exact (`Some` of the same value).
pub fn flat_image_coord_fast(
    pos: Vec3,
    cal: &Calibration,
    mm: &MultimediaParams,
) -> Option<(f64, f64)> {
    let fast = flat_fast_with_err(pos, cal, mm).filter(|&(_, err)| err <= FAST_FLAT_BOUND_MM);
    stats::count(fast.is_some()).then_some(fast?.0)
}

/// [`flat_image_coord_fast`] of two points in one camera (the refraction iterations in lock
/// step): both flat positions and one bound (mm, per coordinate, the larger of the two) on
/// their differences from [`flat_image_coord`]'s, or `None` where either cannot be bounded
/// by [`FAST_FLAT_BOUND_MM`]. A bound of 0 means both are exact (all air). (The reference
/// of [`flat_image_coord_fast_pairs`] in tests.)
#[cfg(test)]
pub(crate) fn flat_image_coord_fast_pair(
    pos: [Vec3; 2],
    cal: &Calibration,
    mm: &MultimediaParams,
) -> Option<FastPair> {
    let [a, b] = flat_fast_lanes(pos, [cal, cal], mm);
    let ((pa, ea), (pb, eb)) = (a?, b?);
    // All air: the refraction factor is 1.0 in both and the rest is the same arithmetic.
    let air = mm.n1 == 1.0 && mm.n2 == 1.0 && mm.n3 == 1.0;
    let err = if air { 0.0 } else { ea.max(eb) };
    (err <= FAST_FLAT_BOUND_MM).then_some(([pa, pb], err))
}

/// Point pairs per call of [`flat_image_coord_fast_pairs`].
pub(crate) const FAST_PAIRS: usize = 4;

/// Two fast flat positions (mm) and one bound (mm, per coordinate) on their differences
/// from the exact ones, as [`flat_image_coord_fast_pair`] gives them.
pub(crate) type FastPair = ([(f64, f64); 2], f64);

/// [`flat_image_coord_fast_pair`] of [`FAST_PAIRS`] point pairs in one camera, all
/// `2 * FAST_PAIRS` refraction iterations in lock step (more independent dependency chains
/// for the CPU to overlap than one pair's two). Each result is exactly
/// [`flat_image_coord_fast_pair`]'s of its pair: every lane of
/// [`multimed_r_nlay_fast_lanes`] is the scalar iteration, and the pairing (both `Some`, the
/// larger bound, 0 for all air, at most [`FAST_FLAT_BOUND_MM`]) is the same code.
pub(crate) fn flat_image_coord_fast_pairs(
    pos: [[Vec3; 2]; FAST_PAIRS],
    cal: &Calibration,
    mm: &MultimediaParams,
) -> [Option<FastPair>; FAST_PAIRS] {
    let lanes: [Vec3; 2 * FAST_PAIRS] = std::array::from_fn(|l| pos[l / 2][l % 2]);
    let r = flat_fast_lanes(lanes, [cal; 2 * FAST_PAIRS], mm);
    let air = mm.n1 == 1.0 && mm.n2 == 1.0 && mm.n3 == 1.0;
    std::array::from_fn(|k| {
        let ((pa, ea), (pb, eb)) = (r[2 * k]?, r[2 * k + 1]?);
        let err = if air { 0.0 } else { ea.max(eb) };
        (err <= FAST_FLAT_BOUND_MM).then_some(([pa, pb], err))
    })
}

/// The fast flat projection and its error bound (mm).
#[inline]
fn flat_fast_with_err(
    pos: Vec3,
    cal: &Calibration,
    mm: &MultimediaParams,
) -> Option<((f64, f64), f64)> {
    flat_fast_lanes([pos], [cal], mm)[0]
}

/// [`flat_fast_with_err`] of `N` points (each with its calibration), the refraction
/// iterations in lock step ([`multimed_r_nlay_fast_lanes`]).
#[inline]
fn flat_fast_lanes<const N: usize>(
    pos: [Vec3; N],
    cals: [&Calibration; N],
    mm: &MultimediaParams,
) -> [Option<((f64, f64), f64)>; N] {
    // The camera constants once when all lanes share one calibration (the epipolar
    // segments), else per lane; the same values either way.
    let gc: [GlassCam; N] = if cals.iter().all(|c| std::ptr::eq(*c, cals[0])) {
        [glass_cam(cals[0], mm); N]
    } else {
        std::array::from_fn(|l| glass_cam(cals[l], mm))
    };
    flat_fast_lanes_with(pos, cals, gc.each_ref(), mm)
}

/// The camera constants of the refraction for `cal` ([`flat_fast_lanes_with`]; callers
/// that project many points with fixed cameras compute them once).
#[inline]
pub(crate) fn glass_cam(cal: &Calibration, mm: &MultimediaParams) -> GlassCam {
    GlassCam::new(&cal.ext, mm, cal.glass)
}

/// [`flat_fast_lanes`] with each lane's camera constants given (`gc[l]` =
/// [`glass_cam`]`(cals[l], mm)`): the same values.
#[inline]
fn flat_fast_lanes_with<const N: usize>(
    pos: [Vec3; N],
    cals: [&Calibration; N],
    gc: [&GlassCam; N],
    mm: &MultimediaParams,
) -> [Option<((f64, f64), f64)>; N] {
    let fr: [(GlassFrame, GlassRadial); N] = std::array::from_fn(|l| gc[l].frame(pos[l]));
    let f =
        multimed_r_nlay_fast_lanes(fr.map(|g| [0.0, 0.0, g.0.cam_z]), mm, fr.map(|g| g.0.pos_t));
    std::array::from_fn(|l| {
        let (f, err_rq) = f[l]?;
        let ((x, y), gain) = finish_flat(gc[l], fr[l].0, &fr[l].1, f, cals[l]);
        // |delta pos_t[0] * f| <= err_rq (1 + 4 eps); back_trans_point moves the point along
        // a unit vector; the pinhole step amplifies by `gain`; 1e-15 mm covers the roundings
        // of the shared arithmetic at slightly different inputs.
        let err = gain * err_rq * (1.0 + 1e-9) + 1e-15;
        (x.is_finite() && y.is_finite() && err.is_finite()).then_some(((x, y), err))
    })
}

/// Bound of the Jacobian (max-row-sum norm) of [`flat_to_dist`] at flat `(x, y)`, times 4
/// (safety for the second-order terms and the classic model's `xd` in the tangential term).
#[inline]
fn distortion_gain(x: f64, y: f64, cal: &Calibration) -> f64 {
    let ap = &cal.added;
    let (x, y) = (x + cal.int.xh, y + cal.int.yh);
    let r2 = x * x + y * y;
    let r = r2.sqrt();
    let rad = (1.0 + ap.k1 * r2 + ap.k2 * r2 * r2 + ap.k3 * r2 * r2 * r2).abs();
    let drad = r2 * (2.0 * ap.k1.abs() + 4.0 * ap.k2.abs() * r2 + 6.0 * ap.k3.abs() * r2 * r2);
    let tang = 8.0 * (ap.p1.abs() + ap.p2.abs()) * r * (1.0 + 2.0 * ap.p1.abs() * r);
    let radial = 2.0 * (rad + drad) + tang;
    // optv 0.3.2: scx (xd - sin yd), scx cos yd; classic: scx xd - sin yd, cos yd.
    // (|sin she| + |cos she| <= sqrt 2 < 1.5)
    let affine = (ap.scx.abs() + 1.0) * 2.5;
    if r < 1e-6 {
        // Both models special-case r ~ 0 (a jump of <= 1e-10 mm): leave it to the exact path.
        return f64::INFINITY;
    }
    4.0 * affine * radial
}

/// [`point_to_pixel`] with the fast refraction ([`flat_image_coord_fast`]): pixel
/// coordinates within [`FAST_PX_BOUND`] per coordinate of [`point_to_pixel`]'s, or `None`
/// where that cannot be guaranteed (call [`point_to_pixel`]). The bound is computed for
/// every point (refraction error x pinhole gain x distortion Jacobian / pixel size) and
/// checked against [`FAST_PX_BOUND`]; see docs/camera_model.md.
///
/// Use it only for decisions that are then guarded by the bound (a target farther than the
/// bound from a window edge is on the same side for both), so results stay exact.
pub fn point_to_pixel_fast(
    pos: Vec3,
    cal: &Calibration,
    cpar: &ControlParams,
) -> Option<(f64, f64)> {
    point_to_pixel_fast_lanes([pos], [cal], cpar)[0]
}

/// [`point_to_pixel_fast`] of `N` points, each with its calibration (e.g. one point in
/// every camera, or two points in one camera), with the refraction iterations in lock step
/// so that they overlap in the CPU. Each result is exactly [`point_to_pixel_fast`]'s.
pub fn point_to_pixel_fast_lanes<const N: usize>(
    pos: [Vec3; N],
    cals: [&Calibration; N],
    cpar: &ControlParams,
) -> [Option<(f64, f64)>; N] {
    let flat = flat_fast_lanes(pos, cals, &cpar.mm);
    pixels_of_fast_flat(flat, cals, cpar)
}

/// [`point_to_pixel_fast_lanes`] with each lane's camera constants given (`gc[l]` =
/// [`glass_cam`]`(cals[l], &cpar.mm)`, computed once per camera by the caller): the same
/// values.
pub(crate) fn point_to_pixel_fast_lanes_with<const N: usize>(
    pos: [Vec3; N],
    cals: [&Calibration; N],
    gc: [&GlassCam; N],
    cpar: &ControlParams,
) -> [Option<(f64, f64)>; N] {
    let flat = flat_fast_lanes_with(pos, cals, gc, &cpar.mm);
    pixels_of_fast_flat(flat, cals, cpar)
}

/// The pixel coordinates of fast flat projections and their bounds (the second half of
/// [`point_to_pixel_fast_lanes`]).
#[inline]
fn pixels_of_fast_flat<const N: usize>(
    flat: [Option<((f64, f64), f64)>; N],
    cals: [&Calibration; N],
    cpar: &ControlParams,
) -> [Option<(f64, f64)>; N] {
    std::array::from_fn(|l| {
        let cal = cals[l];
        let Some(((x, y), err)) = flat[l] else {
            stats::count(false);
            return None;
        };
        let (xd, yd) = flat_to_dist(x, y, cal);
        let (u, v) = metric_to_pixel(xd, yd, cpar);
        let scale = match cpar.chfield {
            Chfield::Odd | Chfield::Even => 0.5,
            Chfield::Frame | Chfield::Other(_) => 1.0,
        };
        let err_px = err * distortion_gain(x, y, cal) / cpar.pix_x.abs().min(cpar.pix_y.abs())
            * scale
            + 1e-12 * (1.0 + u.abs().max(v.abs()) / 1e3);
        let ok = u.is_finite() && v.is_finite() && err_px <= FAST_PX_BOUND;
        stats::count(ok).then_some((u, v))
    })
}

/// Per-thread counters of the fast projections: how many were asked for and how many fell
/// back (returned `None`). For tests and diagnostics; counting costs a thread-local add.
pub mod stats {
    use std::cell::Cell;

    thread_local! {
        static CALLS: Cell<u64> = const { Cell::new(0) };
        static FALLBACKS: Cell<u64> = const { Cell::new(0) };
    }

    /// Counts one fast projection; `ok == false`: it fell back. Returns `ok`.
    #[inline]
    pub(crate) fn count(ok: bool) -> bool {
        CALLS.with(|c| c.set(c.get() + 1));
        if !ok {
            FALLBACKS.with(|c| c.set(c.get() + 1));
        }
        ok
    }

    /// `(calls, fallbacks)` of this thread since the last [`reset`].
    pub fn get() -> (u64, u64) {
        (CALLS.with(Cell::get), FALLBACKS.with(Cell::get))
    }

    /// Zeroes this thread's counters.
    pub fn reset() {
        CALLS.with(|c| c.set(0));
        FALLBACKS.with(|c| c.set(0));
    }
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
