//! liboptv's `orient()`: Gauss-Markov least-squares orientation of one camera from known 3D
//! points and their detections, with the interior and distortion parameters tied to their
//! start values by weighted pseudo-observations ("identities").
//!
//! The algorithm, its numerical derivatives, its stopping rule and its quirks are liboptv's
//! (spec section 5.9), so that with the same input the result equals liboptv's:
//! * the observations are corrected with `correct_brown_affin` **without** removing the
//!   principal point, while the predictions include it;
//! * the analytic distortion columns are derivatives of the classic affine model evaluated
//!   at the distorted point;
//! * the glass tilt basis has two typos (`e1z = gy - 2 gy`, `e2z = e1x gy - e1y gy`);
//! * the glass vector is reset to its *start* value after each point's glass derivatives,
//!   so with `interfflag` only the last iteration's glass update survives a pass;
//! * the normal matrix is inverted by Gauss-Jordan without pivoting;
//! * convergence: every solved |update| <= 1e-5 (checked before fixed parameters are
//!   zeroed), at most 80 iterations; the last update is still applied.

use super::lsq::{ata, atl, mat_vec, matinv};
use super::CalibError;
use crate::camera::{Calibration, DistortionModel};
use crate::params::{ControlParams, OrientParams};
use crate::projection::img_coord;
use crate::target::Target;
use crate::transforms::{
    correct_brown_affine, correct_brown_affine_exact_classic, correct_brown_affine_newton,
    pixel_to_metric,
};
use crate::vec3::{cross, norm, sub, unit, Vec3};

/// Maximum number of iterations (liboptv's `NUM_ITER`).
pub const NUM_ITER: usize = 80;
/// Convergence threshold on every solved parameter update (mixed units: mm, rad).
pub const CONVERGENCE: f64 = 1e-5;
/// Weight of the identity pseudo-observation of a fixed parameter (liboptv's `POS_INF`).
const POS_INF: f64 = 1e20;
/// Number of identity pseudo-observations (cc, xh, yh, k1, k2, k3, p1, p2, scx, she).
const IDT: usize = 10;
/// Columns of the design matrix.
pub const NPAR: usize = 19;
/// Finite-difference step for positions, cc and the glass vector (mm).
const DPOS: f64 = 1e-5;
/// Finite-difference step for angles (rad).
const DRAD: f64 = 1e-7;

/// The outcome of a converged [`orient`].
#[derive(Debug, Clone, PartialEq)]
pub struct OrientResult {
    /// The adjusted calibration (rotation matrix recomputed).
    pub cal: Calibration,
    /// liboptv's residual vector `X beta - y` of the last iteration: an (x, y) pair per used
    /// point (metric sensor mm, in [`OrientResult::used`] order), then the 10 identity
    /// residuals (cc, xh, yh, k1, k2, k3, p1, p2, scx, she).
    pub residuals: Vec<f64>,
    /// Indices (into the calibration points) of the points used, in order.
    pub used: Vec<usize>,
    /// liboptv's `sigmabeta`: standard errors of the 19 columns (x0 y0 z0 mm, omega phi
    /// kappa rad, cc xh yh mm, k1 k2 k3 p1 p2 scx she, glass tilts 2, glass scale), zero for
    /// unsolved ones, then `sigma0` (mm, a-posteriori standard deviation of unit weight) at 19.
    pub sigmabeta: [f64; NPAR + 1],
    /// Iterations performed.
    pub iterations: usize,
}

impl OrientResult {
    /// A-posteriori standard deviation of unit weight, metric mm.
    pub fn sigma0(&self) -> f64 {
        self.sigmabeta[NPAR]
    }

    /// `(point index, rx, ry)` residuals of the used points, metric sensor mm.
    pub fn point_residuals(&self) -> Vec<(usize, f64, f64)> {
        self.used
            .iter()
            .enumerate()
            .map(|(k, &i)| (i, self.residuals[2 * k], self.residuals[2 * k + 1]))
            .collect()
    }
}

/// liboptv's `num_deriv_exterior`: forward differences of the distorted metric projection
/// of `pos` (world mm) with respect to x0, y0, z0 (step `dpos`, mm) and omega, phi, kappa
/// (step `dang`, rad). Works in place on `cal` exactly as liboptv does (each variable is
/// incremented then decremented, so rounding may move it by an ulp), and recomputes the
/// rotation matrix at the end. Returns the x and y derivative rows.
pub fn num_deriv_exterior(
    cal: &mut Calibration,
    cpar: &ControlParams,
    dpos: f64,
    dang: f64,
    pos: Vec3,
) -> ([f64; 6], [f64; 6]) {
    let mut xd = [0.0; 6];
    let mut yd = [0.0; 6];
    cal.ext.update_rotation();
    let (xs, ys) = img_coord(pos, cal, &cpar.mm);
    for pd in 0..6 {
        let step = if pd > 2 { dang } else { dpos };
        *ext_var(cal, pd) += step;
        if pd > 2 {
            cal.ext.update_rotation();
        }
        let (xp, yp) = img_coord(pos, cal, &cpar.mm);
        xd[pd] = (xp - xs) / step;
        yd[pd] = (yp - ys) / step;
        *ext_var(cal, pd) -= step;
    }
    cal.ext.update_rotation();
    (xd, yd)
}

fn ext_var(cal: &mut Calibration, pd: usize) -> &mut f64 {
    match pd {
        0 => &mut cal.ext.x0,
        1 => &mut cal.ext.y0,
        2 => &mut cal.ext.z0,
        3 => &mut cal.ext.omega,
        4 => &mut cal.ext.phi,
        _ => &mut cal.ext.kappa,
    }
}

/// The correction liboptv's `orient` applies to the observations (`correct_brown_affin`,
/// without the principal point); the consistent model uses its exact inverse.
fn correct_observation(x: f64, y: f64, cal: &Calibration) -> (f64, f64) {
    match cal.model {
        DistortionModel::Optv032 => correct_brown_affine(x, y, &cal.added),
        DistortionModel::Optv032Consistent => correct_brown_affine_newton(x, y, &cal.added),
        // The classic `correct_brown_affin`: one pass of the exact iteration (tol 1e5).
        DistortionModel::Classic => correct_brown_affine_exact_classic(x, y, &cal.added, 1e5),
    }
}

/// The glass tilt basis of liboptv's `orient`, typos included.
fn glass_basis(g: Vec3) -> (Vec3, Vec3) {
    let e1 = unit([
        2.0 * g[2] - 3.0 * g[0],
        3.0 * g[0] - g[2],
        g[1] - 2.0 * g[1],
    ]);
    let e2 = unit([
        e1[1] * g[2] - e1[2] * g[0],
        e1[2] * g[0] - e1[0] * g[2],
        e1[0] * g[1] - e1[1] * g[1],
    ]);
    (e1, e2)
}

fn flags_of(f: &OrientParams) -> [bool; IDT] {
    [
        f.ccflag, f.xhflag, f.yhflag, f.k1flag, f.k2flag, f.k3flag, f.p1flag, f.p2flag, f.scxflag,
        f.sheflag,
    ]
}

fn interior_values(c: &Calibration) -> [f64; IDT] {
    let a = &c.added;
    [
        c.int.cc, c.int.xh, c.int.yh, a.k1, a.k2, a.k3, a.p1, a.p2, a.scx, a.she,
    ]
}

/// Relative tolerance below which the used points count as coincident or collinear.
const COLLINEAR_REL: f64 = 1e-6;

/// A message when the points cannot determine a camera pose: all (nearly) coincident or on
/// one line (max distance from the line through the two farthest-apart points below
/// [`COLLINEAR_REL`] times their distance). Coplanar points are fine.
pub fn degenerate_points(pts: &[Vec3]) -> Option<String> {
    let first = *pts.first()?;
    let far = |from: Vec3| {
        pts.iter()
            .copied()
            .max_by(|a, b| norm(sub(*a, from)).total_cmp(&norm(sub(*b, from))))
            .unwrap_or(from)
    };
    let a = far(first);
    let b = far(a);
    let len = norm(sub(b, a));
    if len == 0.0 || !len.is_finite() {
        return Some("all calibration points coincide".into());
    }
    let d = unit(sub(b, a));
    let off = pts
        .iter()
        .map(|&p| norm(cross(sub(p, a), d)))
        .fold(0.0, f64::max);
    (off <= COLLINEAR_REL * len).then(|| "all calibration points lie on one line".into())
}

/// Whether calibration point `i` takes part, by `orient.par`'s `useflag`.
pub fn use_point(i: usize, useflag: i32) -> bool {
    match useflag {
        1 => i % 2 != 0,
        2 => i % 2 == 0,
        3 => i % 3 != 0,
        _ => true,
    }
}

/// liboptv's `orient`: adjusts `cal` to the correspondences `fix[i]` (world mm) <->
/// `pix[i]` (pixels), using point `i` only when `pix[i].pnr == i` (as [`super::sortgrid`]
/// marks matches) and `flags.useflag` admits it. `flags` selects the solved interior,
/// distortion and glass parameters; the exterior orientation is always solved.
///
/// Errors (the input calibration is untouched): too few used points for the solved
/// parameters, a singular/non-finite system, or no convergence in [`NUM_ITER`] iterations.
pub fn orient(
    cal_in: &Calibration,
    cpar: &ControlParams,
    fix: &[Vec3],
    pix: &[Target],
    flags: &OrientParams,
) -> Result<OrientResult, CalibError> {
    orient_with(cal_in, cpar, fix, pix, flags, &OrientOptions::default())
}

/// Extensions of [`orient`]; the default is exactly liboptv's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientOptions<'a> {
    /// A weight per calibration point (indexed like `fix`; both coordinates get it), for
    /// iteratively reweighted least squares. `None` = all 1 (liboptv). A weight of 0 removes
    /// the point from the fit (it still counts as used).
    pub weights: Option<&'a [f64]>,
    /// Weight of the identity pseudo-observation that ties each *free* interior/distortion
    /// parameter to its start value. liboptv uses 1 (per mm^2 of image residual), a strong
    /// pull that keeps e.g. a freed `cc` near its start (its own test: cc started 5 mm off
    /// ends 7e-4 mm from the start). 0 lets the data alone determine the free parameters.
    pub free_prior_weight: f64,
}

impl Default for OrientOptions<'_> {
    fn default() -> Self {
        OrientOptions {
            weights: None,
            free_prior_weight: 1.0,
        }
    }
}

/// [`orient`] with [`OrientOptions`].
// Indexed loops mirror liboptv's component-wise updates (their order matters for equality).
#[allow(clippy::needless_range_loop)]
pub fn orient_with(
    cal_in: &Calibration,
    cpar: &ControlParams,
    fix: &[Vec3],
    pix: &[Target],
    flags: &OrientParams,
    opts: &OrientOptions<'_>,
) -> Result<OrientResult, CalibError> {
    let weights = opts.weights;
    let mut cal = *cal_in;
    let free = flags_of(flags);
    let numbers = if flags.interfflag { 18 } else { 16 };
    let used: Vec<usize> = (0..fix.len().min(pix.len()))
        .filter(|&i| pix[i].pnr == i as i32 && use_point(i, flags.useflag))
        .collect();
    let n_unknown = 6 + free.iter().filter(|&&f| f).count() + if flags.interfflag { 2 } else { 0 };
    let needed = n_unknown.div_ceil(2).max(3);
    if used.len() < needed {
        return Err(CalibError::TooFewPoints {
            got: used.len(),
            needed,
        });
    }

    if let Some(msg) = degenerate_points(&used.iter().map(|&i| fix[i]).collect::<Vec<_>>()) {
        return Err(CalibError::Degenerate(msg));
    }

    let g0 = cal.glass;
    let n_gl = norm(g0);
    let (e1, e2) = glass_basis(g0);
    let ident = interior_values(&cal);
    let n_pts = 2 * used.len();
    let n_obs = n_pts + IDT;
    let mut x = vec![0.0; n_obs * NPAR];
    let mut y = vec![0.0; n_obs];
    let mut p = vec![1.0; n_obs];
    if let Some(w) = weights {
        for (k, &i) in used.iter().enumerate() {
            let wi = w.get(i).copied().unwrap_or(1.0);
            p[2 * k] = wi;
            p[2 * k + 1] = wi;
        }
    }
    let mut xpx = [0.0; NPAR * NPAR];
    let mut beta = [0.0; NPAR];
    let mut itnum = 0;
    let mut stop = false;

    while !stop && itnum < NUM_ITER {
        itnum += 1;
        for (k, &i) in used.iter().enumerate() {
            let n = 2 * k;
            let (xm, ym) = pixel_to_metric(pix[i].x, pix[i].y, cpar);
            let (xc, yc) = correct_observation(xm, ym, &cal);
            cal.ext.update_rotation();
            let (xp, yp) = img_coord(fix[i], &cal, &cpar.mm);
            let (rx, ry) = x.split_at_mut((n + 1) * NPAR);
            let rx = &mut rx[n * NPAR..];
            let ry = &mut ry[..NPAR];
            let a = cal.added;
            let r = (xp * xp + yp * yp).sqrt();
            let r4 = r.powf(4.0);
            let r6 = r.powf(6.0);
            rx[7] = a.scx;
            ry[7] = a.she.sin();
            rx[8] = 0.0;
            ry[8] = 1.0;
            rx[9] = a.scx * xp * r * r;
            ry[9] = yp * r * r;
            rx[10] = a.scx * xp * r4;
            ry[10] = yp * r4;
            rx[11] = a.scx * xp * r6;
            ry[11] = yp * r6;
            rx[12] = a.scx * (2.0 * xp * xp + r * r);
            ry[12] = 2.0 * xp * yp;
            rx[13] = 2.0 * a.scx * xp * yp;
            ry[13] = 2.0 * yp * yp + r * r;
            let mut qq = a.k1 * r * r;
            qq += a.k2 * r4;
            qq += a.k3 * r6;
            qq += 1.0;
            rx[14] = xp * qq + a.p1 * (r * r + 2.0 * xp * xp) + 2.0 * a.p2 * xp * yp;
            ry[14] = 0.0;
            rx[15] = -a.she.cos() * yp;
            ry[15] = -a.she.sin() * yp;

            let (dx, dy) = num_deriv_exterior(&mut cal, cpar, DPOS, DRAD, fix[i]);
            rx[..6].copy_from_slice(&dx);
            ry[..6].copy_from_slice(&dy);

            cal.int.cc += DPOS;
            cal.ext.update_rotation();
            let (xpd, ypd) = img_coord(fix[i], &cal, &cpar.mm);
            rx[6] = (xpd - xp) / DPOS;
            ry[6] = (ypd - yp) / DPOS;
            cal.int.cc -= DPOS;

            // Glass derivatives: liboptv's al/be/ga are always DPOS here.
            for (col, e) in [(16, e1), (17, e2)] {
                for c in 0..3 {
                    cal.glass[c] += e[c] * n_gl * DPOS;
                }
                let (xpd, ypd) = img_coord(fix[i], &cal, &cpar.mm);
                rx[col] = (xpd - xp) / DPOS;
                ry[col] = (ypd - yp) / DPOS;
                cal.glass = g0;
            }
            for c in 0..3 {
                cal.glass[c] += cal.glass[c] * n_gl * DPOS;
            }
            let (xpd, ypd) = img_coord(fix[i], &cal, &cpar.mm);
            rx[18] = (xpd - xp) / DPOS;
            ry[18] = (ypd - yp) / DPOS;
            cal.glass = g0;

            y[n] = xc - xp;
            y[n + 1] = yc - yp;
        }

        let cur = interior_values(&cal);
        for k in 0..IDT {
            x[(n_pts + k) * NPAR + 6 + k] = 1.0;
            y[n_pts + k] = ident[k] - cur[k];
            p[n_pts + k] = if free[k] {
                opts.free_prior_weight
            } else {
                POS_INF
            };
        }
        let mut xh = vec![0.0; n_obs * NPAR];
        let mut yh = vec![0.0; n_obs];
        for i in 0..n_obs {
            let s = p[i].sqrt();
            for j in 0..NPAR {
                xh[i * NPAR + j] = s * x[i * NPAR + j];
            }
            yh[i] = s * y[i];
        }
        ata(&xh, &mut xpx, n_obs, numbers, NPAR);
        matinv(&mut xpx, numbers, NPAR);
        let mut xpy = [0.0; NPAR];
        atl(&mut xpy, &xh, &yh, n_obs, numbers, NPAR);
        mat_vec(&mut beta, &xpx, &xpy, numbers, numbers, NPAR);
        if beta[..numbers].iter().any(|b| !b.is_finite()) {
            return Err(CalibError::Degenerate(
                "the normal equations of the orientation are singular".into(),
            ));
        }

        stop = beta[..numbers].iter().all(|b| b.abs() <= CONVERGENCE);
        for k in 0..IDT {
            if !free[k] {
                beta[6 + k] = 0.0;
            }
        }
        cal.ext.x0 += beta[0];
        cal.ext.y0 += beta[1];
        cal.ext.z0 += beta[2];
        cal.ext.omega += beta[3];
        cal.ext.phi += beta[4];
        cal.ext.kappa += beta[5];
        cal.int.cc += beta[6];
        cal.int.xh += beta[7];
        cal.int.yh += beta[8];
        cal.added.k1 += beta[9];
        cal.added.k2 += beta[10];
        cal.added.k3 += beta[11];
        cal.added.p1 += beta[12];
        cal.added.p2 += beta[13];
        cal.added.scx += beta[14];
        cal.added.she += beta[15];
        if flags.interfflag {
            for c in 0..3 {
                cal.glass[c] += e1[c] * n_gl * beta[16];
            }
            for c in 0..3 {
                cal.glass[c] += e2[c] * n_gl * beta[17];
            }
        }
    }

    if !stop {
        let last_step = beta[..numbers].iter().fold(0.0f64, |m, b| m.max(b.abs()));
        return Err(CalibError::NotConverged {
            iterations: itnum,
            last_step,
        });
    }

    let mut xbeta = vec![0.0; n_obs];
    mat_vec(&mut xbeta, &x, &beta, n_obs, numbers, NPAR);
    let mut omega = 0.0;
    let resi: Vec<f64> = (0..n_obs)
        .map(|i| {
            let r = xbeta[i] - y[i];
            omega += r * p[i] * r;
            r
        })
        .collect();
    let mut sigmabeta = [0.0; NPAR + 1];
    sigmabeta[NPAR] = (omega / (n_obs - numbers) as f64).sqrt();
    for i in 0..numbers {
        sigmabeta[i] = sigmabeta[NPAR] * xpx[i * NPAR + i].sqrt();
    }
    cal.ext.update_rotation();
    Ok(OrientResult {
        cal,
        residuals: resi,
        used,
        sigmabeta,
        iterations: itnum,
    })
}
