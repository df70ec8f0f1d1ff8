//! liboptv's `raw_orient`: a first exterior orientation from a few (normally 4) manually
//! identified calibration points, distortion ignored.

use super::lsq::{ata, atl, mat_vec, matinv};
use super::orient::num_deriv_exterior;
use super::CalibError;
use crate::camera::{AddedPar, Calibration};
use crate::params::ControlParams;
use crate::projection::img_coord;
use crate::transforms::pixel_to_metric;
use crate::vec3::Vec3;

/// Maximum number of iterations of [`raw_orient`].
pub const RAW_NUM_ITER: usize = 20;
/// Convergence threshold on every exterior update (mm and rad mixed, as liboptv).
pub const RAW_CONVERGENCE: f64 = 0.1;
/// Finite-difference steps of raw_orient: position (mm) and angle (rad).
const RAW_DPOS: f64 = 1e-4;
const RAW_DANG: f64 = 1e-4;

/// Result of [`raw_orient`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawOrient {
    /// The calibration as liboptv leaves it: distortion reset to none (`0 0 0 0 0 1 0`),
    /// exterior updated; when not converged the rotation matrix is stale, as in liboptv.
    pub cal: Calibration,
    /// Whether every update of the last iteration was <= [`RAW_CONVERGENCE`].
    pub converged: bool,
    /// Iterations performed.
    pub iterations: usize,
}

/// liboptv's `raw_orient`: adjusts the exterior orientation of `cal` so that the world
/// points `fix` (mm) project onto the pixel positions `pix` (same order, no `pnr` check).
///
/// liboptv's fixed arrays allow at most 5 points; more are accepted here (same algorithm).
/// Errors: fewer than 3 points, or a singular system.
pub fn raw_orient(
    cal: &Calibration,
    cpar: &ControlParams,
    fix: &[Vec3],
    pix: &[(f64, f64)],
) -> Result<RawOrient, CalibError> {
    let n_pts = fix.len().min(pix.len());
    if n_pts < 3 {
        return Err(CalibError::TooFewPoints {
            got: n_pts,
            needed: 3,
        });
    }
    let mut cal = *cal;
    cal.added = AddedPar::default();
    let n = 2 * n_pts;
    let mut x = vec![0.0; n * 6];
    let mut y = vec![0.0; n];
    let mut itnum = 0;
    let mut stop = false;
    while !stop && itnum < RAW_NUM_ITER {
        itnum += 1;
        for i in 0..n_pts {
            let (xc, yc) = pixel_to_metric(pix[i].0, pix[i].1, cpar);
            cal.ext.update_rotation();
            let (xp, yp) = img_coord(fix[i], &cal, &cpar.mm);
            let (dx, dy) = num_deriv_exterior(&mut cal, cpar, RAW_DPOS, RAW_DANG, fix[i]);
            x[2 * i * 6..2 * i * 6 + 6].copy_from_slice(&dx);
            x[(2 * i + 1) * 6..(2 * i + 1) * 6 + 6].copy_from_slice(&dy);
            y[2 * i] = xc - xp;
            y[2 * i + 1] = yc - yp;
        }
        let mut xpx = [0.0; 36];
        ata(&x, &mut xpx, n, 6, 6);
        matinv(&mut xpx, 6, 6);
        let mut xpy = [0.0; 6];
        atl(&mut xpy, &x, &y, n, 6, 6);
        let mut beta = [0.0; 6];
        mat_vec(&mut beta, &xpx, &xpy, 6, 6, 6);
        if beta.iter().any(|b| !b.is_finite()) {
            return Err(CalibError::Degenerate(
                "raw orientation: the points do not determine the camera pose".into(),
            ));
        }
        stop = beta.iter().all(|b| b.abs() <= RAW_CONVERGENCE);
        cal.ext.x0 += beta[0];
        cal.ext.y0 += beta[1];
        cal.ext.z0 += beta[2];
        cal.ext.omega += beta[3];
        cal.ext.phi += beta[4];
        cal.ext.kappa += beta[5];
    }
    if stop {
        cal.ext.update_rotation();
    }
    Ok(RawOrient {
        cal,
        converged: stop,
        iterations: itnum,
    })
}
