//! Small dense least-squares helpers with liboptv's exact operation order (`lsqadj.c`), so
//! that the Gauss-Markov adjustments of [`super::orient`] reproduce liboptv bit for bit.
//!
//! Matrices are row-major slices with an explicit row stride (`n_large`), as in liboptv,
//! which works on the leading `n` columns of a wider array.

/// `ata[i][j] = sum_k a[k][i] * a[k][j]` for `i, j < n`, over `m` rows; `a` and `ata` have
/// row stride `n_large` (liboptv's `ata`).
pub fn ata(a: &[f64], ata: &mut [f64], m: usize, n: usize, n_large: usize) {
    for i in 0..n {
        for j in 0..n {
            let mut s = 0.0;
            for k in 0..m {
                s += a[k * n_large + i] * a[k * n_large + j];
            }
            ata[i * n_large + j] = s;
        }
    }
}

/// `u[i] = sum_k a[k][i] * l[k]` for `i < n`, over `m` rows (liboptv's `atl`).
pub fn atl(u: &mut [f64], a: &[f64], l: &[f64], m: usize, n: usize, n_large: usize) {
    for (i, ui) in u.iter_mut().enumerate().take(n) {
        let mut s = 0.0;
        for k in 0..m {
            s += a[k * n_large + i] * l[k];
        }
        *ui = s;
    }
}

/// In-place Gauss-Jordan inversion of the leading `n x n` block **without pivoting**
/// (liboptv's `matinv`). A zero pivot yields non-finite entries, which callers check.
pub fn matinv(a: &mut [f64], n: usize, n_large: usize) {
    for p in 0..n {
        let pivot = 1.0 / a[p * n_large + p];
        for r in 0..n {
            if r == p {
                continue;
            }
            for c in 0..n {
                if c == p {
                    continue;
                }
                a[r * n_large + c] -= a[p * n_large + c] * a[r * n_large + p] * pivot;
            }
        }
        for c in 0..n {
            if c != p {
                a[p * n_large + c] *= -pivot;
            }
        }
        for r in 0..n {
            if r != p {
                a[r * n_large + p] *= pivot;
            }
        }
        a[p * n_large + p] = pivot;
    }
}

/// `out[j] = sum_{l < n} b[j][l] * c[l]` for `j < m`; `b` has row stride `n_large`
/// (liboptv's `matmul` with `k = 1`, the only use).
pub fn mat_vec(out: &mut [f64], b: &[f64], c: &[f64], m: usize, n: usize, n_large: usize) {
    for (j, o) in out.iter_mut().enumerate().take(m) {
        let mut s = 0.0;
        for l in 0..n {
            s += b[j * n_large + l] * c[l];
        }
        *o = s;
    }
}

#[cfg(test)]
mod tests {
    //! Values from liboptv's `check_lsqadj.c` (spec section 6.1).
    use super::*;

    /// Tolerance of `check_lsqadj.c`'s matinv test.
    const MATINV_TOL: f64 = 1e-5;

    #[test]
    fn ata_atl_matmul_of_check_lsqadj() {
        let a = [1., 0., 1., 2., 2., 4., 1., 2., 3., 2., 4., 3.];
        let mut out = [0.0; 9];
        ata(&a, &mut out, 4, 3, 3);
        assert_eq!(out, [10., 14., 18., 14., 24., 26., 18., 26., 35.]);
        let mut u = [0.0; 3];
        atl(&mut u, &a, &[1., 2., 3., 4.], 4, 3, 3);
        assert_eq!(u, [16., 26., 30.]);
        let b = [
            1., 2., 3., 0., 4., 5., 6., 0., 7., 8., 9., 0., 0., 0., 0., 0.,
        ];
        let mut r = [0.0; 3];
        mat_vec(&mut r, &b, &[10., 11., 12.], 3, 3, 4);
        assert_eq!(r, [68., 167., 266.]);
        let dm = [1., 0.2, -0.3, 0.2, 1., 0., -0.3, 0., 1.];
        mat_vec(&mut r, &dm, &[1., 1., 1.], 3, 3, 3);
        for (x, e) in r.iter().zip([0.9, 1.2, 0.7]) {
            assert!((x - e).abs() < 1e-12);
        }
    }

    #[test]
    fn matinv_of_check_lsqadj() {
        let mut a = [1., 2., 3., 0., 4., 5., 1., 0., 6.];
        matinv(&mut a, 3, 3);
        let e = [
            1.090909, -0.545455, -0.090909, 0.227273, 0.136364, -0.227273, -0.181818, 0.090909,
            0.181818,
        ];
        for (x, e) in a.iter().zip(e) {
            assert!((x - e).abs() < MATINV_TOL, "{x} vs {e}");
        }
    }
}
