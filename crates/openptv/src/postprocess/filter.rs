//! Trajectory filtering by a moving polynomial fit (Lüthi et al. 2005, section 2.3): at every
//! frame of a track, one least-squares polynomial in time over a window of `2h + 1` frames
//! gives the filtered position (its value), velocity (first derivative), acceleration
//! (second) and jerk (third), so the three are consistent with each other.
//!
//! * Time in frames, positions in world mm: velocity mm/frame, acceleration mm/frame²,
//!   jerk mm/frame³ ([`FilteredTrajectory::scaled`] for seconds).
//! * The window is centred on the point where the track allows, and shifted to stay inside
//!   the track at its ends (so the fit is never extrapolated beyond the data); a track
//!   shorter than the window is fitted whole. Frames without a measurement (a bridged gap,
//!   [`super::validate::bridge_gaps`]) and flagged outliers are left out of the fits; the
//!   fit's order drops to what the remaining samples allow ([`flags::REDUCED`]).
//! * Outliers: the measured position farthest from its fit (3D distance, mm), when farther
//!   than `outlier_sigmas` times the noise, is flagged [`flags::OUTLIER`] and left out of the
//!   fits; this repeats until no point is beyond the threshold (at most a quarter of the
//!   track's points). An outlier's filtered values come from its neighbours; it stays in
//!   the output with its raw position.
//! * The noise is measured from the data ([`estimate_noise`]) and the window can be chosen
//!   from it ([`choose_half_window`]).

use rayon::prelude::*;

use super::lstsq::Normal;
use super::validate::Track;
use crate::error::{Error, Result};
use crate::vec3::Vec3;

/// Bits of [`FilteredPoint::flags`]. A point with flags is kept in every output; the flags
/// say why it is suspect.
pub mod flags {
    /// The measured position is farther than the outlier threshold from the fit; it was left
    /// out of the fits.
    pub const OUTLIER: u8 = 1;
    /// |acceleration| above [`super::super::ValidateParams::max_acc`].
    pub const ACC_LIMIT: u8 = 2;
    /// |jerk| above [`super::super::ValidateParams::max_jerk`].
    pub const JERK_LIMIT: u8 = 4;
    /// No measurement in this frame: a point inside a bridged gap, from the fit only.
    pub const BRIDGED: u8 = 8;
    /// Fewer samples in the window than the fit's order needs: the order was lowered.
    pub const REDUCED: u8 = 16;
}

/// Parameters of the moving polynomial fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterParams {
    /// Half width `h` of the window, frames: the fit spans `2h + 1` frames (at least 1).
    pub half_window: usize,
    /// Order of the polynomial, 1 (velocity only, zero acceleration) to 3 (cubic, as Lüthi
    /// et al. 2005; the default).
    pub order: usize,
    /// Position noise, mm (standard deviation per component), for the outlier test.
    pub noise: f64,
    /// Outlier threshold in units of `noise` (3D distance of the measurement from the fit);
    /// `None` (or a zero `noise`) flags no outliers.
    pub outlier_sigmas: Option<f64>,
}

impl Default for FilterParams {
    /// A cubic over 11 frames (h = 5), no outlier test.
    fn default() -> Self {
        FilterParams {
            half_window: 5,
            order: 3,
            noise: 0.0,
            outlier_sigmas: None,
        }
    }
}

impl FilterParams {
    /// Checks the ranges (order 1..=3, half window >= 1, finite noise >= 0, threshold > 0).
    pub fn validate(&self) -> Result<()> {
        if !(1..=3).contains(&self.order) {
            return Err(Error::invalid(
                "filter order",
                format!("must be 1, 2 or 3, not {}", self.order),
            ));
        }
        if self.half_window == 0 {
            return Err(Error::invalid(
                "filter half window",
                "must be at least 1 frame",
            ));
        }
        if !(self.noise >= 0.0 && self.noise.is_finite()) {
            return Err(Error::invalid(
                "filter noise",
                format!("must be a finite number of mm >= 0, not {}", self.noise),
            ));
        }
        if let Some(k) = self.outlier_sigmas {
            if !(k > 0.0 && k.is_finite()) {
                return Err(Error::invalid(
                    "outlier threshold",
                    format!("must be a positive number of noise sigmas, not {k}"),
                ));
            }
        }
        Ok(())
    }
}

/// One frame of a filtered trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilteredPoint {
    /// Frame number.
    pub frame: i32,
    /// Measured position, world mm; `None` inside a bridged gap.
    pub raw: Option<Vec3>,
    /// Filtered position, world mm.
    pub pos: Vec3,
    /// Velocity, mm/frame.
    pub vel: Vec3,
    /// Acceleration, mm/frame² (zero for a first-order fit).
    pub acc: Vec3,
    /// Jerk (time derivative of the acceleration), mm/frame³ (zero below a cubic).
    pub jerk: Vec3,
    /// Distance of the measured position from the filtered one, mm (NaN in a gap).
    pub residual: f64,
    /// [`flags`] bits.
    pub flags: u8,
}

/// A filtered track: one point per frame from its first to its last.
#[derive(Debug, Clone, PartialEq)]
pub struct FilteredTrajectory {
    /// The track's id ([`Track::id`]: the id of its first trajectory).
    pub id: usize,
    /// Points in frame order, consecutive frames.
    pub points: Vec<FilteredPoint>,
}

impl FilteredTrajectory {
    /// The same trajectory per second at `frame_rate` frames/s: velocities times the rate,
    /// accelerations times its square, jerk times its cube.
    pub fn scaled(mut self, frame_rate: f64) -> Self {
        let (r, r2, r3) = (frame_rate, frame_rate.powi(2), frame_rate.powi(3));
        for p in &mut self.points {
            p.vel = p.vel.map(|c| c * r);
            p.acc = p.acc.map(|c| c * r2);
            p.jerk = p.jerk.map(|c| c * r3);
        }
        self
    }
}

/// Fit of one window: (position, velocity, acceleration, jerk, order used).
type Fit = (Vec3, Vec3, Vec3, Vec3, usize);

/// The window `[a, b]` (indices) for point `i` of a track of `len` frames.
fn window(i: usize, len: usize, h: usize) -> (usize, usize) {
    let w = 2 * h + 1;
    if len <= w {
        return (0, len - 1);
    }
    let a = i.saturating_sub(h).min(len - w);
    (a, a + w - 1)
}

/// Polynomial fit at index `i` over the samples `use_it` allows; `None` without samples.
fn fit_at(
    pos: &[Option<Vec3>],
    use_it: &dyn Fn(usize) -> bool,
    i: usize,
    h: usize,
    order: usize,
) -> Option<Fit> {
    let (a, b) = window(i, pos.len(), h);
    let n = (a..=b).filter(|&j| use_it(j)).count();
    if n == 0 {
        return None;
    }
    let q = order.min(n - 1);
    let s = h.max(1) as f64;
    let mut ne = Normal::<3>::new(q + 1);
    for j in (a..=b).filter(|&j| use_it(j)) {
        let t = (j as f64 - i as f64) / s;
        let row = [1.0, t, t * t, t * t * t];
        ne.add(&row[..=q], pos[j]?);
    }
    // A window with n >= q + 1 distinct times is never singular; guard anyway by lowering
    // the order.
    let mut q = q;
    let c = loop {
        if let Some(c) = ne.solve() {
            break c;
        }
        if q == 0 {
            return None;
        }
        q -= 1;
        let mut lower = Normal::<3>::new(q + 1);
        for j in (a..=b).filter(|&j| use_it(j)) {
            let t = (j as f64 - i as f64) / s;
            let row = [1.0, t, t * t, t * t * t];
            lower.add(&row[..=q], pos[j]?);
        }
        ne = lower;
    };
    let coef = |k: usize, f: f64| -> Vec3 {
        if k <= q {
            [c[k][0] * f, c[k][1] * f, c[k][2] * f]
        } else {
            [0.0; 3]
        }
    };
    Some((
        coef(0, 1.0),
        coef(1, 1.0 / s),
        coef(2, 2.0 / (s * s)),
        coef(3, 6.0 / (s * s * s)),
        q,
    ))
}

fn dist(a: Vec3, b: Vec3) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Filters one track (module documentation). Errors: invalid parameters only.
pub fn filter_trajectory(track: &Track, params: &FilterParams) -> Result<FilteredTrajectory> {
    params.validate()?;
    let pos = &track.pos;
    let (h, order) = (params.half_window, params.order);
    let mut outlier = vec![false; pos.len()];
    // No test at zero noise: every deviation would be an outlier.
    if let Some(k) = params.outlier_sigmas.filter(|_| params.noise > 0.0) {
        // One outlier at a time, the worst first: a spike pulls the fits of its neighbours,
        // which must not be flagged for it.
        let limit = k * params.noise;
        let max_outliers = pos.len() / 4;
        for _ in 0..max_outliers {
            let good = |j: usize| pos[j].is_some() && !outlier[j];
            let worst = (0..pos.len())
                .filter(|&i| good(i))
                .filter_map(|i| {
                    let fit = fit_at(pos, &good, i, h, order)?;
                    Some((dist(pos[i]?, fit.0), i))
                })
                .max_by(|a, b| a.0.total_cmp(&b.0));
            match worst {
                Some((d, i)) if d > limit => outlier[i] = true,
                _ => break,
            }
        }
    }
    let good = |j: usize| pos[j].is_some() && !outlier[j];
    let measured = |j: usize| pos[j].is_some();
    let points = (0..pos.len())
        .map(|i| {
            let fit =
                fit_at(pos, &good, i, h, order).or_else(|| fit_at(pos, &measured, i, h, order));
            let (p, v, a, jk, q) =
                fit.unwrap_or(([f64::NAN; 3], [f64::NAN; 3], [0.0; 3], [0.0; 3], 0));
            let mut fl = 0u8;
            if outlier[i] {
                fl |= flags::OUTLIER;
            }
            if pos[i].is_none() {
                fl |= flags::BRIDGED;
            }
            if q < order {
                fl |= flags::REDUCED;
            }
            FilteredPoint {
                frame: track.first_frame + i as i32,
                raw: pos[i],
                pos: p,
                vel: v,
                acc: a,
                jerk: jk,
                residual: pos[i].map_or(f64::NAN, |r| dist(r, p)),
                flags: fl,
            }
        })
        .collect();
    Ok(FilteredTrajectory {
        id: track.id,
        points,
    })
}

/// [`filter_trajectory`] for every track (in parallel), in the order given.
pub fn filter_trajectories(
    tracks: &[Track],
    params: &FilterParams,
) -> Result<Vec<FilteredTrajectory>> {
    params.validate()?;
    tracks
        .par_iter()
        .map(|t| filter_trajectory(t, params))
        .collect()
}

/// Weights `w_j`, `j = -h..=h`, of the centre value of a least-squares polynomial of order
/// `order` over `2h + 1` equally spaced samples (Savitzky-Golay smoothing weights).
pub fn centre_weights(h: usize, order: usize) -> Vec<f64> {
    let n = 2 * h + 1;
    let q = order.min(n - 1);
    let s = h.max(1) as f64;
    (0..n)
        .map(|k| {
            let mut ne = Normal::<1>::new(q + 1);
            for j in 0..n {
                let t = (j as f64 - h as f64) / s;
                let row = [1.0, t, t * t, t * t * t];
                ne.add(&row[..=q], [if j == k { 1.0 } else { 0.0 }]);
            }
            ne.solve().map_or(0.0, |c| c[0][0])
        })
        .collect()
}

/// Per component and per interior point whose full window of `2h + 1` frames is measured:
/// the measured minus the centre value of the fit, in mm.
fn centre_residuals(tracks: &[Track], h: usize, order: usize) -> Vec<f64> {
    let w = centre_weights(h, order);
    let n = w.len();
    let mut out = Vec::new();
    for t in tracks {
        if t.pos.len() < n {
            continue;
        }
        for a in 0..=t.pos.len() - n {
            let win = &t.pos[a..a + n];
            if win.iter().any(Option::is_none) {
                continue;
            }
            let centre = win[h].unwrap_or([0.0; 3]);
            for c in 0..3 {
                let fit: f64 = win
                    .iter()
                    .zip(&w)
                    .map(|(p, wj)| p.map_or(0.0, |p| p[c]) * wj)
                    .sum();
                out.push(centre[c] - fit);
            }
        }
    }
    out
}

/// Position noise, mm (standard deviation per component), measured from the tracks: the
/// residuals of the centre of a cubic fit over 7 frames (at every point whose 7 frames are
/// measured), divided by their expected share of the noise (`sqrt(1 - w_0)`, `w_0 = 1/3`),
/// as a robust spread (1.4826 times the median absolute value). The smooth motion of a
/// particle barely enters a cubic over 7 frames, so this measures the noise of the
/// positions. `None` when no track has 7 measured frames in a row.
pub fn estimate_noise(tracks: &[Track]) -> Option<f64> {
    let mut r: Vec<f64> = centre_residuals(tracks, 3, 3)
        .into_iter()
        .map(f64::abs)
        .collect();
    if r.is_empty() {
        return None;
    }
    r.sort_by(f64::total_cmp);
    let med = r[r.len() / 2];
    let w0 = centre_weights(3, 3)[3];
    Some(1.4826 * med / (1.0 - w0).sqrt())
}

/// The widest half window `h <= max_half` whose fit the measured noise explains: at every
/// `h` from the smallest with a residual degree of freedom up, the mean square centre
/// residual (per component, over the points with a full measured window) is compared with
/// what noise `noise` alone gives, `noise² (1 - w_0(h))`; the first `h` where the excess
/// (the square of the fit's bias, mm²) exceeds `noise² / 4` (a bias of half the noise)
/// ends the search, and the last `h` before it is returned. Fewer than 30 residuals at an
/// `h` also end it. At least the smallest `h` is returned.
pub fn choose_half_window(tracks: &[Track], order: usize, noise: f64, max_half: usize) -> usize {
    let h_min = (order + 1).div_ceil(2).max(1);
    let mut best = h_min;
    for h in h_min..=max_half.max(h_min) {
        let r = centre_residuals(tracks, h, order);
        if r.len() < 30 {
            break;
        }
        let ms = r.iter().map(|x| x * x).sum::<f64>() / r.len() as f64;
        let w0 = centre_weights(h, order)[h];
        let excess = ms - noise * noise * (1.0 - w0);
        if excess > 0.25 * noise * noise {
            break;
        }
        best = h;
    }
    best
}
