//! The guarded fast refracted projection (`projection::point_to_pixel_fast`,
//! `flat_image_coord_fast`) against the exact libm one (`point_to_pixel`,
//! `flat_image_coord`, which reproduce liboptv), over every calibration in `data/`
//! (test_cavity and the liboptv fodder's), with and without glass.
//!
//! Ground truth: the exact functions (pinned to liboptv by `geometry_vs_optv.rs`). Points:
//! random pixels traced into the object medium (`ray_tracing`) to random distances, plus
//! random points of a box around the origin.

use std::path::{Path, PathBuf};

use openptv::formats::ori::read_calibration;
use openptv::formats::par::read_control_par;
use openptv::multimedia::{move_along_ray, ray_tracing};
use openptv::params::MultimediaParams;
use openptv::projection::{
    flat_image_coord, flat_image_coord_fast, point_to_pixel, point_to_pixel_fast, stats,
    FAST_FLAT_BOUND_MM, FAST_PX_BOUND,
};

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data")
}

fn ori_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            ori_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "ori") {
            out.push(p);
        }
    }
}

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn fast_projection_agrees_with_exact_within_bound() {
    let mut oris = Vec::new();
    ori_files(&data(), &mut oris);
    assert!(oris.len() >= 30, "calibrations found: {}", oris.len());
    let base = read_control_par(&data().join("test_cavity/parameters/ptv.par")).unwrap();
    let media = [
        base.mm,
        MultimediaParams {
            n1: 1.0,
            n2: 1.5,
            n3: 1.33,
            d: 10.0,
        },
        MultimediaParams::AIR,
    ];
    let mut rng = Lcg(7);
    let (mut n_traced, mut some_traced) = (0usize, 0usize);
    let (mut max_px, mut max_flat) = (0.0f64, 0.0f64);
    for ori in &oris {
        let addpar = ori.with_extension("addpar");
        let cal = read_calibration(ori, addpar.exists().then_some(addpar.as_path())).unwrap();
        for mm in &media {
            let mut cpar = base.clone();
            cpar.mm = *mm;
            let (hx, hy) = (
                cpar.imx as f64 * cpar.pix_x / 2.0,
                cpar.imy as f64 * cpar.pix_y / 2.0,
            );
            for i in 0..600 {
                let traced = i < 500;
                let pos = if traced {
                    let (x, y) = ((rng.next() * 2.0 - 1.0) * hx, (rng.next() * 2.0 - 1.0) * hy);
                    let ray = ray_tracing(x, y, &cal, mm);
                    let s = 10.0 + rng.next() * 400.0;
                    let v = ray.vertex;
                    let p = [
                        v[0] + s * ray.dir[0],
                        v[1] + s * ray.dir[1],
                        v[2] + s * ray.dir[2],
                    ];
                    // same point, through liboptv's helper (checks the direction is usable)
                    move_along_ray(p[2], v, ray.dir)
                } else {
                    [
                        (rng.next() * 2.0 - 1.0) * 200.0,
                        (rng.next() * 2.0 - 1.0) * 200.0,
                        (rng.next() * 2.0 - 1.0) * 200.0,
                    ]
                };
                if !pos.iter().all(|v| v.is_finite()) {
                    continue;
                }
                let exact = point_to_pixel(pos, &cal, &cpar);
                let fast = point_to_pixel_fast(pos, &cal, &cpar);
                if traced {
                    n_traced += 1;
                    some_traced += fast.is_some() as usize;
                }
                if let Some((u, v)) = fast {
                    let d = (u - exact.0).abs().max((v - exact.1).abs());
                    assert!(
                        d <= FAST_PX_BOUND,
                        "{}: {pos:?}: fast {u},{v} vs exact {exact:?} ({d} px)",
                        ori.display()
                    );
                    max_px = max_px.max(d);
                    if *mm == MultimediaParams::AIR {
                        assert_eq!((u, v), exact, "all air is exact");
                    }
                }
                let exact = flat_image_coord(pos, &cal, mm);
                if let Some((x, y)) = flat_image_coord_fast(pos, &cal, mm) {
                    let d = (x - exact.0).abs().max((y - exact.1).abs());
                    assert!(
                        d <= FAST_FLAT_BOUND_MM,
                        "{}: {pos:?}: {d} mm",
                        ori.display()
                    );
                    max_flat = max_flat.max(d);
                }
            }
        }
    }
    println!(
        "{} calibrations, {n_traced} traced points: fast {some_traced}, max diff {max_px:e} px, \
         {max_flat:e} mm (flat)",
        oris.len()
    );
    // The fallback is for the rare iterate at the 0.001 mm stop and steep rays only.
    assert!(
        some_traced as f64 >= 0.99 * n_traced as f64,
        "fast for {some_traced} of {n_traced}"
    );
}

#[test]
fn fallback_counter_counts() {
    let base = read_control_par(&data().join("test_cavity/parameters/ptv.par")).unwrap();
    let cal = read_calibration(
        &data().join("test_cavity/cal/cam1.tif.ori"),
        Some(&data().join("test_cavity/cal/cam1.tif.addpar")),
    )
    .unwrap();
    stats::reset();
    assert!(point_to_pixel_fast([1.0, 2.0, -3.0], &cal, &base).is_some());
    assert!(point_to_pixel_fast([f64::NAN, 2.0, -3.0], &cal, &base).is_none());
    assert_eq!(stats::get(), (2, 1));
}

#[test]
fn lanes_equal_the_scalar_fast_projection() {
    // The lock-step variant must give exactly the scalar function's values, lane by lane.
    use openptv::projection::point_to_pixel_fast_lanes;
    let base = read_control_par(&data().join("test_cavity/parameters/ptv.par")).unwrap();
    let cals: Vec<_> = (1..=4)
        .map(|c| {
            let d = data().join("test_cavity/cal");
            read_calibration(
                &d.join(format!("cam{c}.tif.ori")),
                Some(&d.join(format!("cam{c}.tif.addpar"))),
            )
            .unwrap()
        })
        .collect();
    let refs = [&cals[0], &cals[1], &cals[2], &cals[3]];
    let mut rng = Lcg(3);
    for _ in 0..2000 {
        let p = [
            (rng.next() * 2.0 - 1.0) * 60.0,
            (rng.next() * 2.0 - 1.0) * 60.0,
            (rng.next() * 2.0 - 1.0) * 30.0,
        ];
        let q = [p[0] + 5.0, p[1] - 3.0, p[2] + 1.0];
        let lanes = point_to_pixel_fast_lanes([p, q, p, q], refs, &base);
        for (l, (pos, cal)) in [p, q, p, q].iter().zip(refs).enumerate() {
            assert_eq!(
                lanes[l],
                point_to_pixel_fast(*pos, cal, &base),
                "lane {l} {pos:?}"
            );
        }
    }
}
