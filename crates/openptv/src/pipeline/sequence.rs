//! The sequence stage: per frame, targets -> flat coordinates -> correspondences -> 3D
//! positions -> `rt_is` records (PyPTV's `py_sequence_loop` on liboptv), parallel over frames.
//!
//! Per frame, as PyPTV with optv 0.3.2:
//! 1. optionally sort each camera's targets by y with liboptv's quicksort and renumber them
//!    (`TargetArray.sort_y()`, done right after detection);
//! 2. flat coordinates with optv's `MatchedCoords` (tolerance [`MATCHED_COORDS_TOL_MM`],
//!    x-sorted);
//! 3. [`correspondences`], then the used targets' `tnr` = clique row;
//! 4. each clique's position by [`point_position`] from its flat coordinates (one camera:
//!    `epi_mm_2D`), giving one `rt_is` row per clique in clique order, the camera columns
//!    being the targets' numbers.
//!
//! No file access here: targets come from, and results go to, caller-supplied closures.

use rayon::prelude::*;

use crate::camera::Calibration;
use crate::correspondences::{
    assign_tnr, correspondences, flat_coords, sort_targets_y, CorrespondenceOptions, FlatCoord,
    MATCHED_COORDS_TOL_MM,
};
use crate::epipolar::epi_mm_2d;
use crate::error::Result;
use crate::formats::results::RtIsRecord;
use crate::params::{ControlParams, VolumeParams};
use crate::reconstruction::point_position;
use crate::target::{Target, CORRES_NONE};

/// Options of the sequence stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SequenceOptions {
    /// Sort each camera's targets by y (liboptv's quicksort) and renumber them first, as
    /// PyPTV does after detection. Leave off for targets already in that order (e.g. read
    /// from liboptv's `_targets` files: re-sorting may permute equal-y targets).
    pub sort_y: bool,
    /// Set every `tnr` to -1 first. liboptv / PyPTV do not: a target no clique uses keeps the
    /// `tnr` it came with (-1 after detection, but a stale row number when existing
    /// `_targets` files of an earlier run are re-read). Off by default (liboptv's behaviour).
    pub reset_tnr: bool,
    /// Correspondence options (limits, search method).
    pub corresp: CorrespondenceOptions,
}

/// The scene of a sequence run.
#[derive(Debug, Clone, Copy)]
pub struct Scene<'a> {
    /// Image size, pixel pitch, multimedia, `allCam_flag`.
    pub cpar: &'a ControlParams,
    /// Observation volume and correspondence criteria.
    pub vpar: &'a VolumeParams,
    /// One calibration per camera.
    pub cals: &'a [Calibration],
}

/// The result of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameOutput {
    /// Frame number.
    pub frame: i32,
    /// Targets per camera (pixel), with `tnr` set to the `rt_is` row using them or -1.
    pub targets: Vec<Vec<Target>>,
    /// The 3D particles (world mm), one per clique, in liboptv's order.
    pub rt_is: Vec<RtIsRecord>,
    /// Cliques per size, largest first (4 cameras: quadruplets, triplets, pairs).
    pub counts: Vec<usize>,
    /// Epipolar searches cut at the candidate limit (0 unless the scene is very dense).
    pub truncated_searches: usize,
    /// Clique stages cut at the clique limit.
    pub truncated_stages: usize,
    /// Guarded epipolar searches redone exactly ([`crate::correspondences::Correspondences::epipolar_fallbacks`]).
    pub epipolar_fallbacks: usize,
    /// 1 when the frame's clique selection was redone exactly
    /// ([`crate::correspondences::Correspondences::selection_fallbacks`]).
    pub selection_fallbacks: usize,
}

/// Correspondences and 3D positions of one frame (steps 1-4 of the module documentation).
pub fn process_frame(
    frame: i32,
    mut targets: Vec<Vec<Target>>,
    scene: &Scene,
    opts: &SequenceOptions,
) -> FrameOutput {
    let n = scene.cals.len();
    for t in targets.iter_mut() {
        if opts.sort_y {
            sort_targets_y(t);
        }
        if opts.reset_tnr {
            for x in t.iter_mut() {
                x.tnr = CORRES_NONE;
            }
        }
    }
    let flat: Vec<Vec<FlatCoord>> = (0..n)
        .into_par_iter()
        .map(|c| {
            flat_coords(
                &targets[c],
                scene.cpar,
                &scene.cals[c],
                MATCHED_COORDS_TOL_MM,
            )
        })
        .collect();
    let trefs: Vec<&[Target]> = targets.iter().map(|t| t.as_slice()).collect();
    let frefs: Vec<&[FlatCoord]> = flat.iter().map(|f| f.as_slice()).collect();
    let res = correspondences(
        &trefs,
        &frefs,
        scene.cals,
        scene.cpar,
        scene.vpar,
        &opts.corresp,
    );
    assign_tnr(&mut targets, &res);
    let mm = &scene.cpar.mm;
    let rt_is: Vec<RtIsRecord> = res
        .cliques
        .par_iter()
        .map(|c| {
            let pos = if n == 1 {
                let f = flat[0][c.flat[0].unwrap_or(0)];
                epi_mm_2d(f.x, f.y, &scene.cals[0], mm, scene.vpar)
            } else {
                let coords: Vec<Option<(f64, f64)>> = c
                    .flat
                    .iter()
                    .enumerate()
                    .map(|(cam, k)| k.map(|k| (flat[cam][k].x, flat[cam][k].y)))
                    .collect();
                point_position(&coords, scene.cals, mm).map_or([f64::NAN; 3], |(p, _)| p)
            };
            RtIsRecord {
                pos,
                p: c.pnr.clone(),
            }
        })
        .collect();
    FrameOutput {
        frame,
        targets,
        rt_is,
        counts: res.counts,
        truncated_searches: res.truncated_searches,
        truncated_stages: res.truncated_stages,
        epipolar_fallbacks: res.epipolar_fallbacks,
        selection_fallbacks: res.selection_fallbacks,
    }
}

/// Per-frame summary returned by [`run_sequence`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameSummary {
    /// Frame number.
    pub frame: i32,
    /// Targets per camera.
    pub targets: Vec<usize>,
    /// Cliques per size, largest first.
    pub counts: Vec<usize>,
    /// Number of 3D particles.
    pub points: usize,
    /// Truncated epipolar searches.
    pub truncated_searches: usize,
    /// Guarded epipolar searches redone exactly, and 1 when the selection was redone.
    pub fallbacks: (usize, usize),
}

impl FrameSummary {
    /// The summary of one frame's result.
    pub fn of(out: &FrameOutput) -> Self {
        FrameSummary {
            frame: out.frame,
            targets: out.targets.iter().map(|t| t.len()).collect(),
            counts: out.counts.clone(),
            points: out.rt_is.len(),
            truncated_searches: out.truncated_searches,
            fallbacks: (out.epipolar_fallbacks, out.selection_fallbacks),
        }
    }
}

/// Runs the stage over `frames` in parallel: `load(frame)` gives the targets per camera,
/// `store(&output)` receives each frame's result (e.g. writes `_targets` and `rt_is`). The
/// first error (in frame order) is returned.
pub fn run_sequence<L, S>(
    frames: &[i32],
    scene: &Scene,
    opts: &SequenceOptions,
    load: L,
    store: S,
) -> Result<Vec<FrameSummary>>
where
    L: Fn(i32) -> Result<Vec<Vec<Target>>> + Sync,
    S: Fn(&FrameOutput) -> Result<()> + Sync,
{
    frames
        .par_iter()
        .map(|&frame| {
            let out = process_frame(frame, load(frame)?, scene, opts);
            store(&out)?;
            Ok(FrameSummary::of(&out))
        })
        .collect()
}
