//! Target-plate calibration of one camera from a calibration body and the detections on
//! its calibration image: liboptv's pipeline ([`calibrate_plate`]: sortgrid, then orient)
//! and a robust one ([`calibrate_plate_robust`]) that recovers from a start a few mm and
//! ~0.01 rad off, where liboptv's sortgrid mismatches points and its fit lands far away.
//!
//! Inputs: calibration body points (world mm), detections (pixels), a start calibration.

use super::orient::{orient_with, OrientOptions, OrientResult};
use super::sortgrid::{sortgrid, unused_target};
use super::CalibError;
use crate::camera::Calibration;
use crate::params::{ControlParams, OrientParams};
use crate::projection::point_to_pixel;
use crate::target::Target;
use crate::vec3::Vec3;

/// A calibrated camera with its matches and reprojection residuals.
#[derive(Debug, Clone, PartialEq)]
pub struct PlateResult {
    /// The adjustment (calibration, liboptv residuals, standard errors).
    pub orient: OrientResult,
    /// Detection matched to each calibration point (`pnr == i` when matched and used,
    /// `PT_UNUSED` otherwise), the input of the final [`orient`].
    pub matched: Vec<Target>,
    /// Calibration points matched by the final sortgrid but rejected as outliers (robust
    /// mode with [`RobustOptions::final_reject_k`] only): point index and the rejected
    /// detection's position (pixels).
    pub rejected: Vec<(usize, f64, f64)>,
    /// Matching rounds performed (1 for the liboptv pipeline).
    pub rounds: usize,
}

/// Reprojection residual of one used calibration point, pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelResidual {
    /// Calibration point index.
    pub point: usize,
    /// Detected position, pixels.
    pub x: f64,
    /// Detected position, pixels.
    pub y: f64,
    /// Projection minus detection, x, pixels.
    pub dx: f64,
    /// Projection minus detection, y, pixels.
    pub dy: f64,
}

impl PlateResult {
    /// Reprojection residuals of the used points with the final calibration, pixels.
    pub fn pixel_residuals(&self, cpar: &ControlParams, fix: &[Vec3]) -> Vec<PixelResidual> {
        self.orient
            .used
            .iter()
            .map(|&i| {
                let t = &self.matched[i];
                let (px, py) = point_to_pixel(fix[i], &self.orient.cal, cpar);
                PixelResidual {
                    point: i,
                    x: t.x,
                    y: t.y,
                    dx: px - t.x,
                    dy: py - t.y,
                }
            })
            .collect()
    }
}

/// Root mean square of the residual vector lengths, pixels (0 for none).
pub fn rms(res: &[PixelResidual]) -> f64 {
    if res.is_empty() {
        return 0.0;
    }
    (res.iter().map(|r| r.dx * r.dx + r.dy * r.dy).sum::<f64>() / res.len() as f64).sqrt()
}

/// liboptv's (PyPTV's) target-plate step: `sortgrid` with radius `eps` pixels around the
/// projections by `start`, then `orient` with `flags`. Equals optv's
/// `match_detection_to_ref` + `full_calibration` with the default `opts`.
pub fn calibrate_plate(
    start: &Calibration,
    cpar: &ControlParams,
    fix: &[Vec3],
    detections: &[Target],
    eps: f64,
    flags: &OrientParams,
    opts: &OrientOptions<'_>,
) -> Result<PlateResult, CalibError> {
    let matched = sortgrid(start, cpar, fix, detections, eps);
    let orient = orient_with(start, cpar, fix, &matched, flags, opts)?;
    Ok(PlateResult {
        orient,
        matched,
        rejected: Vec::new(),
        rounds: 1,
    })
}

/// Options of [`calibrate_plate_robust`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustOptions {
    /// Matching radius, pixels (sortgrid.par's radius).
    pub eps: f64,
    /// Search radius of the initial image-shift vote, in multiples of `eps`.
    pub search_factor: f64,
    /// Huber constant, in robust standard deviations.
    pub huber_k: f64,
    /// Outlier threshold, in robust standard deviations.
    pub reject_k: f64,
    /// Lower bound of the robust standard deviation, pixels (avoids rejecting good points
    /// when the fit is nearly perfect).
    pub min_sigma_px: f64,
    /// Maximum matching rounds.
    pub max_rounds: usize,
    /// Minimum number of inlier points.
    pub min_points: usize,
    /// Number of candidate image shifts tried (best vote peaks); each is recovered and
    /// polished, and among the results using the most points the lowest reprojection RMS
    /// is kept.
    pub hypotheses: usize,
    /// Largest acceptable reprojection RMS of the result, pixels; beyond it the robust
    /// pipeline reports [`CalibError::Unreliable`] instead of a calibration.
    pub max_rms_px: f64,
    /// Outlier rejection after the final fit: points whose reprojection residual exceeds
    /// this many robust standard deviations are dropped and the fit repeated. `None` keeps
    /// liboptv's final step unchanged (sortgrid + orient from the recovered orientation).
    pub final_reject_k: Option<f64>,
    /// [`OrientOptions::free_prior_weight`] of the final fits (1 = liboptv).
    pub free_prior_weight: f64,
}

impl Default for RobustOptions {
    fn default() -> Self {
        RobustOptions {
            eps: 20.0,
            search_factor: 25.0,
            huber_k: 1.345,
            reject_k: 3.0,
            min_sigma_px: 0.1,
            max_rounds: 10,
            min_points: 6,
            hypotheses: 4,
            max_rms_px: 5.0,
            final_reject_k: None,
            free_prior_weight: 1.0,
        }
    }
}

/// Projections (pixels) of the calibration points that fall within `margin` of the image.
fn projections(
    cal: &Calibration,
    cpar: &ControlParams,
    fix: &[Vec3],
    margin: f64,
) -> Vec<Option<(f64, f64)>> {
    let (w, h) = (cpar.imx as f64, cpar.imy as f64);
    fix.iter()
        .map(|&p| {
            let (x, y) = point_to_pixel(p, cal, cpar);
            (x.is_finite()
                && y.is_finite()
                && x > -margin
                && y > -margin
                && x < w + margin
                && y < h + margin)
                .then_some((x, y))
        })
        .collect()
}

/// Candidate image shifts (pixels) that bring many projections within `eps / 2` of a
/// detection: a vote over all projection-detection offsets shorter than `radius`; the `k`
/// best-scoring, mutually separated peaks, each refined by the mean of its offsets.
fn shift_votes(
    proj: &[Option<(f64, f64)>],
    det: &[Target],
    radius: f64,
    eps: f64,
    k: usize,
) -> Vec<(f64, f64)> {
    let cell = (eps / 2.0).max(1.0);
    let mut votes: std::collections::HashMap<(i64, i64), Vec<(f64, f64)>> = Default::default();
    for &(px, py) in proj.iter().flatten() {
        for d in det {
            let (dx, dy) = (d.x - px, d.y - py);
            if dx * dx + dy * dy < radius * radius {
                let key = ((dx / cell).floor() as i64, (dy / cell).floor() as i64);
                votes.entry(key).or_default().push((dx, dy));
            }
        }
    }
    // Score each cell with its 3x3 neighbourhood, so a peak on a cell border is not split.
    let score = |c: &(i64, i64)| -> usize {
        let mut s = 0;
        for a in -1..=1 {
            for b in -1..=1 {
                s += votes.get(&(c.0 + a, c.1 + b)).map_or(0, |v| v.len());
            }
        }
        s
    };
    let mut cells: Vec<((i64, i64), usize)> = votes.keys().map(|c| (*c, score(c))).collect();
    cells.sort_by_key(|&(c, sc)| (std::cmp::Reverse(sc), c.0.abs() + c.1.abs(), c));
    let mut peaks: Vec<(i64, i64)> = Vec::new();
    for (c, _) in cells {
        if peaks.len() >= k {
            break;
        }
        if peaks
            .iter()
            .all(|p| (p.0 - c.0).abs() > 2 || (p.1 - c.1).abs() > 2)
        {
            peaks.push(c);
        }
    }
    peaks
        .iter()
        .map(|best| {
            let mut n = 0.0;
            let (mut sx, mut sy) = (0.0, 0.0);
            for a in -1..=1 {
                for b in -1..=1 {
                    for &(dx, dy) in votes.get(&(best.0 + a, best.1 + b)).into_iter().flatten() {
                        sx += dx;
                        sy += dy;
                        n += 1.0;
                    }
                }
            }
            (sx / n, sy / n)
        })
        .collect()
}

/// Mutual nearest neighbours within `eps` (box and distance) between shifted projections
/// and detections: each detection serves at most one point.
fn mutual_matches(
    proj: &[Option<(f64, f64)>],
    shift: (f64, f64),
    det: &[Target],
    eps: f64,
) -> Vec<Target> {
    let nearest_det = |x: f64, y: f64| -> Option<usize> {
        let mut best = None;
        let mut dmin = eps;
        for (j, d) in det.iter().enumerate() {
            let dist = ((d.x - x).powi(2) + (d.y - y).powi(2)).sqrt();
            if dist < dmin {
                dmin = dist;
                best = Some(j);
            }
        }
        best
    };
    let shifted: Vec<Option<(f64, f64)>> = proj
        .iter()
        .map(|p| p.map(|(x, y)| (x + shift.0, y + shift.1)))
        .collect();
    let mut out = vec![unused_target(); proj.len()];
    for (i, p) in shifted.iter().enumerate() {
        let Some((x, y)) = *p else { continue };
        let Some(j) = nearest_det(x, y) else { continue };
        let d = &det[j];
        // Is point i also the nearest projection of detection j?
        let mut back = i;
        let mut dmin = f64::INFINITY;
        for (k, q) in shifted.iter().enumerate() {
            if let Some((qx, qy)) = *q {
                let dist = ((d.x - qx).powi(2) + (d.y - qy).powi(2)).sqrt();
                if dist < dmin {
                    dmin = dist;
                    back = k;
                }
            }
        }
        if back == i {
            out[i] = *d;
            out[i].pnr = i as i32;
        }
    }
    out
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Residual lengths (pixels) of the matched points under `cal`.
fn residual_lengths(
    cal: &Calibration,
    cpar: &ControlParams,
    fix: &[Vec3],
    m: &[Target],
) -> Vec<(usize, f64)> {
    m.iter()
        .enumerate()
        .filter(|(i, t)| t.pnr == *i as i32)
        .map(|(i, t)| {
            let (x, y) = point_to_pixel(fix[i], cal, cpar);
            (i, ((x - t.x).powi(2) + (y - t.y).powi(2)).sqrt())
        })
        .collect()
}

fn count(m: &[Target]) -> usize {
    m.iter()
        .enumerate()
        .filter(|(i, t)| t.pnr == *i as i32)
        .count()
}

/// Robust target-plate calibration. Each round: match detections to the projections by
/// the current calibration (mutual nearest neighbours within `eps`; in the first round
/// after an image-shift vote within `search_factor * eps`), fit the exterior orientation
/// by iteratively reweighted least squares (Huber), reject points beyond `reject_k` robust
/// standard deviations; repeat until the matched set no longer changes. The final fit is
/// liboptv's [`orient`] with `flags` on the inliers, so its standard errors are liboptv's.
///
/// Errors: fewer than `min_points` inliers, a degenerate configuration, or no convergence.
pub fn calibrate_plate_robust(
    start: &Calibration,
    cpar: &ControlParams,
    fix: &[Vec3],
    detections: &[Target],
    flags: &OrientParams,
    opts: &RobustOptions,
) -> Result<PlateResult, CalibError> {
    let ext_only = OrientParams {
        useflag: flags.useflag,
        ..OrientParams::default()
    };
    let radius = opts.search_factor * opts.eps;
    let proj = projections(start, cpar, fix, radius);
    let mut shifts = shift_votes(&proj, detections, radius, opts.eps, opts.hypotheses.max(1));
    if shifts.is_empty() {
        shifts.push((0.0, 0.0));
    }
    // Recover and polish from each candidate shift; among the results using the most
    // points (HYPOTHESIS_KEEP of the largest count), keep the lowest reprojection RMS.
    let mut results = Vec::new();
    let mut first_err = None;
    for shift in shifts {
        let r = recover(start, cpar, fix, detections, shift, &ext_only, opts)
            .and_then(|(cal, rounds)| polish(cal, rounds, cpar, fix, detections, flags, opts));
        match r {
            Ok(r) => {
                let rms = rms(&r.pixel_residuals(cpar, fix));
                results.push((r, rms));
            }
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    let most = results
        .iter()
        .map(|(r, _)| r.orient.used.len())
        .max()
        .unwrap_or(0);
    let (best, rms_px) = results
        .into_iter()
        .filter(|(r, _)| r.orient.used.len() as f64 >= HYPOTHESIS_KEEP * most as f64)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .ok_or_else(|| {
            first_err.unwrap_or(CalibError::TooFewPoints {
                got: 0,
                needed: opts.min_points,
            })
        })?;
    if rms_px > opts.max_rms_px {
        return Err(CalibError::Unreliable(format!(
            "the best match leaves an RMS residual of {rms_px:.2} px over {} points (limit \
             {} px): the start orientation is probably too far off",
            best.orient.used.len(),
            opts.max_rms_px
        )));
    }
    Ok(best)
}

/// Fraction of the largest used-point count a hypothesis needs to compete on RMS (1: only
/// the hypotheses with the most points; fewer points easily mean a lower RMS).
const HYPOTHESIS_KEEP: f64 = 1.0;

/// The robust rounds from one candidate image shift (see [`calibrate_plate_robust`]).
fn recover(
    start: &Calibration,
    cpar: &ControlParams,
    fix: &[Vec3],
    detections: &[Target],
    shift: (f64, f64),
    ext_only: &OrientParams,
    opts: &RobustOptions,
) -> Result<(Calibration, usize), CalibError> {
    let mut cal = *start;
    let proj = projections(&cal, cpar, fix, opts.search_factor * opts.eps);
    let mut matched = mutual_matches(&proj, shift, detections, opts.eps);
    let mut rounds = 0;
    loop {
        rounds += 1;
        if count(&matched) < opts.min_points {
            return Err(CalibError::TooFewPoints {
                got: count(&matched),
                needed: opts.min_points,
            });
        }
        // IRLS with Huber weights on the residual length (pixels).
        let mut w = vec![1.0; fix.len()];
        for _ in 0..4 {
            let r = orient_with(
                &cal,
                cpar,
                fix,
                &matched,
                ext_only,
                &OrientOptions {
                    weights: Some(&w),
                    ..OrientOptions::default()
                },
            )?;
            cal = r.cal;
            let res = residual_lengths(&cal, cpar, fix, &matched);
            let sigma = (1.4826 * median(res.iter().map(|r| r.1).collect())).max(opts.min_sigma_px);
            for &(i, e) in &res {
                w[i] = if e <= opts.huber_k * sigma {
                    1.0
                } else {
                    opts.huber_k * sigma / e
                };
            }
        }
        let res = residual_lengths(&cal, cpar, fix, &matched);
        let sigma = (1.4826 * median(res.iter().map(|r| r.1).collect())).max(opts.min_sigma_px);
        // Re-match with the refined calibration, then drop outliers.
        let proj = projections(&cal, cpar, fix, opts.eps);
        let mut next = mutual_matches(&proj, (0.0, 0.0), detections, opts.eps);
        for (i, e) in residual_lengths(&cal, cpar, fix, &next) {
            if e > opts.reject_k * sigma {
                next[i] = unused_target();
            }
        }
        let same = next
            .iter()
            .zip(&matched)
            .all(|(a, b)| a.pnr == b.pnr && a.x == b.x && a.y == b.y);
        matched = next;
        if same || rounds >= opts.max_rounds {
            break;
        }
    }
    Ok((cal, rounds))
}

/// liboptv's sortgrid + orient from the recovered orientation, re-matched until stable,
/// then the optional outlier rejection.
fn polish(
    cal: Calibration,
    rounds: usize,
    cpar: &ControlParams,
    fix: &[Vec3],
    detections: &[Target],
    flags: &OrientParams,
    opts: &RobustOptions,
) -> Result<PlateResult, CalibError> {
    // Polish: liboptv's sortgrid + orient from the recovered orientation, so that the
    // result equals liboptv's from a good start (where re-matching changes nothing).
    let mut matched = sortgrid(&cal, cpar, fix, detections, opts.eps);
    if count(&matched) < opts.min_points {
        return Err(CalibError::TooFewPoints {
            got: count(&matched),
            needed: opts.min_points,
        });
    }
    let final_opts = OrientOptions {
        free_prior_weight: opts.free_prior_weight,
        ..OrientOptions::default()
    };
    let mut orient = orient_with(&cal, cpar, fix, &matched, flags, &final_opts)?;
    // Iterate sortgrid with the refined orientation until the matches settle.
    for _ in 1..opts.max_rounds {
        let next = sortgrid(&orient.cal, cpar, fix, detections, opts.eps);
        if next == matched {
            break;
        }
        matched = next;
        orient = orient_with(&cal, cpar, fix, &matched, flags, &final_opts)?;
    }
    let polished: Vec<(usize, f64, f64)> = (0..fix.len())
        .filter(|&i| matched[i].pnr == i as i32)
        .map(|i| (i, matched[i].x, matched[i].y))
        .collect();
    if let Some(k) = opts.final_reject_k {
        for _ in 0..opts.max_rounds {
            let res = residual_lengths(&orient.cal, cpar, fix, &matched);
            let sigma = (1.4826 * median(res.iter().map(|r| r.1).collect())).max(opts.min_sigma_px);
            let out: Vec<usize> = res
                .iter()
                .filter(|r| r.1 > k * sigma)
                .map(|r| r.0)
                .collect();
            if out.is_empty() {
                break;
            }
            for i in out {
                matched[i] = unused_target();
            }
            if count(&matched) < opts.min_points {
                return Err(CalibError::TooFewPoints {
                    got: count(&matched),
                    needed: opts.min_points,
                });
            }
            orient = orient_with(&orient.cal, cpar, fix, &matched, flags, &final_opts)?;
        }
    }
    let rejected = polished
        .into_iter()
        .filter(|&(i, _, _)| matched[i].pnr != i as i32)
        .collect();
    Ok(PlateResult {
        orient,
        matched,
        rejected,
        rounds,
    })
}
