//! Initial exterior orientation from a few clicked points when no usable start pose exists
//! (perspective-n-point), refraction included.
//!
//! liboptv's [`raw_orient`](super::raw_orient) is a Gauss-Newton adjustment that only
//! converges from a start a few degrees and a few percent of the distance off; PyPTV's users
//! hand-edit the `.ori` until the projected calibration body roughly matches the image
//! before clicking. [`pose_from_points`] needs no start pose: only the interior orientation
//! (principal distance, principal point, distortion), the glass vector and the media.
//!
//! Method:
//! 1. **Pinhole pose.** The clicked pixels become flat sensor coordinates (distortion and
//!    principal point removed). Starts are spread over the sphere of viewing directions
//!    (a Fibonacci lattice of [`N_DIRECTIONS`] directions towards the centroid of the
//!    points); for each, the distance follows from the ratio of the points' spread across
//!    the view to the clicked spread on the sensor, and the roll about the optical axis from
//!    a 2D Procrustes fit of the predicted to the clicked image vectors. A damped
//!    Gauss-Newton (Levenberg-Marquardt) adjustment of the six exterior parameters in air
//!    then converges from each start; poses that put a point behind the camera are dropped.
//! 2. **Refraction.** The best pinhole poses are refined with the full multimedia model
//!    (`ptv.par`'s indices and window thickness, the calibration's glass vector), the one
//!    with the smallest residual wins.
//!
//! Frames: world points in mm, clicked points in pixels (top-left origin); the adjustment's
//! residuals are flat sensor mm.

use super::CalibError;
use crate::camera::{Calibration, Exterior};
use crate::params::{ControlParams, MultimediaParams};
use crate::projection::flat_image_coord;
use crate::transforms::pixel_to_flat;
use crate::vec3::{cross, dot, norm, scale, sub, unit, Vec3};

/// Viewing directions tried as starts of the pinhole adjustment.
pub const N_DIRECTIONS: usize = 200;
/// Pinhole poses refined with refraction (the best ones, distinct poses).
const N_REFINED: usize = 4;
/// Iteration limit of one Levenberg-Marquardt adjustment.
const MAX_ITER: usize = 100;

/// Exterior orientation of a camera from `fix` (world mm) seen at `pix` (pixels, same
/// order): at least 4 points, not all on one line. `cal`'s exterior is ignored (any start,
/// also a default `.ori` with the camera at the origin and no rotation); its interior
/// orientation, distortion and glass vector are kept and used.
///
/// Returns `cal` with the new exterior (rotation matrix updated). Errors: fewer than 4
/// points, collinear points, or no pose with every point in front of the camera.
/// With 4 coplanar points and imprecise clicks two mirror-like poses can fit almost
/// equally well; the one with the smaller residual is returned (check the projected body).
pub fn pose_from_points(
    cal: &Calibration,
    cpar: &ControlParams,
    fix: &[Vec3],
    pix: &[(f64, f64)],
) -> Result<Calibration, CalibError> {
    let n = fix.len().min(pix.len());
    if n < 4 {
        return Err(CalibError::TooFewPoints { got: n, needed: 4 });
    }
    let fix = &fix[..n];
    let flat: Vec<(f64, f64)> = pix[..n]
        .iter()
        .map(|&(x, y)| pixel_to_flat(x, y, cpar, cal, 1e-9))
        .collect();
    if flat.iter().any(|f| !f.0.is_finite() || !f.1.is_finite())
        || fix.iter().any(|p| p.iter().any(|v| !v.is_finite()))
    {
        return Err(CalibError::Degenerate(
            "pose from points: a point or click is not a finite number".into(),
        ));
    }
    let centroid = scale(
        fix.iter().fold([0.0; 3], |a, p| crate::vec3::add(a, *p)),
        1.0 / n as f64,
    );
    let spread = (fix
        .iter()
        .map(|p| dot(sub(*p, centroid), sub(*p, centroid)))
        .sum::<f64>()
        / n as f64)
        .sqrt();
    let max_area = max_triangle_area(fix);
    if spread == 0.0 || max_area <= 1e-6 * spread * spread {
        return Err(CalibError::Degenerate(
            "pose from points: the points lie on one line (or coincide)".into(),
        ));
    }
    let (fx, fy) = (
        flat.iter().map(|f| f.0).sum::<f64>() / n as f64,
        flat.iter().map(|f| f.1).sum::<f64>() / n as f64,
    );
    let img_spread = (flat
        .iter()
        .map(|f| (f.0 - fx).powi(2) + (f.1 - fy).powi(2))
        .sum::<f64>()
        / n as f64)
        .sqrt();
    if img_spread == 0.0 {
        return Err(CalibError::Degenerate(
            "pose from points: all clicks are at one pixel".into(),
        ));
    }

    let problem = Problem {
        cal,
        fix,
        flat: &flat,
    };
    let mut candidates: Vec<(f64, Exterior)> = Vec::new();
    for v in fibonacci_sphere(N_DIRECTIONS) {
        let Some(start) = start_pose(&problem, v, centroid, img_spread) else {
            continue;
        };
        if let Some((cost, ext)) = problem.adjust(start, &MultimediaParams::AIR) {
            candidates.push((cost, ext));
        }
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut distinct: Vec<Exterior> = Vec::new();
    for (_, ext) in &candidates {
        let same = distinct.iter().any(|d| {
            norm(sub(d.position(), ext.position())) < 1e-3 * spread
                && (0..3).all(|i| (0..3).all(|j| (d.dm[i][j] - ext.dm[i][j]).abs() < 1e-4))
        });
        if !same {
            distinct.push(*ext);
        }
        if distinct.len() == N_REFINED {
            break;
        }
    }
    let best = distinct
        .into_iter()
        .filter_map(|ext| problem.adjust(ext, &cpar.mm))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .ok_or_else(|| {
            CalibError::Degenerate(
                "pose from points: no camera pose sees every point in front of it".into(),
            )
        })?;
    let mut out = *cal;
    out.ext = best.1;
    out.ext.update_rotation();
    Ok(out)
}

/// Largest area of a triangle of three of the points (mm^2), for the collinearity check.
fn max_triangle_area(p: &[Vec3]) -> f64 {
    let mut best = 0.0f64;
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            for k in j + 1..p.len() {
                let a = 0.5 * norm(cross(sub(p[j], p[i]), sub(p[k], p[i])));
                best = best.max(a);
            }
        }
    }
    best
}

/// `n` nearly uniform unit vectors (Fibonacci lattice).
fn fibonacci_sphere(n: usize) -> Vec<Vec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let t = golden * i as f64;
            [r * t.cos(), r * t.sin(), z]
        })
        .collect()
}

/// liboptv's angles of a rotation matrix `Rx(omega) Ry(phi) Rz(kappa)` (row-major).
fn angles(dm: &[[f64; 3]; 3]) -> (f64, f64, f64) {
    let phi = dm[0][2].clamp(-1.0, 1.0).asin();
    let omega = (-dm[1][2]).atan2(dm[2][2]);
    let kappa = (-dm[0][1]).atan2(dm[0][0]);
    (omega, phi, kappa)
}

/// A start pose looking along `v` (world, from the camera towards `centroid`): distance
/// from the spread ratio, roll from a Procrustes fit of the pinhole image vectors.
fn start_pose(p: &Problem, v: Vec3, centroid: Vec3, img_spread: f64) -> Option<Exterior> {
    let cc = p.cal.int.cc;
    let n = p.fix.len() as f64;
    // Spread of the points across the view.
    let across = (p
        .fix
        .iter()
        .map(|q| {
            let d = sub(*q, centroid);
            let along = dot(d, v);
            dot(d, d) - along * along
        })
        .sum::<f64>()
        / n)
        .sqrt();
    if across <= 0.0 || cc == 0.0 {
        return None;
    }
    let dist = cc.abs() * across / img_spread;
    // The camera's local z axis points away from the scene: zc = -v.
    let zc = scale(v, -1.0);
    let helper = if zc[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let xc = unit(cross(helper, zc));
    let yc = cross(zc, xc);
    let pos = sub(centroid, scale(v, dist));
    // Predicted pinhole image vectors of this pose (roll 0) against the clicked ones.
    let proj = |q: Vec3, xc: Vec3, yc: Vec3| {
        let d = sub(q, pos);
        let l2 = dot(d, zc);
        (-cc * dot(d, xc) / l2, -cc * dot(d, yc) / l2)
    };
    let pred: Vec<(f64, f64)> = p.fix.iter().map(|q| proj(*q, xc, yc)).collect();
    let (px, py) = mean2(&pred);
    let (ox, oy) = mean2(p.flat);
    let (mut s_dot, mut s_cross) = (0.0, 0.0);
    for (u, o) in pred.iter().zip(p.flat) {
        let (ux, uy, vx, vy) = (u.0 - px, u.1 - py, o.0 - ox, o.1 - oy);
        s_dot += ux * vx + uy * vy;
        s_cross += ux * vy - uy * vx;
    }
    // Rotating the local x/y axes by `alpha` turns the image vectors by `-alpha`.
    let alpha = -s_cross.atan2(s_dot);
    let (ca, sa) = (alpha.cos(), alpha.sin());
    let xr = crate::vec3::add(scale(xc, ca), scale(yc, sa));
    let yr = crate::vec3::add(scale(xc, -sa), scale(yc, ca));
    // dm's columns are the local axes in world coordinates.
    let dm = [
        [xr[0], yr[0], zc[0]],
        [xr[1], yr[1], zc[1]],
        [xr[2], yr[2], zc[2]],
    ];
    let (omega, phi, kappa) = angles(&dm);
    Some(Exterior::new(pos, omega, phi, kappa))
}

fn mean2(v: &[(f64, f64)]) -> (f64, f64) {
    let n = v.len() as f64;
    (
        v.iter().map(|a| a.0).sum::<f64>() / n,
        v.iter().map(|a| a.1).sum::<f64>() / n,
    )
}

/// The points, their clicks and the camera's fixed parts.
struct Problem<'a> {
    cal: &'a Calibration,
    fix: &'a [Vec3],
    flat: &'a [(f64, f64)],
}

impl Problem<'_> {
    /// Residuals (flat mm, 2 per point) of pose `x` = (x0, y0, z0, omega, phi, kappa), or
    /// `None` when a point is behind the camera or a projection is not finite.
    fn residuals(&self, x: &[f64; 6], mm: &MultimediaParams) -> Option<Vec<f64>> {
        let mut cal = *self.cal;
        cal.ext = Exterior::new([x[0], x[1], x[2]], x[3], x[4], x[5]);
        let mut r = Vec::with_capacity(2 * self.fix.len());
        for (q, o) in self.fix.iter().zip(self.flat) {
            let d = sub(*q, cal.ext.position());
            let l2 = d[0] * cal.ext.dm[0][2] + d[1] * cal.ext.dm[1][2] + d[2] * cal.ext.dm[2][2];
            if l2 >= 0.0 {
                return None;
            }
            let (xf, yf) = flat_image_coord(*q, &cal, mm);
            if !xf.is_finite() || !yf.is_finite() {
                return None;
            }
            r.push(xf - o.0);
            r.push(yf - o.1);
        }
        Some(r)
    }

    /// Levenberg-Marquardt adjustment of the six exterior parameters from `start` in media
    /// `mm`; the final cost (sum of squared flat mm) and pose.
    fn adjust(&self, start: Exterior, mm: &MultimediaParams) -> Option<(f64, Exterior)> {
        let mut x = [
            start.x0,
            start.y0,
            start.z0,
            start.omega,
            start.phi,
            start.kappa,
        ];
        let mut r = self.residuals(&x, mm)?;
        let mut cost: f64 = r.iter().map(|v| v * v).sum();
        let scale_pos = norm(start.position()).max(1.0);
        let steps = [
            1e-7 * scale_pos,
            1e-7 * scale_pos,
            1e-7 * scale_pos,
            1e-7,
            1e-7,
            1e-7,
        ];
        let mut lambda = 1e-3;
        for _ in 0..MAX_ITER {
            // Central-difference Jacobian.
            let m = r.len();
            let mut jac = vec![[0.0f64; 6]; m];
            for k in 0..6 {
                let (mut xp, mut xm) = (x, x);
                xp[k] += steps[k];
                xm[k] -= steps[k];
                let (rp, rm) = (self.residuals(&xp, mm)?, self.residuals(&xm, mm)?);
                for i in 0..m {
                    jac[i][k] = (rp[i] - rm[i]) / (2.0 * steps[k]);
                }
            }
            let mut jtj = [[0.0f64; 6]; 6];
            let mut jtr = [0.0f64; 6];
            for (row, ri) in jac.iter().zip(&r) {
                for a in 0..6 {
                    jtr[a] += row[a] * ri;
                    for b in 0..6 {
                        jtj[a][b] += row[a] * row[b];
                    }
                }
            }
            let mut improved = false;
            let mut tiny_step = false;
            for _ in 0..12 {
                let mut a = jtj;
                for (k, row) in a.iter_mut().enumerate() {
                    row[k] += lambda * jtj[k][k].max(1e-12);
                }
                let Some(delta) = solve6(a, jtr.map(|v| -v)) else {
                    lambda *= 10.0;
                    continue;
                };
                let mut xn = x;
                for k in 0..6 {
                    xn[k] += delta[k];
                }
                tiny_step = (0..3).all(|k| delta[k].abs() < 1e-9 * scale_pos)
                    && (3..6).all(|k| delta[k].abs() < 1e-11);
                if let Some(rn) = self.residuals(&xn, mm) {
                    let cn: f64 = rn.iter().map(|v| v * v).sum();
                    if cn <= cost {
                        x = xn;
                        r = rn;
                        cost = cn;
                        lambda = (lambda / 3.0).max(1e-12);
                        improved = true;
                        break;
                    }
                }
                lambda *= 4.0;
            }
            if !improved || tiny_step {
                break;
            }
        }
        Some((cost, Exterior::new([x[0], x[1], x[2]], x[3], x[4], x[5])))
    }
}

/// Solves the 6x6 system `a x = b` by Gaussian elimination with partial pivoting; `None`
/// when singular.
fn solve6(mut a: [[f64; 6]; 6], mut b: [f64; 6]) -> Option<[f64; 6]> {
    for c in 0..6 {
        let p = (c..6).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() < 1e-300 || !a[p][c].is_finite() {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..6 {
            let f = a[r][c] / a[c][c];
            for k in c..6 {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = [0.0; 6];
    for c in (0..6).rev() {
        let s: f64 = (c + 1..6).map(|k| a[c][k] * x[k]).sum();
        x[c] = (b[c] - s) / a[c][c];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Pixel distance between each click and the projection of its point with `cal`.
pub fn click_residuals_px(
    cal: &Calibration,
    cpar: &ControlParams,
    fix: &[Vec3],
    pix: &[(f64, f64)],
) -> Vec<f64> {
    fix.iter()
        .zip(pix)
        .map(|(q, p)| {
            let (x, y) = crate::projection::point_to_pixel(*q, cal, cpar);
            ((x - p.0).powi(2) + (y - p.1).powi(2)).sqrt()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Exterior;
    use crate::formats::calblock::read_calblock;
    use crate::formats::calblock::{man_ori_fix, parse_man_ori_dat, parse_man_ori_par};
    use crate::formats::ori::read_calibration;
    use crate::formats::par::read_control_par;
    use crate::formats::tokens::read_text;
    use std::path::PathBuf;

    fn cavity() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity")
    }

    fn default_pose(cal: &Calibration) -> Calibration {
        let mut c = *cal;
        c.ext = Exterior::new([0.0; 3], 0.0, 0.0, 0.0);
        c
    }

    /// Exact projections of 4 and of all calibration points with the shipped cameras (with
    /// refraction and distortion): the pose is recovered from a default start.
    #[test]
    fn recovers_the_shipped_poses_from_exact_projections() {
        let exp = cavity();
        let cpar = read_control_par(&exp.join("parameters/ptv.par")).unwrap();
        let body = read_calblock(&exp.join("cal/target_on_a_side.txt")).unwrap();
        let fix: Vec<Vec3> = body.iter().map(|p| p.pos).collect();
        for cam in 1..=4 {
            let dir = exp.join("cal");
            let truth = read_calibration(
                &dir.join(format!("cam{cam}.tif.ori")),
                Some(&dir.join(format!("cam{cam}.tif.addpar"))),
            )
            .unwrap();
            for pts in [vec![0usize, 4, 71, 72], (0..fix.len()).collect::<Vec<_>>()] {
                let f: Vec<Vec3> = pts.iter().map(|&i| fix[i]).collect();
                let pix: Vec<(f64, f64)> = f
                    .iter()
                    .map(|q| crate::projection::point_to_pixel(*q, &truth, &cpar))
                    .collect();
                let got = pose_from_points(&default_pose(&truth), &cpar, &f, &pix).unwrap();
                let dpos = norm(sub(got.ext.position(), truth.ext.position()));
                // The shipped angles are not reduced to one turn: compare the matrices.
                let dang = (0..3)
                    .flat_map(|i| (0..3).map(move |j| (i, j)))
                    .map(|(i, j)| (got.ext.dm[i][j] - truth.ext.dm[i][j]).abs())
                    .fold(0.0, f64::max);
                assert!(
                    dpos < 1e-4 && dang < 1e-7,
                    "cam{cam} {} pts: {dpos} mm {dang} rad",
                    f.len()
                );
            }
        }
    }

    /// The real clicks of test_cavity's man_ori.dat: the pose lands within a few mm and
    /// mrad of the shipped calibration (clicks are whole pixels), from a default start.
    #[test]
    fn real_clicks_give_a_pose_near_the_shipped_one() {
        let exp = cavity();
        let par = exp.join("parameters");
        let cpar = read_control_par(&par.join("ptv.par")).unwrap();
        let body = read_calblock(&exp.join("cal/target_on_a_side.txt")).unwrap();
        let pp = par.join("man_ori.par");
        let dp = par.join("man_ori.dat");
        let rows = parse_man_ori_par(&pp, &read_text(&pp).unwrap(), 4).unwrap();
        let clicks = parse_man_ori_dat(&dp, &read_text(&dp).unwrap(), 4).unwrap();
        for cam in 0..4 {
            let dir = exp.join("cal");
            let truth = read_calibration(
                &dir.join(format!("cam{}.tif.ori", cam + 1)),
                Some(&dir.join(format!("cam{}.tif.addpar", cam + 1))),
            )
            .unwrap();
            let f = man_ori_fix(&body, &rows[cam]).unwrap();
            let got = pose_from_points(&default_pose(&truth), &cpar, &f, &clicks[cam]).unwrap();
            let dpos = norm(sub(got.ext.position(), truth.ext.position()));
            let res = click_residuals_px(&got, &cpar, &f, &clicks[cam]);
            let worst = res.iter().cloned().fold(0.0, f64::max);
            // The shipped pose itself misses the clicks by a few px: same order here.
            let shipped = click_residuals_px(&truth, &cpar, &f, &clicks[cam]);
            eprintln!(
                "cam{}: {dpos:.2} mm from shipped, clicks worst {worst:.2} px (shipped {:.2})",
                cam + 1,
                shipped.iter().cloned().fold(0.0, f64::max)
            );
            assert!(dpos < 30.0, "cam{}: {dpos} mm", cam + 1);
            assert!(worst < 5.0, "cam{}: {worst} px", cam + 1);
        }
    }

    #[test]
    fn rejects_too_few_and_collinear_points() {
        let exp = cavity();
        let cpar = read_control_par(&exp.join("parameters/ptv.par")).unwrap();
        let cal = read_calibration(&exp.join("cal/cam1.tif.ori"), None).unwrap();
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [3.0, 0.0, 0.0],
        ];
        let c = [(1.0, 1.0), (2.0, 1.0), (3.0, 1.0), (4.0, 1.0)];
        assert!(matches!(
            pose_from_points(&cal, &cpar, &p[..3], &c[..3]),
            Err(CalibError::TooFewPoints { got: 3, needed: 4 })
        ));
        assert!(matches!(
            pose_from_points(&cal, &cpar, &p, &c),
            Err(CalibError::Degenerate(_))
        ));
    }
}
