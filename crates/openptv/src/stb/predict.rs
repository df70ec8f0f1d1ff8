//! Track prediction: a per-axis least-squares polynomial over a track's last positions,
//! evaluated one frame ahead. Translation invariant (fitted relative to the last point)
//! and exact for uniform acceleration, unlike OpenLPT's "Wiener" formula (`stb_ipr.md`
//! §4.3). Units: world mm, time in frames.

use crate::vec3::Vec3;

/// The position one frame after the last of `points` (consecutive frames, oldest first,
/// world mm), from the last `max_points` positions: constant for 1 point, linear for 2,
/// quadratic for 3 or more (least squares). `None` for an empty track.
pub fn predict_next(points: &[Vec3], max_points: usize) -> Option<Vec3> {
    predict_next_deg(points, max_points, 2)
}

/// [`predict_next`] with the polynomial degree at most `max_deg` (0, 1 or 2; larger
/// values act as 2): degree `min(points - 1, max_deg)`. A linear fit over 5 noisy points
/// extrapolates with ~1.0 x the position noise, the quadratic one with ~2.3 x (3 points:
/// 4.4 x), at the price of a bias of half the acceleration.
pub fn predict_next_deg(points: &[Vec3], max_points: usize, max_deg: usize) -> Option<Vec3> {
    let m = points.len().min(max_points.max(1));
    let last = *points.last()?;
    if m == 1 || max_deg == 0 {
        return Some(last);
    }
    let tail = &points[points.len() - m..];
    let deg = if m == 2 || max_deg == 1 { 1 } else { 2 };
    // times -(m-1)..=0, positions relative to the last point
    let t: Vec<f64> = (0..m).map(|i| i as f64 - (m - 1) as f64).collect();
    let mut out = last;
    for a in 0..3 {
        let y: Vec<f64> = tail.iter().map(|p| p[a] - last[a]).collect();
        let c = poly_fit(&t, &y, deg)?;
        let x = 1.0;
        let v = c[0] + c[1] * x + c[2] * x * x;
        out[a] = last[a] + v;
    }
    Some(out)
}

/// The position one frame before the first of `points` (oldest first): [`predict_next`]
/// over the reversed series.
pub fn predict_prev(points: &[Vec3], max_points: usize) -> Option<Vec3> {
    predict_prev_deg(points, max_points, 2)
}

/// [`predict_prev`] with the degree at most `max_deg` ([`predict_next_deg`]).
pub fn predict_prev_deg(points: &[Vec3], max_points: usize, max_deg: usize) -> Option<Vec3> {
    let m = points.len().min(max_points.max(1));
    let rev: Vec<Vec3> = points[..m].iter().rev().copied().collect();
    predict_next_deg(&rev, max_points, max_deg)
}

/// Least-squares coefficients `[c0, c1, c2]` (c2 = 0 for degree 1) of `y ~ sum c_j t^j`.
fn poly_fit(t: &[f64], y: &[f64], deg: usize) -> Option<[f64; 3]> {
    let n = deg + 1;
    let mut a = [[0.0f64; 3]; 3];
    let mut b = [0.0f64; 3];
    for (&ti, &yi) in t.iter().zip(y) {
        let pw = [1.0, ti, ti * ti];
        for r in 0..n {
            b[r] += pw[r] * yi;
            for c in 0..n {
                a[r][c] += pw[r] * pw[c];
            }
        }
    }
    // Gaussian elimination with partial pivoting on the n x n system
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..n {
            let f = a[r][col] / a[col][col];
            for c in col..n {
                a[r][c] -= f * a[col][c];
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = [0.0f64; 3];
    for r in (0..n).rev() {
        let mut s = b[r];
        for c in r + 1..n {
            s -= a[r][c] * x[c];
        }
        x[r] = s / a[r][r];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform acceleration x(t) = x0 + v t + a t^2 / 2 is predicted exactly (round-off
    /// only, 1e-9 mm) from 3 to 6 points, far from and at the origin (OpenLPT's predictor
    /// is biased in both cases, `stb_ipr.md` §4.3).
    #[test]
    fn uniform_acceleration_predicted_exactly() {
        const TOL_MM: f64 = 1e-9;
        for x0 in [[0.0, 0.0, 0.0], [1.5, -20.0, 300.0]] {
            let (v, acc) = ([0.5, -0.3, 0.05], [0.02, 0.01, -0.04]);
            let at = |t: f64| -> Vec3 {
                std::array::from_fn(|k| x0[k] + v[k] * t + 0.5 * acc[k] * t * t)
            };
            for n in 3..=6 {
                let pts: Vec<Vec3> = (0..n).map(|i| at(i as f64)).collect();
                let p = predict_next(&pts, 6).unwrap();
                let want = at(n as f64);
                for k in 0..3 {
                    assert!((p[k] - want[k]).abs() < TOL_MM, "n {n}: {p:?} vs {want:?}");
                }
                let b = predict_prev(&pts, 6).unwrap();
                let want = at(-1.0);
                for k in 0..3 {
                    assert!((b[k] - want[k]).abs() < TOL_MM, "back n {n}: {b:?}");
                }
            }
        }
    }

    /// Two points extrapolate linearly, one point stays; uniform motion is exact.
    #[test]
    fn short_tracks() {
        let p = predict_next(&[[1.0, 2.0, 3.0], [1.5, 2.0, 2.0]], 6).unwrap();
        assert_eq!(p, [2.0, 2.0, 1.0]);
        assert_eq!(predict_next(&[[1.0, 2.0, 3.0]], 6), Some([1.0, 2.0, 3.0]));
        assert_eq!(predict_next(&[], 6), None);
    }

    /// Degree 1: uniform motion is exact from 2-6 points, forward and backward. Under
    /// uniform acceleration (x = a t^2 / 2) the least-squares line through t = 0..4 is
    /// t^2 ~ 4t - 2 (closed form), so t = 5 is predicted at a/2 * 18 instead of a/2 * 25.
    /// Degree 0 keeps the last point.
    #[test]
    fn linear_degree() {
        const TOL_MM: f64 = 1e-9;
        let (x0, v) = ([1.0, -2.0, 30.0], [0.3, 0.1, -0.2]);
        for n in 2..=6 {
            let pts: Vec<Vec3> = (0..n)
                .map(|i| std::array::from_fn(|k| x0[k] + v[k] * i as f64))
                .collect();
            let p = predict_next_deg(&pts, 6, 1).unwrap();
            let b = predict_prev_deg(&pts, 6, 1).unwrap();
            for k in 0..3 {
                assert!((p[k] - (x0[k] + v[k] * n as f64)).abs() < TOL_MM);
                assert!((b[k] - (x0[k] - v[k])).abs() < TOL_MM);
            }
        }
        let acc = 0.04;
        let pts: Vec<Vec3> = (0..5)
            .map(|i| [0.5 * acc * (i * i) as f64, 0.0, 0.0])
            .collect();
        let p = predict_next_deg(&pts, 5, 1).unwrap();
        assert!((p[0] - 0.5 * acc * 18.0).abs() < TOL_MM, "{p:?}");
        assert_eq!(predict_next_deg(&pts, 5, 0), Some(pts[4]));
    }
}
