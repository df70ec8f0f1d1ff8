//! Small dense linear least squares (at most 4 unknowns) through the normal equations,
//! solved by Gaussian elimination with partial pivoting.

/// Largest number of unknowns.
pub const MAX_N: usize = 4;

/// Accumulates the normal equations `A^T A x = A^T b` of `n` unknowns and `K` right-hand
/// sides, row by row.
#[derive(Debug, Clone)]
pub struct Normal<const K: usize> {
    n: usize,
    ata: [[f64; MAX_N]; MAX_N],
    atb: [[f64; K]; MAX_N],
    rows: usize,
}

impl<const K: usize> Normal<K> {
    /// Empty system of `n <= MAX_N` unknowns.
    pub fn new(n: usize) -> Self {
        debug_assert!((1..=MAX_N).contains(&n));
        Normal {
            n,
            ata: [[0.0; MAX_N]; MAX_N],
            atb: [[0.0; K]; MAX_N],
            rows: 0,
        }
    }

    /// Adds the equation row `a` (first `n` entries used) with right-hand sides `b`.
    pub fn add(&mut self, a: &[f64], b: [f64; K]) {
        for i in 0..self.n {
            for j in 0..self.n {
                self.ata[i][j] += a[i] * a[j];
            }
            for k in 0..K {
                self.atb[i][k] += a[i] * b[k];
            }
        }
        self.rows += 1;
    }

    /// The solution, `x[i][k]` for unknown `i` and right-hand side `k`; `None` when the
    /// system is (numerically) singular: fewer rows than unknowns, or a pivot below
    /// `1e-10` times the largest diagonal entry.
    pub fn solve(&self) -> Option<[[f64; K]; MAX_N]> {
        let n = self.n;
        if self.rows < n {
            return None;
        }
        let mut m = self.ata;
        let mut b = self.atb;
        let scale = (0..n).map(|i| m[i][i].abs()).fold(0.0, f64::max);
        if !(scale > 0.0 && scale.is_finite()) {
            return None;
        }
        for c in 0..n {
            let p = (c..n)
                .max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))
                .unwrap_or(c);
            if m[p][c].abs() <= 1e-10 * scale {
                return None;
            }
            m.swap(c, p);
            b.swap(c, p);
            for r in c + 1..n {
                let f = m[r][c] / m[c][c];
                for j in c..n {
                    m[r][j] -= f * m[c][j];
                }
                for k in 0..K {
                    b[r][k] -= f * b[c][k];
                }
            }
        }
        let mut x = [[0.0; K]; MAX_N];
        for r in (0..n).rev() {
            for k in 0..K {
                let s: f64 = (r + 1..n).map(|j| m[r][j] * x[j][k]).sum();
                x[r][k] = (b[r][k] - s) / m[r][r];
            }
        }
        Some(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An exact line y = 2 - 3 t through four points, and a rank-deficient system.
    #[test]
    fn fits_a_line_and_refuses_singular() {
        let mut ne = Normal::<1>::new(2);
        for t in [-1.0, 0.0, 1.0, 2.0] {
            ne.add(&[1.0, t], [2.0 - 3.0 * t]);
        }
        let x = ne.solve().unwrap();
        assert!((x[0][0] - 2.0).abs() < 1e-12 && (x[1][0] + 3.0).abs() < 1e-12);
        let mut s = Normal::<1>::new(2);
        s.add(&[1.0, 1.0], [1.0]);
        s.add(&[2.0, 2.0], [2.0]);
        assert!(s.solve().is_none());
    }
}
