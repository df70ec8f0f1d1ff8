//! Volume self-calibration from particles (Wieneke 2008's idea on liboptv's camera
//! model): the cameras' exterior orientations refined so that the images of the same
//! particles agree, using the particles themselves as calibration points.
//!
//! Input: observations of particles, each its pixel position in the cameras that see it
//! (e.g. liboptv's quadruplets and triplets of a few frames). Per iteration, with
//! threshold `thr` (pixels, decreasing over the iterations):
//! 1. every observation is triangulated with the current calibrations
//!    ([`crate::reconstruction::point_position`]) and reprojected; its *disparity* is
//!    the largest reprojection error over its cameras, pixels;
//! 2. the observations with disparity below `thr` are the inliers; every camera's
//!    exterior orientation is adjusted to the inliers' 3D points and its pixel positions
//!    ([`super::orient_with`], exterior only);
//! 3. the gauge: moving every camera and every point by one translation parallel to the
//!    refractive window leaves every projection unchanged, so nothing in step 2 holds
//!    the reconstruction in place. The mean translation of the inliers' points, parallel
//!    to the window, from their triangulation with the *input* calibrations is removed
//!    from every camera, so the world frame stays the input calibration's (on average).
//!
//! Ghost correspondences (a loose epipolar band, `criteria.par`'s `eps0`) are rejected
//! by the shrinking threshold; the result is only as good as the real particles among
//! the observations. Units: pixels for disparities, world mm for positions.

use super::{orient_with, CalibError, OrientOptions};
use crate::camera::Calibration;
use crate::params::{ControlParams, OrientParams};
use crate::projection::point_to_pixel;
use crate::reconstruction::point_position;
use crate::target::Target;
use crate::transforms::pixel_to_flat;
use crate::vec3::{cross, dot, norm, scale, sub, Vec3};

/// One observed particle: its pixel position per camera (`None`: not seen).
pub type Observation = Vec<Option<(f64, f64)>>;

/// Options of [`volume_self_calibration`].
#[derive(Debug, Clone, PartialEq)]
pub struct VscOptions {
    /// Disparity thresholds of the iterations, pixels (one iteration each). Default
    /// 6, 4, 3, 2, 1.5, 1, 1, 0.8, 0.8.
    pub thresholds_px: Vec<f64>,
    /// Fewest inliers for an iteration to adjust the cameras. Default 30.
    pub min_inliers: usize,
}

impl Default for VscOptions {
    fn default() -> Self {
        VscOptions {
            thresholds_px: vec![6.0, 4.0, 3.0, 2.0, 1.5, 1.0, 1.0, 0.8, 0.8],
            min_inliers: 30,
        }
    }
}

/// Disparities of the observations under one set of calibrations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disparity {
    /// Observations triangulated.
    pub observations: usize,
    /// Of those, disparity below 0.5 px.
    pub below_half_px: usize,
    /// Of those, disparity below 1 px.
    pub below_1px: usize,
    /// Median disparity of the observations below 1 px (0 when none), pixels.
    pub median_below_1px: f64,
}

/// One iteration of [`volume_self_calibration`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VscIteration {
    /// Threshold, pixels.
    pub threshold_px: f64,
    /// Inliers used.
    pub inliers: usize,
    /// Gauge translation removed (parallel to the window), world mm.
    pub gauge_mm: Vec3,
    /// Gauge rotation removed (about the window's normal), rad.
    pub gauge_rad: f64,
}

/// The result of [`volume_self_calibration`].
#[derive(Debug, Clone, PartialEq)]
pub struct VscResult {
    /// The refined calibrations (the input's interior and distortion unchanged).
    pub cals: Vec<Calibration>,
    /// Disparities with the input calibrations.
    pub before: Disparity,
    /// Disparities with the refined calibrations.
    pub after: Disparity,
    /// The iterations.
    pub iterations: Vec<VscIteration>,
}

/// Rodrigues' rotation of `v` by `angle` (rad) about the unit axis `n`.
fn rotate(v: Vec3, n: Vec3, angle: f64) -> Vec3 {
    let (c, s) = (angle.cos(), angle.sin());
    let k = cross(n, v);
    let d = dot(n, v) * (1.0 - c);
    [
        v[0] * c + k[0] * s + n[0] * d,
        v[1] * c + k[1] * s + n[1] * d,
        v[2] * c + k[2] * s + n[2] * d,
    ]
}

/// Removes the gauge motion of `pairs` (point with the new calibrations, the same with
/// the input ones) from every camera: the mean translation parallel to the window, then
/// the rotation about the window's normal `n` (unit) through the points' centroid that
/// best maps the new points onto the reference (2D Procrustes). Both leave every
/// projection unchanged (the window plane maps to itself). Returns both.
fn hold_gauge(cals: &mut [Calibration], pairs: &[(Vec3, Vec3)], n: Vec3) -> (Vec3, f64) {
    if pairs.is_empty() {
        return ([0.0; 3], 0.0);
    }
    let m = pairs.len() as f64;
    let (mut cp, mut cr) = ([0.0; 3], [0.0; 3]);
    for (p, r) in pairs {
        for a in 0..3 {
            cp[a] += p[a] / m;
            cr[a] += r[a] / m;
        }
    }
    let d = sub(cp, cr);
    let shift = sub(d, scale(n, dot(d, n)));
    // The rotation about n taking (p - cp) to (r - cr), in the plane.
    let (mut num, mut den) = (0.0, 0.0);
    for (p, r) in pairs {
        let (a, b) = (sub(*p, cp), sub(*r, cr));
        let (a, b) = (sub(a, scale(n, dot(a, n))), sub(b, scale(n, dot(b, n))));
        num += dot(cross(a, b), n);
        den += dot(a, b);
    }
    let angle = num.atan2(den);
    // The centre after the translation: the reference centroid (parallel part).
    let centre = sub(cp, shift);
    for c in cals.iter_mut() {
        let x = sub(c.ext.position(), shift);
        let x = rotate(sub(x, centre), n, angle);
        c.ext.x0 = centre[0] + x[0];
        c.ext.y0 = centre[1] + x[1];
        c.ext.z0 = centre[2] + x[2];
        // dm (local to global) rotated: columns rotated by the same rotation.
        let dm = c.ext.dm;
        let mut r = [[0.0; 3]; 3];
        for col in 0..3 {
            let v = rotate([dm[0][col], dm[1][col], dm[2][col]], n, angle);
            for row in 0..3 {
                r[row][col] = v[row];
            }
        }
        // Angles of dm = Rx(omega) Ry(phi) Rz(kappa).
        c.ext.phi = r[0][2].clamp(-1.0, 1.0).asin();
        c.ext.omega = (-r[1][2]).atan2(r[2][2]);
        c.ext.kappa = (-r[0][1]).atan2(r[0][0]);
        c.ext.update_rotation();
    }
    (shift, angle)
}

/// Triangulates `obs` and returns the point and its disparity (pixels), or `None` with
/// fewer than 2 cameras.
pub fn triangulate(
    obs: &Observation,
    cals: &[Calibration],
    cpar: &ControlParams,
) -> Option<(Vec3, f64)> {
    let flat: Vec<Option<(f64, f64)>> = obs
        .iter()
        .zip(cals)
        .map(|(o, c)| o.map(|(x, y)| pixel_to_flat(x, y, cpar, c, 1e-5)))
        .collect();
    if flat.iter().flatten().count() < 2 {
        return None;
    }
    let (p, _) = point_position(&flat, cals, &cpar.mm)?;
    if !p.iter().all(|v| v.is_finite()) {
        return None;
    }
    let mut worst: f64 = 0.0;
    for (o, c) in obs.iter().zip(cals) {
        if let Some((x, y)) = o {
            let (u, v) = point_to_pixel(p, c, cpar);
            worst = worst.max((u - x).hypot(v - y));
        }
    }
    worst.is_finite().then_some((p, worst))
}

/// The disparity statistics of `obs` under `cals`.
pub fn disparity(obs: &[Observation], cals: &[Calibration], cpar: &ControlParams) -> Disparity {
    let d: Vec<f64> = obs
        .iter()
        .filter_map(|o| triangulate(o, cals, cpar).map(|x| x.1))
        .collect();
    let mut good: Vec<f64> = d.iter().copied().filter(|&x| x < 1.0).collect();
    good.sort_by(f64::total_cmp);
    Disparity {
        observations: d.len(),
        below_half_px: d.iter().filter(|&&x| x < 0.5).count(),
        below_1px: good.len(),
        median_below_1px: good.get(good.len() / 2).copied().unwrap_or(0.0),
    }
}

/// Refines the cameras' exterior orientations from particle observations (module
/// documentation). Fails only when no iteration had enough inliers.
pub fn volume_self_calibration(
    obs: &[Observation],
    cals: &[Calibration],
    cpar: &ControlParams,
    opts: &VscOptions,
) -> Result<VscResult, CalibError> {
    let before = disparity(obs, cals, cpar);
    // The input calibrations' points: the gauge reference.
    let reference: Vec<Option<Vec3>> = obs
        .iter()
        .map(|o| triangulate(o, cals, cpar).map(|x| x.0))
        .collect();
    let mut cur = cals.to_vec();
    let mut iterations = Vec::new();
    for &thr in &opts.thresholds_px {
        let inl: Vec<(usize, Vec3)> = obs
            .iter()
            .enumerate()
            .filter_map(|(i, o)| {
                triangulate(o, &cur, cpar)
                    .filter(|x| x.1 < thr)
                    .map(|x| (i, x.0))
            })
            .collect();
        if inl.len() < opts.min_inliers {
            continue;
        }
        let mut next = cur.clone();
        for (k, cal) in next.iter_mut().enumerate() {
            // The inliers this camera sees, numbered as `orient` expects (pnr = index).
            let (fix, pix): (Vec<Vec3>, Vec<Target>) = inl
                .iter()
                .filter_map(|&(i, p)| obs[i][k].map(|xy| (p, xy)))
                .enumerate()
                .map(|(n, (p, (x, y)))| {
                    (
                        p,
                        Target {
                            pnr: n as i32,
                            x,
                            y,
                            n: 1,
                            nx: 1,
                            ny: 1,
                            sumg: 1,
                            tnr: -1,
                        },
                    )
                })
                .unzip();
            if fix.len() < opts.min_inliers {
                continue;
            }
            let flags = OrientParams::default();
            if let Ok(r) = orient_with(cal, cpar, &fix, &pix, &flags, &OrientOptions::default()) {
                *cal = r.cal;
            }
        }
        // Gauge: the mean shift of the inliers parallel to the window.
        let normal = {
            let g = cals[0].glass;
            let n = norm(g);
            if n > 0.0 {
                scale(g, 1.0 / n)
            } else {
                [0.0, 0.0, 1.0]
            }
        };
        let pairs: Vec<(Vec3, Vec3)> = inl
            .iter()
            .filter_map(|&(i, _)| {
                let r = reference[i]?;
                let (p, _) = triangulate(&obs[i], &next, cpar)?;
                Some((p, r))
            })
            .collect();
        let (shift, angle) = hold_gauge(&mut next, &pairs, normal);
        iterations.push(VscIteration {
            threshold_px: thr,
            inliers: inl.len(),
            gauge_mm: shift,
            gauge_rad: angle,
        });
        cur = next;
    }
    if iterations.is_empty() {
        return Err(CalibError::TooFewPoints {
            got: before.below_1px,
            needed: opts.min_inliers,
        });
    }
    let after = disparity(obs, &cur, cpar);
    Ok(VscResult {
        cals: cur,
        before,
        after,
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::experiment::Experiment;

    fn cavity() -> Experiment {
        Experiment::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity"),
        )
        .unwrap()
    }

    /// Observations of points spread over test_cavity's volume, projected with `cals`,
    /// plus `ghosts` random pixel tuples.
    fn observe(cals: &[Calibration], cpar: &ControlParams, ghosts: usize) -> Vec<Observation> {
        let mut obs = Vec::new();
        for i in 0..8 {
            for j in 0..8 {
                for k in 0..4 {
                    let p = [
                        -35.0 + 10.0 * i as f64,
                        -30.0 + 9.0 * j as f64,
                        -15.0 + 10.0 * k as f64,
                    ];
                    obs.push(
                        cals.iter()
                            .map(|c| Some(point_to_pixel(p, c, cpar)))
                            .collect(),
                    );
                }
            }
        }
        let mut s = 99u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / ((1u64 << 53) as f64)
        };
        for _ in 0..ghosts {
            obs.push(
                cals.iter()
                    .map(|_| Some((200.0 + 800.0 * rnd(), 200.0 + 600.0 * rnd())))
                    .collect(),
            );
        }
        obs
    }

    #[test]
    fn perturbed_cameras_are_recovered_from_their_particles() {
        let exp = cavity();
        let truth = exp.cals.clone();
        let obs = observe(&truth, &exp.control, 100);
        // Each camera moved by 0.5 mm and turned by 0.4 mrad: several pixels of disparity.
        let mut start = truth.clone();
        for (k, c) in start.iter_mut().enumerate() {
            let s = if k % 2 == 0 { 1.0 } else { -1.0 };
            c.ext.x0 += 0.4 * s;
            c.ext.y0 -= 0.3 * s;
            c.ext.phi += 4e-4 * s;
            c.ext.update_rotation();
        }
        let r =
            volume_self_calibration(&obs, &start, &exp.control, &VscOptions::default()).unwrap();
        assert!(r.before.below_half_px < 50, "{:?}", r.before);
        // Every real particle agrees to 0.05 px afterwards; the ghosts do not.
        assert_eq!(r.after.below_half_px, 256, "{:?}", r.after);
        assert!(r.after.median_below_1px < 0.05, "{:?}", r.after);
        // The gauge held: the points' mean parallel to the window and their turn about
        // its normal stay those of the start's triangulation. (The configuration is the
        // truth's only up to that gauge and a weakly determined scale along the depth:
        // refraction at a flat window fixes the scale only through the window's
        // position.)
        let tri = |o: &Observation, c: &[Calibration]| triangulate(o, c, &exp.control).unwrap().0;
        let mut again = r.cals.clone();
        let pairs: Vec<(Vec3, Vec3)> = obs
            .iter()
            .take(256)
            .map(|o| (tri(o, &r.cals), tri(o, &start)))
            .collect();
        let (g, turn) = hold_gauge(&mut again, &pairs, [0.0, 0.0, 1.0]);
        assert!(g[0].hypot(g[1]) < 0.01, "{g:?}");
        assert!(turn.abs() < 1e-4, "{turn}");
        // The rotation gauge: kept with the rotation removed, lost without.
        let mut turned = r.cals.clone();
        let pairs: Vec<(Vec3, Vec3)> = obs
            .iter()
            .take(256)
            .map(|o| {
                let p = triangulate(o, &r.cals, &exp.control).unwrap().0;
                (rotate(p, [0.0, 0.0, 1.0], 0.01), p)
            })
            .collect();
        let (_, a) = hold_gauge(&mut turned, &pairs, [0.0, 0.0, 1.0]);
        assert!((a + 0.01).abs() < 1e-9, "{a}");
        // Turning the cameras leaves the disparities as they were.
        let d2 = disparity(&obs, &turned, &exp.control);
        assert_eq!(d2.below_half_px, 256);
    }
}
