//! Shake-The-Box (STB, Schanz et al. 2016) on top of [`crate::ipr`]: Lagrangian particle
//! tracking over a time-resolved image sequence (design notes: `stb_ipr.md` §4 and §8).
//!
//! One forward pass over the frames; per frame `t`, with `I_k` the images:
//! 1. **Prediction** ([`predict::predict_next`]): every *long* active track (at least
//!    [`StbParams::long_len`] points) is extrapolated to `t` by a least-squares polynomial
//!    (quadratic from 3 points) over its last [`StbParams::fit_points`] positions.
//! 2. **New particles**: IPR ([`crate::ipr::run_ipr`]) on the residual images, the
//!    predictions subtracted; full IPR with [`StbParams::ipr`] while nothing is predicted
//!    (the initialisation frames), [`StbParams::residual_ipr`] afterwards. New particles
//!    within the duplicate distance of a prediction are dropped.
//! 3. **Shake** the predictions and the new particles together on the original images
//!    (the IPR shake, [`crate::ipr::shake_all`], [`StbParams::shake_iterations`]). A track
//!    ends when its particle is seen by fewer than 2 cameras, is too dim (intensity below
//!    [`StbParams::ghost_fraction`] of the median), moved farther than
//!    [`StbParams::max_shift_px`] from its prediction, or duplicates another track's
//!    particle (the longer track is kept). New particles dimmer than
//!    [`StbParams::new_ghost_fraction`] of the tracked median, or duplicating a tracked
//!    one, are dropped. (With [`StbParams::joint_shake`] `false`, OpenLPT's order: the
//!    predictions are shaken alone first, IPR runs on the residual of the survivors.)
//! 4. **Linking** short tracks (fewer than `long_len` points) to the new particles: a
//!    track of 2 or more points is predicted by its own polynomial and linked within
//!    [`StbParams::link_px`]; a one-point track takes the weighted mean displacement of
//!    the long tracks around it ([`StbParams::neighbour_px`]) and links within
//!    [`StbParams::neighbour_link_px`], or, without neighbours, the nearest new particle
//!    within [`StbParams::search_px`]. Candidate pairs are taken by increasing distance
//!    (one-to-one). Unlinked short tracks are deleted; unclaimed new particles start
//!    tracks. In the first frames this is the linking of the IPR particles of the
//!    initialisation into short tracks.
//!
//! With [`StbParams::passes`] > 1, further passes alternate in direction: pass 2 runs the
//! same steps backward in time, starting from the first pass's tracks within its last
//! [`StbParams::pass_window`] frames (converged there) and redoing every earlier frame;
//! pass 3 runs forward again from pass 2's first frames, and so on. Each pass's start-up
//! thus gets the converged state of the one before instead of a cold start.
//!
//! With [`StbParams::backward`], a backward pass then extends every track that starts
//! after the first frame one frame back at a time (prediction by the reversed polynomial,
//! shaken on that frame's images with the particles already tracked there subtracted,
//! same checks). Output: the tracks of at least [`StbParams::min_len`] points.
//!
//! Distances given in pixels are object-space pixels at the volume centre
//! ([`crate::ipr::IprSetup::mm_per_px`]); positions are world mm, time in frames.
//! Deterministic for any thread count (ordered parallel maps, sorted one-to-one choices).

pub mod grid;
pub mod motion;
pub mod predict;
pub mod stitch;

use std::time::Instant;

use rayon::prelude::*;

use crate::camera::Calibration;
use crate::error::{Error, Result};
use crate::ipr::residual::{render_sum, CameraModel};
use crate::ipr::{run_ipr, shake_all, IprParams, IprParticle, IprSetup};
use crate::params::{ControlParams, VolumeParams};
use crate::projection::point_to_pixel;
use crate::vec3::{norm, sub, Vec3};
use grid::Grid;
use predict::{predict_next_deg, predict_prev_deg};

/// Parameters of STB.
#[derive(Debug, Clone, PartialEq)]
pub struct StbParams {
    /// IPR of a frame without tracked particles (initialisation). Default
    /// [`IprParams::default`].
    pub ipr: IprParams,
    /// IPR on the residual of the converged frames. Default: 3 outer loops, 1 reduced
    /// round, otherwise [`IprParams::default`].
    pub residual_ipr: IprParams,
    /// Points from which a track is long (predicted and shaken). Default 3: the third
    /// point already had to fall within [`StbParams::link_px`] of the linear prediction
    /// from the first two.
    pub long_len: usize,
    /// Positions of the polynomial fit of the prediction. Default 5.
    pub fit_points: usize,
    /// Largest degree of the prediction polynomial (1: linear, 2: quadratic;
    /// [`predict::predict_next_deg`]). With noisy positions (few cameras, parallel lines
    /// of sight) a line over 5 points extrapolates with about 1 x the position noise, a
    /// parabola with 2.3 x. Default 2.
    pub fit_degree: usize,
    /// Tolerances scaled to the measured reconstruction error: when > 0, the shift check
    /// ([`StbParams::max_shift_px`]) and the link radius of tracks of 2 or more points
    /// ([`StbParams::link_px`]) become per-axis ellipsoids with half axes
    /// `max(tolerance, tol_sigmas * s_a)`, `s_a` the robust spread (1.4826 x median
    /// absolute value) along world axis `a` of the shaken-minus-predicted offsets of the
    /// tracks kept in the previous frame (at least 50). 0 = fixed spheres. Default 0.
    pub tol_sigmas: f64,
    /// Shake iterations (residual re-render + shake) of the predictions. Default 4.
    pub shake_iterations: usize,
    /// Joint re-shakes of tracked and new particles after the residual IPR (only without
    /// [`StbParams::joint_shake`]). Default 1.
    pub final_shakes: usize,
    /// Order of a converged frame. `true`: IPR on the residual of the *predictions*, then
    /// the predictions and the new particles shaken together
    /// ([`StbParams::shake_iterations`]), then the checks: every particle image is
    /// modelled while the predictions are shaken, which matters while few particles are
    /// tracked at high density. `false`: OpenLPT's order (shake the predictions alone,
    /// check, IPR on the residual of the survivors, [`StbParams::final_shakes`] joint
    /// re-shakes). Default true.
    pub joint_shake: bool,
    /// Search radius of a one-point track without neighbouring long tracks, object-space
    /// pixels. Must exceed the largest displacement per frame. Default 8.
    pub search_px: f64,
    /// Radius of the neighbourhood whose long tracks give a one-point track's velocity,
    /// object-space pixels. Default 40.
    pub neighbour_px: f64,
    /// Link radius of a one-point track around its neighbour-velocity prediction,
    /// object-space pixels. Default 3.
    pub neighbour_link_px: f64,
    /// Link radius of a track of 2 or more points around its polynomial prediction,
    /// object-space pixels. Default 2.
    pub link_px: f64,
    /// A shaken prediction farther than this from the prediction ends its track,
    /// object-space pixels. Default 2.
    pub max_shift_px: f64,
    /// A shaken prediction dimmer than this fraction of the median ends its track.
    /// Default 0.15.
    pub ghost_fraction: f64,
    /// A new (residual IPR) particle dimmer than this fraction of the tracked median is
    /// dropped (only with at least 50 tracked particles). Default 0.3.
    pub new_ghost_fraction: f64,
    /// Tracks shorter than this are not output. Default 4.
    pub min_len: usize,
    /// Run the backward pass. Default true.
    pub backward: bool,
    /// Tracking passes over the sequence, alternating in direction (1: the forward pass
    /// only). Pass 2 runs STB backward in time from the last frames, pass 3 forward again
    /// from the first, ...: each later pass starts from the previous pass's tracks within
    /// its first [`StbParams::pass_window`] frames (the converged end of the previous
    /// pass), keeps them there, and redoes every other frame with prediction, residual
    /// IPR and linking (the tracks of the previous pass outside the window are
    /// discarded), so the start-up frames of one pass get the converged state of the
    /// previous one. Default 1.
    pub passes: usize,
    /// Frames of the previous pass kept at the start of a later pass (at least 2,
    /// clamped to the sequence). Default 5.
    pub pass_window: usize,
}

impl Default for StbParams {
    fn default() -> Self {
        StbParams {
            ipr: IprParams::default(),
            residual_ipr: IprParams {
                outer_loops: 3,
                reduced_loops: 1,
                ..IprParams::default()
            },
            long_len: 3,
            fit_points: 5,
            fit_degree: 2,
            tol_sigmas: 0.0,
            shake_iterations: 4,
            final_shakes: 1,
            joint_shake: true,
            search_px: 8.0,
            neighbour_px: 40.0,
            neighbour_link_px: 3.0,
            link_px: 2.0,
            max_shift_px: 2.0,
            ghost_fraction: 0.15,
            new_ghost_fraction: 0.3,
            min_len: 4,
            backward: true,
            passes: 1,
            pass_window: 5,
        }
    }
}

/// A track: the particle of each frame from `start` on (consecutive frames).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Track {
    /// Frame index (0-based, in the sequence given to [`run_stb`]) of the first point.
    pub start: usize,
    /// The particle per frame, oldest first.
    pub particles: Vec<IprParticle>,
    /// Still extended by the forward pass.
    pub active: bool,
}

impl Track {
    /// Frame index of the last point.
    pub fn end(&self) -> usize {
        self.start + self.particles.len().saturating_sub(1)
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.particles.len()
    }

    /// True when the track has no points.
    pub fn is_empty(&self) -> bool {
        self.particles.is_empty()
    }

    /// The positions, world mm, oldest first.
    pub fn positions(&self) -> Vec<Vec3> {
        self.particles.iter().map(|p| p.pos).collect()
    }

    /// The particle at frame index `t`, if the track covers it.
    pub fn at(&self, t: usize) -> Option<&IprParticle> {
        t.checked_sub(self.start)
            .and_then(|i| self.particles.get(i))
    }
}

/// What the forward pass did in one frame.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FrameStats {
    /// Frame index.
    pub frame: usize,
    /// Long tracks predicted and shaken.
    pub predicted: usize,
    /// Of those, tracks ended by the checks.
    pub lost: usize,
    /// Particles found by IPR (after the dimness and duplicate filters).
    pub new_particles: usize,
    /// Short tracks extended.
    pub linked: usize,
    /// Tracks started.
    pub started: usize,
    /// Particles of tracks covering this frame at the end of its step.
    pub tracked: usize,
    /// Whether IPR ran on the full images (nothing tracked) or on the residual.
    pub full_ipr: bool,
    /// Wall time of the prediction + shake, s (0 with [`StbParams::joint_shake`]: the
    /// shake is part of `ipr_s`).
    pub shake_s: f64,
    /// Wall time of the IPR step and the shakes after it, s.
    pub ipr_s: f64,
    /// Wall time of the whole frame, s.
    pub wall_s: f64,
    /// Half axes (world x, y, z, mm) of the shift check used in this frame (all equal
    /// to `max_shift_px` in mm unless [`StbParams::tol_sigmas`] > 0).
    pub shift_tol_mm: Vec3,
}

/// What the backward pass did at one frame.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BackStats {
    /// Frame index.
    pub frame: usize,
    /// Tracks predicted backward to this frame.
    pub predicted: usize,
    /// Of those, tracks extended.
    pub extended: usize,
    /// Of those, tracks merged into a track that ends in this frame.
    pub merged: usize,
    /// Wall time, s.
    pub wall_s: f64,
}

/// The result of [`run_stb`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StbResult {
    /// The output tracks (at least [`StbParams::min_len`] points), ordered by start frame
    /// then by creation.
    pub tracks: Vec<Track>,
    /// One entry per frame of the forward pass.
    pub frames: Vec<FrameStats>,
    /// Per later pass ([`StbParams::passes`] > 1): one entry per frame it redid, `frame`
    /// being the frame index in the sequence (pass 2 runs from the last frames down).
    pub passes: Vec<Vec<FrameStats>>,
    /// One entry per frame of the backward pass (last-but-one frame first).
    pub backward: Vec<BackStats>,
}

/// One output row of a frame: a track's particle with its links.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameRow {
    /// Index of the track in [`StbResult::tracks`].
    pub track: usize,
    /// Position, world mm.
    pub pos: Vec3,
    /// Row of the same track in the previous frame, or -1.
    pub prev: i32,
    /// Row of the same track in the next frame, or -2 (liboptv's "no link").
    pub next: i32,
}

/// The rows of every frame (`nframes` frames) for `ptv_is`-style output: per frame the
/// particles of the tracks covering it, in track order, linked to their neighbours.
pub fn frame_rows(tracks: &[Track], nframes: usize) -> Vec<Vec<FrameRow>> {
    let mut rows: Vec<Vec<FrameRow>> = vec![Vec::new(); nframes];
    // row of track i in frame t
    let mut row_of: Vec<Vec<i32>> = vec![Vec::new(); tracks.len()];
    for (i, tr) in tracks.iter().enumerate() {
        for (j, p) in tr.particles.iter().enumerate() {
            let t = tr.start + j;
            if t >= nframes {
                break;
            }
            row_of[i].push(rows[t].len() as i32);
            rows[t].push(FrameRow {
                track: i,
                pos: p.pos,
                prev: -1,
                next: -2,
            });
        }
    }
    for (i, tr) in tracks.iter().enumerate() {
        let r = &row_of[i];
        for j in 0..r.len() {
            let t = tr.start + j;
            let row = &mut rows[t][r[j] as usize];
            if j > 0 {
                row.prev = r[j - 1];
            }
            if j + 1 < r.len() {
                row.next = r[j + 1];
            }
        }
    }
    rows
}

/// `images[k] - min(headroom, sum of the particles' images)`: the background stays.
fn subtract(
    images: &[Vec<f32>],
    particles: &[IprParticle],
    models: &[CameraModel],
) -> Vec<Vec<f32>> {
    (0..images.len())
        .into_par_iter()
        .map(|k| {
            let m = &models[k];
            let head = m.headroom();
            let mut s = render_sum(particles, k, m);
            for (v, &i) in s.iter_mut().zip(&images[k]) {
                *v = i - v.min(head);
            }
            s
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn seen_by(p: &IprParticle) -> usize {
    p.amp.iter().filter(|&&a| a > 0.0).count()
}

/// The particle moved to `pos`, projections updated (amplitudes and width kept).
fn moved(p: &IprParticle, pos: Vec3, cals: &[Calibration], cpar: &ControlParams) -> IprParticle {
    let mut q = p.clone();
    q.pos = pos;
    for (k, c) in cals.iter().enumerate() {
        let (u, v) = point_to_pixel(pos, c, cpar);
        q.pix[k] = [u, v];
    }
    q
}

/// Whether offset `d` (mm) lies in the ellipsoid of half axes `tol` (mm, per world axis);
/// with equal half axes exactly the sphere test `|d| <= tol`.
fn within_tol(d: Vec3, tol: Vec3) -> bool {
    if tol[0] == tol[1] && tol[1] == tol[2] {
        return norm(d) <= tol[0];
    }
    (0..3).map(|a| (d[a] / tol[a]).powi(2)).sum::<f64>() <= 1.0
}

/// Per-axis robust spread (1.4826 x the median absolute value, mm) of offsets; `None`
/// for fewer than 50.
fn robust_spread(offsets: &[Vec3]) -> Option<Vec3> {
    if offsets.len() < 50 {
        return None;
    }
    Some(std::array::from_fn(|a| {
        1.4826 * median(offsets.iter().map(|d| d[a].abs()).collect())
    }))
}

/// The half axes `max(base_mm, sigmas * spread_a)` (the sphere `base_mm` without a
/// spread or with `sigmas` <= 0).
fn scaled_tol(base_mm: f64, sigmas: f64, spread: Option<Vec3>) -> Vec3 {
    match spread {
        Some(s) if sigmas > 0.0 => std::array::from_fn(|a| base_mm.max(sigmas * s[a])),
        _ => [base_mm; 3],
    }
}

/// Checks of shaken predictions: per prediction, whether it survives (seen by 2 or more
/// cameras, intensity above `ghost_fraction` x the median, within the ellipsoid
/// `max_shift_mm` (half axes per world axis) of its prediction, not a duplicate of a
/// higher-priority one within `dup_mm`).
fn check_shaken(
    pred: &[IprParticle],
    shaken: &[IprParticle],
    priority: &[usize],
    ghost_fraction: f64,
    max_shift_mm: Vec3,
    dup_mm: f64,
) -> Vec<bool> {
    let med = median(shaken.iter().map(|p| p.intensity).collect());
    let mut ok: Vec<bool> = pred
        .iter()
        .zip(shaken)
        .map(|(a, b)| {
            seen_by(b) >= 2
                && b.intensity > ghost_fraction * med
                && b.intensity > 0.0
                && within_tol(sub(b.pos, a.pos), max_shift_mm)
        })
        .collect();
    // duplicates: higher priority (longer track), then brighter, then index
    let mut order: Vec<usize> = (0..shaken.len()).filter(|&i| ok[i]).collect();
    order.sort_by(|&a, &b| {
        priority[b]
            .cmp(&priority[a])
            .then(shaken[b].intensity.total_cmp(&shaken[a].intensity))
            .then(a.cmp(&b))
    });
    let pos: Vec<Vec3> = shaken.iter().map(|p| p.pos).collect();
    let g = Grid::new(&pos, dup_mm);
    let mut taken = vec![false; shaken.len()];
    for i in order {
        if g.within(&pos, pos[i], dup_mm)
            .iter()
            .any(|&(_, j)| j != i && taken[j])
        {
            ok[i] = false;
        } else {
            taken[i] = true;
        }
    }
    ok
}

/// Runs STB over a sequence: `frames[t][k]` is camera `k`'s image of frame index `t`
/// (`cpar.imx * cpar.imy` grey values, row-major).
pub fn run_stb(
    frames: &[Vec<Vec<f32>>],
    cals: &[Calibration],
    cpar: &ControlParams,
    vpar: &VolumeParams,
    prm: &StbParams,
) -> Result<StbResult> {
    run_stb_with(frames, cals, cpar, vpar, prm, &|_| {})
}

/// [`run_stb`], calling `on_frame` after each frame of the forward pass (progress).
pub fn run_stb_with(
    frames: &[Vec<Vec<f32>>],
    cals: &[Calibration],
    cpar: &ControlParams,
    vpar: &VolumeParams,
    prm: &StbParams,
    on_frame: &dyn Fn(&FrameStats),
) -> Result<StbResult> {
    if prm.long_len < 2 || prm.min_len < 1 || prm.passes < 1 || prm.pass_window < 2 {
        return Err(Error::invalid(
            "stb",
            "long_len and pass_window must be >= 2, min_len and passes >= 1",
        ));
    }
    let mut tracks: Vec<Track> = Vec::new();
    let mut stats = Vec::with_capacity(frames.len());
    let mut spread = None;
    for (t, images) in frames.iter().enumerate() {
        let st = forward_frame(&mut tracks, &mut spread, t, images, cals, cpar, vpar, prm)?;
        on_frame(&st);
        stats.push(st);
    }
    let n = frames.len();
    let win = prm.pass_window.min(n);
    let mut later = Vec::new();
    for pass in 1..prm.passes {
        if win >= n {
            break;
        }
        // pass order: odd passes run backward in time. `tracks` is in real time here.
        let backward_in_time = pass % 2 == 1;
        let order: Vec<&Vec<Vec<f32>>> = if backward_in_time {
            frames.iter().rev().collect()
        } else {
            frames.iter().collect()
        };
        let mut pt = if backward_in_time {
            reverse_tracks(window_tracks(&tracks, n - win, n - 1, n - win), n)
        } else {
            window_tracks(&tracks, 0, win - 1, win - 1)
        };
        let mut st = Vec::with_capacity(n - win);
        for (t, images) in order.iter().enumerate().skip(win) {
            let mut s = forward_frame(&mut pt, &mut spread, t, images, cals, cpar, vpar, prm)?;
            if backward_in_time {
                s.frame = n - 1 - t;
            }
            on_frame(&s);
            st.push(s);
        }
        tracks = if backward_in_time {
            reverse_tracks(pt, n)
        } else {
            pt
        };
        later.push(st);
    }
    let mut back = Vec::new();
    if prm.backward && frames.len() >= 2 {
        for t in (0..frames.len() - 1).rev() {
            back.push(backward_frame(
                &mut tracks,
                spread,
                t,
                &frames[t],
                cals,
                cpar,
                vpar,
                prm,
            )?);
        }
    }
    tracks.retain(|tr| tr.len() >= prm.min_len);
    tracks.sort_by_key(|tr| tr.start);
    Ok(StbResult {
        tracks,
        frames: stats,
        passes: later,
        backward: back,
    })
}

/// The tracks cut to the frames `lo..=hi` (those without a point there dropped), active
/// when they cover frame `active_at` (where the next pass continues from).
fn window_tracks(tracks: &[Track], lo: usize, hi: usize, active_at: usize) -> Vec<Track> {
    tracks
        .iter()
        .filter_map(|tr| {
            let a = tr.start.max(lo);
            let b = tr.end().min(hi);
            if tr.is_empty() || a > b {
                return None;
            }
            let particles = tr.particles[a - tr.start..=b - tr.start].to_vec();
            Some(Track {
                start: a,
                active: a <= active_at && active_at <= b,
                particles,
            })
        })
        .collect()
}

/// The tracks in reversed time over `n` frames (frame index `t` -> `n - 1 - t`, points
/// reversed); applied twice it is the identity.
fn reverse_tracks(tracks: Vec<Track>, n: usize) -> Vec<Track> {
    tracks
        .into_iter()
        .map(|mut tr| {
            let end = tr.end();
            tr.particles.reverse();
            tr.start = n - 1 - end;
            tr
        })
        .collect()
}

/// Steps 2 / 2' of a forward frame: each shaken prediction `shaken[n]` of track
/// `long[n]` that passed the checks (`ok[n]`) is appended to its track, its shift from
/// the prediction `pred[n]` recorded in `offsets` and the track in `tracked_idx`; the
/// others end their track. Returns the number of tracks ended.
fn accept_shaken(
    tracks: &mut [Track],
    long: &[usize],
    shaken: Vec<IprParticle>,
    ok: &[bool],
    pred: &[IprParticle],
    offsets: &mut Vec<Vec3>,
    tracked_idx: &mut Vec<usize>,
) -> usize {
    let mut lost = 0;
    for (((&i, p), &k), q) in long.iter().zip(shaken).zip(ok).zip(pred) {
        if k {
            offsets.push(sub(p.pos, q.pos));
            tracks[i].particles.push(p);
            tracked_idx.push(i);
        } else {
            tracks[i].active = false;
            lost += 1;
        }
    }
    lost
}

/// One frame of the forward pass (module documentation, steps 1-4). `spread`: the
/// robust spread of the shaken-minus-predicted offsets of the previous frame's kept
/// tracks ([`StbParams::tol_sigmas`]), updated with this frame's.
#[allow(clippy::too_many_arguments)]
fn forward_frame(
    tracks: &mut Vec<Track>,
    spread: &mut Option<Vec3>,
    t: usize,
    images: &[Vec<f32>],
    cals: &[Calibration],
    cpar: &ControlParams,
    vpar: &VolumeParams,
    prm: &StbParams,
) -> Result<FrameStats> {
    let t0 = Instant::now();
    let setup = IprSetup::new(images, cals, cpar, vpar, &prm.ipr)?;
    let px = setup.mm_per_px;
    let bg: Vec<f32> = setup.models.iter().map(|m| m.background).collect();
    let dup_mm = prm.ipr.duplicate_px * px;
    let shift_tol = scaled_tol(prm.max_shift_px * px, prm.tol_sigmas, *spread);
    let link_tol = scaled_tol(prm.link_px * px, prm.tol_sigmas, *spread);
    // 1. predict the long active tracks
    let long: Vec<usize> = (0..tracks.len())
        .filter(|&i| {
            let tr = &tracks[i];
            tr.active && tr.len() >= prm.long_len && t > 0 && tr.end() == t - 1
        })
        .collect();
    let pred: Vec<IprParticle> = long
        .par_iter()
        .map(|&i| {
            let tr = &tracks[i];
            let pos = predict_next_deg(&tr.positions(), prm.fit_points, prm.fit_degree)
                .unwrap_or([f64::NAN; 3]);
            moved(&tr.particles[tr.len() - 1], pos, cals, cpar)
        })
        .collect();
    let full_ipr = pred.is_empty();
    let ipr_params = |base: &IprParams| IprParams {
        background: bg.clone(),
        ..base.clone()
    };
    let priority: Vec<usize> = long.iter().map(|&i| tracks[i].len()).collect();
    let (mut tracked_idx, mut lost) = (Vec::new(), 0);
    let mut offsets: Vec<Vec3> = Vec::new();
    let (new, shake_s, t1);
    if prm.joint_shake {
        // 2'. IPR on the residual of the predictions, then one joint shake of the
        // predictions and the new particles (every particle image modelled)
        let base = subtract(images, &pred, &setup.models);
        let ip = if full_ipr {
            &prm.ipr
        } else {
            &prm.residual_ipr
        };
        t1 = Instant::now();
        let mut fresh = run_ipr(&base, cals, cpar, vpar, &ipr_params(ip))?.particles;
        let ppos: Vec<Vec3> = pred.iter().map(|p| p.pos).collect();
        let g = Grid::new(&ppos, dup_mm);
        fresh.retain(|p| g.within(&ppos, p.pos, dup_mm).is_empty());
        let mut all = pred.clone();
        all.append(&mut fresh);
        if !pred.is_empty() {
            shake_all(
                &mut all,
                images,
                cals,
                cpar,
                &setup,
                &prm.ipr,
                prm.shake_iterations,
            );
        }
        let mut fresh = all.split_off(pred.len());
        let ok = check_shaken(
            &pred,
            &all,
            &priority,
            prm.ghost_fraction,
            shift_tol,
            dup_mm,
        );
        lost += accept_shaken(
            tracks,
            &long,
            all,
            &ok,
            &pred,
            &mut offsets,
            &mut tracked_idx,
        );
        if tracked_idx.len() >= 50 {
            let tracked: Vec<&IprParticle> = tracked_idx
                .iter()
                .map(|&i| &tracks[i].particles[tracks[i].len() - 1])
                .collect();
            let med = median(tracked.iter().map(|p| p.intensity).collect());
            let tpos: Vec<Vec3> = tracked.iter().map(|p| p.pos).collect();
            let g = Grid::new(&tpos, dup_mm);
            fresh.retain(|p| {
                p.intensity >= prm.new_ghost_fraction * med
                    && g.within(&tpos, p.pos, dup_mm).is_empty()
            });
        }
        fresh.retain(|p| seen_by(p) >= 2 && p.intensity > 0.0);
        new = fresh;
        shake_s = 0.0;
    } else {
        // 2. shake the predictions on the original images, check, append
        let mut shaken = pred.clone();
        shake_all(
            &mut shaken,
            images,
            cals,
            cpar,
            &setup,
            &prm.ipr,
            prm.shake_iterations,
        );
        let ok = check_shaken(
            &pred,
            &shaken,
            &priority,
            prm.ghost_fraction,
            shift_tol,
            dup_mm,
        );
        lost += accept_shaken(
            tracks,
            &long,
            shaken,
            &ok,
            &pred,
            &mut offsets,
            &mut tracked_idx,
        );
        shake_s = t0.elapsed().as_secs_f64();
        // 3. IPR on the residual
        t1 = Instant::now();
        let tracked: Vec<IprParticle> = tracked_idx
            .iter()
            .map(|&i| tracks[i].particles[tracks[i].len() - 1].clone())
            .collect();
        let mut fresh = if tracked.is_empty() {
            run_ipr(images, cals, cpar, vpar, &ipr_params(&prm.ipr))?.particles
        } else {
            let base = subtract(images, &tracked, &setup.models);
            run_ipr(&base, cals, cpar, vpar, &ipr_params(&prm.residual_ipr))?.particles
        };
        if tracked.len() >= 50 {
            let med = median(tracked.iter().map(|p| p.intensity).collect());
            fresh.retain(|p| p.intensity >= prm.new_ghost_fraction * med);
            let tpos: Vec<Vec3> = tracked.iter().map(|p| p.pos).collect();
            let g = Grid::new(&tpos, dup_mm);
            fresh.retain(|p| g.within(&tpos, p.pos, dup_mm).is_empty());
        }
        // joint re-shake of tracked and new particles
        if prm.final_shakes > 0 && !fresh.is_empty() && !tracked.is_empty() {
            let mut all = tracked;
            all.append(&mut fresh);
            shake_all(
                &mut all,
                images,
                cals,
                cpar,
                &setup,
                &prm.ipr,
                prm.final_shakes,
            );
            fresh = all.split_off(tracked_idx.len());
            for (&i, p) in tracked_idx.iter().zip(all) {
                let n = tracks[i].len();
                tracks[i].particles[n - 1] = p;
            }
            fresh.retain(|p| seen_by(p) >= 2 && p.intensity > 0.0);
        }
        new = fresh;
    }
    let ipr_s = t1.elapsed().as_secs_f64();
    // 4. link the short tracks to the new particles
    let short: Vec<usize> = (0..tracks.len())
        .filter(|&i| {
            let tr = &tracks[i];
            tr.active && tr.len() < prm.long_len && t > 0 && tr.end() == t - 1
        })
        .collect();
    // neighbour velocities: long tracks extended into t
    let nb: Vec<(Vec3, Vec3)> = tracked_idx
        .iter()
        .map(|&i| {
            let tr = &tracks[i];
            let n = tr.len();
            let (a, b) = (tr.particles[n - 2].pos, tr.particles[n - 1].pos);
            (a, sub(b, a))
        })
        .collect();
    let nb_pos: Vec<Vec3> = nb.iter().map(|x| x.0).collect();
    let nb_r = prm.neighbour_px * px;
    let nb_grid = Grid::new(&nb_pos, nb_r);
    let new_pos: Vec<Vec3> = new.iter().map(|p| p.pos).collect();
    let link_r = link_tol[0].max(link_tol[1]).max(link_tol[2]);
    let rmax = (prm.search_px.max(prm.neighbour_link_px) * px).max(link_r);
    let new_grid = Grid::new(&new_pos, rmax);
    let mut pairs: Vec<(f64, usize, usize)> = short
        .par_iter()
        .flat_map_iter(|&i| {
            let tr = &tracks[i];
            let pts = tr.positions();
            let (pred, r, ell) = if pts.len() >= 2 {
                (
                    predict_next_deg(&pts, prm.fit_points, prm.fit_degree)
                        .unwrap_or(pts[pts.len() - 1]),
                    link_r,
                    true,
                )
            } else {
                let x = pts[0];
                let near = nb_grid.within(&nb_pos, x, nb_r);
                if near.is_empty() {
                    (x, prm.search_px * px, false)
                } else {
                    let l2 = (0.3 * nb_r).powi(2);
                    let (mut w, mut v) = (0.0, [0.0; 3]);
                    for (d2, j) in near {
                        let wi = 1.0 / (1.0 + d2 / l2);
                        w += wi;
                        for k in 0..3 {
                            v[k] += wi * nb[j].1[k];
                        }
                    }
                    (
                        [x[0] + v[0] / w, x[1] + v[1] / w, x[2] + v[2] / w],
                        prm.neighbour_link_px * px,
                        false,
                    )
                }
            };
            let new_pos = &new_pos;
            new_grid
                .within(new_pos, pred, r)
                .into_iter()
                .filter(move |&(_, j)| !ell || within_tol(sub(new_pos[j], pred), link_tol))
                .map(move |(d2, j)| (d2, i, j))
        })
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut claimed = vec![false; new.len()];
    let mut extended = vec![false; tracks.len()];
    let mut link = Vec::new();
    for (_, i, j) in pairs {
        if !extended[i] && !claimed[j] {
            extended[i] = true;
            claimed[j] = true;
            link.push((i, j));
        }
    }
    let linked = link.len();
    let mut slots: Vec<Option<IprParticle>> = new.into_iter().map(Some).collect();
    for (i, j) in link {
        if let Some(p) = slots[j].take() {
            tracks[i].particles.push(p);
        }
    }
    for &i in &short {
        if !extended[i] {
            tracks[i].active = false;
        }
    }
    let mut started = 0;
    for p in slots.into_iter().flatten() {
        tracks.push(Track {
            start: t,
            particles: vec![p],
            active: true,
        });
        started += 1;
    }
    // failed short tracks are deleted
    tracks.retain(|tr| tr.active || tr.len() >= prm.min_len);
    let tracked_n = tracks.iter().filter(|tr| tr.at(t).is_some()).count();
    if let Some(sp) = robust_spread(&offsets) {
        *spread = Some(sp);
    }
    Ok(FrameStats {
        frame: t,
        predicted: long.len(),
        lost,
        new_particles: linked + started,
        linked,
        started,
        tracked: tracked_n,
        full_ipr,
        shake_s,
        ipr_s,
        wall_s: t0.elapsed().as_secs_f64(),
        shift_tol_mm: shift_tol,
    })
}

/// One frame of the backward pass: tracks starting at `t + 1` are predicted to `t`,
/// shaken on `images` (frame `t`) with the particles tracked at `t` subtracted, checked
/// as in the forward pass, and prepended. A prediction that lands within the duplicate
/// distance of the last point of a track ending at `t` merges the two tracks.
#[allow(clippy::too_many_arguments)]
fn backward_frame(
    tracks: &mut Vec<Track>,
    spread: Option<Vec3>,
    t: usize,
    images: &[Vec<f32>],
    cals: &[Calibration],
    cpar: &ControlParams,
    vpar: &VolumeParams,
    prm: &StbParams,
) -> Result<BackStats> {
    let t0 = Instant::now();
    let setup = IprSetup::new(images, cals, cpar, vpar, &prm.ipr)?;
    let px = setup.mm_per_px;
    let dup_mm = prm.ipr.duplicate_px * px;
    let shift_tol = scaled_tol(prm.max_shift_px * px, prm.tol_sigmas, spread);
    let cand: Vec<usize> = (0..tracks.len())
        .filter(|&i| tracks[i].start == t + 1 && tracks[i].len() >= 2)
        .collect();
    let fixed_idx: Vec<usize> = (0..tracks.len())
        .filter(|&i| tracks[i].at(t).is_some())
        .collect();
    let fixed: Vec<IprParticle> = fixed_idx
        .iter()
        .filter_map(|&i| tracks[i].at(t).cloned())
        .collect();
    let pred: Vec<IprParticle> = cand
        .par_iter()
        .map(|&i| {
            let tr = &tracks[i];
            let pos = predict_prev_deg(&tr.positions(), prm.fit_points, prm.fit_degree)
                .unwrap_or([f64::NAN; 3]);
            moved(&tr.particles[0], pos, cals, cpar)
        })
        .collect();
    // merges: a prediction near the end point of a track ending at t
    let fpos: Vec<Vec3> = fixed.iter().map(|p| p.pos).collect();
    let fgrid = Grid::new(&fpos, dup_mm.max(prm.link_px * px));
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (c, p) in pred.iter().enumerate() {
        for (d2, j) in fgrid.within(&fpos, p.pos, prm.link_px * px) {
            let other = &tracks[fixed_idx[j]];
            if other.end() == t && fixed_idx[j] != cand[c] {
                pairs.push((d2, c, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut merged_c = vec![false; cand.len()];
    let mut merged_f = vec![false; fixed.len()];
    let mut merges = Vec::new();
    for (_, c, j) in pairs {
        if !merged_c[c] && !merged_f[j] {
            merged_c[c] = true;
            merged_f[j] = true;
            merges.push((c, j));
        }
    }
    // shake the others against the residual of the fixed particles
    let rest: Vec<usize> = (0..cand.len()).filter(|&c| !merged_c[c]).collect();
    let rpred: Vec<IprParticle> = rest.iter().map(|&c| pred[c].clone()).collect();
    let mut shaken = rpred.clone();
    let base = subtract(images, &fixed, &setup.models);
    shake_all(
        &mut shaken,
        &base,
        cals,
        cpar,
        &setup,
        &prm.ipr,
        prm.shake_iterations,
    );
    let priority: Vec<usize> = rest.iter().map(|&c| tracks[cand[c]].len()).collect();
    let mut ok = check_shaken(
        &rpred,
        &shaken,
        &priority,
        prm.ghost_fraction,
        shift_tol,
        dup_mm,
    );
    // and not onto a fixed particle
    for (k, p) in shaken.iter().enumerate() {
        if ok[k] && !fgrid.within(&fpos, p.pos, dup_mm).is_empty() {
            ok[k] = false;
        }
    }
    let mut extended = 0;
    for ((&c, p), &k) in rest.iter().zip(shaken).zip(&ok) {
        if k {
            let tr = &mut tracks[cand[c]];
            tr.particles.insert(0, p);
            tr.start = t;
            extended += 1;
        }
    }
    let merged = merges.len();
    let mut remove = vec![false; tracks.len()];
    for (c, j) in merges {
        let (a, b) = (fixed_idx[j], cand[c]);
        let tail = std::mem::take(&mut tracks[b].particles);
        tracks[a].particles.extend(tail);
        tracks[a].active = tracks[b].active;
        remove[b] = true;
    }
    let mut it = remove.into_iter();
    tracks.retain(|_| !it.next().unwrap_or(false));
    Ok(BackStats {
        frame: t,
        predicted: cand.len(),
        extended,
        merged,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests;
