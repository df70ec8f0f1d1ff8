use openptv::calibration::vsc::triangulate;
use openptv::formats::experiment::Experiment;
use openptv::formats::ori::read_calibration;
use openptv::formats::targets::read_targets;
use std::path::Path;
fn main() {
    let exp = Experiment::load(Path::new("data/test_cavity")).unwrap();
    let vsc: Vec<_> = (1..=4)
        .map(|k| {
            read_calibration(
                Path::new(&format!("/work/runs/stb3/res/vsc/cam{k}.ori")),
                Some(Path::new(&format!("/work/runs/stb3/res/vsc/cam{k}.addpar"))),
            )
            .unwrap()
        })
        .collect();
    let list = std::fs::read_to_string("/work/ana/rows4.txt").unwrap();
    let (mut d0, mut d1, mut mv) = (vec![], vec![], vec![]);
    let mut ncams = [0usize; 5];
    for l in list.lines() {
        let v: Vec<i64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
        let (f, row) = (v[0], v[1] as usize);
        let txt = std::fs::read_to_string(format!("/work/runs/lib/res/rt_is.{f}")).unwrap();
        let r: Vec<f64> = txt
            .lines()
            .nth(row + 1)
            .unwrap()
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        let obs: Vec<Option<(f64, f64)>> = (0..4)
            .map(|c| {
                let k = r[4 + c] as i64;
                if k < 0 {
                    return None;
                }
                let t = read_targets(Path::new(&format!(
                    "/work/runs/lib/img/cam{}.{f}_targets",
                    c + 1
                )))
                .unwrap();
                Some((t[k as usize].x, t[k as usize].y))
            })
            .collect();
        let nc = obs.iter().flatten().count();
        ncams[nc] += 1;
        if nc < 2 {
            continue;
        }
        if let (Some(a), Some(b)) = (
            triangulate(&obs, &exp.cals, &exp.control),
            triangulate(&obs, &vsc, &exp.control),
        ) {
            d0.push(a.1);
            d1.push(b.1);
            eprintln!(
                "P {f} {:.4} {:.4} {:.4} {:.4} {:.4} {:.4} {:.3} {:.3}",
                a.0[0], a.0[1], a.0[2], b.0[0], b.0[1], b.0[2], a.1, b.1
            );
            mv.push(
                ((a.0[0] - b.0[0]).powi(2) + (a.0[1] - b.0[1]).powi(2) + (a.0[2] - b.0[2]).powi(2))
                    .sqrt(),
            );
        }
    }
    let pct = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let n = v.len();
        format!(
            "n {n} p25 {:.2} p50 {:.2} p75 {:.2} p90 {:.2} <1: {} <2: {}",
            v[n / 4],
            v[n / 2],
            v[3 * n / 4],
            v[9 * n / 10],
            v.iter().filter(|&&x| x < 1.0).count(),
            v.iter().filter(|&&x| x < 2.0).count()
        )
    };
    println!("cams per point {ncams:?}");
    println!("disparity shipped cal: {}", pct(d0));
    println!("disparity vsc cal:     {}", pct(d1));
    println!("position shift mm:     {}", pct(mv));
}
