//! A uniform 3D hash grid over points (world mm) for radius queries.

use std::collections::HashMap;

use crate::vec3::Vec3;

/// Points bucketed by cells of edge `cell` mm.
#[derive(Debug, Clone)]
pub struct Grid {
    cell: f64,
    map: HashMap<[i64; 3], Vec<usize>>,
}

impl Grid {
    /// Buckets `points` (index = position in the slice); non-finite points are skipped.
    /// `cell` (mm) must be > 0; queries are exact for radii up to `cell`.
    pub fn new(points: &[Vec3], cell: f64) -> Self {
        let cell = if cell > 0.0 && cell.is_finite() {
            cell
        } else {
            1.0
        };
        let mut map: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
        for (i, p) in points.iter().enumerate() {
            if p.iter().all(|v| v.is_finite()) {
                map.entry(key(*p, cell)).or_default().push(i);
            }
        }
        Grid { cell, map }
    }

    /// Indices of the points within `r` (mm, at most the cell size) of `p`, with their
    /// squared distances, in bucket order.
    pub fn within(&self, points: &[Vec3], p: Vec3, r: f64) -> Vec<(f64, usize)> {
        let mut out = Vec::new();
        if !p.iter().all(|v| v.is_finite()) {
            return out;
        }
        let c = key(p, self.cell);
        let r2 = r * r;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(v) = self.map.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                        for &i in v {
                            let q = points[i];
                            let d2 = (0..3).map(|k| (q[k] - p[k]).powi(2)).sum::<f64>();
                            if d2 <= r2 {
                                out.push((d2, i));
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

fn key(p: Vec3, cell: f64) -> [i64; 3] {
    std::array::from_fn(|k| (p[k] / cell).floor() as i64)
}
