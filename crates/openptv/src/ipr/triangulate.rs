//! Candidate particles from 2D peaks: epipolar search over a camera subset, a one-to-one
//! pruning of the matches.
//!
//! For a subset `(c0, c1, c2, ...)` of the cameras: the ray of each peak of `c0` (through the
//! window, [`ray_tracing`]) is sampled between the volume's depth limits and projected into
//! `c1` as a polyline (pixels); the peaks of `c1` within `tol_px` of it are looked up in a
//! uniform grid. Each pair is intersected ([`skew_midpoint`]); the point is projected into
//! the remaining cameras, where the nearest peak within `tol_px` must exist. The match is
//! triangulated from all its peaks with [`point_position`] and kept when the mean skew
//! distance is within `tol_mm`. Cost: linear in the peaks times the peaks per epipolar band.

use rayon::prelude::*;

use super::peaks::Peak;
use crate::camera::Calibration;
use crate::epipolar::depth_limits;
use crate::multimedia::{move_along_ray, ray_tracing, Ray};
use crate::params::{ControlParams, VolumeParams};
use crate::projection::point_to_pixel;
use crate::reconstruction::{point_position, skew_midpoint};
use crate::transforms::pixel_to_flat;
use crate::vec3::Vec3;

/// Tolerance of the undistortion in pixel-to-flat conversions (sensor mm), as liboptv's
/// callers.
const FLAT_TOL_MM: f64 = 1e-5;
/// Grid cell of the 2D peak index, pixels.
const CELL_PX: f64 = 4.0;
/// Segments of the projected epipolar polyline (refraction bends the epipolar line).
const EPI_SEGMENTS: usize = 4;

/// A candidate particle: its position and the peaks it was built from.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// Triangulated position, world mm.
    pub pos: Vec3,
    /// Per camera: the index of the peak used, `None` outside the subset.
    pub peaks: Vec<Option<usize>>,
    /// Mean skew distance of the rays, mm.
    pub err: f64,
}

/// A uniform grid of peak indices over one image.
#[derive(Debug)]
pub struct PeakGrid {
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
}

impl PeakGrid {
    /// Buckets `peaks` of a `width x height` image.
    pub fn new(peaks: &[Peak], width: usize, height: usize) -> Self {
        let nx = (width as f64 / CELL_PX).ceil().max(1.0) as usize;
        let ny = (height as f64 / CELL_PX).ceil().max(1.0) as usize;
        let mut cells = vec![Vec::new(); nx * ny];
        for (i, p) in peaks.iter().enumerate() {
            if let Some(c) = Self::cell(nx, ny, p.x, p.y) {
                cells[c].push(i as u32);
            }
        }
        PeakGrid { nx, ny, cells }
    }

    fn cell(nx: usize, ny: usize, x: f64, y: f64) -> Option<usize> {
        let (cx, cy) = ((x / CELL_PX).floor(), (y / CELL_PX).floor());
        if cx < 0.0 || cy < 0.0 || cx >= nx as f64 || cy >= ny as f64 {
            return None;
        }
        Some(cy as usize * nx + cx as usize)
    }

    /// Calls `f` with each peak index in cells meeting the box `[x0, x1] x [y0, y1]`.
    fn visit(&self, x0: f64, x1: f64, y0: f64, y1: f64, mut f: impl FnMut(usize)) {
        let cx0 = (x0 / CELL_PX).floor().max(0.0);
        let cy0 = (y0 / CELL_PX).floor().max(0.0);
        let cx1 = (x1 / CELL_PX).floor().min(self.nx as f64 - 1.0);
        let cy1 = (y1 / CELL_PX).floor().min(self.ny as f64 - 1.0);
        if !(cx0 <= cx1 && cy0 <= cy1) {
            return;
        }
        for cy in cy0 as usize..=cy1 as usize {
            for cx in cx0 as usize..=cx1 as usize {
                for &i in &self.cells[cy * self.nx + cx] {
                    f(i as usize);
                }
            }
        }
    }

    /// The peak nearest to `(x, y)` within `tol` pixels.
    pub fn nearest(&self, peaks: &[Peak], x: f64, y: f64, tol: f64) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        self.visit(x - tol, x + tol, y - tol, y + tol, |i| {
            let d = (peaks[i].x - x).hypot(peaks[i].y - y);
            if d <= tol && best.is_none_or(|(bi, bd)| d < bd || (d == bd && i < bi)) {
                best = Some((i, d));
            }
        });
        best
    }
}

fn seg_dist(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.0 - a.0 - t * dx).hypot(p.1 - a.1 - t * dy)
}

/// What the search reads, per camera.
#[derive(Debug)]
pub struct CameraPeaks<'a> {
    /// The peaks (pixels).
    pub peaks: &'a [Peak],
    /// Their grid.
    pub grid: &'a PeakGrid,
    /// Their flat positions (sensor mm).
    pub flat: Vec<(f64, f64)>,
    /// Their rays.
    pub rays: Vec<Ray>,
}

impl<'a> CameraPeaks<'a> {
    /// Flat positions and rays of `peaks` in a camera.
    pub fn new(
        peaks: &'a [Peak],
        grid: &'a PeakGrid,
        cal: &Calibration,
        cpar: &ControlParams,
    ) -> Self {
        let flat: Vec<(f64, f64)> = peaks
            .par_iter()
            .map(|p| pixel_to_flat(p.x, p.y, cpar, cal, FLAT_TOL_MM))
            .collect();
        let rays = flat
            .par_iter()
            .map(|&(x, y)| ray_tracing(x, y, cal, &cpar.mm))
            .collect();
        CameraPeaks {
            peaks,
            grid,
            flat,
            rays,
        }
    }
}

/// All matches over the camera `subset` (at least 2 cameras; the first two are the
/// epipolar pair), before pruning. `cams[k]` must be given for every camera of the subset.
#[allow(clippy::too_many_arguments)]
pub fn matches(
    cams: &[Option<CameraPeaks>],
    subset: &[usize],
    cals: &[Calibration],
    cpar: &ControlParams,
    vpar: &VolumeParams,
    tol_px: f64,
    tol_mm: f64,
) -> Vec<Candidate> {
    let n = cals.len();
    if subset.len() < 2 {
        return Vec::new();
    }
    let (c0, c1) = (subset[0], subset[1]);
    let (Some(p0), Some(p1)) = (&cams[c0], &cams[c1]) else {
        return Vec::new();
    };
    let depth_margin = 0.0;
    (0..p0.peaks.len())
        .into_par_iter()
        .flat_map_iter(|i0| {
            let ray = p0.rays[i0];
            let (zmin, zmax) = depth_limits(ray.vertex[0], vpar);
            let poly: Vec<(f64, f64)> = (0..=EPI_SEGMENTS)
                .map(|s| {
                    let z = zmin + (zmax - zmin) * s as f64 / EPI_SEGMENTS as f64;
                    point_to_pixel(move_along_ray(z, ray.vertex, ray.dir), &cals[c1], cpar)
                })
                .collect();
            let mut cand1: Vec<usize> = Vec::new();
            for w in poly.windows(2) {
                let (a, b) = (w[0], w[1]);
                p1.grid.visit(
                    a.0.min(b.0) - tol_px,
                    a.0.max(b.0) + tol_px,
                    a.1.min(b.1) - tol_px,
                    a.1.max(b.1) + tol_px,
                    |i| {
                        let q = &p1.peaks[i];
                        if seg_dist((q.x, q.y), a, b) <= tol_px {
                            cand1.push(i);
                        }
                    },
                );
            }
            cand1.sort_unstable();
            cand1.dedup();
            let mut out = Vec::new();
            'pairs: for i1 in cand1 {
                let r1 = p1.rays[i1];
                let Some((mid, dist)) = skew_midpoint(ray.vertex, ray.dir, r1.vertex, r1.dir)
                else {
                    continue;
                };
                let (lo, hi) = depth_limits(mid[0], vpar);
                if dist > 2.0 * tol_mm || mid[2] < lo - depth_margin || mid[2] > hi + depth_margin {
                    continue;
                }
                let mut idx = vec![None; n];
                idx[c0] = Some(i0);
                idx[c1] = Some(i1);
                for &c in &subset[2..] {
                    let Some(pc) = &cams[c] else { continue 'pairs };
                    let (u, v) = point_to_pixel(mid, &cals[c], cpar);
                    match pc.grid.nearest(pc.peaks, u, v, tol_px) {
                        Some((k, _)) => idx[c] = Some(k),
                        None => continue 'pairs,
                    }
                }
                let flat: Vec<Option<(f64, f64)>> = (0..n)
                    .map(|c| idx[c].and_then(|k| cams[c].as_ref().map(|pc| pc.flat[k])))
                    .collect();
                let Some((pos, err)) = point_position(&flat, cals, &cpar.mm) else {
                    continue;
                };
                if err <= tol_mm {
                    out.push(Candidate {
                        pos,
                        peaks: idx,
                        err,
                    });
                }
            }
            out
        })
        .collect()
}

/// One-to-one pruning: every 2D peak is used by at most one accepted candidate. Each
/// candidate scores one point per peak for which it has the smallest error among the
/// candidates using that peak; candidates are taken by more cameras, then higher score,
/// then smaller error (then input order), greedily.
pub fn prune(cands: Vec<Candidate>, peaks_per_cam: &[usize]) -> Vec<Candidate> {
    let n = peaks_per_cam.len();
    let mut best: Vec<Vec<f64>> = peaks_per_cam.iter().map(|&m| vec![f64::MAX; m]).collect();
    for c in &cands {
        for (b, p) in best.iter_mut().zip(&c.peaks) {
            if let Some(i) = *p {
                b[i] = b[i].min(c.err);
            }
        }
    }
    let mut order: Vec<(usize, usize, usize)> = cands
        .iter()
        .enumerate()
        .map(|(ci, c)| {
            let cams = c.peaks.iter().filter(|p| p.is_some()).count();
            let score = (0..n)
                .filter(|&k| c.peaks[k].is_some_and(|i| best[k][i] == c.err))
                .count();
            (cams, score, ci)
        })
        .collect();
    order.sort_by(|a, b| {
        b.0.cmp(&a.0)
            .then(b.1.cmp(&a.1))
            .then(cands[a.2].err.total_cmp(&cands[b.2].err))
            .then(a.2.cmp(&b.2))
    });
    let mut used: Vec<Vec<bool>> = peaks_per_cam.iter().map(|&m| vec![false; m]).collect();
    let mut keep = vec![false; cands.len()];
    for &(_, _, ci) in &order {
        let c = &cands[ci];
        if (0..n).any(|k| c.peaks[k].is_some_and(|i| used[k][i])) {
            continue;
        }
        for (u, p) in used.iter_mut().zip(&c.peaks) {
            if let Some(i) = *p {
                u[i] = true;
            }
        }
        keep[ci] = true;
    }
    cands
        .into_iter()
        .zip(keep)
        .filter_map(|(c, k)| k.then_some(c))
        .collect()
}
