//! Post-processing of a tracked experiment ([`crate::postprocess`]) over its `ptv_is` files:
//! trajectories loaded ([`super::export::load_trajectories`]), gaps bridged, filtered with a
//! window from the measured noise (or given), limits flagged, velocity gradients and grid
//! statistics on request. Shared by `openptv postprocess`, `openptv plot` and the Python
//! package.

use std::path::Path;

use crate::error::{Error, Result};
use crate::postprocess::{
    bin_velocities, bridge_gaps, choose_half_window, estimate_noise, filter_trajectories,
    flag_limits, velocity_gradients, FilterParams, FilteredTrajectory, GradientParams,
    GradientPoint, GridSpec, GridStats, Track, ValidateParams,
};
use crate::trajectories::Trajectory;

/// What to compute. Lengths in mm, time in frames (the limits in mm/frame² and mm/frame³,
/// as the filter works per frame; `frame_rate` only scales the results).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PostprocessOptions {
    /// Half window of the fit, frames; `None`: chosen from the noise
    /// ([`choose_half_window`], up to `max_half_window`).
    pub half_window: Option<usize>,
    /// Largest half window the automatic choice may take, frames.
    pub max_half_window: usize,
    /// Polynomial order, 1..=3.
    pub order: usize,
    /// Position noise, mm; `None`: measured ([`estimate_noise`]).
    pub noise: Option<f64>,
    /// Outlier threshold in noise sigmas; `None`: no outlier test.
    pub outlier_sigmas: Option<f64>,
    /// Gap bridging and limits.
    pub validate: ValidateParams,
    /// Velocity gradients, when given.
    pub gradient: Option<GradientParams>,
    /// Grid statistics over the whole frame range, when given.
    pub grid: Option<GridSpec>,
    /// Frames per second: results per second (velocities mm/s, accelerations mm/s²,
    /// gradients 1/s); `None` keeps them per frame.
    pub frame_rate: Option<f64>,
}

impl Default for PostprocessOptions {
    /// Cubic, window and noise from the data (half window up to 10 frames), outliers
    /// beyond 5 sigmas flagged, no bridging, no limits, no gradients, no grid, per frame.
    fn default() -> Self {
        PostprocessOptions {
            half_window: None,
            max_half_window: 10,
            order: 3,
            noise: None,
            outlier_sigmas: Some(5.0),
            validate: ValidateParams::default(),
            gradient: None,
            grid: None,
            frame_rate: None,
        }
    }
}

/// The results of [`postprocess`].
#[derive(Debug, Clone)]
pub struct Postprocessed {
    /// Position noise used, mm (measured or given).
    pub noise: f64,
    /// Half window used, frames.
    pub half_window: usize,
    /// Tracks (after bridging).
    pub tracks: Vec<Track>,
    /// Filtered tracks, one per track.
    pub filtered: Vec<FilteredTrajectory>,
    /// Points flagged for the acceleration or jerk limits.
    pub limit_flags: usize,
    /// Gradients per point of `filtered`, when asked for.
    pub gradients: Option<Vec<Vec<Option<GradientPoint>>>>,
    /// Grid statistics, when asked for.
    pub grid: Option<GridStats>,
}

/// Post-processes trajectories already loaded (module documentation). Errors: invalid
/// options; no noise given and no track of 7 frames to measure it from.
pub fn postprocess(trajs: &[Trajectory], opts: &PostprocessOptions) -> Result<Postprocessed> {
    if let Some(r) = opts.frame_rate {
        if !(r > 0.0 && r.is_finite()) {
            return Err(Error::invalid(
                "frame rate",
                format!("must be positive, not {r}"),
            ));
        }
    }
    let tracks = bridge_gaps(trajs, &opts.validate)?;
    let noise = match opts.noise {
        Some(n) => n,
        None => estimate_noise(&tracks).ok_or_else(|| {
            Error::invalid(
                "noise",
                "no trajectory has 7 frames to measure the position noise from; give it",
            )
        })?,
    };
    let half_window = match opts.half_window {
        Some(h) => h,
        None => choose_half_window(&tracks, opts.order, noise, opts.max_half_window),
    };
    let params = FilterParams {
        half_window,
        order: opts.order,
        noise,
        outlier_sigmas: opts.outlier_sigmas,
    };
    let mut filtered = filter_trajectories(&tracks, &params)?;
    let limit_flags = flag_limits(&mut filtered, &opts.validate);
    if let Some(r) = opts.frame_rate {
        filtered = filtered.into_iter().map(|t| t.scaled(r)).collect();
    }
    let gradients = match &opts.gradient {
        Some(g) => Some(velocity_gradients(&filtered, g)?),
        None => None,
    };
    let grid = match &opts.grid {
        Some(spec) => {
            let (first, last) = frame_span(&filtered);
            Some(bin_velocities(&filtered, spec, first, last)?)
        }
        None => None,
    };
    Ok(Postprocessed {
        noise,
        half_window,
        tracks,
        filtered,
        limit_flags,
        gradients,
        grid,
    })
}

/// First and last frame of the trajectories ((0, 0) when there are none).
pub fn frame_span(trajs: &[FilteredTrajectory]) -> (i32, i32) {
    let frames = trajs.iter().flat_map(|t| t.points.iter().map(|p| p.frame));
    let (lo, hi) = frames.fold((i32::MAX, i32::MIN), |(a, b), f| (a.min(f), b.max(f)));
    if lo > hi {
        (0, 0)
    } else {
        (lo, hi)
    }
}

/// [`postprocess`] of the trajectories of at least `min_len` frames in
/// `res_dir/ptv_is.FIRST ..= LAST`.
pub fn postprocess_results(
    res_dir: &Path,
    first: i32,
    last: i32,
    min_len: usize,
    opts: &PostprocessOptions,
) -> Result<Postprocessed> {
    let trajs = super::export::load_trajectories(res_dir, first, last, min_len)?;
    postprocess(&trajs, opts)
}
