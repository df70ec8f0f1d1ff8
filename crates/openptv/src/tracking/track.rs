//! liboptv's `trackcorr_c_loop` / `trackcorr_c_finish` (forward) and `trackback_c`
//! (backward), on the in-memory frame ring.

use crate::error::{Error, Result};
use crate::projection::{
    point_to_pixel, point_to_pixel_fast, point_to_pixel_fast_lanes_with, FAST_PX_BOUND,
};
use crate::reconstruction::point_position;
use crate::transforms::{dist_to_flat, pixel_to_metric};
use crate::vec3::{norm, sub, Vec3};

use super::candidates::{
    angle_acc, candsearch_in_pix_guarded, candsearch_in_pix_inner, candsearch_in_pix_rest,
    candsearch_in_pix_rest_guarded, candsearch_in_pix_used, motion_ok, pos3d_in_bounds,
    quader_corners, quader_from_corners, rank_candidates, search_volume_center_moving, sort_links,
    window, FoundPix, Guard, Nearest, Quader, ADD_PART, MAX_CAMS, MAX_CANDS, PT_UNUSED, TR_UNUSED,
};
use super::frame::{FrameData, Ring, Slot, NEXT_NONE, PREV_NONE};
use super::reach::{within, ParticleGrid, REACH_MARGIN_MM};
use super::{StepStats, TrackSummary, Tracker, TR_BUFSPACE};

/// Per camera a projected position (pixels) and its error bound (pixels per coordinate:
/// 0 for an exact projection or a target position, [`FAST_PX_BOUND`] for a fast one).
#[derive(Clone, Copy)]
pub(super) struct Proj {
    pub(super) p: [[f64; 2]; MAX_CAMS],
    pub(super) err: [f64; MAX_CAMS],
}

impl std::ops::Index<usize> for Proj {
    type Output = [f64; 2];
    fn index(&self, cam: usize) -> &[f64; 2] {
        &self.p[cam]
    }
}

/// Candidates of one search, sorted by camera count (liboptv's `foundpix` list without the
/// terminator).
#[derive(Clone, Copy)]
pub(super) struct Cands {
    items: [FoundPix; MAX_CAMS * MAX_CANDS],
    n: usize,
}

impl Cands {
    pub(super) fn as_slice(&self) -> &[FoundPix] {
        &self.items[..self.n]
    }
}

/// A diagonal corner pair `(k, 7 - k)` of the velocity box in one camera: `k` and the
/// pair's fast projections (pixels), `None` where the fast projection refuses.
type FastPair = (usize, [Option<(f64, f64)>; 2]);

/// The corners other than the diagonal pair `(k, 7 - k)`, ascending.
fn other_corners(k: usize) -> [usize; 6] {
    let mut out = [0; 6];
    for (o, i) in out.iter_mut().zip((0..8).filter(|&i| i != k && i != 7 - k)) {
        *o = i;
    }
    out
}

/// A created-particle proposal: liboptv's `assess_new_position` output.
pub(super) struct NewPos {
    pub(super) quali: usize,
    flat: [Option<(f64, f64)>; MAX_CAMS],
    pub(super) philf: [i32; MAX_CAMS],
}

impl Tracker<'_> {
    pub(super) fn ncams(&self) -> usize {
        self.cpar.num_cams.min(MAX_CAMS)
    }

    /// Projections of `x` in every camera: fast ones (with their bound) where available
    /// and enabled, else exact.
    pub(super) fn project(&self, x: Vec3) -> Proj {
        let mut out = Proj {
            p: [[0.0; 2]; MAX_CAMS],
            err: [0.0; MAX_CAMS],
        };
        let nc = self.ncams();
        let mut fast4 = [None; MAX_CAMS];
        if self.options.fast_projection && nc == MAX_CAMS {
            let cals = [&self.cals[0], &self.cals[1], &self.cals[2], &self.cals[3]];
            let g = &self.glass;
            fast4 = point_to_pixel_fast_lanes_with(
                [x; MAX_CAMS],
                cals,
                [&g[0], &g[1], &g[2], &g[3]],
                self.cpar,
            );
        }
        for (cam, cal) in self.cals.iter().enumerate().take(nc) {
            let fast = if !self.options.fast_projection {
                None
            } else if nc == MAX_CAMS {
                fast4[cam]
            } else {
                point_to_pixel_fast(x, cal, self.cpar)
            };
            let ((u, v), e) = match fast {
                Some(uv) => (uv, FAST_PX_BOUND),
                None => (point_to_pixel(x, cal, self.cpar), 0.0),
            };
            out.p[cam] = [u, v];
            out.err[cam] = e;
        }
        out
    }

    /// [`Self::project`] of every point of `xs` into `out` (same length): the same values,
    /// with the fast projections of two points (8 lanes) computed in one batch
    /// ([`point_to_pixel_fast_lanes`]' lanes are independent).
    pub(super) fn project_many(&self, xs: &[Vec3], out: &mut [Proj]) {
        if !(self.options.fast_projection && self.ncams() == MAX_CAMS) {
            for (x, o) in xs.iter().zip(out.iter_mut()) {
                *o = self.project(*x);
            }
            return;
        }
        let mut pairs = xs.chunks_exact(2);
        let mut outs = out.chunks_exact_mut(2);
        for (x, o) in (&mut pairs).zip(&mut outs) {
            let pos: [Vec3; 2 * MAX_CAMS] = std::array::from_fn(|l| x[l / MAX_CAMS]);
            let cals: [&crate::camera::Calibration; 2 * MAX_CAMS] =
                std::array::from_fn(|l| &self.cals[l % MAX_CAMS]);
            let gc = std::array::from_fn(|l| &self.glass[l % MAX_CAMS]);
            let pf = point_to_pixel_fast_lanes_with(pos, cals, gc, self.cpar);
            for (i, oi) in o.iter_mut().enumerate() {
                for cam in 0..MAX_CAMS {
                    let ((u, v), e) = match pf[i * MAX_CAMS + cam] {
                        Some(uv) => (uv, FAST_PX_BOUND),
                        None => (point_to_pixel(x[i], &self.cals[cam], self.cpar), 0.0),
                    };
                    oi.p[cam] = [u, v];
                    oi.err[cam] = e;
                }
            }
        }
        for (x, o) in pairs.remainder().iter().zip(outs.into_remainder()) {
            *o = self.project(*x);
        }
    }

    /// The exact projection of `x` in `cam` given a possibly fast one.
    fn exact(&self, x: Vec3, cam: usize, pr: &Proj) -> [f64; 2] {
        if pr.err[cam] == 0.0 {
            pr.p[cam]
        } else {
            let (u, v) = point_to_pixel(x, &self.cals[cam], self.cpar);
            [u, v]
        }
    }

    /// Index `k` of the diagonal corner pair `(k, 7 - k)` of the velocity box that the
    /// inner searches of camera `cam` use ([`Tracker::pairs`], chosen once by
    /// [`pair_choice`]). The choice does not affect correctness (see
    /// [`candsearch_in_pix_guarded`] and [`candsearch_in_pix_inner`]), only how often the
    /// inner search decides.
    #[inline]
    fn pair_of(&self, cam: usize) -> usize {
        self.pairs.get(cam).copied().unwrap_or(0) & 3
    }

    /// The fast projections (pixels, `None` where the fast path refuses) of every camera's
    /// corner pair ([`Self::pair_of`]) for [`Self::fast_cam_search`], all 8 in
    /// one lane batch ([`point_to_pixel_fast_lanes`], whose lanes are independent: each is
    /// exactly the 2-lane call's result). `None` unless the fast path runs the inner search
    /// in all 4 cameras (then each camera projects its own pair).
    fn batched_pairs(&self, corners: &[Vec3; 8], frm: &Slot) -> Option<[FastPair; MAX_CAMS]> {
        let all = self.options.fast_projection
            && self.options.fast_search
            && self.ncams() == MAX_CAMS
            && (0..MAX_CAMS).all(|cam| frm.sorted.get(cam).copied().unwrap_or(false));
        if !all {
            return None;
        }
        let ks: [usize; MAX_CAMS] = std::array::from_fn(|cam| self.pair_of(cam));
        let pos: [Vec3; 2 * MAX_CAMS] =
            std::array::from_fn(|l| corners[if l % 2 == 0 { ks[l / 2] } else { 7 - ks[l / 2] }]);
        let cals: [&crate::camera::Calibration; 2 * MAX_CAMS] =
            std::array::from_fn(|l| &self.cals[l / 2]);
        let gc = std::array::from_fn(|l| &self.glass[l / 2]);
        let pf = point_to_pixel_fast_lanes_with(pos, cals, gc, self.cpar);
        Some(std::array::from_fn(|cam| {
            (ks[cam], [pf[2 * cam], pf[2 * cam + 1]])
        }))
    }

    /// The fast projections of all 8 corners in `cam` given those of the pair `(k, 7 - k)`
    /// (`pair`): the other 6 in one lane batch; `None` where one refuses. Each value is
    /// the one of the 8-lane batch (the lanes are independent).
    fn all_corners_from_pair(
        &self,
        cam: usize,
        corners: &[Vec3; 8],
        k: usize,
        pair: [(f64, f64); 2],
    ) -> Option<[(f64, f64); 8]> {
        let others = other_corners(k);
        let pf = point_to_pixel_fast_lanes_with(
            others.map(|i| corners[i]),
            [&self.cals[cam]; 6],
            [&self.glass[cam]; 6],
            self.cpar,
        );
        let mut pc = [(0.0, 0.0); 8];
        pc[k] = pair[0];
        pc[7 - k] = pair[1];
        for (&i, p) in others.iter().zip(pf) {
            pc[i] = p?;
        }
        Some(pc)
    }

    /// One camera's candidates (their particles, `tnr`, [`TR_UNUSED`] for an empty slot)
    /// from fast projections of the box corners, or `None` when a
    /// decision is within the projections' error bounds (see
    /// [`candsearch_in_pix_guarded`]). `c` / `ec`: window centre and its error; `p` / `ep`:
    /// the projected centre and its error; `pair`: the chosen corner pair's fast
    /// projections when already computed ([`Self::batched_pairs`]).
    #[allow(clippy::too_many_arguments)]
    fn fast_cam_search(
        &self,
        cam: usize,
        corners: &[Vec3; 8],
        (p, ep): ([f64; 2], f64),
        (c, ec): ([f64; 2], f64),
        pair: Option<FastPair>,
        frm: &Slot,
        rec: &mut Recorder,
    ) -> Option<[i32; MAX_CANDS]> {
        let cal = &self.cals[cam];
        let targets = &frm.targets[cam];
        let g = Guard::new(ec, ep, FAST_PX_BOUND);
        let mut known = None;
        if self.options.fast_search {
            let (k, [a, b]) = match pair {
                Some(pr) => pr,
                None => {
                    let k = self.pair_of(cam);
                    let pf = point_to_pixel_fast_lanes_with(
                        [corners[k], corners[7 - k]],
                        [cal; 2],
                        [&self.glass[cam]; 2],
                        self.cpar,
                    );
                    (k, pf)
                }
            };
            let pair = [a?, b?];
            known = Some((k, pair));
            let q_in = quader_from_corners(pair, p, self.cpar);
            let used = &frm.used[cam];
            if let Some(r) =
                candsearch_in_pix_guarded(targets, used, c[0], c[1], &q_in, self.cpar, &g, true)
            {
                rec.used(cam, c, &q_in, g.edge, reach_of(&r, g.dist), self.cpar);
                return Some(r.tnr);
            }
        }
        let pc = match known {
            // The pair's projections are reused: the other 6 corners only.
            Some((k, pair)) => self.all_corners_from_pair(cam, corners, k, pair)?,
            None => {
                let pf = point_to_pixel_fast_lanes_with(
                    *corners,
                    [cal; 8],
                    [&self.glass[cam]; 8],
                    self.cpar,
                );
                let mut pc = [(0.0, 0.0); 8];
                for (k, p) in pf.iter().enumerate() {
                    pc[k] = (*p)?;
                }
                pc
            }
        };
        let q = quader_from_corners(pc, p, self.cpar);
        let r = candsearch_in_pix_guarded(
            targets,
            &frm.used[cam],
            c[0],
            c[1],
            &q,
            self.cpar,
            &g,
            false,
        )?;
        rec.used(cam, c, &q, g.edge, reach_of(&r, g.dist), self.cpar);
        Some(r.tnr)
    }

    /// liboptv's `sorted_candidates_in_volume`: `proj` = projections of `center`,
    /// `search` = the window centres (usually the same).
    pub(super) fn sorted_candidates(
        &self,
        center: Vec3,
        proj: &Proj,
        search: &Proj,
        frm: &Slot,
        rec: &mut Recorder,
    ) -> Cands {
        let nc = self.ncams();
        let corners = quader_corners(center, self.tpar);
        let mut tnr = [[TR_UNUSED; MAX_CANDS]; MAX_CAMS];
        let pairs = self.batched_pairs(&corners, frm);
        for (cam, cal) in self.cals.iter().enumerate().take(nc) {
            let targets = &frm.targets[cam];
            let sorted = frm.sorted.get(cam).copied().unwrap_or(false);
            let mut found = None;
            if self.options.fast_projection && sorted {
                found = self.fast_cam_search(
                    cam,
                    &corners,
                    (proj[cam], proj.err[cam]),
                    (search[cam], search.err[cam]),
                    pairs.map(|p| p[cam]),
                    frm,
                    rec,
                );
            }
            if let Some(t) = found {
                tnr[cam] = t;
                continue;
            }
            if self.options.fast_projection && sorted {
                stats::fallback();
            }
            // Exact centres (recomputed only when they came from a fast projection).
            let pc = self.exact(center, cam, proj);
            let c = if search.err[cam] == 0.0 {
                search[cam]
            } else {
                self.exact(center, cam, search)
            };
            if self.options.fast_search && sorted {
                // Exact projections of the camera's diagonal corner pair (the choice does
                // not affect correctness, see candsearch_in_pix_inner).
                let k = self.pair_of(cam);
                let pair = [
                    point_to_pixel(corners[k], cal, self.cpar),
                    point_to_pixel(corners[7 - k], cal, self.cpar),
                ];
                let q_in = quader_from_corners(pair, pc, self.cpar);
                if let Some(p) =
                    candsearch_in_pix_inner(targets, &frm.used[cam], c[0], c[1], &q_in, self.cpar)
                {
                    rec.used(cam, c, &q_in, 0.0, reach(&p, targets, c, 0.0), self.cpar);
                    found = Some(p);
                }
            }
            let p = match found {
                Some(p) => p,
                None => {
                    let q = quader_from_corners(
                        corners.iter().map(|x| point_to_pixel(*x, cal, self.cpar)),
                        pc,
                        self.cpar,
                    );
                    let p =
                        candsearch_in_pix_used(targets, &frm.used[cam], c[0], c[1], &q, self.cpar)
                            .0;
                    rec.used(cam, c, &q, 0.0, reach(&p, targets, c, 0.0), self.cpar);
                    p
                }
            };
            Self::fill(&mut tnr, cam, p, targets);
        }
        let (items, n) = rank_candidates(&tnr, nc);
        Cands { items, n }
    }

    /// Camera `cam`'s particles (`tnr`, [`TR_UNUSED`] for an empty slot) of its search
    /// result `p` (target indices), for [`rank_candidates`].
    fn fill(
        tnr: &mut [[i32; MAX_CANDS]; MAX_CAMS],
        cam: usize,
        p: [i32; MAX_CANDS],
        targets: &[crate::target::Target],
    ) {
        for (slot, &ix) in tnr[cam].iter_mut().zip(&p) {
            *slot = if ix == PT_UNUSED {
                TR_UNUSED
            } else {
                targets[ix as usize].tnr
            };
        }
    }

    /// liboptv's `assess_new_position`: nearest unused target within ±3 px of the
    /// projection of `pos` in every camera, converted to flat mm.
    /// `proj` = `point_to_pixel(pos)` per camera (possibly fast, with its bound).
    ///
    /// Every caller uses the result only when `quali >= 2`; with `fast_search` the
    /// cameras left are not searched once they cannot bring `quali` to 2 (then `quali` is
    /// below 2 whatever they hold, and stays so after later creations, which only turn
    /// unused targets into used ones), and the other fields are incomplete.
    pub(super) fn assess_new_position(
        &self,
        pos: Vec3,
        proj: &Proj,
        frm: &Slot,
        rec: &mut Recorder,
    ) -> NewPos {
        let nc = self.ncams();
        let q = Quader {
            left: ADD_PART,
            right: ADD_PART,
            up: ADD_PART,
            down: ADD_PART,
        };
        let mut out = NewPos {
            quali: 0,
            flat: [None; MAX_CAMS],
            philf: [PT_UNUSED; MAX_CAMS],
        };
        for (cam, cal) in self.cals.iter().enumerate().take(nc) {
            if self.options.fast_search && out.quali + (nc - cam) < 2 {
                break;
            }
            let targets = &frm.targets[cam];
            let sorted = frm.sorted.get(cam).copied().unwrap_or(false);
            let mut found = None;
            if proj.err[cam] > 0.0 && sorted {
                let [u, v] = proj[cam];
                let g = Guard::new(proj.err[cam], 0.0, 0.0);
                let unused = &frm.unused[cam];
                found = candsearch_in_pix_rest_guarded(targets, unused, u, v, &q, self.cpar, &g);
                if found.is_none() {
                    stats::fallback();
                }
            }
            let ix = match found {
                Some(ix) => ix,
                None => {
                    let c = self.exact(pos, cam, proj);
                    candsearch_in_pix_rest(targets, c[0], c[1], &q, self.cpar)
                }
            };
            rec.rest(cam, ix);
            out.philf[cam] = ix;
            if ix != PT_UNUSED {
                let t = &frm.targets[cam][ix as usize];
                let (xm, ym) = pixel_to_metric(t.x, t.y, self.cpar);
                out.flat[cam] = Some(dist_to_flat(xm, ym, cal, self.flatten_tol()));
                out.quali += 1;
            }
        }
        out
    }

    pub(super) fn triangulate(&self, np: &NewPos) -> Vec3 {
        point_position(&np.flat[..self.ncams()], self.cals, &self.cpar.mm)
            .map_or([f64::NAN; 3], |(p, _)| p)
    }

    /// `(dl/lmax + acc/dacc + angle/dangle) / quali`, liboptv's link cost (double; stored
    /// as f32 by [`super::frame::PathInfo::register`]).
    #[inline]
    pub(super) fn cost(&self, dl: f64, acc: f64, angle: f64, quali: f64) -> f64 {
        (dl / self.volume.lmax + acc / self.tpar.dacc + angle / self.tpar.dangle) / quali
    }
}

/// Per-thread counters of the tracker's searches that fell back to exact projections (for
/// tests and diagnostics).
pub mod stats {
    use std::cell::Cell;

    thread_local! {
        static FALLBACKS: Cell<u64> = const { Cell::new(0) };
    }

    #[inline]
    pub(crate) fn fallback() {
        FALLBACKS.with(|c| c.set(c.get() + 1));
    }

    /// Searches (one camera each) of this thread that fell back since the last [`reset`].
    pub fn get() -> u64 {
        FALLBACKS.with(Cell::get)
    }

    /// Zeroes this thread's counter.
    pub fn reset() {
        FALLBACKS.with(|c| c.set(0));
    }
}

/// A cheap pinhole projection (no refraction, no distortion), pixels: the reference of
/// [`pinhole_corners`].
#[cfg(test)]
fn pinhole(
    x: Vec3,
    cal: &crate::camera::Calibration,
    cpar: &crate::params::ControlParams,
) -> (f64, f64) {
    let dm = &cal.ext.dm;
    let d = sub(x, cal.ext.position());
    let deno = dm[0][2] * d[0] + dm[1][2] * d[1] + dm[2][2] * d[2];
    let xm = -cal.int.cc * (dm[0][0] * d[0] + dm[1][0] * d[1] + dm[2][0] * d[2]) / deno;
    let ym = -cal.int.cc * (dm[0][1] * d[0] + dm[1][1] * d[1] + dm[2][1] * d[2]) / deno;
    crate::transforms::metric_to_pixel(xm, ym, cpar)
}

/// [`pinhole`] of the 8 corners of a velocity box (`corners` as [`quader_corners`] gives
/// them), cheaper: the linear forms of the corners from those of corner 0 plus the box
/// edges, and one division per corner. Equal to [`pinhole`] up to rounding (only for the
/// choice of corners, which does not affect results).
fn pinhole_corners(
    corners: &[Vec3; 8],
    cal: &crate::camera::Calibration,
    cpar: &crate::params::ControlParams,
) -> [(f64, f64); 8] {
    let dm = &cal.ext.dm;
    let form = |d: Vec3| -> Vec3 {
        std::array::from_fn(|r| dm[0][r] * d[0] + dm[1][r] * d[1] + dm[2][r] * d[2])
    };
    let f0 = form(sub(corners[0], cal.ext.position()));
    // Corner 1, 2, 4 differ from corner 0 in x, y, z only.
    let edge = [1, 2, 4].map(|k| form(sub(corners[k], corners[0])));
    let sx = -cal.int.cc / cpar.pix_x;
    let sy = cal.int.cc / cpar.pix_y;
    let (hx, hy) = (cpar.imx as f64 / 2.0, cpar.imy as f64 / 2.0);
    std::array::from_fn(|k| {
        let mut f = f0;
        for (d, e) in edge.iter().enumerate() {
            if k & (1 << d) != 0 {
                f = [f[0] + e[0], f[1] + e[1], f[2] + e[2]];
            }
        }
        let r = 1.0 / f[2];
        let v = hy + sy * f[1] * r;
        let v = match cpar.chfield {
            crate::params::Chfield::Frame | crate::params::Chfield::Other(_) => v,
            crate::params::Chfield::Odd => (v - 1.0) / 2.0,
            crate::params::Chfield::Even => v / 2.0,
        };
        (hx + sx * f[0] * r, v)
    })
}

/// Per camera, the index `k` of the diagonal corner pair `(k, 7 - k)` of the velocity box
/// whose projections span the largest window around the projected box centre (a cheap
/// pinhole projection, pixels) most often over a grid of box centres in the volume: the
/// pair the inner searches use
/// ([`Tracker::pairs`]). Chosen once: which pair spans the largest window depends mostly on
/// the camera's orientation, and the choice never affects results (every pair spans a
/// rectangle inside the full window), only how often the inner search decides. On
/// test_cavity (10000-10004, forward) the inner search decided 27693 of 29420 searches
/// with the pair chosen per search at its own centre (the former way), and never fewer
/// than 27665 with the fixed choices tried (all cameras on pair 1; [0, 3, 2, 1],
/// [0, 3, 2, 3], [0, 3, 0, 1], [3, 0, 1, 2]; this vote's [0, 1, 0, 3] was not counted): a
/// fixed choice costs ~0.1 % more full searches and saves the per-search choice (~3 % of
/// the forward's one-thread samples).
pub(crate) fn pair_choice(
    cpar: &crate::params::ControlParams,
    cals: &[crate::camera::Calibration],
    tpar: &crate::params::TrackParams,
    volume: &super::TrackVolume,
) -> [usize; MAX_CAMS] {
    // A 5 x 5 x 5 grid over the volume (a non-finite range: its 0).
    let at = |r: [f64; 2], i: usize| {
        let v = r[0] + (r[1] - r[0]) * (i as f64 + 0.5) / 5.0;
        if v.is_finite() {
            v
        } else {
            0.0
        }
    };
    std::array::from_fn(|cam| {
        let Some(cal) = cals.get(cam) else {
            return 0;
        };
        let mut votes = [0usize; 4];
        for i in 0..125 {
            let x = [
                at(volume.x, i % 5),
                at(volume.y, i / 5 % 5),
                at(volume.z, i / 25),
            ];
            let ph = pinhole_corners(&quader_corners(x, tpar), cal, cpar);
            let (u, v) = pinhole_corners(&[x; 8], cal, cpar)[0];
            let mut best = (f64::NEG_INFINITY, 0);
            for k in 0..4 {
                let q = quader_from_corners([ph[k], ph[7 - k]], [u, v], cpar);
                let [x0, x1, y0, y1] = window(u, v, &q, cpar);
                let e = (u - x0).min(x1 - u).min(v - y0).min(y1 - v);
                if e > best.0 {
                    best = (e, k);
                }
            }
            votes[best.1] += 1;
        }
        // The most votes, the lowest k on a tie.
        (0..4).rev().max_by_key(|&k| votes[k]).unwrap_or(0)
    })
}

pub(super) fn dist(a: Vec3, b: Vec3) -> f64 {
    norm(sub(a, b))
}

/// Reads frame `f` (or an absent frame) into `buf[3]`: liboptv's `fb_read_frame_at_end`.
/// `frames[i]` is frame `first + i` (`first` passed in: a frame already handed to `done`
/// may have been taken). `take`: move the frame's targets into the ring (for a frame that
/// [`write_from_start`] replaces later) instead of copying them.
pub(super) fn read_at_end(
    tr: &Tracker,
    ring: &mut Ring,
    (frames, first): (&mut [FrameData], i32),
    f: i32,
    links: bool,
    take: bool,
) {
    let compat = !tr.options.fix_empty_frames;
    let dims = (tr.cpar.imx, tr.cpar.imy);
    let slot = ring.buf_mut(TR_BUFSPACE - 1);
    match usize::try_from(f - first)
        .ok()
        .and_then(|i| frames.get_mut(i))
    {
        Some(d) if take => slot.load_taking(d, links, compat, dims),
        Some(d) => slot.load(d, links, compat, dims),
        // liboptv: the file does not exist -> read fails like an empty rt_is.
        None => slot.load(&FrameData::default(), links, compat, dims),
    }
}

/// Stores `buf[0]` as frame `f` (liboptv's `fb_write_frame_from_start`), which is then
/// final: the tracker never changes it again (nor reads it). Calls `done` with it.
pub(super) fn write_from_start(
    ring: &Ring,
    (frames, first): (&mut [FrameData], i32),
    f: i32,
    done: &mut dyn FnMut(&mut FrameData),
) {
    if let Some(d) = usize::try_from(f - first)
        .ok()
        .and_then(|i| frames.get_mut(i))
    {
        *d = ring.buf(0).store(f);
        done(d);
    }
}

pub(super) fn check_frames(tr: &Tracker, frames: &[FrameData]) -> Result<()> {
    if frames.is_empty() {
        return Err(Error::invalid(
            "tracking frames",
            "at least one frame is needed",
        ));
    }
    if tr.cpar.num_cams > MAX_CAMS || tr.cals.len() < tr.cpar.num_cams {
        return Err(Error::invalid(
            "tracking input",
            format!(
                "tracking supports 1..={MAX_CAMS} cameras with one calibration each \
             (got {} cameras, {} calibrations)",
                tr.cpar.num_cams,
                tr.cals.len()
            ),
        ));
    }
    for (i, f) in frames.iter().enumerate() {
        if f.frame != frames[0].frame + i as i32 {
            return Err(Error::invalid(
                "tracking input",
                format!(
                    "frames must be consecutive: expected frame {}, found {}",
                    frames[0].frame + i as i32,
                    f.frame
                ),
            ));
        }
        if f.targets.len() < tr.cpar.num_cams && !(f.unreadable || f.particles.is_empty()) {
            return Err(Error::invalid(
                "tracking input",
                format!(
                    "frame {}: targets of {} cameras, expected {}",
                    f.frame,
                    f.targets.len(),
                    tr.cpar.num_cams
                ),
            ));
        }
        for p in &f.particles {
            for cam in 0..tr.cpar.num_cams {
                let ix = p.corres[cam];
                if ix < -1 || (ix >= 0 && ix as usize >= f.targets[cam].len()) {
                    return Err(Error::invalid(
                        "tracking input",
                        format!(
                            "frame {}: a particle refers to target {ix} of camera {}, which has \
                         {} targets",
                            f.frame,
                            cam + 1,
                            f.targets[cam].len()
                        ),
                    ));
                }
            }
        }
        for (cam, ts) in f.targets.iter().enumerate() {
            for t in ts {
                // liboptv never reads the targets of an unreadable frame (they may be stale);
                // with the fix they are used and must refer to this frame's particles.
                let checked = !f.unreadable || tr.options.fix_empty_frames;
                if t.tnr < -1 || (checked && t.tnr >= f.particles.len() as i32) {
                    return Err(Error::invalid(
                        "tracking input",
                        format!(
                            "frame {}, camera {}: target {} refers to particle {} of {}",
                            f.frame,
                            cam + 1,
                            t.pnr,
                            t.tnr,
                            f.particles.len()
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Forward tracking over `frames` (consecutive, `first..=last`), optv's
/// `Tracker.full_forward()`: every frame is rewritten in place with its links (`prev`,
/// `next`), the particles the tracker created (prio 2) and the updated target `tnr`s.
pub fn track_forward(tr: &Tracker, frames: &mut [FrameData]) -> Result<TrackSummary> {
    track_forward_with(tr, frames, &mut |_| {})
}

/// [`track_forward`], calling `done` with every frame as soon as it is final (in frame
/// order; each frame once): its content is then what the result files hold, so that it
/// can be written while the tracker works on the later frames. The tracker does not read
/// a frame after handing it to `done`, which may take its content (`std::mem::take`; the
/// frame then holds what `done` left).
pub fn track_forward_with(
    tr: &Tracker,
    frames: &mut [FrameData],
    done: &mut dyn FnMut(&mut FrameData),
) -> Result<TrackSummary> {
    check_frames(tr, frames)?;
    let first = frames[0].frame;
    let last = first + frames.len() as i32 - 1;
    let mut ring = Ring::new(TR_BUFSPACE, tr.cpar.num_cams);
    for step in first..first + TR_BUFSPACE as i32 - 1 {
        read_at_end(tr, &mut ring, (frames, first), step, false, true);
        ring.next();
    }
    ring.prev();
    let mut summary = TrackSummary {
        steps: Vec::new(),
        npart: 0,
        nlinks: 0,
        range: last - first,
    };
    for step in first..last {
        let st = forward_step(tr, &mut ring, step);
        summary.npart += st.curr as i64;
        summary.nlinks += st.links as i64;
        summary.steps.push(st);
        ring.next();
        write_from_start(&ring, (frames, first), step, done);
        if step < last - 2 {
            read_at_end(tr, &mut ring, (frames, first), step + 3, false, true);
        } else if tr.options.fix_stale_lookahead {
            let s = ring.buf_mut(TR_BUFSPACE - 1);
            s.num_parts = 0;
            s.targets.iter_mut().for_each(Vec::clear);
            s.refresh_sorted(tr.cpar.imx, tr.cpar.imy);
        }
    }
    ring.next();
    write_from_start(&ring, (frames, first), last, done);
    Ok(summary)
}

/// Takes the 4 slots out of the ring (for split borrows); [`put_back`] restores them.
pub(super) fn take4(ring: &mut Ring) -> [Slot; 4] {
    std::array::from_fn(|k| {
        let i = ring.idx(k);
        std::mem::replace(&mut ring.slots[i], Slot::placeholder())
    })
}

pub(super) fn put_back(ring: &mut Ring, slots: [Slot; 4]) {
    for (k, s) in slots.into_iter().enumerate() {
        let i = ring.idx(k);
        ring.slots[i] = s;
    }
}

/// What one particle's work read from `buf[2]` / `buf[3]` (the frames that earlier
/// particles' creations change), to decide whether its speculative result still holds
/// after those changes: a creation turns unused targets into used ones and adds a particle.
#[derive(Default)]
pub(crate) struct Recorder {
    on: bool,
    frame: u8,
    /// Searches among used targets (frame, camera, window grown by the centre/corner
    /// error, window centre, reach): a target that becomes used changes the result only if
    /// it lies in the window and no farther from the centre than `reach` (the 4th
    /// candidate's distance plus twice the distance error, or infinite with fewer than 4
    /// candidates; liboptv's insertion chain keeps the same 4 when every added distance is
    /// larger than the final 4th, ties included).
    used: Vec<UsedSearch>,
    /// Searches for the nearest unused target (frame, camera, the target found): a target
    /// that becomes used changes the result only if it is the one found.
    rest: Vec<(u8, u8, i32)>,
    /// `buf[3]` searches skipped because no reachable particle lay within the radius
    /// (centre, radius incl. margin): a particle created within it changes that.
    skipped: Vec<(Vec3, f64)>,
}

/// A recorded search among used targets: frame, camera, grown window `[x0, x1, y0, y1]`,
/// window centre, reach (pixels).
type UsedSearch = (u8, u8, [f64; 4], [f64; 2], f64);

/// The reach (pixels) of a used-target search result `p` around the window centre `c` for
/// [`Recorder`]: the distance of the 4th candidate plus `2 dist_err` and a margin, or
/// infinite with fewer than 4.
fn reach(
    p: &[i32; MAX_CANDS],
    targets: &[crate::target::Target],
    c: [f64; 2],
    dist_err: f64,
) -> f64 {
    match usize::try_from(p[MAX_CANDS - 1])
        .ok()
        .and_then(|i| targets.get(i))
    {
        Some(t) => {
            let d = ((c[0] - t.x) * (c[0] - t.x) + (c[1] - t.y) * (c[1] - t.y)).sqrt();
            d + 2.0 * dist_err + 1e-6
        }
        None => f64::INFINITY,
    }
}

/// [`reach`] of a guarded search's result from its 4th target's squared distance (the
/// same value: the search computed it with the same expression).
fn reach_of(r: &Nearest, dist_err: f64) -> f64 {
    if r.d2_4.is_finite() {
        r.d2_4.sqrt() + 2.0 * dist_err + 1e-6
    } else {
        f64::INFINITY
    }
}

impl Recorder {
    pub(super) fn off() -> Self {
        Recorder::default()
    }

    /// Records a search among used targets: centre `c`, quader `q` (window grown by `m`
    /// pixels on every side: a window from fast projections then contains the exact one),
    /// `reach` from [`reach`].
    #[inline]
    fn used(
        &mut self,
        cam: usize,
        c: [f64; 2],
        q: &Quader,
        m: f64,
        reach: f64,
        cpar: &crate::params::ControlParams,
    ) {
        if self.on {
            let [x0, x1, y0, y1] = super::candidates::window(c[0], c[1], q, cpar);
            self.used.push((
                self.frame,
                cam as u8,
                [x0 - m, x1 + m, y0 - m, y1 + m],
                c,
                reach,
            ));
        }
    }

    /// Records a search for the nearest unused target that found `ix` (or `PT_UNUSED`).
    #[inline]
    fn rest(&mut self, cam: usize, ix: i32) {
        if self.on && ix != PT_UNUSED {
            self.rest.push((self.frame, cam as u8, ix));
        }
    }

    /// Records a skipped `buf[3]` search: no reachable particle within `lim` of `c`.
    #[inline]
    fn skipped(&mut self, c: Vec3, lim: f64) {
        if self.on {
            self.skipped.push((c, lim));
        }
    }

    /// Whether target `ix` of `frame`/`cam`, at `(x, y)`, turning from unused to used can
    /// change a recorded search.
    fn hits(&self, frame: u8, cam: usize, ix: i32, x: f64, y: f64) -> bool {
        let cam8 = cam as u8;
        self.used
            .iter()
            .any(|&(f, c, [x0, x1, y0, y1], ctr, reach)| {
                f == frame
                    && c == cam8
                    && x >= x0
                    && x <= x1
                    && y >= y0
                    && y <= y1
                    && ((ctr[0] - x) * (ctr[0] - x) + (ctr[1] - y) * (ctr[1] - y)).sqrt() <= reach
            })
            || self
                .rest
                .iter()
                .any(|&(f, c, j)| f == frame && c == cam8 && j == ix)
    }

    /// Whether a particle created in `buf[3]` at `p` can change a skipped search.
    fn hits3(&self, p: &Vec3) -> bool {
        self.skipped
            .iter()
            .any(|(c, lim)| within(p, c, *lim + REACH_MARGIN_MM))
    }
}

/// The frames a particle's work reads: `buf[2]`, `buf[3]`; either read-only (speculative:
/// any particle creation aborts) or mutable (sequential, liboptv's order).
trait Ahead {
    fn b2(&self) -> &Slot;
    fn b3(&self) -> &Slot;
    /// The positions a search in `buf[3]` can reach ([`ParticleGrid::of_slot`], kept up to
    /// date with the additions); `None`: no skipping by reach.
    fn near3(&self) -> Option<&ParticleGrid>;
    /// `add_particle` into `buf[k]` (k = 2, 3); false: not allowed here.
    fn add(&mut self, k: u8, pos: Vec3, philf: &[i32; MAX_CAMS], nc: usize) -> bool;
}

struct ReadOnly<'a>(&'a Slot, &'a Slot, Option<&'a ParticleGrid>);

impl Ahead for ReadOnly<'_> {
    fn b2(&self) -> &Slot {
        self.0
    }
    fn b3(&self) -> &Slot {
        self.1
    }
    fn near3(&self) -> Option<&ParticleGrid> {
        self.2
    }
    fn add(&mut self, _: u8, _: Vec3, _: &[i32; MAX_CAMS], _: usize) -> bool {
        false
    }
}

/// Mutable frames plus what the additions changed: the targets whose `tnr` they set
/// (frame 2 or 3, camera, index, position) and the particles created in `buf[3]`.
struct Writable<'a> {
    b2: &'a mut Slot,
    b3: &'a mut Slot,
    near3: Option<&'a mut ParticleGrid>,
    dirty: Vec<(u8, usize, i32, f64, f64)>,
    added3: Vec<Vec3>,
}

impl Ahead for Writable<'_> {
    fn b2(&self) -> &Slot {
        self.b2
    }
    fn b3(&self) -> &Slot {
        self.b3
    }
    fn near3(&self) -> Option<&ParticleGrid> {
        self.near3.as_deref()
    }
    fn add(&mut self, k: u8, pos: Vec3, philf: &[i32; MAX_CAMS], nc: usize) -> bool {
        let slot = if k == 2 { &mut *self.b2 } else { &mut *self.b3 };
        for (cam, &ix) in philf.iter().enumerate().take(nc) {
            if let Some(t) = usize::try_from(ix)
                .ok()
                .and_then(|i| slot.targets[cam].get(i))
            {
                self.dirty.push((k, cam, ix, t.x, t.y));
            }
        }
        slot.add_particle(pos, philf, nc);
        if k == 3 {
            // The new particle's row (and any stale row it replaces: the old position
            // stays in the grid, a superset) is reachable through its targets.
            if let Some(g) = self.near3.as_deref_mut() {
                g.insert(pos);
            }
            self.added3.push(pos);
        }
        true
    }
}

/// The part of a `buf[1]` particle the work needs.
#[derive(Clone, Copy)]
struct Curr {
    x: Vec3,
    prev: i32,
    corres: [i32; MAX_CAMS],
}

/// Result of one particle's work: its link candidates and the number of particles it
/// created; `None` when a read-only run reached a particle creation.
struct Work {
    /// Fitness (f32, as registered) and candidate.
    links: Vec<(f32, i32)>,
    added: i32,
}

/// The body of liboptv's h loop for one particle of `buf[1]`.
fn particle_work<A: Ahead>(
    tr: &Tracker,
    b0: &Slot,
    b1_targets: &[Vec<crate::target::Target>],
    c: Curr,
    ahead: &mut A,
    rec: &mut Recorder,
) -> Option<Work> {
    let tpar = tr.tpar;
    let nc = tr.ncams();
    let mut added = 0;
    let mut links: Vec<(f32, i32)> = Vec::new();
    let mut best: Option<f32> = None;
    let x1 = c.x;
    let has_prev = c.prev >= 0;
    let x0 = if has_prev {
        b0.x(c.prev)
    } else {
        [f64::NAN; 3]
    };
    let x2 = if has_prev {
        search_volume_center_moving(x0, x1)
    } else {
        x1
    };
    let proj2 = tr.project(x2);
    let mut v1 = proj2;
    if !has_prev {
        for cam in 0..nc {
            let ix = c.corres[cam];
            if ix != -1 {
                if let Some(t) = b1_targets[cam].get(ix as usize) {
                    v1.p[cam] = [t.x, t.y];
                    v1.err[cam] = 0.0;
                }
            }
        }
    }
    rec.frame = 2;
    let w = tr.sorted_candidates(x2, &proj2, &v1, ahead.b2(), rec);
    if w.n == 0 {
        return Some(Work { links, added });
    }
    // The second predictions of all candidates and their projections (in batches; each
    // candidate's work below needs them, and nothing there changes `buf[2]` positions).
    let mut x5s = [[0.0; 3]; MAX_CAMS * MAX_CANDS];
    for (wm, x5) in w.as_slice().iter().zip(x5s.iter_mut()) {
        let x3 = ahead.b2().x(wm.ftnr);
        *x5 = if has_prev {
            [
                0.5 * (5.0 * x3[0] - 4.0 * x1[0] + x0[0]),
                0.5 * (5.0 * x3[1] - 4.0 * x1[1] + x0[1]),
                0.5 * (5.0 * x3[2] - 4.0 * x1[2] + x0[2]),
            ]
        } else {
            search_volume_center_moving(x1, x3)
        };
    }
    let mut proj5s = [proj2; MAX_CAMS * MAX_CANDS];
    tr.project_many(&x5s[..w.n], &mut proj5s[..w.n]);
    for (i, wm) in w.as_slice().iter().enumerate() {
        let x3 = ahead.b2().x(wm.ftnr);
        let (x5, proj5) = (x5s[i], proj5s[i]);
        rec.frame = 3;
        // `angle_acc(x1, x2, x3)` and `dist(x1, x3)`, computed once for `wm` when first
        // needed (the same values at every use).
        let (a013, d13) = (std::cell::OnceCell::new(), std::cell::OnceCell::new());
        let a013 = || *a013.get_or_init(|| angle_acc(x1, x2, x3));
        let d13 = || *d13.get_or_init(|| dist(x1, x3));
        // Only the cheapest link of a particle matters (liboptv keeps `decis[0]` after a
        // stable sort; an equal later one loses). The 4-frame links through `wm` cost at
        // least `lower` (every term of the cost rounded monotonically, the unknown ones
        // >= 0, `quali <= ncams + freq`); when that cannot beat the best so far, the
        // search in `buf[3]` is skipped. Nothing else depends on it: `links` is already
        // non-empty, and particle creation below does not use it.
        let skip = best.is_some_and(|b| {
            let d13 = d13() / 2.0;
            let (mut a0, mut g0) = (0.0, 0.0);
            if has_prev {
                let (angle0, acc0) = a013();
                (a0, g0) = (acc0 / 2.0, angle0 / 2.0);
            }
            let q = (nc as i32 + wm.freq) as f64;
            let lower = tr.cost(d13, a0, g0, q);
            (lower as f32) >= b
        });
        // A link through `buf[3]` needs `acc = (acc0 + |x4 - x5|) / 2 < dacc` (without a
        // predecessor `acc = |x4 - x5|`): when no particle the search can return (x4)
        // lies that near x5, the search cannot give a link and is skipped.
        let skip = skip
            || ahead.near3().is_some_and(|g| {
                let r = if has_prev {
                    2.0 * tpar.dacc - a013().1
                } else {
                    tpar.dacc
                };
                let far = !g.any_within(x5, r);
                if far {
                    rec.skipped(x5, r + REACH_MARGIN_MM);
                }
                far
            });
        let wn = if skip {
            Cands {
                items: [FoundPix::default(); MAX_CAMS * MAX_CANDS],
                n: 0,
            }
        } else {
            tr.sorted_candidates(x5, &proj5, &proj5, ahead.b3(), rec)
        };
        for wk in wn.as_slice() {
            let x4 = ahead.b3().x(wk.ftnr);
            if pos3d_in_bounds(sub(x4, x3), tpar) {
                let (angle1, acc1) = angle_acc(x3, x4, x5);
                let (angle0, acc0) = if has_prev { a013() } else { (angle1, acc1) };
                let acc = (acc0 + acc1) / 2.0;
                let angle = (angle0 + angle1) / 2.0;
                let quali = wk.freq + wm.freq;
                if motion_ok(angle, acc, tpar) {
                    let dl = (d13() + dist(x4, x3)) / 2.0;
                    push(
                        &mut links,
                        &mut best,
                        (tr.cost(dl, acc, angle, quali as f64), wm.ftnr),
                    );
                }
            }
        }
        let np = tr.assess_new_position(x5, &proj5, ahead.b3(), rec);
        if np.quali >= 2 {
            let x4 = tr.triangulate(&np);
            let in_volume = tr.volume.contains(x4, tr.volume.y);
            if in_volume && pos3d_in_bounds(sub(x3, x4), tpar) {
                let (angle, acc) = angle_acc(x3, x4, x5);
                if motion_ok(angle, acc, tpar) {
                    let dl = (d13() + dist(x4, x3)) / 2.0;
                    let q = (np.quali as i32 + wm.freq) as f64;
                    push(&mut links, &mut best, (tr.cost(dl, acc, angle, q), wm.ftnr));
                    if tpar.add {
                        if !ahead.add(3, x4, &np.philf, nc) {
                            return None;
                        }
                        added += 1;
                    }
                }
            }
        }
        if links.is_empty() && has_prev && pos3d_in_bounds(sub(x3, x1), tpar) {
            let (angle, acc) = a013();
            if motion_ok(angle, acc, tpar) {
                let dl = (d13() + dist(x0, x1)) / 2.0;
                push(
                    &mut links,
                    &mut best,
                    (tr.cost(dl, acc, angle, wm.freq as f64), wm.ftnr),
                );
            }
        }
    }
    if tpar.add && links.is_empty() && has_prev {
        rec.frame = 2;
        let np = tr.assess_new_position(x2, &proj2, ahead.b2(), rec);
        if np.quali >= 2 {
            let x3 = tr.triangulate(&np);
            let in_volume = tr.volume.contains(x3, tr.volume.y);
            if in_volume && pos3d_in_bounds(sub(x2, x3), tpar) {
                let (angle, acc) = angle_acc(x1, x2, x3);
                if motion_ok(angle, acc, tpar) {
                    let dl = (dist(x1, x3) + dist(x0, x1)) / 2.0;
                    let n2 = ahead.b2().num_parts;
                    if !ahead.add(2, x3, &np.philf, nc) {
                        return None;
                    }
                    push(
                        &mut links,
                        &mut best,
                        (tr.cost(dl, acc, angle, np.quali as f64), n2),
                    );
                    added += 1;
                }
            }
        }
    }
    Some(Work { links, added })
}

/// Registers a link candidate (fitness stored as f32, as liboptv's `register_link_candidate`
/// does) and keeps the lowest fitness seen so far.
#[inline]
fn push(links: &mut Vec<(f32, i32)>, best: &mut Option<f32>, l: (f64, i32)) {
    let f = l.0 as f32;
    if best.is_none_or(|b| f < b) {
        *best = Some(f);
    }
    links.push((f, l.1));
}

fn y_sorted(s: &Slot) -> bool {
    s.targets
        .iter()
        .all(|t| t.windows(2).all(|w| w[0].y <= w[1].y))
}

/// One `trackcorr_c_loop(step)`: links `buf[1]` to `buf[2]`.
///
/// Particles are worked on in parallel against the frames as they are at the start of the
/// step; then, in liboptv's order, each result is kept unless the particle creates a
/// particle or one of its search windows contains a target whose use changed by an earlier
/// creation — those particles are redone sequentially on the current frames. The result
/// is therefore liboptv's sequential one.
fn forward_step(tr: &Tracker, ring: &mut Ring, step: i32) -> StepStats {
    use rayon::prelude::*;
    let [b0, mut b1, mut b2, mut b3] = take4(ring);
    let mut num_added = 0;
    let orig_parts = b1.len();
    let currs: Vec<Curr> = b1.parts[..orig_parts]
        .iter()
        .map(|p| Curr {
            x: p.x,
            prev: p.prev,
            corres: p.corres,
        })
        .collect();
    for p in b1.parts[..orig_parts].iter_mut() {
        p.links.clear();
    }
    let speculate = tr.options.parallel && y_sorted(&b2) && y_sorted(&b3);
    let mut near3 = tr
        .options
        .fast_search
        .then(|| ParticleGrid::of_slot(&b3, 2.0 * tr.tpar.dacc));
    let spec: Vec<Option<(Work, Recorder)>> = if speculate {
        let (r2, r3, b0r, t1, g3) = (&b2, &b3, &b0, &b1.targets, near3.as_ref());
        currs
            .par_iter()
            .map(|&c| {
                // Room for the usual particle's used-target searches (on test_cavity
                // 10000-10004: 4, 8, 12 or 16 for 1860, 1549, 556, 149 of 4114 particles)
                // in one allocation; the found unused targets (none for 3496 of them) and
                // skipped searches allocate when they occur.
                let mut rec = Recorder {
                    on: true,
                    used: Vec::with_capacity(4 * MAX_CAMS),
                    ..Recorder::default()
                };
                particle_work(tr, b0r, t1, c, &mut ReadOnly(r2, r3, g3), &mut rec).map(|w| (w, rec))
            })
            .collect()
    } else {
        Vec::new()
    };
    let mut spec = spec.into_iter();
    let mut wr = Writable {
        b2: &mut b2,
        b3: &mut b3,
        near3: near3.as_mut(),
        dirty: Vec::new(),
        added3: Vec::new(),
    };
    for (h, &c) in currs.iter().enumerate() {
        let reuse = match spec.next() {
            Some(Some((w, rec)))
                if !wr
                    .dirty
                    .iter()
                    .any(|&(f, cam, ix, x, y)| rec.hits(f, cam, ix, x, y))
                    && !wr.added3.iter().any(|p| rec.hits3(p)) =>
            {
                Some(w)
            }
            _ => None,
        };
        let work = match reuse {
            Some(w) => w,
            None => particle_work(tr, &b0, &b1.targets, c, &mut wr, &mut Recorder::off())
                .expect("sequential work never aborts"),
        };
        num_added += work.added;
        // `p.links` was cleared above: the candidates move in (no copy).
        b1.parts[h].links = work.links;
    }
    drop(wr);

    // Decision: sort each particle's candidates, then resolve conflicts greedily in order.
    let n1 = b1.len();
    for p in b1.parts[..n1].iter_mut() {
        if p.inlist() > 0 {
            sort_links(&mut p.links);
            (p.finaldecis, p.next) = p.links[0];
        }
    }
    let mut count1 = 0;
    for h in 0..n1 {
        if b1.parts[h].inlist() > 0 {
            let nx = b1.parts[h].next;
            let ref_prev = b2.part(nx).prev;
            if ref_prev == PREV_NONE {
                if let Some(r) = b2.part_mut(nx) {
                    r.prev = h as i32;
                }
            } else if b1.part(ref_prev).finaldecis > b1.parts[h].finaldecis {
                if let Some(o) = b1.part_mut(ref_prev) {
                    o.next = NEXT_NONE;
                }
                if let Some(r) = b2.part_mut(nx) {
                    r.prev = h as i32;
                }
            } else {
                b1.parts[h].next = NEXT_NONE;
            }
        }
        if b1.parts[h].next != NEXT_NONE {
            count1 += 1;
        }
    }
    let st = StepStats {
        step,
        curr: b1.num_parts,
        next: b2.num_parts,
        links: count1,
        added: num_added,
    };
    put_back(ring, [b0, b1, b2, b3]);
    st
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::experiment::Experiment;
    use crate::projection::point_to_pixel_fast_lanes;
    use crate::tracking::TrackOptions;

    fn cavity() -> Experiment {
        let dir =
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
        Experiment::load(&dir).expect("data/test_cavity loads")
    }

    /// The tracker of `exp` with the default options.
    fn default_tracker(exp: &Experiment) -> Tracker<'_> {
        Tracker::new(
            &exp.control,
            &exp.volume,
            &exp.track,
            &exp.cals,
            TrackOptions::default(),
        )
    }

    /// Points in (and, every 7th, far beyond) the tracker's volume, world mm: the far ones
    /// make some fast projections refuse.
    fn points(tr: &Tracker, n: usize, seed: u64) -> Vec<Vec3> {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let v = &tr.volume;
        (0..n)
            .map(|i| {
                let grow = if i % 7 == 6 { 40.0 } else { 1.0 };
                let r = |lo: f64, hi: f64, u: f64| {
                    let (c, h) = ((lo + hi) / 2.0, (hi - lo) / 2.0);
                    c + grow * h * (2.0 * u - 1.0)
                };
                [
                    r(v.x[0], v.x[1], next()),
                    r(v.y[0].min(-50.0), v.y[1].max(50.0), next()),
                    r(v.z[0], v.z[1], next()),
                ]
            })
            .collect()
    }

    fn bits(p: &Proj) -> Vec<u64> {
        p.p.iter()
            .flatten()
            .chain(p.err.iter())
            .map(|x| x.to_bits())
            .collect()
    }

    /// The batched projections (8 lanes for two points) are bit for bit the per-point
    /// ones (4 lanes), fast or exact fallback, for every batch length (odd ones leave a
    /// remainder).
    #[test]
    fn project_many_equals_project() {
        let exp = cavity();
        for fast in [true, false] {
            let options = TrackOptions {
                fast_projection: fast,
                ..TrackOptions::default()
            };
            let tr = Tracker::new(&exp.control, &exp.volume, &exp.track, &exp.cals, options);
            let mut exact_seen = 0;
            for len in 0..=9 {
                let xs = points(&tr, len, 7 + len as u64);
                let mut out = vec![tr.project([0.0; 3]); len];
                tr.project_many(&xs, &mut out);
                for (x, o) in xs.iter().zip(&out) {
                    let one = tr.project(*x);
                    assert_eq!(bits(o), bits(&one), "fast {fast}, len {len}, x {x:?}");
                    exact_seen += one.err.iter().filter(|&&e| e == 0.0).count();
                }
            }
            // Without fast projections every value is exact; with them some points refuse.
            assert!(exact_seen > 0, "fast {fast}: no exact projection exercised");
        }
    }

    /// The cheap corner pinhole projections agree with [`pinhole`] to rounding.
    #[test]
    fn pinhole_corners_match_pinhole() {
        let exp = cavity();
        let tr = default_tracker(&exp);
        for x in points(&tr, 100, 17) {
            let corners = quader_corners(x, tr.tpar);
            for cal in tr.cals.iter() {
                let fast = pinhole_corners(&corners, cal, tr.cpar);
                for (q, f) in corners.iter().zip(fast) {
                    let (u, v) = pinhole(*q, cal, tr.cpar);
                    let tol = 1e-9 * (1.0 + u.abs().max(v.abs()));
                    assert!(
                        (u - f.0).abs() <= tol && (v - f.1).abs() <= tol,
                        "{q:?}: {:?} vs {:?}",
                        (u, v),
                        f
                    );
                }
            }
        }
    }

    /// All 8 corners from a pair plus the other 6 ([`Tracker::all_corners_from_pair`])
    /// equal the 8-lane batch bit for bit, `None` exactly where a corner refuses.
    #[test]
    fn corners_from_pair_equal_the_8_lane_batch() {
        let exp = cavity();
        let tr = default_tracker(&exp);
        let (mut some, mut none) = (0, 0);
        for x in points(&tr, 200, 11) {
            let corners = quader_corners(x, tr.tpar);
            for cam in 0..MAX_CAMS {
                let cal = &tr.cals[cam];
                let all = point_to_pixel_fast_lanes(corners, [cal; 8], tr.cpar);
                let want: Option<Vec<(u64, u64)>> = all
                    .iter()
                    .map(|o| o.map(|(u, v)| (u.to_bits(), v.to_bits())))
                    .collect();
                for k in 0..4 {
                    let (Some(a), Some(b)) = (all[k], all[7 - k]) else {
                        continue;
                    };
                    let got = tr
                        .all_corners_from_pair(cam, &corners, k, [a, b])
                        .map(|pc| {
                            pc.iter()
                                .map(|&(u, v)| (u.to_bits(), v.to_bits()))
                                .collect()
                        });
                    assert_eq!(got, want, "cam {cam}, k {k}, x {x:?}");
                    if got.is_some() {
                        some += 1;
                    } else {
                        none += 1;
                    }
                }
            }
        }
        // (A pair that projects while another corner refuses is rare: `none` may be 0.)
        assert!(some > 1000, "complete {some}, refused {none}");
        assert_eq!(other_corners(0), [1, 2, 3, 4, 5, 6]);
        assert_eq!(other_corners(2), [0, 1, 3, 4, 6, 7]);
    }

    /// test_cavity's frames 10000-10004 as the sequence step leaves them (liboptv's
    /// reference outputs, the tracker's inputs).
    fn cavity_frames(exp: &Experiment) -> Vec<FrameData> {
        let refd = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../data/test_cavity/reference_liboptv");
        let nc = exp.control.num_cams;
        (10000..=10004)
            .map(|f| {
                let recs = crate::formats::results::read_rt_is(
                    &refd.join("sequence").join(format!("rt_is.{f}")),
                )
                .expect("reference rt_is reads");
                let targets: Vec<_> = (1..=nc)
                    .map(|cam| {
                        crate::formats::targets::read_targets(
                            &refd.join("detect").join(format!("cam{cam}.{f}_targets")),
                        )
                        .expect("reference targets read")
                    })
                    .collect();
                crate::pipeline::track::reread_sequence_frame(f, &recs, &targets, nc)
                    .expect("finite reference values")
            })
            .collect()
    }

    /// The inner searches' corner pair never changes results: forward tracking with every
    /// camera on each pair `k` (and a mix) gives the frames of the chosen pairs (which the
    /// CLI tests pin to liboptv's output), with the fast paths on.
    #[test]
    fn any_corner_pair_gives_the_same_tracking() {
        let exp = cavity();
        let tr = default_tracker(&exp);
        let mut want = cavity_frames(&exp);
        track_forward(&tr, &mut want).expect("tracks");
        for pairs in [
            [0; MAX_CAMS],
            [1; MAX_CAMS],
            [2; MAX_CAMS],
            [3; MAX_CAMS],
            [3, 0, 1, 2],
        ] {
            let mut other = tr;
            other.pairs = pairs;
            let mut got = cavity_frames(&exp);
            track_forward(&other, &mut got).expect("tracks");
            assert!(got == want, "pairs {pairs:?} change the result");
        }
    }

    /// Every camera's corner pair from the 8-lane batch equals the pair projected alone.
    #[test]
    fn batched_pairs_equal_per_camera_pairs() {
        let exp = cavity();
        let tr = default_tracker(&exp);
        let mut frm = Slot::placeholder();
        frm.sorted = vec![true; MAX_CAMS];
        let (mut some, mut none) = (0, 0);
        for x in points(&tr, 300, 3) {
            let corners = quader_corners(x, tr.tpar);
            let pairs = tr
                .batched_pairs(&corners, &frm)
                .expect("4 sorted cameras batch");
            for (cam, pair) in pairs.iter().enumerate() {
                let k = tr.pair_of(cam);
                let alone = point_to_pixel_fast_lanes(
                    [corners[k], corners[7 - k]],
                    [&tr.cals[cam]; 2],
                    tr.cpar,
                );
                assert_eq!(pair.0, k, "cam {cam}, x {x:?}");
                let b = |p: &[Option<(f64, f64)>; 2]| {
                    p.map(|o| o.map(|(u, v)| (u.to_bits(), v.to_bits())))
                };
                assert_eq!(b(&pair.1), b(&alone), "cam {cam}, x {x:?}");
                for o in &pair.1 {
                    if o.is_some() {
                        some += 1;
                    } else {
                        none += 1;
                    }
                }
            }
        }
        assert!(some > 1000 && none > 0, "fast {some}, refused {none}");
        frm.sorted[2] = false;
        let x = points(&tr, 1, 5)[0];
        assert!(tr
            .batched_pairs(&quader_corners(x, tr.tpar), &frm)
            .is_none());
    }
}
