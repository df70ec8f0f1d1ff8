//! Multi-camera correspondences: liboptv's `correspondences` (correspondences.c) for any
//! number of cameras.
//!
//! Steps, as liboptv:
//! 1. **pair lists**: for every camera pair `c1 < c2` and every target of `c1`, the epipolar
//!    candidates in `c2` ([`candidates`]; the segments from the guarded fast projection by
//!    default, with every decision checked against its error bound, see
//!    [`EpipolarProjection`]);
//! 2. **cliques** of decreasing size, each stage sorted by its score (liboptv's non-stable
//!    quicksort, descending) and taken greedily, a clique being rejected when any of its
//!    targets is already used: all-camera cliques (quadruplets for 4 cameras), then, unless
//!    `allCam_flag`, smaller cliques (triplets), then unambiguous pairs (a camera-1 target
//!    whose pair list holds exactly one candidate);
//! 3. each used target's `tnr` is set to its clique's row.
//!
//! The greedy pass of a large stage sorts only what it may take: the best alive cliques in
//! rounds, the cliques clashing with a taken one dropped unsorted, which gives liboptv's
//! result whenever the kept cliques are strictly (and, with the guarded distances,
//! certainly) ordered; otherwise the whole stage is sorted as liboptv (see
//! `cliques::Selection::take_rounds`).
//!
//! A clique's score is the sum of its pair correlations divided by the sum of its pair
//! distances (pairs in lexicographic camera order, added in that order); it must exceed
//! `corrmin` (a NaN score passes, as in liboptv). For 2-4 cameras the search order, scores and
//! tie order are liboptv's, so the output is the same list in the same order. For more than
//! four cameras (which liboptv does not support) the same rules are applied to cliques of
//! every size from `num_cams` down to 3, then pairs.
//!
//! Limits: liboptv keeps at most `MAXCAND = 200` candidates per pair list and at most
//! `4 * nmax` candidate cliques per stage; both truncations are reproduced by
//! [`Limits::LIBOPTV`] (the default) and reported in [`Correspondences`], and lifted by
//! [`Limits::NONE`]. liboptv's other fixed sizes (target arrays of `nmax`) are not limits
//! here.
//!
//! Buffers: the large per-frame vectors (pair lists, rays, grids, clique buffers) come from
//! a small process-wide pool of workspaces and go back to it after the frame, so that a
//! sequence allocates them once per concurrently processed frame; every user clears what
//! it fills, so nothing carries over between frames.

pub mod candidates;
mod cliques;
pub mod sort;

use rayon::prelude::*;

use crate::camera::Calibration;
use crate::multimedia::{move_along_ray, ray_tracing, Ray};
use crate::params::{ControlParams, VolumeParams};
#[cfg(test)]
use crate::projection::flat_image_coord_fast_pair;
use crate::projection::{flat_image_coord, flat_image_coord_fast_pairs, FAST_PAIRS};
use crate::target::Target;
use crate::transforms::pixel_to_flat;
use crate::vec3::Vec3;

pub use crate::detection::sort_targets_y;
pub use candidates::{find_candidate, Candidate, CandidateGrid, SearchOutcome, SensorBounds};
pub use sort::sort_coords_x;

/// liboptv's `MAXCAND`: candidates kept per epipolar search.
pub const MAXCAND: usize = 200;
/// liboptv's `nmax`: its per-camera target capacity; candidate cliques per stage are capped
/// at `4 * NMAX`.
pub const NMAX: usize = 20240;
/// Tolerance (mm, absolute step) of the distortion inversion used by optv's `MatchedCoords`.
pub const MATCHED_COORDS_TOL_MM: f64 = 1e-5;
/// liboptv's `PT_UNUSED`: a flat coordinate with this x is skipped as a pair-list source.
pub const PT_UNUSED: f64 = -999.0;

/// A target's flat position (mm), liboptv's `coord_2d`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlatCoord {
    /// Index of the target in its camera's target list.
    pub pnr: usize,
    /// Flat x, mm.
    pub x: f64,
    /// Flat y, mm.
    pub y: f64,
}

/// optv's `MatchedCoords(targets, cpar, cal, tol=1e-5)`: the targets' flat coordinates
/// (`pixel_to_metric`, then `dist_to_flat` with `tol`), `pnr` = index in `targets`, sorted by
/// x with liboptv's quicksort.
pub fn flat_coords(
    targets: &[Target],
    cpar: &ControlParams,
    cal: &Calibration,
    tol: f64,
) -> Vec<FlatCoord> {
    let mut out: Vec<FlatCoord> = targets
        .iter()
        .enumerate()
        .map(|(pnr, t)| {
            let (x, y) = pixel_to_flat(t.x, t.y, cpar, cal, tol);
            FlatCoord { pnr, x, y }
        })
        .collect();
    sort_coords_x(&mut out);
    out
}

/// Truncations liboptv applies (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Candidates kept per epipolar search (liboptv: `MAXCAND = 200`).
    pub max_candidates: Option<usize>,
    /// Candidate cliques kept per stage before selection (liboptv: `4 * nmax`).
    pub max_cliques: Option<usize>,
}

impl Limits {
    /// liboptv's truncations: the default.
    pub const LIBOPTV: Limits = Limits {
        max_candidates: Some(MAXCAND),
        max_cliques: Some(4 * NMAX),
    };
    /// No truncation.
    pub const NONE: Limits = Limits {
        max_candidates: None,
        max_cliques: None,
    };
}

impl Default for Limits {
    fn default() -> Self {
        Limits::LIBOPTV
    }
}

/// How the epipolar candidates are searched (same result either way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CandidateSearch {
    /// [`CandidateGrid`]: cells along the band (default).
    #[default]
    Grid,
    /// liboptv's linear scan ([`find_candidate`]), kept as the reference.
    Scan,
}

/// How the epipolar segments are projected (same cliques either way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EpipolarProjection {
    /// The guarded fast projection (`flat_image_coord_fast`, no libm in the refraction
    /// iteration) with a rigorous error bound carried into every decision: a search with a
    /// test within its bound is redone with the exact end points, and a frame whose clique
    /// scores are within their bounds of `corrmin` or of each other (or NaN) is redone
    /// exactly, so the cliques, their order and the candidate lists equal
    /// [`EpipolarProjection::Exact`]'s; only the scores ([`Clique::corr`]) may differ, by
    /// less than their bounds (~1e-10 relative), when the frame was not redone. Applies
    /// with [`CandidateSearch::Grid`] (default). See docs/camera_model.md.
    #[default]
    Guarded,
    /// liboptv's projection (`flat_image_coord`, libm) for every end point.
    Exact,
}

/// Options of [`correspondences`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CorrespondenceOptions {
    /// Truncations (default: liboptv's).
    pub limits: Limits,
    /// Candidate search method.
    pub search: CandidateSearch,
    /// Epipolar segment projection (default: guarded fast).
    pub epipolar: EpipolarProjection,
}

/// One matched particle: a target in two or more cameras.
#[derive(Debug, Clone, PartialEq)]
pub struct Clique {
    /// Per camera: index into that camera's x-sorted flat coordinates, or `None`.
    pub flat: Vec<Option<usize>>,
    /// Per camera: the target's `pnr` (index in the camera's target list), or -1.
    pub pnr: Vec<i32>,
    /// Score (sum of pair correlations / sum of pair distances; for a pair corr / dist).
    pub corr: f64,
}

/// The result of [`correspondences`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Correspondences {
    /// Accepted cliques, largest first, each size in descending score (liboptv's order).
    pub cliques: Vec<Clique>,
    /// Number of cliques per stage, largest size first: for 4 cameras `[quadruplets,
    /// triplets, pairs]` (liboptv's `match_counts[0..3]`), for 3 `[triplets, pairs]`, for 2
    /// `[pairs]`, for 1 `[targets]`.
    pub counts: Vec<usize>,
    /// Epipolar searches cut at `max_candidates`.
    pub truncated_searches: usize,
    /// Stages whose candidate cliques were cut at `max_cliques`.
    pub truncated_stages: usize,
    /// [`EpipolarProjection::Guarded`]: epipolar searches redone with the exact end points
    /// (a fast one could not be bounded or a test was within its bound).
    pub epipolar_fallbacks: usize,
    /// [`EpipolarProjection::Guarded`]: 1 when the frame's selection was redone from exact
    /// pair lists (a score decision within its bound), else 0.
    pub selection_fallbacks: usize,
}

/// Pairwise candidate lists of one camera pair `c1 < c2`: for target `i` of `c1` (index in
/// its x-sorted flat coordinates) the candidates `cands[start[i]..start[i+1]]`, with
/// ascending `index`.
#[derive(Debug, Clone, Default)]
pub(crate) struct PairList {
    pub start: Vec<usize>,
    pub cands: Vec<Candidate>,
    /// `cands[k].index`, contiguous for fast membership tests.
    pub idx: Vec<u32>,
}

impl PairList {
    #[inline]
    pub fn of(&self, i: usize) -> &[Candidate] {
        &self.cands[self.start[i]..self.start[i + 1]]
    }

    /// Position in target `i`'s list of the candidate with `index`, if any.
    #[inline]
    pub fn find(&self, i: usize, index: usize) -> Option<usize> {
        self.idx[self.start[i]..self.start[i + 1]]
            .binary_search(&(index as u32))
            .ok()
    }
}

/// The epipolar segment in camera `cal2` of a camera-1 ray (liboptv's `epi_mm` with the ray
/// traced once per target and reused for every camera pair).
fn epi_segment(
    ray: &Ray,
    cal2: &Calibration,
    cpar: &ControlParams,
    vpar: &VolumeParams,
) -> ((f64, f64), (f64, f64)) {
    let (zmin, zmax) = crate::epipolar::depth_limits(ray.vertex[0], vpar);
    let a = flat_image_coord(move_along_ray(zmin, ray.vertex, ray.dir), cal2, &cpar.mm);
    let b = flat_image_coord(move_along_ray(zmax, ray.vertex, ray.dir), cal2, &cpar.mm);
    (a, b)
}

/// The pair lists of one frame.
struct Pairs {
    lists: Vec<PairList>,
    /// Searches cut at the candidate limit.
    truncated: usize,
    /// Guarded searches redone with exact end points.
    fallbacks: usize,
    /// Bound (mm) on the difference of every candidate distance from the exact one (0:
    /// all exact).
    dist_err: f64,
    /// The camera rays of the targets of cameras `0..n-1` (`None`: `PT_UNUSED`).
    rays: Vec<Vec<Option<Ray>>>,
    /// Per camera, the sensor bounds.
    bounds: Vec<SensorBounds>,
}

/// An epipolar segment in flat mm: the end points at Zmin and Zmax.
type Segment = ((f64, f64), (f64, f64));

/// The reusable buffers of one parallel chunk of a pair list's searches.
#[derive(Debug, Default)]
struct ChunkBuf {
    /// Per target of the chunk, its candidate count.
    lens: Vec<usize>,
    /// The chunk's candidates, target after target.
    cands: Vec<Candidate>,
    /// [`CandidateGrid::find`]'s scratch.
    scratch: Vec<(u32, f64)>,
    /// [`CandidateGrid::find_guarded`]'s scratch.
    near: Vec<(u32, f64, f64)>,
    /// Per target of the chunk, its guarded fast segment ([`fast_epi_segments`]).
    fast: Vec<Option<(Segment, f64)>>,
    /// Searches cut at the candidate limit.
    trunc: usize,
    /// Guarded searches redone exactly.
    fallbacks: usize,
    /// Bound (mm) on the candidate distances.
    dist_err: f64,
}

/// Buffers of one frame's correspondences, kept between frames (in [`WORKSPACES`]) so that
/// the large per-frame vectors are allocated once per concurrently processed frame instead
/// of once per frame (their memory would otherwise be returned to the system and faulted
/// in again on every frame). Contents never carry over: every user clears what it fills.
#[derive(Debug, Default)]
struct Workspace {
    lists: Vec<PairList>,
    rays: Vec<Vec<Option<Ray>>>,
    chunks: Vec<ChunkBuf>,
    grids: Vec<CandidateGrid>,
    selection: cliques::Buffers,
}

/// Idle workspaces (at most [`MAX_IDLE_WORKSPACES`]).
static WORKSPACES: std::sync::Mutex<Vec<Workspace>> = std::sync::Mutex::new(Vec::new());
/// Workspaces kept idle at most (one per frame processed at the same time).
const MAX_IDLE_WORKSPACES: usize = 8;

impl Workspace {
    /// An idle workspace, or a new one.
    fn take() -> Workspace {
        WORKSPACES
            .lock()
            .ok()
            .and_then(|mut v| v.pop())
            .unwrap_or_default()
    }

    /// Returns the workspace to the idle ones (dropped when enough are idle).
    fn give_back(self) {
        if let Ok(mut v) = WORKSPACES.lock() {
            if v.len() < MAX_IDLE_WORKSPACES {
                v.push(self);
            }
        }
    }

    /// Takes back the lists and rays of `p`.
    fn recycle(&mut self, p: Pairs) {
        self.lists = p.lists;
        self.rays = p.rays;
    }
}

/// [`epi_segment`] with [`crate::projection::flat_image_coord_fast`]'s arithmetic: the
/// segment and a bound (mm, per coordinate) on the difference of its end points from the
/// exact ones, or `None` where the fast projection cannot be bounded. (The reference of
/// [`fast_epi_segments`], which the searches use.)
#[cfg(test)]
fn fast_epi_segment(
    ray: &Ray,
    cal2: &Calibration,
    cpar: &ControlParams,
    vpar: &VolumeParams,
) -> Option<(Segment, f64)> {
    let (zmin, zmax) = crate::epipolar::depth_limits(ray.vertex[0], vpar);
    let pa = move_along_ray(zmin, ray.vertex, ray.dir);
    let pb = move_along_ray(zmax, ray.vertex, ray.dir);
    let ([a, b], delta) = flat_image_coord_fast_pair([pa, pb], cal2, &cpar.mm)?;
    Some(((a, b), delta))
}

/// [`fast_epi_segment`] of every ray of `rays` (`None` for a missing ray), into `out[i]`
/// for `rays[i]`, [`FAST_PAIRS`] rays at a time ([`flat_image_coord_fast_pairs`]: each
/// result is exactly [`fast_epi_segment`]'s; a short last group repeats one of its rays).
fn fast_epi_segments(
    rays: &[Option<Ray>],
    cal2: &Calibration,
    cpar: &ControlParams,
    vpar: &VolumeParams,
    out: &mut Vec<Option<(Segment, f64)>>,
) {
    out.clear();
    out.resize(rays.len(), None);
    let mut group = [(0usize, [[0.0f64; 3]; 2]); FAST_PAIRS];
    let mut len = 0;
    let flush = |group: &[(usize, [Vec3; 2]); FAST_PAIRS],
                 len: usize,
                 out: &mut Vec<Option<(Segment, f64)>>| {
        let pos = std::array::from_fn(|l| group[l.min(len - 1)].1);
        let segs = flat_image_coord_fast_pairs(pos, cal2, &cpar.mm);
        for (&(i, _), s) in group[..len].iter().zip(segs) {
            out[i] = s.map(|([a, b], delta)| ((a, b), delta));
        }
    };
    for (i, ray) in rays.iter().enumerate() {
        let Some(ray) = ray else { continue };
        let (zmin, zmax) = crate::epipolar::depth_limits(ray.vertex[0], vpar);
        let pa = move_along_ray(zmin, ray.vertex, ray.dir);
        let pb = move_along_ray(zmax, ray.vertex, ray.dir);
        group[len] = (i, [pa, pb]);
        len += 1;
        if len == FAST_PAIRS {
            flush(&group, len, out);
            len = 0;
        }
    }
    if len > 0 {
        flush(&group, len, out);
    }
}

/// liboptv's `match_pairs`: the candidate lists of every camera pair, in the order
/// `(0,1), (0,2), .., (1,2), ..`; `guarded`: with [`EpipolarProjection::Guarded`]'s fast
/// end points where they can be bounded (grid search only).
#[cfg(test)]
fn match_pairs(
    targets: &[&[Target]],
    flat: &[&[FlatCoord]],
    cals: &[Calibration],
    cpar: &ControlParams,
    vpar: &VolumeParams,
    opts: &CorrespondenceOptions,
    guarded: bool,
) -> Pairs {
    let mut ws = Workspace::default();
    match_pairs_in(targets, flat, cals, cpar, vpar, opts, guarded, &mut ws)
}

/// [`match_pairs`] with the buffers of `ws` (its lists and rays move into the result).
#[allow(clippy::too_many_arguments)]
fn match_pairs_in(
    targets: &[&[Target]],
    flat: &[&[FlatCoord]],
    cals: &[Calibration],
    cpar: &ControlParams,
    vpar: &VolumeParams,
    opts: &CorrespondenceOptions,
    guarded: bool,
    ws: &mut Workspace,
) -> Pairs {
    let n = cals.len();
    let bounds: Vec<SensorBounds> = cals.iter().map(|c| SensorBounds::new(cpar, c)).collect();
    let use_grid = opts.search == CandidateSearch::Grid;
    if use_grid {
        ws.grids.resize_with(n, CandidateGrid::default);
        ws.grids
            .par_iter_mut()
            .enumerate()
            .skip(1)
            .for_each(|(c, g)| g.rebuild(flat[c], targets[c], vpar.eps0));
    }
    let grid = |c: usize| use_grid.then(|| &ws.grids[c]);
    let mut rays = std::mem::take(&mut ws.rays);
    rays.resize_with(n.saturating_sub(1), Vec::new);
    for (c, r) in rays.iter_mut().enumerate() {
        r.clear();
        r.par_extend(
            flat[c]
                .par_iter()
                .map(|f| (f.x != PT_UNUSED).then(|| ray_tracing(f.x, f.y, &cals[c], &cpar.mm))),
        );
    }
    let pairs: Vec<(usize, usize)> = (0..n)
        .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
        .collect();
    const CHUNK: usize = 256;
    let mut lists = std::mem::take(&mut ws.lists);
    lists.resize_with(pairs.len(), PairList::default);
    lists.truncate(pairs.len());
    let mut out = Pairs {
        lists: Vec::new(),
        truncated: 0,
        fallbacks: 0,
        dist_err: 0.0,
        rays: Vec::new(),
        bounds: bounds.clone(),
    };
    // One flat list of tasks (camera pair, chunk of camera-1 targets) for all pairs, so
    // that the threads stay busy to the end of the frame's searches instead of meeting at
    // the end of every pair; `first[p]..first[p + 1]` are pair `p`'s tasks, in target order.
    let mut tasks: Vec<(usize, usize)> = Vec::new();
    let mut first = Vec::with_capacity(pairs.len() + 1);
    for (p, &(c1, _)) in pairs.iter().enumerate() {
        first.push(tasks.len());
        tasks.extend((0..rays[c1].len().div_ceil(CHUNK)).map(|k| (p, k)));
    }
    first.push(tasks.len());
    if ws.chunks.len() < tasks.len() {
        ws.chunks.resize_with(tasks.len(), ChunkBuf::default);
    }
    ws.chunks[..tasks.len()]
        .par_iter_mut()
        .zip(tasks.par_iter())
        .for_each(|(buf, &(p, k))| {
            let (c1, c2) = pairs[p];
            let g2 = grid(c2);
            let chunk = &rays[c1][k * CHUNK..((k + 1) * CHUNK).min(rays[c1].len())];
            let ChunkBuf {
                lens,
                cands,
                scratch,
                near,
                fast,
                trunc,
                fallbacks,
                dist_err,
            } = buf;
            lens.clear();
            cands.clear();
            (*trunc, *fallbacks, *dist_err) = (0, 0, 0.0);
            if guarded && g2.is_some() {
                fast_epi_segments(chunk, &cals[c2], cpar, vpar, fast);
            }
            for (off, ray) in chunk.iter().enumerate() {
                let before = cands.len();
                if let Some(ray) = ray {
                    let i = k * CHUNK + off;
                    let reference = &targets[c1][flat[c1][i].pnr];
                    let max = opts.limits.max_candidates;
                    if let (true, Some(g)) = (guarded, g2) {
                        let found = fast[off].and_then(|(seg, delta)| {
                            g.find_guarded(
                                flat[c2],
                                seg,
                                delta,
                                reference,
                                vpar,
                                &bounds[c2],
                                max,
                                cands,
                                scratch,
                                near,
                            )
                        });
                        if let Some((outcome, ed)) = found {
                            *trunc += (outcome == SearchOutcome::Truncated) as usize;
                            if cands.len() > before {
                                *dist_err = dist_err.max(ed);
                            }
                            lens.push(cands.len() - before);
                            continue;
                        }
                        *fallbacks += 1;
                    }
                    let seg = epi_segment(ray, &cals[c2], cpar, vpar);
                    let outcome = match g2 {
                        Some(g) => g.find(
                            flat[c2],
                            seg,
                            reference,
                            vpar,
                            &bounds[c2],
                            max,
                            cands,
                            scratch,
                        ),
                        None => find_candidate(
                            flat[c2],
                            targets[c2],
                            seg,
                            reference,
                            vpar,
                            &bounds[c2],
                            max,
                            cands,
                        ),
                    };
                    *trunc += (outcome == SearchOutcome::Truncated) as usize;
                }
                lens.push(cands.len() - before);
            }
        });
    for (p, list) in lists.iter_mut().enumerate() {
        list.start.clear();
        list.cands.clear();
        list.idx.clear();
        list.start.push(0);
        let mut total = 0;
        for b in &mut ws.chunks[first[p]..first[p + 1]] {
            for &l in &b.lens {
                total += l;
                list.start.push(total);
            }
            list.idx.extend(b.cands.iter().map(|c| c.index));
            if list.cands.is_empty() {
                // The pair's first candidates: take the chunk's buffer instead of copying
                // it (the chunk keeps the list's old, empty one for the next frame).
                std::mem::swap(&mut list.cands, &mut b.cands);
            } else {
                list.cands.extend_from_slice(&b.cands);
            }
            out.truncated += b.trunc;
            out.fallbacks += b.fallbacks;
            out.dist_err = out.dist_err.max(b.dist_err);
        }
    }
    out.lists = lists;
    out.rays = rays;
    out
}

/// liboptv's `correspondences` (see the module documentation) on one frame.
///
/// `targets[cam]` are the camera's targets (pixel), `flat[cam]` their flat coordinates from
/// [`flat_coords`] (x-sorted, `pnr` indexing `targets[cam]`), `cals[cam]` the calibrations.
/// `cpar` gives the image size, multimedia and `allCam_flag`; `vpar` the volume, `eps0` and
/// the quality criteria. One camera: every target is its own clique, in x order (optv's
/// `single_cam_correspondence`).
pub fn correspondences(
    targets: &[&[Target]],
    flat: &[&[FlatCoord]],
    cals: &[Calibration],
    cpar: &ControlParams,
    vpar: &VolumeParams,
    opts: &CorrespondenceOptions,
) -> Correspondences {
    let mut ws = Workspace::take();
    let result = correspondences_in(targets, flat, cals, cpar, vpar, opts, &mut ws);
    ws.give_back();
    result
}

/// [`correspondences`] with the buffers of `ws`.
fn correspondences_in(
    targets: &[&[Target]],
    flat: &[&[FlatCoord]],
    cals: &[Calibration],
    cpar: &ControlParams,
    vpar: &VolumeParams,
    opts: &CorrespondenceOptions,
    ws: &mut Workspace,
) -> Correspondences {
    let n = cals.len();
    if n == 1 {
        let cliques: Vec<Clique> = flat[0]
            .iter()
            .enumerate()
            .map(|(i, f)| Clique {
                flat: vec![Some(i)],
                pnr: vec![f.pnr as i32],
                corr: 0.0,
            })
            .collect();
        return Correspondences {
            counts: vec![cliques.len()],
            cliques,
            ..Default::default()
        };
    }
    let guarded = opts.epipolar == EpipolarProjection::Guarded;
    let counts_targets: Vec<usize> = flat.iter().map(|f| f.len()).collect();
    let select = |pairs: &Pairs, bufs: &mut cliques::Buffers| {
        let mut sel = cliques::Selection::with_buffers(
            n,
            &counts_targets,
            opts.limits.max_cliques,
            std::mem::take(bufs),
        );
        sel.dist_err = pairs.dist_err;
        // The exact distance of a pair-list entry: liboptv's segment and distance formula.
        let exact = |c1: usize, i: usize, c2: usize, j: usize| {
            let Some(ray) = pairs.rays[c1][i].as_ref() else {
                return f64::NAN;
            };
            let seg = epi_segment(ray, &cals[c2], cpar, vpar);
            let f = &flat[c2][j];
            candidates::exact_distance(seg, vpar.eps0, &pairs.bounds[c2], f.x, f.y)
                .unwrap_or(f64::NAN)
        };
        sel.run_with(&pairs.lists, vpar.corrmin, cpar.all_cam_flag, Some(&exact));
        sel
    };
    let mut pairs = match_pairs_in(targets, flat, cals, cpar, vpar, opts, guarded, ws);
    let mut sel = select(&pairs, &mut ws.selection);
    let epipolar_fallbacks = pairs.fallbacks;
    let mut selection_fallbacks = 0;
    if sel.doubt {
        ws.selection = sel.into_buffers();
        ws.recycle(pairs);
        pairs = match_pairs_in(targets, flat, cals, cpar, vpar, opts, false, ws);
        sel = select(&pairs, &mut ws.selection);
        selection_fallbacks = 1;
    }
    let truncated_searches = pairs.truncated;
    let cliques = sel
        .accepted
        .iter()
        .map(|p| Clique {
            flat: p
                .p
                .iter()
                .map(|&k| (k >= 0).then_some(k as usize))
                .collect(),
            pnr: p
                .p
                .iter()
                .enumerate()
                .map(|(cam, &k)| {
                    if k >= 0 {
                        flat[cam][k as usize].pnr as i32
                    } else {
                        -1
                    }
                })
                .collect(),
            corr: p.corr,
        })
        .collect();
    let result = Correspondences {
        cliques,
        counts: std::mem::take(&mut sel.counts),
        truncated_searches,
        truncated_stages: sel.truncated_stages,
        epipolar_fallbacks,
        selection_fallbacks,
    };
    ws.selection = sel.into_buffers();
    ws.recycle(pairs);
    result
}

/// Sets `tnr` of every target used by a clique to the clique's row (0-based), as liboptv;
/// other targets keep their `tnr`.
pub fn assign_tnr(targets: &mut [Vec<Target>], result: &Correspondences) {
    for (row, c) in result.cliques.iter().enumerate() {
        for (cam, &p) in c.pnr.iter().enumerate() {
            if p >= 0 {
                if let Some(t) = targets[cam].get_mut(p as usize) {
                    t.tnr = row as i32;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;
