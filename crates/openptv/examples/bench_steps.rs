//! Per-step timing of the detection stage on images held in memory (no file I/O), for
//! comparing implementations on a shared machine: each step of each image runs `REPS`
//! times and the fastest run counts (reported: ms per image), which other load inflates
//! least. The steps reuse their buffers as `pipeline::detect`'s workers do. usage: bench_steps EXP_DIR FIRST LAST REPS

use std::path::PathBuf;
use std::time::Instant;

use openptv::detection::{sort_targets_y, targ_rec_reusing, SearchWindow, TargRecOptions};
use openptv::formats::experiment::Experiment;
use openptv::formats::image::decode_image;
use openptv::formats::tiff_fast;
use openptv::image_processing::{
    split, subtract_box_blur_reusing, BlurScratch, PYPTV_HIGHPASS_SIZE,
};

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
    // Per image and step, the fastest of `reps` runs (a few ms each: usually one that no
    // other process interrupted), summed over the images.
    let mut best = vec![[f64::MAX; 3]; files.len()];
    let mut count = 0;
    // The buffers the pipeline's workers reuse (pipeline::detect).
    let (mut pool, mut blur, mut mask) = (Vec::new(), BlurScratch::default(), Vec::new());
    let opts = TargRecOptions::default();
    for _ in 0..reps {
        count = 0;
        for ((cam, b, p), best) in files.iter().zip(best.iter_mut()) {
            let t0 = Instant::now();
            let img = match tiff_fast::decode_with(b, pool.pop().unwrap_or_default()) {
                Some(tiff_fast::FastTiff::U8(g)) => g,
                _ => decode_image(p, b)?.into_u8_pyptv(),
            };
            let t1 = Instant::now();
            let out = pool.pop().unwrap_or_default();
            let mut hp = subtract_box_blur_reusing(PYPTV_HIGHPASS_SIZE, &img, &mut blur, out)?;
            split(&mut hp, exp.control.chfield);
            let t2 = Instant::now();
            let window = SearchWindow::full(hp.width(), hp.height());
            let mut t = targ_rec_reusing(&hp, &exp.targets, *cam, window, &opts, &mut mask)?;
            sort_targets_y(&mut t);
            let t3 = Instant::now();
            pool.push(img.into_data());
            pool.push(hp.into_data());
            count += t.len();
            for (k, d) in [t1 - t0, t2 - t1, t3 - t2].iter().enumerate() {
                best[k] = best[k].min(d.as_secs_f64());
            }
        }
    }
    let sum = |k: usize| best.iter().map(|b| b[k]).sum::<f64>();
    let (tr, th, tt) = (sum(0), sum(1), sum(2));
    println!(
        "targets {count}; fastest of {reps} (ms/image): read {:.3}, highpass {:.3}, targ_rec {:.3}",
        tr / n * 1e3,
        th / n * 1e3,
        tt / n * 1e3
    );
    Ok(())
}
