//! `openptv track EXP_DIR [--first N] [--last N] [--backward | --both] [--out DIR]`:
//! liboptv's tracker on the sequence step's results.

use std::path::PathBuf;

use anyhow::Context;
use openptv::pipeline::track::{run_track, run_track_both, TrackFiles, TrackRun};
use openptv::tracking::{TrackOptions, TrackSummary};

/// Arguments of `openptv track`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (holds `parameters/`, `cal/`, `res/rt_is.N`, the `_targets` files).
    pub exp_dir: PathBuf,
    #[command(flatten)]
    pub frames: crate::ctx::FrameRange,
    /// Backward pass over the forward results (run forward first).
    #[arg(long, conflicts_with = "both")]
    pub backward: bool,
    /// Forward, then backward over the forward's results, in one run: the files
    /// `openptv track` then `openptv track --backward` leave (byte for byte), each input
    /// read once and each output written once, the backward pass on the forward's
    /// results in memory.
    #[arg(long)]
    pub both: bool,
    /// Result folder. Default: `EXP_DIR/res`, with the `_targets` files rewritten next to
    /// the images, as liboptv does. With `--out DIR` forward tracking reads `EXP_DIR/res`
    /// and writes `rt_is`/`ptv_is`/`added` and the `_targets` files into DIR; `--backward
    /// --out DIR` then reads and writes DIR (`--both --out DIR`: both passes, the inputs
    /// read from `EXP_DIR`). The inputs are not modified.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Fix: read a frame without particles as empty (liboptv: "unreadable", -1 header).
    #[arg(long)]
    pub fix_empty_frames: bool,
    /// Fix: treat the missing frame after next in the last forward steps as empty
    /// (liboptv: reuses a stale frame).
    #[arg(long)]
    pub fix_stale_lookahead: bool,
    /// Fix: let the backward pass create particles (liboptv never does).
    #[arg(long)]
    pub fix_backward_add: bool,
    /// Run liboptv's loop as it is written: sequentially, all 8 box corners projected with
    /// the exact (libm) refraction (same results, slower).
    #[arg(long)]
    pub sequential: bool,
}

/// Runs `openptv track`.
pub fn run(a: Args) -> anyhow::Result<()> {
    // --params (folder or YAML) and --quiet are global flags: see ctx.rs.
    let exp = crate::ctx::load_experiment(&a.exp_dir)?;
    let bases: Vec<String> = exp.target_bases();
    let mut files = TrackFiles::in_place(&a.exp_dir, &bases);
    if let Some(out) = &a.out {
        let out_bases: Vec<PathBuf> = files
            .targets_in
            .iter()
            .map(|b| out.join(b.file_name().unwrap_or_default()))
            .collect();
        files.res_out = out.clone();
        files.targets_out = out_bases.clone();
        if a.backward {
            files.res_in = out.clone();
            files.targets_in = out_bases;
        }
    }
    let (first, last) = a
        .frames
        .resolve(&exp.sequence, &crate::ctx::params_source(&a.exp_dir))?;
    // The folder written (`--out`, else the experiment's `res/` and images' folders), held
    // until the command returns.
    let _lock = crate::ctx::lock_output(a.out.as_deref().unwrap_or(&a.exp_dir))?;
    let run = TrackRun {
        cpar: &exp.control,
        vpar: &exp.volume,
        tpar: &exp.track,
        cals: &exp.cals,
        first,
        last,
        backward: a.backward,
        options: TrackOptions {
            fix_empty_frames: a.fix_empty_frames,
            fix_stale_lookahead: a.fix_stale_lookahead,
            fix_backward_add: a.fix_backward_add,
            flatten_tol: None,
            parallel: !a.sequential,
            fast_search: !a.sequential,
            fast_projection: !a.sequential,
        },
    };
    let context = || {
        format!(
            "tracking {} frames {}..{}",
            a.exp_dir.display(),
            run.first,
            run.last
        )
    };
    let summaries = if a.both {
        let s = run_track_both(&run, &files).with_context(context)?;
        vec![s.forward].into_iter().chain(s.backward).collect()
    } else {
        vec![run_track(&run, &files).with_context(context)?]
    };
    if !crate::ctx::global().quiet {
        for s in &summaries {
            print_summary(s);
        }
    }
    Ok(())
}

/// Prints liboptv's per-step lines and average of one pass.
fn print_summary(summary: &TrackSummary) {
    for s in &summary.steps {
        println!(
            "step: {}, curr: {}, next: {}, links: {}, lost: {}, add: {}",
            s.step,
            s.curr,
            s.next,
            s.links,
            s.lost(),
            s.added
        );
    }
    // liboptv divides by zero for a pass without steps (prints nan): say so instead.
    match summary.averages() {
        Some((np, nl)) => println!(
            "Average over sequence, particles: {np:5.1}, links: {nl:5.1}, lost: {:5.1}",
            np - nl
        ),
        None => println!("Average over sequence: no step to average over"),
    }
}
