//! Timing driver for `tools/bench_corresp.py`: correspondences + 3D positions of given
//! `_targets` files with an experiment's parameters and calibrations.
//!
//! usage: corresp_bench EXP_DIR TARGETS_DIR FIRST LAST REPS [EPS0] [OUT_DIR]
//!
//! Reads `TARGETS_DIR/camK.FRAME_targets` (K = 1..num_cams), runs the sequence stage
//! (flat coordinates, correspondences, 3D; frames in parallel) REPS times and prints one JSON
//! line: the median and all wall times (s), clique counts and truncated searches per frame.
//! With OUT_DIR, writes `OUT_DIR/rt_is.FRAME`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use openptv::formats::experiment::Experiment;
use openptv::formats::results::write_rt_is;
use openptv::formats::targets::read_targets;
use openptv::pipeline::sequence::{process_frame, run_sequence, Scene, SequenceOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 6 {
        return Err(
            "usage: corresp_bench EXP_DIR TARGETS_DIR FIRST LAST REPS [EPS0] [OUT_DIR]".into(),
        );
    }
    let mut exp = Experiment::load(Path::new(&a[1]))?;
    let dir = PathBuf::from(&a[2]);
    let (first, last, reps): (i32, i32, usize) = (a[3].parse()?, a[4].parse()?, a[5].parse()?);
    if let Some(e) = a.get(6) {
        exp.volume.eps0 = e.parse()?;
    }
    let frames: Vec<i32> = (first..=last).collect();
    let n = exp.control.num_cams;
    let inputs: Vec<Vec<Vec<_>>> = frames
        .iter()
        .map(|f| {
            (1..=n)
                .map(|c| read_targets(&dir.join(format!("cam{c}.{f}_targets"))))
                .collect::<Result<Vec<_>, _>>()
        })
        .collect::<Result<_, _>>()?;
    let scene = Scene {
        cpar: &exp.control,
        vpar: &exp.volume,
        cals: &exp.cals,
    };
    let opts = SequenceOptions::default();
    let mut times = Vec::with_capacity(reps);
    let mut summary = Vec::new();
    for _ in 0..reps {
        let t0 = Instant::now();
        summary = run_sequence(
            &frames,
            &scene,
            &opts,
            |f| Ok(inputs[(f - first) as usize].clone()),
            |_| Ok(()),
        )?;
        times.push(t0.elapsed().as_secs_f64());
    }
    if let Some(out) = a.get(7) {
        for (k, &f) in frames.iter().enumerate() {
            let o = process_frame(f, inputs[k].clone(), &scene, &opts);
            write_rt_is(&Path::new(out).join(format!("rt_is.{f}")), &o.rt_is)?;
        }
    }
    let mut sorted = times.clone();
    sorted.sort_by(|x, y| x.partial_cmp(y).unwrap());
    let counts: Vec<String> = summary.iter().map(|s| format!("{:?}", s.counts)).collect();
    let trunc: Vec<usize> = summary.iter().map(|s| s.truncated_searches).collect();
    let fb: Vec<String> = summary
        .iter()
        .map(|s| format!("[{}, {}]", s.fallbacks.0, s.fallbacks.1))
        .collect();
    println!(
        "{{\"median_s\": {}, \"times_s\": {:?}, \"counts\": [{}], \"truncated_searches\": {:?}, \"fallbacks\": [{}], \"threads\": {}}}",
        sorted[sorted.len() / 2],
        times,
        counts.join(", "),
        trunc,
        fb.join(", "),
        rayon::current_num_threads()
    );
    Ok(())
}
