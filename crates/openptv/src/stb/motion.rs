//! Motion from the data: the displacement per frame that STB's first links must reach,
//! measured by matching the particle clouds of consecutive frames (liboptv's
//! correspondences of the same frames, i.e. the well-separated particles), bounded by
//! `track.par`.
//!
//! A match is a pair `(p in frame t, q in frame t + 1)` that are each other's nearest
//! neighbour within the bound and pass a ratio test: `|q - p|` is below
//! [`CloudMatchOptions::ratio`] times the distance from `p` to the second-nearest point
//! of frame `t + 1`, and from `q` to the second-nearest of frame `t`. Where particles
//! move less than their spacing (the regime any tracker needs) these are the true
//! displacements of isolated particles; a conventional tracker's wide search, by
//! contrast, links unrelated particles at the bound's scale. Units: world mm, frames.

use crate::stb::grid::Grid;
use crate::vec3::{norm, sub, Vec3};

/// Options of the cloud matching.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CloudMatchOptions {
    /// Largest displacement per frame considered, mm (`track.par`'s bounds).
    pub max_mm: f64,
    /// Ratio test: nearest distance below this fraction of the second-nearest. Default
    /// 0.5.
    pub ratio: f64,
}

/// What the measured motion gives.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionEstimate {
    /// Matches used (over all pairs of consecutive frames).
    pub links: usize,
    /// Median displacement per frame, mm.
    pub median_mm: f64,
    /// 95th percentile of the displacement per frame, mm.
    pub p95_mm: f64,
    /// Largest displacement per frame, mm.
    pub max_mm: f64,
    /// Samples of the motion field: (position in frame t, displacement to frame t + 1),
    /// world mm, one per match.
    pub field: Vec<(Vec3, Vec3)>,
}

/// The nearest and second-nearest distances from `p` to `pts` within `r`, and the
/// nearest's index.
fn two_nearest(grid: &Grid, pts: &[Vec3], p: Vec3, r: f64) -> Option<(usize, f64, f64)> {
    let mut best: Option<(usize, f64)> = None;
    let mut second = f64::INFINITY;
    for (d2, j) in grid.within(pts, p, r) {
        let d = d2.sqrt();
        match best {
            Some((bj, bd)) if d < bd || (d == bd && j < bj) => {
                second = bd;
                best = Some((j, d));
            }
            Some(_) => second = second.min(d),
            None => best = Some((j, d)),
        }
    }
    best.map(|(j, d)| (j, d, second))
}

/// The mutual nearest-neighbour matches of two clouds (module documentation): per
/// match `(p, q - p)`.
pub fn match_clouds(a: &[Vec3], b: &[Vec3], opts: &CloudMatchOptions) -> Vec<(Vec3, Vec3)> {
    if a.is_empty() || b.is_empty() || opts.max_mm.is_nan() || opts.max_mm <= 0.0 {
        return Vec::new();
    }
    // The ratio test looks up to max / ratio for the second neighbour.
    let r = opts.max_mm / opts.ratio.max(1e-3);
    let (ga, gb) = (Grid::new(a, r), Grid::new(b, r));
    let mut out = Vec::new();
    for (i, &p) in a.iter().enumerate() {
        let Some((j, d, d2)) = two_nearest(&gb, b, p, r) else {
            continue;
        };
        if d > opts.max_mm || d >= opts.ratio * d2 {
            continue;
        }
        let Some((back, _, e2)) = two_nearest(&ga, a, b[j], r) else {
            continue;
        };
        if back == i && d < opts.ratio * e2 {
            out.push((p, sub(b[j], p)));
        }
    }
    out
}

/// Measures the motion from the particle clouds of consecutive frames (`clouds[t]`: the
/// positions of frame t, mm). `None` without matches.
pub fn estimate_motion(clouds: &[Vec<Vec3>], opts: &CloudMatchOptions) -> Option<MotionEstimate> {
    let field: Vec<(Vec3, Vec3)> = clouds
        .windows(2)
        .flat_map(|w| match_clouds(&w[0], &w[1], opts))
        .collect();
    if field.is_empty() {
        return None;
    }
    let mut d: Vec<f64> = field.iter().map(|x| norm(x.1)).collect();
    d.sort_by(f64::total_cmp);
    let q = |p: f64| d[((d.len() - 1) as f64 * p).round() as usize];
    Some(MotionEstimate {
        links: d.len(),
        median_mm: q(0.5),
        p95_mm: q(0.95),
        max_mm: d[d.len() - 1],
        field,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A lattice of points (spacing 5 mm) moved by a rotation-like field of up to 1 mm.
    fn clouds() -> (Vec<Vec3>, Vec<Vec3>) {
        let mut a = Vec::new();
        for i in 0..10 {
            for j in 0..10 {
                for k in 0..4 {
                    // a slight jitter so that no distances tie
                    let x = [
                        5.0 * i as f64 + 0.01 * j as f64,
                        5.0 * j as f64 + 0.01 * k as f64,
                        5.0 * k as f64 + 0.01 * i as f64,
                    ];
                    a.push(x);
                }
            }
        }
        let b = a
            .iter()
            .map(|p| [p[0] + 0.02 * p[1], p[1] - 0.02 * p[0], p[2] + 0.3])
            .collect();
        (a, b)
    }

    #[test]
    fn mutual_matches_give_the_true_displacements() {
        let (a, b) = clouds();
        let o = CloudMatchOptions {
            max_mm: 4.0,
            ratio: 0.5,
        };
        let m = match_clouds(&a, &b, &o);
        assert_eq!(m.len(), a.len());
        for (p, d) in &m {
            let truth = [0.02 * p[1], -0.02 * p[0], 0.3];
            assert!(norm(sub(*d, truth)) < 1e-12);
        }
        let e = estimate_motion(&[a.clone(), b.clone()], &o).unwrap();
        assert_eq!(e.links, a.len());
        let largest = (0.02f64 * 45.09).hypot(0.02 * 45.09).hypot(0.3);
        assert!(
            e.max_mm <= largest + 1e-9 && e.max_mm > 0.9 * largest,
            "{e:?}"
        );
        assert!(e.median_mm < e.p95_mm);
    }

    #[test]
    fn ambiguous_and_far_points_are_not_matched() {
        // Two candidates equally near: the ratio test refuses; a point beyond the bound
        // is not matched.
        let a = vec![[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]];
        let b = vec![[1.0, 0.0, 0.0], [-1.0, 0.1, 0.0], [110.0, 0.0, 0.0]];
        let o = CloudMatchOptions {
            max_mm: 4.0,
            ratio: 0.5,
        };
        assert!(match_clouds(&a, &b, &o).is_empty());
        assert!(estimate_motion(&[a, b], &o).is_none());
    }
}
