//! Which particles of a frame a link search can reach in 3D: a grid of the positions
//! (world mm) that the frame's used targets lead to, for the exact skip of searches whose
//! candidates could not pass the acceleration test (`docs/tracking.md`).

use crate::vec3::Vec3;

use super::candidates::TR_UNUSED;
use super::frame::Slot;

/// Absolute slack (mm) of [`ParticleGrid::any_within`]: far above the rounding of the
/// distances the tracker computes (coordinates below 1e6 mm round to < 1e-9 mm).
pub(crate) const REACH_MARGIN_MM: f64 = 1e-6;

/// The most grid columns/rows; beyond that the cells grow.
const MAX_CELLS_PER_SIDE: usize = 512;

/// Positions (world mm) in a grid over x and y with cells of at least the query radius,
/// plus an unsorted list of positions added later or lying outside the grid.
#[derive(Debug, Clone, Default)]
pub(crate) struct ParticleGrid {
    x0: f64,
    y0: f64,
    cell: f64,
    gw: usize,
    gh: usize,
    /// Cell `c` holds `pts[start[c]..start[c + 1]]`.
    start: Vec<u32>,
    pts: Vec<Vec3>,
    /// Positions outside the grid or inserted after it was built: always scanned.
    extra: Vec<Vec3>,
}

impl ParticleGrid {
    /// The positions `slot.x(tnr)` of every target of `slot` that is used (`tnr != -1`):
    /// every particle position a search in `slot` can return (`x4` of liboptv's
    /// `trackcorr_c_loop`), including stale rows. `cell`: grid cell size (mm), the usual
    /// query radius.
    pub(crate) fn of_slot(slot: &Slot, cell: f64) -> Self {
        let mut seen = vec![false; slot.parts.len() + 1];
        let mut pos = Vec::new();
        for t in slot.targets.iter().flatten() {
            if t.tnr == TR_UNUSED {
                continue;
            }
            // Rows past the written ones read as zeroed memory (Slot::x): one entry for all.
            let k = usize::try_from(t.tnr)
                .ok()
                .filter(|&k| k < slot.parts.len())
                .unwrap_or(slot.parts.len());
            if !seen[k] {
                seen[k] = true;
                pos.push(slot.x(t.tnr));
            }
        }
        Self::new(&pos, cell)
    }

    /// A grid of `pos` with cells of about `cell` mm (no grid, everything in the plain
    /// list, when `cell` is not a positive finite number).
    pub(crate) fn new(pos: &[Vec3], cell: f64) -> Self {
        let finite = pos.iter().filter(|p| p[0].is_finite() && p[1].is_finite());
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for p in finite {
            x0 = x0.min(p[0]);
            x1 = x1.max(p[0]);
            y0 = y0.min(p[1]);
            y1 = y1.max(p[1]);
        }
        if !(cell.is_finite() && cell > 0.0 && x0 <= x1 && y0 <= y1) {
            return ParticleGrid {
                extra: pos.to_vec(),
                ..Default::default()
            };
        }
        let span = (x1 - x0).max(y1 - y0);
        let cell = cell.max(span / MAX_CELLS_PER_SIDE as f64);
        let gw = ((x1 - x0) / cell).floor() as usize + 1;
        let gh = ((y1 - y0) / cell).floor() as usize + 1;
        let mut g = ParticleGrid {
            x0,
            y0,
            cell,
            gw,
            gh,
            start: vec![0; gw * gh + 1],
            pts: Vec::new(),
            extra: Vec::new(),
        };
        let cells: Vec<Option<usize>> = pos.iter().map(|p| g.cell_of(p)).collect();
        for c in cells.iter().flatten() {
            g.start[c + 1] += 1;
        }
        for c in 0..gw * gh {
            g.start[c + 1] += g.start[c];
        }
        let mut fill: Vec<u32> = g.start[..gw * gh].to_vec();
        g.pts = vec![[0.0; 3]; g.start[gw * gh] as usize];
        for (p, c) in pos.iter().zip(&cells) {
            match c {
                Some(c) => {
                    g.pts[fill[*c] as usize] = *p;
                    fill[*c] += 1;
                }
                None => g.extra.push(*p),
            }
        }
        g
    }

    /// The cell of `p`, `None` outside the grid (or non-finite).
    fn cell_of(&self, p: &Vec3) -> Option<usize> {
        let i = (p[0] - self.x0) / self.cell;
        let j = (p[1] - self.y0) / self.cell;
        if !(i >= 0.0 && j >= 0.0) {
            return None;
        }
        let (i, j) = (i.floor() as usize, j.floor() as usize);
        (i < self.gw && j < self.gh).then(|| j * self.gw + i)
    }

    /// Adds a position (a particle created during the step).
    pub(crate) fn insert(&mut self, p: Vec3) {
        self.extra.push(p);
    }

    /// Whether some position lies within `r` (+ [`REACH_MARGIN_MM`]) of `c` (world mm).
    /// `false` guarantees that every position `p` has `|p - c| >= r + REACH_MARGIN_MM`
    /// up to the rounding of this test (far below the margin). A NaN `r` gives `false`.
    pub(crate) fn any_within(&self, c: Vec3, r: f64) -> bool {
        let lim = r + REACH_MARGIN_MM;
        // Also a NaN radius: nothing is within it.
        if lim.is_nan() || lim <= 0.0 {
            return false;
        }
        if self.extra.iter().any(|p| within(p, &c, lim)) {
            return true;
        }
        if self.gw == 0 {
            return false;
        }
        let lo_i = ((c[0] - lim - self.x0) / self.cell).floor();
        let hi_i = ((c[0] + lim - self.x0) / self.cell).floor();
        let lo_j = ((c[1] - lim - self.y0) / self.cell).floor();
        let hi_j = ((c[1] + lim - self.y0) / self.cell).floor();
        if !(hi_i >= 0.0 && hi_j >= 0.0 && lo_i < self.gw as f64 && lo_j < self.gh as f64) {
            // Also NaN centres: no finite position is within a NaN distance.
            return false;
        }
        let clamp = |v: f64, n: usize| (v.max(0.0) as usize).min(n - 1);
        let (i0, i1) = (clamp(lo_i, self.gw), clamp(hi_i, self.gw));
        let (j0, j1) = (clamp(lo_j, self.gh), clamp(hi_j, self.gh));
        for j in j0..=j1 {
            let a = self.start[j * self.gw + i0] as usize;
            let b = self.start[j * self.gw + i1 + 1] as usize;
            if self.pts[a..b].iter().any(|p| within(p, &c, lim)) {
                return true;
            }
        }
        false
    }
}

/// `|p - c| < lim` (world mm).
#[inline]
pub(crate) fn within(p: &Vec3, c: &Vec3, lim: f64) -> bool {
    let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < lim * lim
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute(pos: &[Vec3], c: Vec3, r: f64) -> bool {
        pos.iter().any(|p| within(p, &c, r + REACH_MARGIN_MM))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        #[test]
        fn any_within_equals_the_scan(
            pos in proptest::collection::vec((-60.0f64..60.0, -60.0f64..60.0, -30.0f64..30.0), 0..80),
            added in proptest::collection::vec((-80.0f64..80.0, -80.0f64..80.0, -30.0f64..30.0), 0..3),
            queries in proptest::collection::vec((-90.0f64..90.0, -90.0f64..90.0, -40.0f64..40.0, 0.0f64..12.0), 1..40),
            cell in 0.5f64..12.0,
        ) {
            let mut pos: Vec<Vec3> = pos.iter().map(|&(x, y, z)| [x, y, z]).collect();
            let mut g = ParticleGrid::new(&pos, cell);
            for &(x, y, z) in &added {
                g.insert([x, y, z]);
                pos.push([x, y, z]);
            }
            for &(x, y, z, r) in &queries {
                prop_assert_eq!(g.any_within([x, y, z], r), brute(&pos, [x, y, z], r));
                // A query right next to a stored point.
                if let Some(p) = pos.first() {
                    let q = [p[0] + r * 0.7, p[1] - r * 0.7, p[2]];
                    prop_assert_eq!(g.any_within(q, r), brute(&pos, q, r));
                }
            }
        }
    }

    #[test]
    fn degenerate_inputs() {
        let pos = vec![[1.0, 2.0, 3.0], [f64::NAN, 0.0, 0.0]];
        for cell in [0.0, -1.0, f64::NAN, f64::INFINITY, 5.6] {
            let g = ParticleGrid::new(&pos, cell);
            assert!(g.any_within([1.0, 2.0, 3.5], 1.0));
            assert!(!g.any_within([1.0, 2.0, 5.0], 1.0));
            assert!(!g.any_within([1.0, 2.0, 3.0], f64::NAN));
            assert!(!g.any_within([f64::NAN, 2.0, 3.0], 1.0));
            assert!(!g.any_within([1.0, 2.0, 3.0], -1.0));
        }
        let empty = ParticleGrid::new(&[], 5.6);
        assert!(!empty.any_within([0.0; 3], 100.0));
        // Points far apart: the cells grow, answers stay exact.
        let far = vec![[0.0, 0.0, 0.0], [1e7, 1e7, 0.0]];
        let g = ParticleGrid::new(&far, 1.0);
        assert!(g.any_within([1e7, 1e7 + 0.5, 0.0], 1.0));
        assert!(!g.any_within([5e6, 5e6, 0.0], 1.0));
    }
}
