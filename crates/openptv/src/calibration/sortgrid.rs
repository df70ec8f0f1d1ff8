//! liboptv's `sortgrid`: match each calibration body point to the nearest detection around
//! its projection.

use super::PT_UNUSED;
use crate::camera::Calibration;
use crate::params::ControlParams;
use crate::projection::point_to_pixel;
use crate::target::{Target, CORRES_NONE};
use crate::vec3::Vec3;

/// liboptv's `nearest_neighbour_pix`: index of the target nearest to `(x, y)` (pixels)
/// inside the open box `|dx| < eps`, `|dy| < eps`, by Euclidean distance (first wins ties),
/// or `None`.
pub fn nearest_neighbour_pix(pix: &[Target], x: f64, y: f64, eps: f64) -> Option<usize> {
    let mut best = None;
    let mut dmin = 1e20;
    for (j, p) in pix.iter().enumerate() {
        if p.y > y - eps && p.y < y + eps && p.x > x - eps && p.x < x + eps {
            let d = ((x - p.x) * (x - p.x) + (y - p.y) * (y - p.y)).sqrt();
            if d < dmin {
                dmin = d;
                best = Some(j);
            }
        }
    }
    best
}

/// An empty slot of [`sortgrid`]'s output (`pnr = PT_UNUSED`, other fields zero; liboptv
/// leaves them uninitialised).
pub fn unused_target() -> Target {
    Target {
        pnr: PT_UNUSED,
        x: 0.0,
        y: 0.0,
        n: 0,
        nx: 0,
        ny: 0,
        sumg: 0,
        tnr: CORRES_NONE,
    }
}

/// liboptv's `sortgrid`: for every calibration point `fix[i]` (world mm) projected into
/// the image (pixels) within `eps` of the image bounds, the nearest detection within the
/// box of half-width `eps` pixels is copied to slot `i` with `pnr = i`; other slots get
/// `pnr = PT_UNUSED`. A detection may serve several points (no uniqueness), as in liboptv.
pub fn sortgrid(
    cal: &Calibration,
    cpar: &ControlParams,
    fix: &[Vec3],
    pix: &[Target],
    eps: f64,
) -> Vec<Target> {
    let (imx, imy) = (cpar.imx as f64, cpar.imy as f64);
    fix.iter()
        .enumerate()
        .map(|(i, &p)| {
            let (px, py) = point_to_pixel(p, cal, cpar);
            if px > -eps && py > -eps && px < imx + eps && py < imy + eps {
                if let Some(j) = nearest_neighbour_pix(pix, px, py, eps) {
                    let mut t = pix[j];
                    t.pnr = i as i32;
                    return t;
                }
            }
            unused_target()
        })
        .collect()
}
