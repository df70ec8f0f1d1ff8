//! Velocity gradient tensor along trajectories (Lüthi et al. 2005, section 2.4): at each
//! point, the filtered velocities of the points of the same frame within a radius are fitted
//! by a linear field `u(x) = u0 + A (x - x0)` in least squares (the point itself included);
//! `A[i][j] = du_i/dx_j`. An incompressible flow has `tr A = div u = 0`, so the measured
//! divergence tells the quality of each tensor. Vorticity `w = (A21 - A12, A02 - A20,
//! A10 - A01)` and strain rate `S = (A + A^T) / 2` follow.
//!
//! Units: positions mm, velocities in the trajectories' units (mm/frame by default), so the
//! gradient, divergence, vorticity and strain rate are in 1/frame (1/s for velocities in
//! mm/s).

use std::collections::HashMap;

use rayon::prelude::*;

use super::filter::FilteredTrajectory;
use super::lstsq::Normal;
use crate::error::{Error, Result};
use crate::vec3::Vec3;

/// Parameters of [`velocity_gradients`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GradientParams {
    /// Neighbourhood radius, mm.
    pub radius: f64,
    /// Fewest points in a fit (the point included), at least 4 (the unknowns per
    /// component); fewer gives no tensor.
    pub min_points: usize,
}

impl Default for GradientParams {
    /// Radius 5 mm, at least 8 points.
    fn default() -> Self {
        GradientParams {
            radius: 5.0,
            min_points: 8,
        }
    }
}

/// The velocity gradient at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GradientPoint {
    /// `grad[i][j] = du_i / dx_j`, 1/frame (module documentation).
    pub grad: [[f64; 3]; 3],
    /// Divergence `tr A`, 1/frame.
    pub div: f64,
    /// Relative divergence `|tr A| / |A|` (`|A|` the Frobenius norm; 0 when `A = 0`):
    /// near 0 for a good tensor of an incompressible flow, of order 1 for noise.
    pub rel_div: f64,
    /// Vorticity, 1/frame.
    pub vorticity: Vec3,
    /// Strain rate `(A + A^T) / 2`, 1/frame.
    pub strain: [[f64; 3]; 3],
    /// Points in the fit (the point included).
    pub points: usize,
}

impl GradientPoint {
    /// The derived quantities of a gradient tensor.
    pub fn from_grad(grad: [[f64; 3]; 3], points: usize) -> Self {
        let div = grad[0][0] + grad[1][1] + grad[2][2];
        let fro = grad.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
        let strain =
            std::array::from_fn(|i| std::array::from_fn(|j| 0.5 * (grad[i][j] + grad[j][i])));
        GradientPoint {
            grad,
            div,
            rel_div: if fro > 0.0 { div.abs() / fro } else { 0.0 },
            vorticity: [
                grad[2][1] - grad[1][2],
                grad[0][2] - grad[2][0],
                grad[1][0] - grad[0][1],
            ],
            strain,
            points,
        }
    }
}

/// The gradient at every point of every trajectory: `out[k][i]` for point `i` of
/// `trajs[k]`, `None` where the neighbourhood has fewer than `min_points` points or they
/// lie (nearly) in a plane or on a line. Points with a non-finite position or velocity are
/// neither fitted nor used.
pub fn velocity_gradients(
    trajs: &[FilteredTrajectory],
    params: &GradientParams,
) -> Result<Vec<Vec<Option<GradientPoint>>>> {
    if !(params.radius > 0.0 && params.radius.is_finite()) {
        return Err(Error::invalid(
            "gradient radius",
            format!("must be a positive number of mm, not {}", params.radius),
        ));
    }
    if params.min_points < 4 {
        return Err(Error::invalid(
            "gradient min_points",
            format!("must be at least 4, not {}", params.min_points),
        ));
    }
    // Points by frame: (trajectory, point index).
    let mut by_frame: HashMap<i32, Vec<(usize, usize)>> = HashMap::new();
    for (k, t) in trajs.iter().enumerate() {
        for (i, p) in t.points.iter().enumerate() {
            if p.pos.iter().chain(&p.vel).all(|x| x.is_finite()) {
                by_frame.entry(p.frame).or_default().push((k, i));
            }
        }
    }
    let frames: Vec<(i32, Vec<(usize, usize)>)> = by_frame.into_iter().collect();
    let results: Vec<Vec<PointGradient>> = frames
        .par_iter()
        .map(|(_, pts)| frame_gradients(trajs, pts, params))
        .collect();
    let mut out: Vec<Vec<Option<GradientPoint>>> =
        trajs.iter().map(|t| vec![None; t.points.len()]).collect();
    for ((k, i), g) in results.into_iter().flatten() {
        out[k][i] = g;
    }
    Ok(out)
}

/// A point (trajectory, index) and its gradient.
type PointGradient = ((usize, usize), Option<GradientPoint>);

fn frame_gradients(
    trajs: &[FilteredTrajectory],
    pts: &[(usize, usize)],
    params: &GradientParams,
) -> Vec<PointGradient> {
    let r = params.radius;
    let get = |&(k, i): &(usize, usize)| {
        let p = &trajs[k].points[i];
        (p.pos, p.vel)
    };
    let cell = |x: Vec3| -> [i64; 3] { std::array::from_fn(|c| (x[c] / r).floor() as i64) };
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (n, p) in pts.iter().enumerate() {
        grid.entry(cell(get(p).0)).or_default().push(n);
    }
    pts.iter()
        .map(|p| {
            let (x0, _) = get(p);
            let c0 = cell(x0);
            let mut ne = Normal::<3>::new(4);
            let mut count = 0;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let Some(list) = grid.get(&[c0[0] + dx, c0[1] + dy, c0[2] + dz]) else {
                            continue;
                        };
                        for &m in list {
                            let (x, u) = get(&pts[m]);
                            let d = [(x[0] - x0[0]) / r, (x[1] - x0[1]) / r, (x[2] - x0[2]) / r];
                            if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > 1.0 {
                                continue;
                            }
                            ne.add(&[1.0, d[0], d[1], d[2]], u);
                            count += 1;
                        }
                    }
                }
            }
            let g = if count >= params.min_points {
                ne.solve().map(|c| {
                    // c[1 + j][i] = r du_i/dx_j (positions scaled by 1/r).
                    let grad = std::array::from_fn(|i| std::array::from_fn(|j| c[1 + j][i] / r));
                    GradientPoint::from_grad(grad, count)
                })
            } else {
                None
            };
            (*p, g)
        })
        .collect()
}
