//! Refraction through a flat window (air | glass | water), liboptv's `multimed.c` and
//! `ray_tracing.c`.
//!
//! The window's object-side surface passes through the tip of the glass vector `g`
//! (world mm), normal `g/|g|`; its camera-side surface is `d` mm further toward the camera.
//! Rays from pixels are traced in closed form ([`ray_tracing`]); projecting a 3D point needs
//! liboptv's radial fixed-point iteration ([`multimed_r_nlay`]).

use crate::camera::{Calibration, Exterior};
use crate::isa::Isa;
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
    GlassCam::new(ex, mm, glass).frame(pos).0
}

/// The camera's part of [`trans_cam_point`] and [`back_trans_point`], computed once per
/// camera: the same expressions on the same inputs as there, so every value, and every
/// point's [`GlassCam::frame`] and [`GlassCam::back`], is bit-equal to theirs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct GlassCam {
    glass: Vec3,
    /// `|glass|`, mm.
    n: f64,
    /// [`GlassFrame::cam_z`] (`dist_cam_glas + d`), mm.
    cam_z: f64,
    /// [`GlassFrame::cross_c`], world mm.
    cross_c: Vec3,
    /// `cross_c - glass d / n` (the camera's foot on the object-side surface), world mm.
    after_glass: Vec3,
}

/// The point's part of a [`GlassFrame`] needed by [`GlassCam::back`]: `cross_p -
/// after_glass` and its norm (liboptv recomputes both in `back_trans_Point`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GlassRadial {
    temp: Vec3,
    nve: f64,
}

impl GlassCam {
    /// The camera constants of `ex` behind the window `glass` (world mm).
    #[inline]
    pub(crate) fn new(ex: &Exterior, mm: &MultimediaParams, glass: Vec3) -> GlassCam {
        let n = norm(glass);
        let cam = ex.position();
        let dist_cam_glas = dot(cam, glass) / n - n - mm.d;
        let cross_c = sub(cam, scale(glass, dist_cam_glas / n));
        GlassCam {
            glass,
            n,
            cam_z: dist_cam_glas + mm.d,
            cross_c,
            after_glass: sub(cross_c, scale(glass, mm.d / n)),
        }
    }

    /// [`trans_cam_point`] of `pos` (world mm), with what [`GlassCam::back`] reuses.
    #[inline]
    pub(crate) fn frame(&self, pos: Vec3) -> (GlassFrame, GlassRadial) {
        let (glass, n) = (self.glass, self.n);
        let dist_point_glas = dot(pos, glass) / n - n;
        let cross_p = sub(pos, scale(glass, dist_point_glas / n));
        let temp = sub(cross_p, self.after_glass);
        let nve = norm(temp);
        (
            GlassFrame {
                cam_z: self.cam_z,
                pos_t: [nve, 0.0, dist_point_glas],
                cross_p,
                cross_c: self.cross_c,
            },
            GlassRadial { temp, nve },
        )
    }

    /// [`back_trans_point`] of `pos_t` in the frame of a point whose [`GlassCam::frame`]
    /// gave `radial` (its `cross_p`, and this camera's `cross_c`).
    #[inline]
    pub(crate) fn back(&self, pos_t: Vec3, radial: &GlassRadial) -> Vec3 {
        let mut pos = sub(self.after_glass, scale(self.glass, -pos_t[2] / self.n));
        if radial.nve > 0.0 {
            pos = sub(pos, scale(radial.temp, -pos_t[0] / radial.nve));
        }
        pos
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

/// [`multimed_r_nlay_fast`] falls back when an iterate's `|rdiff|` is within this many mm
/// of liboptv's 0.001 mm stop (or within its running error bound, if larger): there the
/// exact iteration could stop one step earlier or later.
pub const MM_STOP_MARGIN: f64 = 1e-9;

/// [`multimed_r_nlay`] without libm: the same fixed-point iterates computed algebraically
/// (`t = tan(beta1) = rq / (cam_z - z)`, `tan(beta_i) = n t / sqrt(1 + (1 - n^2) t^2)` with
/// `n = n1/n2` or `n1/n3`), plus a bound on how far its radius can be from the exact one.
///
/// Returns `Some((factor, err_mm))`: `factor` differs from [`multimed_r_nlay`]'s by at most
/// `err_mm / r` (`err_mm` bounds the difference of the iterated radius `rq`, mm; `r` the
/// point's radial distance). When the 40-step limit is reached with every stop decision
/// certain, the result is liboptv's 1.0, exactly. Returns `None` ("use the exact function") when the exact
/// iteration could take a different number of steps: an iterate's `|rdiff|` is within
/// `max(MM_STOP_MARGIN, bound)` of 0.001 mm, a ray is nearly
/// grazing (`tan^2(beta1) > 1e4`, or `sin^2(beta2|3) > 0.999`), or anything is not finite.
///
/// The bound: at equal `rq` the two evaluations of `rbeta` differ by
/// `eta <= 16 eps (|(cam_z - d) t| c1 + |z tan3| c3 + |d tan2| c2) + 4 eps (|r| + |rq|)`:
/// libm's atan/sin/asin/tan are within 1 ulp, and the condition numbers of the
/// compositions are `c1 = 2 + t^2` for `tan(atan(t))` and `c_i = 1 + (1 + (1 + |1 - n^2|)
/// t^2) / (1 + (1 - n^2) t^2)` (that is, about `1 / cos^2(beta_i)`) for `tan(asin(..))` and
/// for the algebraic form with its cancellation. A difference `E`
/// of `rq` propagates as `E' = |g'| E + eta` with `g'(rq) = 1 - d rbeta / d rq` evaluated
/// at the iterate (plus 1e-6 for its variation over the ~1e-9 mm between the two iterates),
/// and the two `rdiff`s differ by at most `(1 + |g'|) E + eta`.
pub fn multimed_r_nlay_fast(cam: Vec3, mm: &MultimediaParams, pos: Vec3) -> Option<(f64, f64)> {
    multimed_r_nlay_fast_lanes_scalar([cam], mm, [pos])[0]
}

/// State of one [`multimed_r_nlay_fast`] iteration.
#[derive(Clone, Copy)]
struct Lane {
    r: f64,
    rq: f64,
    err: f64,
    it: u32,
    inv_h: f64,
    zd: f64,
    zout: f64,
    /// `Some(result)` once the lane has finished.
    done: Option<Option<(f64, f64)>>,
}

impl Lane {
    fn new(cam: Vec3, mm: &MultimediaParams, pos: Vec3) -> Lane {
        let (x, y, z) = (pos[0], pos[1], pos[2]);
        let r = ((x - cam[0]) * (x - cam[0]) + (y - cam[1]) * (y - cam[1])).sqrt();
        Lane {
            r,
            rq: r,
            err: 0.0,
            it: 0,
            inv_h: 1.0 / (cam[2] - z),
            zd: cam[2] - mm.d,
            zout: z,
            done: None,
        }
    }

    /// One iteration (see [`multimed_r_nlay_fast`]); sets `done` when it stops.
    #[inline(always)]
    fn step(&mut self, mm: &MultimediaParams, n12: f64, n13: f64, k12: f64, k13: f64) {
        const EPS: f64 = f64::EPSILON;
        let (r, rq, zout) = (self.r, self.rq, self.zout);
        let t = rq * self.inv_h;
        let t2 = t * t;
        let a2 = 1.0 + k12 * t2;
        let a3 = 1.0 + k13 * t2;
        // sin^2(beta_i) = n^2 t^2 / (1 + t^2) <= 0.999  <=>  a_i >= 0.001 (1 + t^2)
        let lim = 1e-3 * (1.0 + t2);
        if !(t2 <= 1e4 && a2 >= lim && a3 >= lim) {
            self.done = Some(None);
            return;
        }
        let (i2, i3) = (1.0 / a2.sqrt(), 1.0 / a3.sqrt());
        let tan2 = n12 * t * i2;
        let tan3 = n13 * t * i3;
        let (u1, u3, u2) = (self.zd * t, zout * tan3, mm.d * tan2);
        let rbeta = u1 - u3 + u2;
        let rdiff = r - rbeta;
        // Condition numbers: tan(atan(t)) ~ 1 + t^2; tan(asin(u)) and the fast form
        // ~ 1 / (1 - u^2) = (1 + t^2) / a_i (with the cancellation in a_i); 1/a_i = i_i^2.
        let c1 = 2.0 + t2;
        let c2 = 1.0 + (1.0 + (1.0 + k12.abs()) * t2) * (i2 * i2);
        let c3 = 1.0 + (1.0 + (1.0 + k13.abs()) * t2) * (i3 * i3);
        let eta = 16.0 * EPS * (u1.abs() * c1 + u3.abs() * c3 + u2.abs() * c2)
            + 4.0 * EPS * (r.abs() + rq.abs());
        // d rbeta / d rq, and the contraction factor of the fixed-point map
        // (d tan_i / dt = n / a_i^(3/2)).
        let drb = (self.zd - zout * n13 * i3 * i3 * i3 + mm.d * n12 * i2 * i2 * i2) * self.inv_h;
        let lip = (1.0 - drb).abs() + 1e-6;
        let rdiff_err = (1.0 + lip) * self.err + eta;
        if !rdiff.is_finite() || (rdiff.abs() - 0.001).abs() <= MM_STOP_MARGIN.max(rdiff_err) {
            self.done = Some(None);
            return;
        }
        self.rq = rq + rdiff;
        self.err = lip * self.err + eta;
        self.it += 1;
        if !(rdiff.abs() > 0.001 && self.it < 40) {
            self.done = Some(self.finish());
        }
    }

    fn finish(&self) -> Option<(f64, f64)> {
        if self.it >= 40 {
            // Every stop decision was the exact one's, so the exact iteration also ran
            // into the limit and returns liboptv's 1.0.
            return Some((1.0, 0.0));
        }
        if !self.rq.is_finite() || !self.err.is_finite() || self.err >= 1e-6 {
            return None;
        }
        if self.r != 0.0 {
            Some((self.rq / self.r, self.err))
        } else {
            Some((1.0, 0.0))
        }
    }
}

/// [`multimed_r_nlay_fast`] for `N` points at once (each with its own camera), iterated in
/// lock step so that the independent iterations overlap in the CPU. Each result is
/// exactly the scalar function's.
///
/// Structure of arrays: each step first evaluates the arithmetic of [`Lane::step`] for
/// all lanes (one loop without branches over `[f64; N]` arrays, which the compiler turns
/// into vector instructions: the same IEEE operations, no contraction, so every lane's
/// values are the scalar ones), then applies the scalar step's decisions lane by lane, in
/// its order; a finished lane's values are computed and ignored. Compiled for AVX2 where
/// the CPU has it (4 lanes per vector instead of SSE2's 2; same operations, same bits).
pub fn multimed_r_nlay_fast_lanes<const N: usize>(
    cam: [Vec3; N],
    mm: &MultimediaParams,
    pos: [Vec3; N],
) -> [Option<(f64, f64)>; N] {
    multimed_r_nlay_fast_lanes_isa(cam, mm, pos, Isa::detect())
}

/// [`multimed_r_nlay_fast_lanes`] compiled for `isa` (which the CPU must support: from
/// [`Isa::detect`], or in tests from `Isa::all`).
fn multimed_r_nlay_fast_lanes_isa<const N: usize>(
    cam: [Vec3; N],
    mm: &MultimediaParams,
    pos: [Vec3; N],
    isa: Isa,
) -> [Option<(f64, f64)>; N] {
    match isa {
        Isa::Portable => lanes_soa(cam, mm, pos),
        #[cfg(target_arch = "x86_64")]
        #[allow(unsafe_code)]
        Isa::Avx2 => {
            // SAFETY: `lanes_soa_avx2` only needs the CPU to support AVX2, and `isa` is
            // `Avx2` only when `Isa::detect` found it with `is_x86_feature_detected!` (or a
            // test chose it from `Isa::all`, after the same check).
            unsafe { lanes_soa_avx2(cam, mm, pos) }
        }
    }
}

/// [`lanes_soa`] compiled with AVX2 (no FMA: the operations stay separately rounded).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn lanes_soa_avx2<const N: usize>(
    cam: [Vec3; N],
    mm: &MultimediaParams,
    pos: [Vec3; N],
) -> [Option<(f64, f64)>; N] {
    lanes_soa(cam, mm, pos)
}

/// The body of [`multimed_r_nlay_fast_lanes`] (inlined into each instruction set's form).
#[inline(always)]
fn lanes_soa<const N: usize>(
    cam: [Vec3; N],
    mm: &MultimediaParams,
    pos: [Vec3; N],
) -> [Option<(f64, f64)>; N] {
    let Some((n12, n13, k12, k13)) = lane_ratios(mm) else {
        return [Some((1.0, 0.0)); N];
    };
    const EPS: f64 = f64::EPSILON;
    let mut lanes: [Lane; N] = std::array::from_fn(|l| Lane::new(cam[l], mm, pos[l]));
    let r: [f64; N] = lanes.map(|l| l.r);
    let inv_h: [f64; N] = lanes.map(|l| l.inv_h);
    let zd: [f64; N] = lanes.map(|l| l.zd);
    let zout: [f64; N] = lanes.map(|l| l.zout);
    let mut rq: [f64; N] = r;
    let mut err = [0.0f64; N];
    loop {
        let mut ok_a = [false; N];
        let mut rdiff = [0.0f64; N];
        let mut rdiff_err = [0.0f64; N];
        let mut eta = [0.0f64; N];
        let mut lip = [0.0f64; N];
        for l in 0..N {
            // Lane::step's arithmetic, the same expressions in the same order.
            let (r, rq) = (r[l], rq[l]);
            let t = rq * inv_h[l];
            let t2 = t * t;
            let a2 = 1.0 + k12 * t2;
            let a3 = 1.0 + k13 * t2;
            let lim = 1e-3 * (1.0 + t2);
            ok_a[l] = t2 <= 1e4 && a2 >= lim && a3 >= lim;
            let (i2, i3) = (1.0 / a2.sqrt(), 1.0 / a3.sqrt());
            let tan2 = n12 * t * i2;
            let tan3 = n13 * t * i3;
            let (u1, u3, u2) = (zd[l] * t, zout[l] * tan3, mm.d * tan2);
            let rbeta = u1 - u3 + u2;
            rdiff[l] = r - rbeta;
            let c1 = 2.0 + t2;
            let c2 = 1.0 + (1.0 + (1.0 + k12.abs()) * t2) * (i2 * i2);
            let c3 = 1.0 + (1.0 + (1.0 + k13.abs()) * t2) * (i3 * i3);
            eta[l] = 16.0 * EPS * (u1.abs() * c1 + u3.abs() * c3 + u2.abs() * c2)
                + 4.0 * EPS * (r.abs() + rq.abs());
            let drb = (zd[l] - zout[l] * n13 * i3 * i3 * i3 + mm.d * n12 * i2 * i2 * i2) * inv_h[l];
            lip[l] = (1.0 - drb).abs() + 1e-6;
            rdiff_err[l] = (1.0 + lip[l]) * err[l] + eta[l];
        }
        let mut active = false;
        for (l, lane) in lanes.iter_mut().enumerate() {
            if lane.done.is_some() {
                continue;
            }
            if !ok_a[l] {
                lane.done = Some(None);
                continue;
            }
            let rdiff = rdiff[l];
            if !rdiff.is_finite() || (rdiff.abs() - 0.001).abs() <= MM_STOP_MARGIN.max(rdiff_err[l])
            {
                lane.done = Some(None);
                continue;
            }
            rq[l] += rdiff;
            err[l] = lip[l] * err[l] + eta[l];
            lane.it += 1;
            if !(rdiff.abs() > 0.001 && lane.it < 40) {
                (lane.rq, lane.err) = (rq[l], err[l]);
                lane.done = Some(lane.finish());
            } else {
                active = true;
            }
        }
        if !active {
            break;
        }
    }
    lanes.map(|l| l.done.flatten())
}

/// The index ratios of the fast lanes' steps, `(n1/n2, n1/n3, 1 - (n1/n2)^2,
/// 1 - (n1/n3)^2)`; `None` when every medium is air (then the radial factor is 1).
#[inline(always)]
fn lane_ratios(mm: &MultimediaParams) -> Option<(f64, f64, f64, f64)> {
    if mm.n1 == 1.0 && mm.n2 == 1.0 && mm.n3 == 1.0 {
        return None;
    }
    let n12 = mm.n1 / mm.n2;
    let n13 = mm.n1 / mm.n3;
    Some((n12, n13, 1.0 - n12 * n12, 1.0 - n13 * n13))
}

/// [`multimed_r_nlay_fast_lanes`] as each lane's scalar [`Lane::step`] loop: the one-point
/// form ([`multimed_r_nlay_fast`]) and the reference of the structure-of-arrays form in
/// tests.
fn multimed_r_nlay_fast_lanes_scalar<const N: usize>(
    cam: [Vec3; N],
    mm: &MultimediaParams,
    pos: [Vec3; N],
) -> [Option<(f64, f64)>; N] {
    let Some((n12, n13, k12, k13)) = lane_ratios(mm) else {
        return [Some((1.0, 0.0)); N];
    };
    let mut lanes: [Lane; N] = std::array::from_fn(|l| Lane::new(cam[l], mm, pos[l]));
    loop {
        let mut active = false;
        for lane in lanes.iter_mut() {
            if lane.done.is_none() {
                lane.step(mm, n12, n13, k12, k13);
                active |= lane.done.is_none();
            }
        }
        if !active {
            break;
        }
    }
    lanes.map(|l| l.done.flatten())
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

#[cfg(test)]
mod tests {
    use super::*;

    /// liboptv's `trans_Cam_Point` written as before [`GlassCam`] (the reference).
    fn trans_cam_point_reference(
        ex: &Exterior,
        mm: &MultimediaParams,
        glass: Vec3,
        pos: Vec3,
    ) -> GlassFrame {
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

    #[test]
    fn glass_cam_equals_trans_and_back_trans_point_bitwise() {
        // test_cavity's four cameras (glass vectors, exteriors) and its media, points in
        // and around its observation volume plus one below the camera along the glass
        // normal (radial distance about 0).
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
        let exp = crate::formats::experiment::Experiment::load(&dir).unwrap();
        let mm = exp.control.mm;
        let bits = |v: Vec3| v.map(f64::to_bits);
        let mut state = 0x243f_6a88_85a3_08d3u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for cal in &exp.cals {
            let gc = GlassCam::new(&cal.ext, &mm, cal.glass);
            let on_axis = {
                let n = norm(cal.glass);
                sub(cal.ext.position(), scale(cal.glass, 200.0 / n))
            };
            let mut pts = vec![on_axis];
            pts.extend((0..500).map(|_| {
                [
                    next() * 120.0 - 60.0,
                    next() * 120.0 - 50.0,
                    next() * 80.0 - 40.0,
                ]
            }));
            for pos in pts {
                let want = trans_cam_point_reference(&cal.ext, &mm, cal.glass, pos);
                let (gf, radial) = gc.frame(pos);
                assert_eq!(bits(gf.pos_t), bits(want.pos_t));
                assert_eq!(bits(gf.cross_p), bits(want.cross_p));
                assert_eq!(bits(gf.cross_c), bits(want.cross_c));
                assert_eq!(gf.cam_z.to_bits(), want.cam_z.to_bits());
                assert_eq!(trans_cam_point(&cal.ext, &mm, cal.glass, pos), gf);
                let f = 0.5 + next();
                let pos_t = [gf.pos_t[0] * f, 0.0, gf.pos_t[2]];
                let back = back_trans_point(pos_t, &mm, cal.glass, gf.cross_p, gf.cross_c);
                assert_eq!(bits(gc.back(pos_t, &radial)), bits(back));
            }
        }
    }

    /// liboptv's iteration count of [`multimed_r_nlay`] (the same loop, counting).
    fn iterations(cam: Vec3, mm: &MultimediaParams, pos: Vec3) -> u32 {
        let (x, y, z) = (pos[0], pos[1], pos[2]);
        let r = ((x - cam[0]).powi(2) + (y - cam[1]).powi(2)).sqrt();
        let mut rq = r;
        let mut it = 0;
        loop {
            let beta1 = (rq / (cam[2] - z)).atan();
            let s = beta1.sin();
            let beta2 = (s * mm.n1 / mm.n2).asin();
            let beta3 = (s * mm.n1 / mm.n3).asin();
            let rbeta = (cam[2] - mm.d) * beta1.tan() - z * beta3.tan() + mm.d * beta2.tan();
            let rdiff = r - rbeta;
            rq += rdiff;
            it += 1;
            if !(rdiff.abs() > 0.001 && it < 40) {
                return it;
            }
        }
    }

    const MM: MultimediaParams = MultimediaParams {
        n1: 1.0,
        n2: 1.33,
        n3: 1.46,
        d: 6.0,
    };

    #[test]
    fn structure_of_arrays_lanes_equal_the_scalar_steps() {
        // Eight lanes with their own cameras and points: ordinary points (a few to ten
        // iterations), far off-axis points, grazing rays (fallback at the first step) and
        // radius 0 (then, below, points at the 0.001 mm stop: fallback),
        // shuffled so that lanes finish at different steps; every lane's result must be
        // the scalar iteration's, bit for bit.
        let mut state = 0x1357_9bdf_2468_ace0u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let bits =
            |v: [Option<(f64, f64)>; 8]| v.map(|o| o.map(|(a, b)| (a.to_bits(), b.to_bits())));
        let (mut some, mut none) = (0, 0);
        for case in 0..4000 {
            let cam: [Vec3; 8] = std::array::from_fn(|_| {
                [
                    next() * 40.0 - 20.0,
                    next() * 40.0 - 20.0,
                    300.0 + next() * 600.0,
                ]
            });
            let pos: [Vec3; 8] = std::array::from_fn(|l| match (case + l) % 9 {
                0 => [cam[l][0], cam[l][1], -20.0],
                1 => [next() * 4000.0, 0.0, -40.0 + next() * 80.0],
                2 => [next() * 2e5, next() * 1e3, -40.0 + next() * 80.0],
                _ => [
                    next() * 300.0 - 150.0,
                    next() * 300.0 - 150.0,
                    -40.0 + next() * 80.0,
                ],
            });
            for mm in [MM, MultimediaParams { n2: 1.0, ..MM }] {
                let got = multimed_r_nlay_fast_lanes(cam, &mm, pos);
                let want = multimed_r_nlay_fast_lanes_scalar(cam, &mm, pos);
                assert_eq!(bits(got), bits(want), "{cam:?} {pos:?}");
                for isa in Isa::all() {
                    let got = multimed_r_nlay_fast_lanes_isa(cam, &mm, pos, isa);
                    assert_eq!(bits(got), bits(want), "{isa:?} {cam:?} {pos:?}");
                }
                for r in got {
                    if r.is_some() {
                        some += 1;
                    } else {
                        none += 1;
                    }
                }
            }
        }
        // Both outcomes occur (the fallbacks are compared too).
        assert!(some > 10_000 && none > 100, "{some} {none}");
        // The stop-threshold points of `fast_falls_back_at_the_stop_threshold` among
        // ordinary ones.
        let cam = [0.0, 0.0, 600.0];
        let z = -30.0;
        let (mut lo, mut hi) = (1.0, 300.0);
        let it_lo = iterations(cam, &MM, [lo, 0.0, z]);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if iterations(cam, &MM, [mid, 0.0, z]) == it_lo {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let pos: [Vec3; 8] = std::array::from_fn(|l| match l {
            0 => [lo, 0.0, z],
            3 => [hi, 0.0, z],
            l => [lo - l as f64, 0.5, z],
        });
        let got = multimed_r_nlay_fast_lanes([cam; 8], &MM, pos);
        let want = multimed_r_nlay_fast_lanes_scalar([cam; 8], &MM, pos);
        assert_eq!(bits(got), bits(want));
        for isa in Isa::all() {
            let got = multimed_r_nlay_fast_lanes_isa([cam; 8], &MM, pos, isa);
            assert_eq!(bits(got), bits(want), "{isa:?}");
        }
        assert!(got[0].is_none() && got[3].is_none() && got[1].is_some());
    }

    #[test]
    fn fast_factor_is_within_its_bound() {
        // Generated ground truth: the libm iteration.
        let cam = [0.0, 0.0, 600.0];
        for i in 0..2000 {
            let x = i as f64 * 0.173;
            let pos = [x, 0.3 * x, -40.0 + (i % 80) as f64];
            let exact = multimed_r_nlay(cam, &MM, pos);
            if let Some((f, err)) = multimed_r_nlay_fast(cam, &MM, pos) {
                let r = (pos[0].powi(2) + pos[1].powi(2)).sqrt();
                let tol = if r > 0.0 { err / r } else { 0.0 } + 4.0 * f64::EPSILON;
                assert!((f - exact).abs() <= tol, "{pos:?}: {f} vs {exact} ({err})");
                assert!(err < 1e-9, "bound {err} mm");
            }
        }
    }

    #[test]
    fn fast_falls_back_at_the_stop_threshold() {
        // Bisect the radius where the exact iteration count changes: there the deciding
        // |rdiff| crosses 0.001 mm, and the fast path must refuse.
        let cam = [0.0, 0.0, 600.0];
        let z = -30.0;
        let (mut lo, mut hi) = (1.0, 300.0);
        let it_lo = iterations(cam, &MM, [lo, 0.0, z]);
        assert_ne!(it_lo, iterations(cam, &MM, [hi, 0.0, z]), "counts differ");
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if iterations(cam, &MM, [mid, 0.0, z]) == it_lo {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        assert!(multimed_r_nlay_fast(cam, &MM, [lo, 0.0, z]).is_none());
        assert!(multimed_r_nlay_fast(cam, &MM, [hi, 0.0, z]).is_none());
        // A micrometre away the decision is clear and the fast path is used.
        assert!(multimed_r_nlay_fast(cam, &MM, [lo - 1e-3, 0.0, z]).is_some());
        assert!(multimed_r_nlay_fast(cam, &MM, [hi + 1e-3, 0.0, z]).is_some());
        // A camera 59 mm above the glass seeing a point 240 mm deep and 372 mm off axis
        // (data/liboptv_fodder burgers cam3): liboptv's iteration runs into its 40-step
        // limit and returns 1.0; so does the fast one, exactly.
        let (cam, pos) = (
            [0.0, 0.0, 58.923154196180576],
            [371.6357666389546, 0.0, -240.69071145958972],
        );
        assert_eq!(multimed_r_nlay(cam, &MM, pos), 1.0);
        assert_eq!(multimed_r_nlay_fast(cam, &MM, pos), Some((1.0, 0.0)));
        // Air needs no iteration.
        assert_eq!(
            multimed_r_nlay_fast(cam, &MultimediaParams::AIR, [5.0, 0.0, z]),
            Some((1.0, 0.0))
        );
    }
}
