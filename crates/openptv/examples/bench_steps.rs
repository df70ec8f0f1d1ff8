//! Per-step timing of the detection stage on images held in memory (no file I/O), for
//! comparing implementations on a shared machine: each step runs `REPS` times over all
//! images and the fastest repetition is reported (ms per image), which other load
//! inflates least. usage: bench_steps EXP_DIR FIRST LAST REPS

use std::path::PathBuf;
use std::time::Instant;

use openptv::detection::{sort_targets_y, targ_rec};
use openptv::formats::experiment::Experiment;
use openptv::formats::image::decode_image;
use openptv::image_processing::highpass_pyptv;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    if a.len() != 5 {
        return Err("usage: bench_steps EXP_DIR FIRST LAST REPS".into());
    }
    let exp = Experiment::load(&PathBuf::from(&a[1]))?;
    let (first, last, reps): (i32, i32, usize) = (a[2].parse()?, a[3].parse()?, a[4].parse()?);
    let mut files = Vec::new();
    for frame in first..=last {
        for cam in 0..exp.control.num_cams {
            let p = exp.image_path(cam, frame);
            files.push((cam, std::fs::read(&p)?, p));
        }
    }
    let n = files.len() as f64;
    let (mut tr, mut th, mut tt) = (f64::MAX, f64::MAX, f64::MAX);
    let mut count = 0;
    for _ in 0..reps {
        let t = Instant::now();
        let imgs = files
            .iter()
            .map(|(cam, b, p)| Ok((*cam, decode_image(p, b)?.into_u8_pyptv())))
            .collect::<openptv::Result<Vec<_>>>()?;
        tr = tr.min(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let hps = imgs
            .iter()
            .map(|(cam, g)| Ok((*cam, highpass_pyptv(g, exp.control.chfield)?)))
            .collect::<openptv::Result<Vec<_>>>()?;
        th = th.min(t.elapsed().as_secs_f64());
        let t = Instant::now();
        count = 0;
        for (cam, hp) in &hps {
            let mut t = targ_rec(hp, &exp.targets, *cam, &Default::default())?;
            sort_targets_y(&mut t);
            count += t.len();
        }
        tt = tt.min(t.elapsed().as_secs_f64());
    }
    println!(
        "targets {count}; fastest of {reps} (ms/image): read {:.3}, highpass {:.3}, targ_rec {:.3}",
        tr / n * 1e3,
        th / n * 1e3,
        tt / n * 1e3
    );
    Ok(())
}
