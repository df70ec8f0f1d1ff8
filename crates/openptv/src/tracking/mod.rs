//! liboptv's 4-frame particle tracker (Willneff / Malik; `track.c`), in memory.
//!
//! * [`track_forward`] = optv's `Tracker.full_forward()`: links every frame `first..last`
//!   to the next one, using the previous frame for the prediction and the frame after next
//!   for the quality of a link; may create particles from unused targets (`track.par`'s
//!   `add`).
//! * [`track_backward`] = `Tracker.full_backward()` on the forward results: tries to give
//!   the first particle of each forward trajectory a predecessor.
//!
//! Both work on a slice of [`FrameData`] (one per frame, `first..=last`, the content of
//! `rt_is`/`ptv_is`/`added`/`_targets`) and update it in place, as liboptv updates the
//! files. With [`TrackOptions::default`] the result equals liboptv 0.3.2's, including its
//! quirks; the options name the fixes (see `docs/tracking.md`).
//!
//! Units: positions world mm; velocity bounds mm/frame; `dangle` gon; `dacc` mm/frame^2;
//! search windows pixels.

mod backward;
pub mod candidates;
pub mod frame;
mod reach;
mod track;

pub use backward::{backward_creates, track_backward, track_backward_with};
pub use frame::{FrameData, Particle, NEXT_NONE, PREV_NONE};
pub use track::stats as search_stats;
pub use track::{track_forward, track_forward_with};

use crate::camera::Calibration;
use crate::multimedia::ray_tracing;
use crate::params::{ControlParams, TrackParams, VolumeParams};
use crate::transforms::{correct_brown_affine, pixel_to_metric};
use crate::vec3::norm;

/// liboptv's `TR_BUFSPACE`: frames in the ring.
pub const TR_BUFSPACE: usize = 4;
/// optv's `Tracker` default `flatten_tol` (mm): tolerance of the distortion correction of
/// targets when a particle is created.
pub const FLATTEN_TOL_PYTHON: f64 = 1e-4;

/// Fixes of liboptv quirks (all `false` = liboptv's behaviour by default) and execution
/// options that do not change results.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackOptions {
    /// liboptv reads a frame without `rt_is` records as "unreadable" (`num_parts = -1`):
    /// its targets are not read (the ring slot keeps the previous occupant's targets and
    /// particles, which are then searched and written under this frame's number) and the
    /// frame is written with a `-1` header. With this fix such a frame is an ordinary empty
    /// frame: its own targets are used and it is written with a `0` header.
    pub fix_empty_frames: bool,
    /// In the last forward step liboptv has no frame `step + 2` and uses the stale ring
    /// slot (frame `step - 2`) as if it were. With this fix that slot is treated as an
    /// empty frame.
    pub fix_stale_lookahead: bool,
    /// liboptv's backward pass checks new particles against `0 < y < 0` (local `Ymin =
    /// Ymax = 0`), so it never creates one. With this fix it uses the tracker's y range.
    pub fix_backward_add: bool,
    /// Tolerance (mm) of the distortion correction when a particle is created
    /// (`dist_to_flat`). `None`: optv's `Tracker` default, [`FLATTEN_TOL_PYTHON`]
    /// (liboptv's `tr_new_legacy` uses 10000).
    pub flatten_tol: Option<f64>,
    /// Work on the particles of a step in parallel (rayon). The result is identical to the
    /// sequential run (particles whose work depends on an earlier particle's creations are
    /// redone in order); `false` runs liboptv's loop strictly sequentially.
    pub parallel: bool,
    /// Search windows from 2 of the 8 box corners per camera where that provably gives the
    /// same candidates (`candidates::candsearch_in_pix_inner`), else from all 8. Same
    /// results, fewer projections; `false` projects all 8 corners always, as liboptv.
    pub fast_search: bool,
    /// Search windows and nearest-target rankings from the guarded fast refracted
    /// projection ([`crate::projection::point_to_pixel_fast`]); every decision within the
    /// projection's error bound of a tie or a window edge is redone with the exact
    /// projection, so the results are identical. `false`: exact projections only.
    pub fast_projection: bool,
}

impl Default for TrackOptions {
    fn default() -> Self {
        TrackOptions {
            fix_empty_frames: false,
            fix_stale_lookahead: false,
            fix_backward_add: false,
            flatten_tol: None,
            parallel: true,
            fast_search: true,
            fast_projection: true,
        }
    }
}

/// Statistics of one tracking step, as liboptv prints them
/// (`step: %d, curr: %d, next: %d, links: %d, lost: %d, add: %d`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepStats {
    /// Frame processed.
    pub step: i32,
    /// Particles in that frame (liboptv's `num_parts`, -1 for an unreadable frame).
    pub curr: i32,
    /// Particles in the frame linked to.
    pub next: i32,
    /// Links made (liboptv's `count1`).
    pub links: i32,
    /// Particles added (forward) or links added (backward).
    pub added: i32,
}

impl StepStats {
    /// `curr - links`, liboptv's "lost".
    pub fn lost(&self) -> i32 {
        self.curr - self.links
    }
}

/// Summary of a tracking run.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackSummary {
    /// One entry per step.
    pub steps: Vec<StepStats>,
    /// Sum of `curr` over the steps (liboptv's `npart`).
    pub npart: i64,
    /// Sum of `links` over the steps (liboptv's `nlinks`).
    pub nlinks: i64,
    /// liboptv's divisor for the averages: `last - first` forward, `last - first - 1`
    /// backward.
    pub range: i32,
}

impl TrackSummary {
    /// Average particles per step, as liboptv prints it.
    pub fn avg_particles(&self) -> f64 {
        self.npart as f64 / self.range as f64
    }

    /// Average links per step (what `trackback_c` returns).
    pub fn avg_links(&self) -> f64 {
        self.nlinks as f64 / self.range as f64
    }

    /// (average particles, average links) per step, or `None` when the pass made no step
    /// or liboptv's divisor is not positive (a backward pass over two frames, a one-frame
    /// forward pass), where [`TrackSummary::avg_particles`] is liboptv's NaN or infinity.
    pub fn averages(&self) -> Option<(f64, f64)> {
        (!self.steps.is_empty() && self.range > 0).then(|| (self.avg_particles(), self.avg_links()))
    }
}

#[cfg(test)]
mod summary_tests {
    use super::*;

    #[test]
    fn averages_need_a_step_and_a_positive_divisor() {
        let step = StepStats {
            step: 1,
            curr: 6,
            next: 5,
            links: 4,
            added: 0,
        };
        let s = |steps: Vec<StepStats>, range| TrackSummary {
            npart: steps.iter().map(|s| s.curr as i64).sum(),
            nlinks: steps.iter().map(|s| s.links as i64).sum(),
            steps,
            range,
        };
        assert_eq!(s(vec![step, step], 2).averages(), Some((6.0, 4.0)));
        // A backward pass over two frames: no step, liboptv divides 0 by 0.
        let none = s(Vec::new(), 0);
        assert!(none.avg_particles().is_nan());
        assert_eq!(none.averages(), None);
        assert_eq!(s(vec![step], 0).averages(), None);
        assert_eq!(s(Vec::new(), 3).averages(), None);
    }
}

/// The observation volume the tracker checks created particles against, as liboptv's
/// `tr_new` computes it (world mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackVolume {
    /// x range: `criteria.par`'s `X_lay` expanded by the cameras' view frusta.
    pub x: [f64; 2],
    /// y range: from 0 expanded by the frusta (liboptv starts from uninitialised memory,
    /// in practice 0).
    pub y: [f64; 2],
    /// z range: min of `Zmin_lay`, max of `Zmax_lay`.
    pub z: [f64; 2],
    /// liboptv's `lmax`: the norm of the velocity box diagonal, mm.
    pub lmax: f64,
}

/// liboptv's `volumedimension`: expands `x`/`y` (in/out, world mm) by the points where the
/// rays of the 4 image corners of every camera cross `z = zmin` and `z = zmax`; returns
/// `(zmin, zmax)` = (min of `Zmin_lay`, max of `Zmax_lay`).
pub fn volumedimension(
    x: &mut [f64; 2],
    y: &mut [f64; 2],
    vpar: &VolumeParams,
    cpar: &ControlParams,
    cals: &[Calibration],
) -> (f64, f64) {
    let mut zmin = vpar.zmin_lay[0];
    let mut zmax = vpar.zmax_lay[0];
    if vpar.zmin_lay[1] < zmin {
        zmin = vpar.zmin_lay[1];
    }
    if vpar.zmax_lay[1] > zmax {
        zmax = vpar.zmax_lay[1];
    }
    let xc = [0.0, cpar.imx as f64];
    let yc = [0.0, cpar.imy as f64];
    for cal in cals.iter().take(cpar.num_cams) {
        for &px in &xc {
            for &py in &yc {
                let (xm, ym) = pixel_to_metric(px, py, cpar);
                let (xf, yf) = correct_brown_affine(xm - cal.int.xh, ym - cal.int.yh, &cal.added);
                let ray = ray_tracing(xf, yf, cal, &cpar.mm);
                for z in [zmin, zmax] {
                    let xx = ray.vertex[0] + (z - ray.vertex[2]) * ray.dir[0] / ray.dir[2];
                    let yy = ray.vertex[1] + (z - ray.vertex[2]) * ray.dir[1] / ray.dir[2];
                    if xx > x[1] {
                        x[1] = xx;
                    }
                    if xx < x[0] {
                        x[0] = xx;
                    }
                    if yy > y[1] {
                        y[1] = yy;
                    }
                    if yy < y[0] {
                        y[0] = yy;
                    }
                }
            }
        }
    }
    (zmin, zmax)
}

impl TrackVolume {
    /// liboptv's `tr_new`: the volume from `criteria.par` and the cameras, `lmax` from the
    /// velocity bounds.
    pub fn new(
        vpar: &VolumeParams,
        cpar: &ControlParams,
        cals: &[Calibration],
        tpar: &TrackParams,
    ) -> Self {
        let mut x = vpar.x_lay;
        let mut y = [0.0, 0.0];
        let (zmin, zmax) = volumedimension(&mut x, &mut y, vpar, cpar, cals);
        let lmax = norm([
            tpar.dvxmin - tpar.dvxmax,
            tpar.dvymin - tpar.dvymax,
            tpar.dvzmin - tpar.dvzmax,
        ]);
        TrackVolume {
            x,
            y,
            z: [zmin, zmax],
            lmax,
        }
    }

    /// Strictly inside (liboptv's test for created particles); `y` given separately
    /// because the backward pass uses its own (empty) y range.
    #[inline]
    pub(crate) fn contains(&self, p: crate::vec3::Vec3, y: [f64; 2]) -> bool {
        self.x[0] < p[0]
            && p[0] < self.x[1]
            && y[0] < p[1]
            && p[1] < y[1]
            && self.z[0] < p[2]
            && p[2] < self.z[1]
    }
}

/// Everything the tracker needs besides the frames.
#[derive(Debug, Clone, Copy)]
pub struct Tracker<'a> {
    /// `ptv.par`.
    pub cpar: &'a ControlParams,
    /// One calibration per camera.
    pub cals: &'a [Calibration],
    /// `track.par`.
    pub tpar: &'a TrackParams,
    /// The volume from [`TrackVolume::new`].
    pub volume: TrackVolume,
    /// Quirk fixes.
    pub options: TrackOptions,
    /// Per camera, the diagonal corner pair `(k, 7 - k)` of the velocity box that the
    /// inner candidate searches project (`track::pair_choice`; never affects results).
    pub(crate) pairs: [usize; candidates::MAX_CAMS],
    /// Per camera, the refraction's camera constants of the fast projections
    /// (`projection::glass_cam`), computed once instead of per projected point (zero for
    /// slots beyond the calibrations, which are never projected).
    pub(crate) glass: [crate::multimedia::GlassCam; candidates::MAX_CAMS],
}

impl<'a> Tracker<'a> {
    /// A tracker as optv's `Tracker(cpar, vpar, tpar, spar, cals)` sets it up.
    pub fn new(
        cpar: &'a ControlParams,
        vpar: &VolumeParams,
        tpar: &'a TrackParams,
        cals: &'a [Calibration],
        options: TrackOptions,
    ) -> Self {
        let volume = TrackVolume::new(vpar, cpar, cals, tpar);
        Tracker {
            cpar,
            cals,
            tpar,
            pairs: track::pair_choice(cpar, cals, tpar, &volume),
            glass: std::array::from_fn(|cam| {
                cals.get(cam)
                    .map(|c| crate::projection::glass_cam(c, &cpar.mm))
                    .unwrap_or_default()
            }),
            volume,
            options,
        }
    }

    pub(crate) fn flatten_tol(&self) -> f64 {
        self.options.flatten_tol.unwrap_or(FLATTEN_TOL_PYTHON)
    }
}
