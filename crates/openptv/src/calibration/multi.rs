//! Calibration from more than one plate image, and from particles.
//!
//! * [`calibrate_multi_plane`]: one camera, several positions of the calibration plate
//!   (PyPTV's multi-plane calibration, `multi_planes.par`): liboptv's sortgrid per plane,
//!   then one liboptv [`orient`] over all planes' points, optionally re-matched with the
//!   refined orientation until the matches settle. Depth variation between planes lets
//!   `cc`, `xh`, `yh` be solved together with the pose.
//! * [`shake`]: "orientation with particles": each camera in turn is re-oriented with
//!   liboptv's [`orient`] against the 3D positions that the *other* cameras triangulate for
//!   the particles it sees (Gauss-Seidel over the cameras, repeated).

use super::orient::{orient, orient_with, OrientOptions, OrientResult};
use super::plate::PlateResult;
use super::sortgrid::sortgrid;
use super::CalibError;
use crate::camera::Calibration;
use crate::params::{ControlParams, OrientParams};
use crate::reconstruction::point_position;
use crate::target::{Target, CORRES_NONE};
use crate::transforms::pixel_to_flat;
use crate::vec3::Vec3;

/// One plate position: calibration body points (world mm) and the detections (pixels) on
/// that plate's image.
#[derive(Debug, Clone, Copy)]
pub struct Plane<'a> {
    /// Calibration body points, world mm.
    pub fix: &'a [Vec3],
    /// Detections on this plate's image, pixels.
    pub detections: &'a [Target],
}

/// Result of [`calibrate_multi_plane`].
#[derive(Debug, Clone, PartialEq)]
pub struct MultiPlaneResult {
    /// The fit over the concatenated points (indices into [`MultiPlaneResult::fix`]).
    pub plate: PlateResult,
    /// All planes' points, concatenated in plane order, world mm.
    pub fix: Vec<Vec3>,
    /// Plane of each concatenated point.
    pub plane: Vec<usize>,
}

/// Multi-plane calibration of one camera (see the module doc); `opts` as for
/// [`orient_with`] (the default is liboptv's orient). With `max_rounds > 1` the planes
/// are re-matched with the refined orientation until no match changes (at most
/// `max_rounds` fits); `max_rounds <= 1` is PyPTV's stacking of the planes' sortgrid
/// matches.
pub fn calibrate_multi_plane(
    start: &Calibration,
    cpar: &ControlParams,
    planes: &[Plane<'_>],
    eps: f64,
    flags: &OrientParams,
    opts: &OrientOptions<'_>,
    max_rounds: usize,
) -> Result<MultiPlaneResult, CalibError> {
    let mut fix = Vec::new();
    let mut plane = Vec::new();
    for (k, p) in planes.iter().enumerate() {
        fix.extend_from_slice(p.fix);
        plane.extend(std::iter::repeat_n(k, p.fix.len()));
    }
    let match_all = |cal: &Calibration| -> Vec<Target> {
        let mut out = Vec::with_capacity(fix.len());
        for p in planes {
            let base = out.len() as i32;
            out.extend(
                sortgrid(cal, cpar, p.fix, p.detections, eps)
                    .into_iter()
                    .map(|mut t| {
                        if t.pnr >= 0 {
                            t.pnr += base;
                        }
                        t
                    }),
            );
        }
        out
    };
    let mut matched = match_all(start);
    let mut result = orient_with(start, cpar, &fix, &matched, flags, opts)?;
    let mut rounds = 1;
    while rounds < max_rounds {
        let next = match_all(&result.cal);
        if next == matched {
            break;
        }
        matched = next;
        result = orient_with(&result.cal, cpar, &fix, &matched, flags, opts)?;
        rounds += 1;
    }
    Ok(MultiPlaneResult {
        plate: PlateResult {
            orient: result,
            matched,
            rejected: Vec::new(),
            rounds,
        },
        fix,
        plane,
    })
}

/// Result of [`shake`].
#[derive(Debug, Clone, PartialEq)]
pub struct ShakeResult {
    /// Refined calibrations, one per camera.
    pub cals: Vec<Calibration>,
    /// The last orientation of each camera.
    pub last: Vec<OrientResult>,
    /// Rounds over all cameras performed.
    pub rounds: usize,
    /// Largest camera position change of the last round, mm.
    pub last_change_mm: f64,
}

/// Orientation with particles. `obs[p][cam]` is particle `p`'s target in camera `cam`
/// (pixels) or `None`. Each round re-orients every camera listed in `refine` (in order)
/// with `flags` from the particles it sees that at least two other cameras see too,
/// triangulated by those other cameras with the current calibrations. The cameras not in
/// `refine` (at least two) stay fixed and anchor the frame and scale: refining all cameras
/// from particles alone has no fixed frame, and PyPTV's version (each camera against
/// points it helped triangulate) drifts. Stops when no camera moves more than `tol_mm`, or
/// after `max_rounds`.
pub fn shake(
    cals: &[Calibration],
    cpar: &ControlParams,
    obs: &[Vec<Option<(f64, f64)>>],
    flags: &OrientParams,
    refine: &[usize],
    max_rounds: usize,
    tol_mm: f64,
) -> Result<ShakeResult, CalibError> {
    let n = cals.len();
    let fixed = (0..n).filter(|c| !refine.contains(c)).count();
    if fixed < 2 || refine.iter().any(|&c| c >= n) {
        return Err(CalibError::Degenerate(format!(
            "orientation with particles needs at least 2 fixed reference cameras and valid \
             camera indices ({n} cameras, refining {refine:?})"
        )));
    }
    let mut cals = cals.to_vec();
    let mut last = Vec::new();
    let mut rounds = 0;
    let mut change = f64::INFINITY;
    // Flat-coordinate tolerance of liboptv's correspondences stage.
    const FLAT_TOL: f64 = 1e-5;
    while rounds < max_rounds && change > tol_mm {
        rounds += 1;
        change = 0.0;
        last.clear();
        for &cam in refine {
            let mut fix = Vec::new();
            let mut pix = Vec::new();
            for o in obs {
                let Some(Some((x, y))) = o.get(cam).copied() else {
                    continue;
                };
                let flat: Vec<Option<(f64, f64)>> = (0..n)
                    .map(|c| {
                        if c == cam {
                            return None;
                        }
                        o.get(c)
                            .copied()
                            .flatten()
                            .map(|(u, v)| pixel_to_flat(u, v, cpar, &cals[c], FLAT_TOL))
                    })
                    .collect();
                if flat.iter().flatten().count() < 2 {
                    continue;
                }
                let Some((p, _)) = point_position(&flat, &cals, &cpar.mm) else {
                    continue;
                };
                pix.push(Target {
                    pnr: fix.len() as i32,
                    x,
                    y,
                    n: 0,
                    nx: 0,
                    ny: 0,
                    sumg: 0,
                    tnr: CORRES_NONE,
                });
                fix.push(p);
            }
            let r = orient(&cals[cam], cpar, &fix, &pix, flags)?;
            let (a, b) = (r.cal.ext.position(), cals[cam].ext.position());
            let d = (0..3).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max);
            change = change.max(d);
            cals[cam] = r.cal;
            last.push(r);
        }
    }
    Ok(ShakeResult {
        cals,
        last,
        rounds,
        last_change_mm: change,
    })
}
