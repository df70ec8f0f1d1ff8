//! Eulerian statistics: the filtered velocities of a frame range binned onto a regular grid
//! of boxes, with count, mean and RMS fluctuation per bin.
//!
//! Units: grid corners in world mm; velocities in the trajectories' units (mm/frame by
//! default).

use super::filter::FilteredTrajectory;
use crate::error::{Error, Result};
use crate::vec3::Vec3;

/// A regular grid of `n[0] x n[1] x n[2]` bins filling the box `[lo, hi]` (world mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    /// Lower corner, mm.
    pub lo: Vec3,
    /// Upper corner, mm.
    pub hi: Vec3,
    /// Bins per axis (each at least 1).
    pub n: [usize; 3],
}

impl GridSpec {
    /// Checks that the box has positive extent and the counts are at least 1.
    pub fn validate(&self) -> Result<()> {
        for c in 0..3 {
            if !(self.hi[c] > self.lo[c] && self.lo[c].is_finite() && self.hi[c].is_finite()) {
                return Err(Error::invalid(
                    "grid",
                    format!(
                        "axis {c}: need finite lo < hi, got {} .. {}",
                        self.lo[c], self.hi[c]
                    ),
                ));
            }
            if self.n[c] == 0 {
                return Err(Error::invalid(
                    "grid",
                    format!("axis {c}: need at least 1 bin"),
                ));
            }
        }
        Ok(())
    }

    /// Bin size per axis, mm.
    pub fn spacing(&self) -> Vec3 {
        std::array::from_fn(|c| (self.hi[c] - self.lo[c]) / self.n[c] as f64)
    }

    /// Number of bins.
    pub fn len(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    /// Whether the grid has no bins (never after [`GridSpec::validate`]).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Index of the bin holding `p` (x fastest, then y, then z: VTK's order), `None`
    /// outside the box. The upper faces belong to the last bins.
    pub fn bin(&self, p: Vec3) -> Option<usize> {
        let d = self.spacing();
        let mut idx = [0usize; 3];
        for c in 0..3 {
            if !(p[c] >= self.lo[c] && p[c] <= self.hi[c]) {
                return None;
            }
            idx[c] = (((p[c] - self.lo[c]) / d[c]) as usize).min(self.n[c] - 1);
        }
        Some(idx[0] + self.n[0] * (idx[1] + self.n[1] * idx[2]))
    }

    /// Centre of bin `(i, j, k)`, mm.
    pub fn centre(&self, ijk: [usize; 3]) -> Vec3 {
        let d = self.spacing();
        std::array::from_fn(|c| self.lo[c] + (ijk[c] as f64 + 0.5) * d[c])
    }
}

/// Statistics per bin, in the order of [`GridSpec::bin`].
#[derive(Debug, Clone, PartialEq)]
pub struct GridStats {
    /// The grid.
    pub spec: GridSpec,
    /// First and last frame binned.
    pub frames: (i32, i32),
    /// Samples per bin.
    pub count: Vec<u64>,
    /// Mean velocity per bin (zero where the count is 0).
    pub mean: Vec<Vec3>,
    /// RMS of the velocity fluctuation (standard deviation about the mean, per component)
    /// per bin (zero where the count is below 2).
    pub rms: Vec<Vec3>,
}

/// Bins the velocities of the points of frames `first..=last` by their filtered positions.
/// Points with a non-finite position or velocity are left out.
pub fn bin_velocities(
    trajs: &[FilteredTrajectory],
    spec: &GridSpec,
    first: i32,
    last: i32,
) -> Result<GridStats> {
    spec.validate()?;
    if last < first {
        return Err(Error::invalid(
            "frame range",
            format!("first {first} is after last {last}"),
        ));
    }
    let n = spec.len();
    let mut count = vec![0u64; n];
    let mut sum = vec![[0.0f64; 3]; n];
    let mut sum2 = vec![[0.0f64; 3]; n];
    for t in trajs {
        for p in &t.points {
            if p.frame < first || p.frame > last {
                continue;
            }
            if !p.pos.iter().chain(&p.vel).all(|x| x.is_finite()) {
                continue;
            }
            if let Some(b) = spec.bin(p.pos) {
                count[b] += 1;
                for c in 0..3 {
                    sum[b][c] += p.vel[c];
                    sum2[b][c] += p.vel[c] * p.vel[c];
                }
            }
        }
    }
    let mut mean = vec![[0.0; 3]; n];
    let mut rms = vec![[0.0; 3]; n];
    for b in 0..n {
        let m = count[b] as f64;
        if count[b] >= 1 {
            mean[b] = std::array::from_fn(|c| sum[b][c] / m);
        }
        if count[b] >= 2 {
            rms[b] = std::array::from_fn(|c| {
                (((sum2[b][c] - m * mean[b][c] * mean[b][c]) / (m - 1.0)).max(0.0)).sqrt()
            });
        }
    }
    Ok(GridStats {
        spec: *spec,
        frames: (first, last),
        count,
        mean,
        rms,
    })
}
