//! Geometry benchmarks: projection of N world points into test_cavity's 4 cameras
//! (`point_to_pixel`: refraction through the window, distortion, pixel), and triangulation of
//! N 4-camera points (`point_position` on flat coordinates).
//!
//! The inputs are the deterministic points of [`points`], which
//! `tools/bench_geometry_optv.py` builds the same way for optv; `tools/bench_geometry.sh`
//! runs both and prints the ratio.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use openptv::camera::Calibration;
use openptv::formats::ori::read_calibration;
use openptv::formats::par::read_control_par;
use openptv::params::ControlParams;
use openptv::projection::point_to_pixel;
use openptv::reconstruction::point_position;
use openptv::transforms::{dist_to_flat, pixel_to_metric};

/// Points per benchmark iteration.
const N: usize = 10_000;

/// `n` points in test_cavity's volume (+-40 x +-40 x +-20 mm) from integer hashes, so that
/// Python builds exactly the same values.
fn points(n: usize) -> Vec<[f64; 3]> {
    let f = |i: usize, a: usize| ((i * a) % 10007) as f64 / 10007.0;
    (0..n)
        .map(|i| {
            [
                -40.0 + 80.0 * f(i, 7919),
                -40.0 + 80.0 * f(i, 104_729),
                -20.0 + 40.0 * f(i, 1_299_709),
            ]
        })
        .collect()
}

fn setup() -> (Vec<Calibration>, ControlParams) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
    let cpar = read_control_par(&root.join("parameters/ptv.par")).unwrap();
    let cals = (1..=4)
        .map(|k| {
            read_calibration(
                &root.join(format!("cal/cam{k}.tif.ori")),
                Some(&root.join(format!("cal/cam{k}.tif.addpar"))),
            )
            .unwrap()
        })
        .collect();
    (cals, cpar)
}

fn bench(c: &mut Criterion) {
    let (cals, cpar) = setup();
    let pts = points(N);
    let mut g = c.benchmark_group("geometry");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(20);

    g.bench_function("project_4cams", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for cal in &cals {
                for p in &pts {
                    let (x, y) = point_to_pixel(*p, cal, &cpar);
                    acc += x + y;
                }
            }
            black_box(acc)
        })
    });

    // flat coordinates of every point in every camera, as the correspondence stage hands
    // them to the triangulation (pixel -> metric -> flat, tol 1e-5)
    let flats: Vec<Vec<Option<(f64, f64)>>> = pts
        .iter()
        .map(|p| {
            cals.iter()
                .map(|cal| {
                    let (px, py) = point_to_pixel(*p, cal, &cpar);
                    let (xm, ym) = pixel_to_metric(px, py, &cpar);
                    Some(dist_to_flat(xm, ym, cal, 1e-5))
                })
                .collect()
        })
        .collect();
    g.bench_function("triangulate_4cams", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for f in &flats {
                let (r, rcm) = point_position(f, &cals, &cpar.mm).unwrap();
                acc += r[0] + rcm;
            }
            black_box(acc)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
