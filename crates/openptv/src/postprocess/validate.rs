//! Validation of trajectories: gaps bridged or left split ([`bridge_gaps`]), acceleration
//! and jerk limits ([`flag_limits`]). Nothing is dropped: suspect points keep their place
//! and get [`super::filter::flags`] bits.
//!
//! Units: mm, frames (mm/frame² and mm/frame³ for the limits).

use crate::error::{Error, Result};
use crate::trajectories::Trajectory;
use crate::vec3::Vec3;

use super::filter::{flags, FilteredTrajectory};

/// A particle's measured positions over consecutive frames, with holes where a gap was
/// bridged.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Id: that of its first trajectory.
    pub id: usize,
    /// Frame of `pos[0]`.
    pub first_frame: i32,
    /// Position per frame from `first_frame`, world mm; `None` where no measurement joins
    /// the pieces (a bridged gap).
    pub pos: Vec<Option<Vec3>>,
    /// Ids of the trajectories joined into this track, in frame order.
    pub sources: Vec<usize>,
}

impl Track {
    /// A track of one trajectory (no gaps).
    pub fn from_trajectory(t: &Trajectory) -> Self {
        Track {
            id: t.id,
            first_frame: t.points.first().map_or(0, |p| p.frame),
            pos: t.points.iter().map(|p| Some(p.pos)).collect(),
            sources: vec![t.id],
        }
    }

    /// Last frame.
    pub fn last_frame(&self) -> i32 {
        self.first_frame + self.pos.len() as i32 - 1
    }
}

/// Parameters of the validation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValidateParams {
    /// Longest gap bridged, frames missing between two trajectories (0: no bridging, every
    /// trajectory stays its own track).
    pub max_gap: usize,
    /// Largest distance, mm, between a trajectory's start and the position the earlier
    /// trajectory predicts for it (linear extrapolation of its last two points), for the two
    /// to be joined across a gap.
    pub bridge_radius: f64,
    /// Largest |acceleration|, mm/frame²; larger is flagged [`flags::ACC_LIMIT`].
    pub max_acc: Option<f64>,
    /// Largest |jerk|, mm/frame³; larger is flagged [`flags::JERK_LIMIT`].
    pub max_jerk: Option<f64>,
}

impl Default for ValidateParams {
    /// No bridging, no limits.
    fn default() -> Self {
        ValidateParams {
            max_gap: 0,
            bridge_radius: 0.0,
            max_acc: None,
            max_jerk: None,
        }
    }
}

impl ValidateParams {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<()> {
        if self.max_gap > 0 && !(self.bridge_radius > 0.0 && self.bridge_radius.is_finite()) {
            return Err(Error::invalid(
                "bridge radius",
                format!(
                    "bridging gaps of up to {} frames needs a positive radius in mm, not {}",
                    self.max_gap, self.bridge_radius
                ),
            ));
        }
        for (what, v) in [("max_acc", self.max_acc), ("max_jerk", self.max_jerk)] {
            if let Some(v) = v {
                if !(v > 0.0 && v.is_finite()) {
                    return Err(Error::invalid(what, format!("must be positive, not {v}")));
                }
            }
        }
        Ok(())
    }
}

fn last_velocity(t: &Trajectory) -> Vec3 {
    let n = t.points.len();
    if n < 2 {
        return [0.0; 3];
    }
    let (a, b) = (t.points[n - 2].pos, t.points[n - 1].pos);
    [b[0] - a[0], b[1] - a[1], b[2] - a[2]]
}

/// Joins trajectories across gaps of 1 to `max_gap` missing frames: a trajectory ending at
/// frame `f` and one starting at `f + g + 1` are joined when the later one's first point lies
/// within `bridge_radius` of the earlier one's last point moved on by its last velocity for
/// `g + 1` frames. Candidate pairs are taken closest first, each end and each start at most
/// once; chains of joins make one track. The other trajectories stay as they are (split).
/// Tracks come in the order of their first trajectory's position in `trajs`.
///
/// Errors: invalid parameters; a trajectory with frames that are not consecutive.
pub fn bridge_gaps(trajs: &[Trajectory], params: &ValidateParams) -> Result<Vec<Track>> {
    params.validate()?;
    for t in trajs {
        if t.points.windows(2).any(|w| w[1].frame != w[0].frame + 1) || t.points.is_empty() {
            return Err(Error::invalid(
                "trajectory",
                format!(
                    "trajectory {} is empty or its frames are not consecutive",
                    t.id
                ),
            ));
        }
    }
    let n = trajs.len();
    let mut next: Vec<Option<usize>> = vec![None; n];
    let mut has_prev = vec![false; n];
    if params.max_gap > 0 {
        // Starts by frame.
        let mut starts: std::collections::BTreeMap<i32, Vec<usize>> = Default::default();
        for (k, t) in trajs.iter().enumerate() {
            starts.entry(t.points[0].frame).or_default().push(k);
        }
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (a, ta) in trajs.iter().enumerate() {
            let last = ta.points[ta.points.len() - 1];
            let v = last_velocity(ta);
            for g in 1..=params.max_gap as i32 {
                let f = last.frame + g + 1;
                let dt = (g + 1) as f64;
                let pred = [
                    last.pos[0] + v[0] * dt,
                    last.pos[1] + v[1] * dt,
                    last.pos[2] + v[2] * dt,
                ];
                for &b in starts.get(&f).into_iter().flatten() {
                    let d = super::filter_dist(trajs[b].points[0].pos, pred);
                    if d <= params.bridge_radius {
                        pairs.push((d, a, b));
                    }
                }
            }
        }
        pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
        for (_, a, b) in pairs {
            if next[a].is_none() && !has_prev[b] {
                next[a] = Some(b);
                has_prev[b] = true;
            }
        }
    }
    let mut out = Vec::new();
    for k in 0..n {
        if has_prev[k] {
            continue;
        }
        let mut track = Track::from_trajectory(&trajs[k]);
        let mut cur = k;
        while let Some(b) = next[cur] {
            let tb = &trajs[b];
            let gap = tb.points[0].frame - track.last_frame() - 1;
            track.pos.extend(std::iter::repeat_n(None, gap as usize));
            track.pos.extend(tb.points.iter().map(|p| Some(p.pos)));
            track.sources.push(tb.id);
            cur = b;
        }
        out.push(track);
    }
    Ok(out)
}

/// Flags the points whose |acceleration| or |jerk| exceed the limits of `params`
/// (the filtered values, in the units the trajectories are in). Returns the number of
/// points flagged.
pub fn flag_limits(trajs: &mut [FilteredTrajectory], params: &ValidateParams) -> usize {
    let norm = |v: Vec3| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let mut count = 0;
    for t in trajs {
        for p in &mut t.points {
            let before = p.flags;
            if params.max_acc.is_some_and(|m| norm(p.acc) > m) {
                p.flags |= flags::ACC_LIMIT;
            }
            if params.max_jerk.is_some_and(|m| norm(p.jerk) > m) {
                p.flags |= flags::JERK_LIMIT;
            }
            if p.flags & (flags::ACC_LIMIT | flags::JERK_LIMIT)
                != before & (flags::ACC_LIMIT | flags::JERK_LIMIT)
            {
                count += 1;
            }
        }
    }
    count
}
