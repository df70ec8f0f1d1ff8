//! Timing of the detection stage (read + highpass + targ_rec + sort_y) for
//! `tools/bench_detect.py`. usage: bench_detect EXP_DIR FIRST LAST REPS
//! Prints one JSON line: wall seconds per repetition of `detect_frames` (all cameras and
//! frames, parallel), and a single-threaded per-step breakdown of one extra pass.

use std::path::PathBuf;
use std::time::Instant;

use openptv::detection::{sort_targets_y, targ_rec};
use openptv::formats::experiment::Experiment;
use openptv::formats::image::read_image_sized;
use openptv::image_processing::highpass_pyptv;
use openptv::pipeline::detect::{detect_frames, DetectOptions};

/// CPU time of this process so far, seconds: the sum over its threads of the first field
/// of `/proc/self/task/*/schedstat` (nanoseconds on CPU); `None` where that is unavailable.
fn cpu_seconds() -> Option<f64> {
    let mut ns: u64 = 0;
    for t in std::fs::read_dir("/proc/self/task").ok()? {
        let s = std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok()?;
        ns += s.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(ns as f64 * 1e-9)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    if a.len() != 5 {
        return Err("usage: bench_detect EXP_DIR FIRST LAST REPS".into());
    }
    let exp = Experiment::load(&PathBuf::from(&a[1]))?;
    let (first, last, reps): (i32, i32, usize) = (a[2].parse()?, a[3].parse()?, a[4].parse()?);
    let opts = DetectOptions::default();
    let mut wall = Vec::new();
    let mut cpu = Vec::new();
    let mut count = 0;
    for _ in 0..reps {
        let c = cpu_seconds().unwrap_or(f64::NAN);
        let t = Instant::now();
        let f = detect_frames(&exp, first, last, &opts)?;
        wall.push(t.elapsed().as_secs_f64());
        cpu.push(cpu_seconds().unwrap_or(f64::NAN) - c);
        count = f
            .iter()
            .flat_map(|f| f.cams.iter().map(Vec::len))
            .sum::<usize>();
    }
    // Single-threaded breakdown.
    let (mut tr, mut th, mut tt) = (0.0, 0.0, 0.0);
    for frame in first..=last {
        for cam in 0..exp.control.num_cams {
            let t0 = Instant::now();
            let img = read_image_sized(
                &exp.image_path(cam, frame),
                exp.control.imx,
                exp.control.imy,
            )?
            .into_u8_pyptv();
            let t1 = Instant::now();
            let hp = highpass_pyptv(&img, exp.control.chfield)?;
            let t2 = Instant::now();
            let mut t = targ_rec(&hp, &exp.targets, cam, &opts.targ_rec)?;
            sort_targets_y(&mut t);
            let t3 = Instant::now();
            tr += (t1 - t0).as_secs_f64();
            th += (t2 - t1).as_secs_f64();
            tt += (t3 - t2).as_secs_f64();
        }
    }
    let w: Vec<String> = wall.iter().map(|v| format!("{v:.6}")).collect();
    let c: Vec<String> = cpu.iter().map(|v| format!("{v:.6}")).collect();
    println!(
        "{{\"wall\": [{}], \"cpu\": [{}], \"targets\": {count}, \"threads\": {}, \"single\": {{\"read\": {tr:.6}, \"highpass\": {th:.6}, \"targets\": {tt:.6}}}}}",
        w.join(", "),
        c.join(", "),
        rayon::current_num_threads()
    );
    Ok(())
}
