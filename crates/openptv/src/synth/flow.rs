//! A smooth, steady, divergence-free 3D flow confined to a box, and RK4 path integration.
//!
//! The field is a 3D Taylor-Green cell spanning the box `[lo, hi]` (world mm). With
//! `X = pi (x - lo_x) / L_x` (and `Y`, `Z` likewise):
//!
//! ```text
//! u =      U L_x sin X cos Y cos Z
//! v =      U L_y cos X sin Y cos Z
//! w = -2 U L_z cos X cos Y sin Z
//! ```
//!
//! Its divergence is `U pi (1 + 1 - 2) cos X cos Y cos Z = 0`, and the normal velocity
//! vanishes on every face of the box, so exact paths never leave it. Velocities are in
//! mm/frame; `U` is chosen so that the largest speed in the box is the requested one.

use crate::vec3::{add, scale, Vec3};
use std::f64::consts::PI;

/// An axis-aligned box, world mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Box3 {
    /// Lower corner, mm.
    pub lo: Vec3,
    /// Upper corner, mm.
    pub hi: Vec3,
}

impl Box3 {
    /// Edge lengths, mm.
    pub fn size(&self) -> Vec3 {
        [
            self.hi[0] - self.lo[0],
            self.hi[1] - self.lo[1],
            self.hi[2] - self.lo[2],
        ]
    }

    /// True when `p` is inside or on the box.
    pub fn contains(&self, p: Vec3) -> bool {
        (0..3).all(|k| p[k] >= self.lo[k] && p[k] <= self.hi[k])
    }

    /// `p` moved onto the box where it lies outside.
    pub fn clamp(&self, p: Vec3) -> Vec3 {
        [
            p[0].clamp(self.lo[0], self.hi[0]),
            p[1].clamp(self.lo[1], self.hi[1]),
            p[2].clamp(self.lo[2], self.hi[2]),
        ]
    }
}

/// The Taylor-Green cell flow of the module documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellFlow {
    /// The box the cell fills, mm.
    pub bounds: Box3,
    /// Amplitude `U`, 1/frame.
    pub amp: f64,
}

impl CellFlow {
    /// A cell filling `bounds` whose largest speed is `max_speed` mm/frame (found on a
    /// 41^3 grid; the maximum of this field lies on grid points such as the face centres).
    pub fn new(bounds: Box3, max_speed: f64) -> Self {
        let unit = CellFlow { bounds, amp: 1.0 };
        const N: usize = 41;
        let s = bounds.size();
        let mut vmax = 0.0f64;
        for i in 0..N {
            for j in 0..N {
                for k in 0..N {
                    let f = |n: usize, a: usize| bounds.lo[a] + s[a] * n as f64 / (N - 1) as f64;
                    let v = unit.velocity([f(i, 0), f(j, 1), f(k, 2)]);
                    vmax = vmax.max((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
                }
            }
        }
        let amp = if vmax > 0.0 { max_speed / vmax } else { 0.0 };
        CellFlow { bounds, amp }
    }

    /// Velocity at `p` (world mm), mm/frame.
    pub fn velocity(&self, p: Vec3) -> Vec3 {
        let s = self.bounds.size();
        let a: [f64; 3] = std::array::from_fn(|k| PI * (p[k] - self.bounds.lo[k]) / s[k]);
        let (sx, cx) = a[0].sin_cos();
        let (sy, cy) = a[1].sin_cos();
        let (sz, cz) = a[2].sin_cos();
        [
            self.amp * s[0] * sx * cy * cz,
            self.amp * s[1] * cx * sy * cz,
            -2.0 * self.amp * s[2] * cx * cy * sz,
        ]
    }

    /// Velocity gradient at `p` (world mm), analytic: `g[i][j] = du_i/dx_j`, 1/frame.
    pub fn gradient(&self, p: Vec3) -> [[f64; 3]; 3] {
        let s = self.bounds.size();
        let k: [f64; 3] = std::array::from_fn(|c| PI / s[c]);
        let a: [f64; 3] = std::array::from_fn(|c| k[c] * (p[c] - self.bounds.lo[c]));
        let (sx, cx) = a[0].sin_cos();
        let (sy, cy) = a[1].sin_cos();
        let (sz, cz) = a[2].sin_cos();
        let u = self.amp;
        [
            [
                u * s[0] * k[0] * cx * cy * cz,
                -u * s[0] * k[1] * sx * sy * cz,
                -u * s[0] * k[2] * sx * cy * sz,
            ],
            [
                -u * s[1] * k[0] * sx * sy * cz,
                u * s[1] * k[1] * cx * cy * cz,
                -u * s[1] * k[2] * cx * sy * sz,
            ],
            [
                2.0 * u * s[2] * k[0] * sx * cy * sz,
                2.0 * u * s[2] * k[1] * cx * sy * sz,
                -2.0 * u * s[2] * k[2] * cx * cy * cz,
            ],
        ]
    }

    /// Divergence at `p` by central differences with step `h` mm (for tests), 1/frame.
    pub fn divergence_fd(&self, p: Vec3, h: f64) -> f64 {
        (0..3)
            .map(|k| {
                let mut a = p;
                let mut b = p;
                a[k] += h;
                b[k] -= h;
                (self.velocity(a)[k] - self.velocity(b)[k]) / (2.0 * h)
            })
            .sum()
    }

    /// Advances `p` by `dt` frames with one classical Runge-Kutta (RK4) step.
    pub fn rk4_step(&self, p: Vec3, dt: f64) -> Vec3 {
        let k1 = self.velocity(p);
        let k2 = self.velocity(add(p, scale(k1, dt / 2.0)));
        let k3 = self.velocity(add(p, scale(k2, dt / 2.0)));
        let k4 = self.velocity(add(p, scale(k3, dt)));
        let incr = add(add(k1, scale(k2, 2.0)), add(scale(k3, 2.0), k4));
        add(p, scale(incr, dt / 6.0))
    }

    /// Advances `p` by one frame in `substeps` RK4 steps, kept inside the box (the exact
    /// path cannot leave it; clamping only removes round-off).
    pub fn advance_frame(&self, p: Vec3, substeps: usize) -> Vec3 {
        let n = substeps.max(1);
        let dt = 1.0 / n as f64;
        let mut q = p;
        for _ in 0..n {
            q = self.bounds.clamp(self.rk4_step(q, dt));
        }
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vec3::{norm, sub};

    fn cell() -> CellFlow {
        let b = Box3 {
            lo: [-40.0, -30.0, -20.0],
            hi: [40.0, 50.0, 25.0],
        };
        CellFlow::new(b, 1.5)
    }

    /// Analytic property: zero divergence; finite differences with h = 1e-3 mm have a
    /// truncation error ~ h^2 |u'''| ~ 1e-8 /frame.
    #[test]
    fn divergence_free() {
        const TOL_PER_FRAME: f64 = 1e-7;
        let f = cell();
        for p in [[0.0, 0.0, 0.0], [13.0, -7.0, 4.0], [-33.0, 41.0, -18.0]] {
            let d = f.divergence_fd(p, 1e-3);
            assert!(d.abs() < TOL_PER_FRAME, "div {d} at {p:?}");
        }
    }

    /// The analytic gradient equals central differences of the velocity (h = 1e-4 mm,
    /// truncation ~ h^2 times the third derivative, ~ 1e-9 /frame) and its trace is zero.
    #[test]
    fn gradient_matches_finite_differences() {
        const TOL_PER_FRAME: f64 = 1e-7;
        let f = cell();
        for p in [[0.0, 0.0, 0.0], [13.0, -7.0, 4.0], [-33.0, 41.0, -18.0]] {
            let g = f.gradient(p);
            for j in 0..3 {
                let (mut a, mut b) = (p, p);
                a[j] += 1e-4;
                b[j] -= 1e-4;
                let (ua, ub) = (f.velocity(a), f.velocity(b));
                for i in 0..3 {
                    let fd = (ua[i] - ub[i]) / 2e-4;
                    assert!(
                        (g[i][j] - fd).abs() < TOL_PER_FRAME,
                        "{i}{j} {} {fd}",
                        g[i][j]
                    );
                }
            }
            assert!((g[0][0] + g[1][1] + g[2][2]).abs() < 1e-12);
        }
    }

    /// The speed bound is the requested one and no normal velocity leaves the faces.
    #[test]
    fn speed_and_walls() {
        let f = cell();
        let b = f.bounds;
        // Centre of the z faces: u = v = 0, |w| maximal = 2 U Lz (the grid maximum).
        let v = f.velocity([b.lo[0], b.lo[1], 0.5 * (b.lo[2] + b.hi[2])]);
        assert!((norm(v) - 1.5).abs() < 1e-9, "{v:?}");
        let on_x_face = f.velocity([b.hi[0], 3.0, 7.0]);
        assert!(on_x_face[0].abs() < 1e-12);
    }

    /// RK4 convergence: one frame in 4 substeps agrees with 64 substeps to < 1e-5 mm
    /// (error ~ dt^4), and a particle stays in the box over 500 frames.
    #[test]
    fn rk4_converges_and_stays_inside() {
        const TOL_MM: f64 = 1e-5;
        let f = cell();
        let p = [10.0, 5.0, 3.0];
        let a = f.advance_frame(p, 4);
        let b = f.advance_frame(p, 64);
        assert!(norm(sub(a, b)) < TOL_MM, "{:?}", sub(a, b));
        assert!(norm(sub(a, p)) > 0.1);
        let mut q = [39.0, 49.0, 24.0];
        for _ in 0..500 {
            q = f.advance_frame(q, 4);
            assert!(f.bounds.contains(q));
        }
    }
}
