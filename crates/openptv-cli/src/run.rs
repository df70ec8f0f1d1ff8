//! `openptv run EXP_DIR [--first N] [--last N] [--out DIR]`: the whole pipeline (detection,
//! correspondences, 3D positions, tracking forward and backward), writing the files liboptv's
//! pipeline writes, then a per-stage timing and count summary (wall time per stage, stages
//! that overlap the one before marked, and the pipeline's total wall time).

use std::path::PathBuf;

use anyhow::Context;
use openptv::correspondences::Limits;
use openptv::pipeline::run::{run_pipeline, PipelineOptions, Progress};
use openptv::tracking::TrackSummary;

/// Arguments of `openptv run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (holds `parameters/`, `cal/`, images).
    pub exp_dir: PathBuf,
    #[command(flatten)]
    pub frames: crate::ctx::FrameRange,
    /// Write all results (`_targets`, `res/`) under this folder, with the same relative
    /// paths liboptv uses under the experiment folder. Default: the experiment folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Lift liboptv's truncations in the correspondence search (dense scenes).
    #[arg(long)]
    pub no_limits: bool,
    /// Skip the backward tracking pass.
    #[arg(long)]
    pub no_backward: bool,
}

/// The averages of a tracking pass for the summary; a pass without steps (the backward
/// pass over two frames, where liboptv divides by zero) has none.
fn averages(pass: &TrackSummary) -> String {
    match pass.averages() {
        Some((np, nl)) => format!("avg particles {np:.1}, avg links {nl:.1}"),
        None => "no averages (no step to average over)".to_string(),
    }
}

/// Runs `openptv run`.
pub fn run(args: Args) -> anyhow::Result<()> {
    // --params (folder or YAML) and --quiet are global flags: see ctx.rs.
    let exp = crate::ctx::load_experiment(&args.exp_dir)
        .with_context(|| format!("loading experiment {}", args.exp_dir.display()))?;
    let (first, last) = args
        .frames
        .resolve(&exp.sequence, &crate::ctx::params_source(&args.exp_dir))?;
    let out_root = args.out.clone().unwrap_or_else(|| exp.dir.clone());
    let mut opts = PipelineOptions::default();
    if args.no_limits {
        opts.sequence.corresp.limits = Limits::NONE;
    }
    opts.skip_backward = args.no_backward;
    let quiet = crate::ctx::global().quiet;
    // Bars / JSON lines per stage (--progress); the plain lines only for people.
    let human = !quiet && crate::ctx::global().progress != crate::progress::ProgressMode::Json;
    let stages = crate::progress::Stages::new();
    let report = |p: Progress| {
        stages.report(p.stage, p.done, p.total);
        if human && p.done == p.total {
            eprintln!("{}: {} frames done", p.stage, p.total);
        }
    };
    let s = run_pipeline(&exp, Some(first), Some(last), &out_root, &opts, &report);
    stages.finish();
    let s = s?;
    if quiet {
        return Ok(());
    }
    println!(
        "frames {}..{}, results under {}",
        s.frames.0,
        s.frames.1,
        s.out_root.display()
    );
    println!(
        "{:>6}  {:>24}  {:>20}  {:>6}",
        "frame", "targets per camera", "cliques", "points"
    );
    for f in &s.sequence {
        println!(
            "{:>6}  {:>24}  {:>20}  {:>6}",
            f.frame,
            format!("{:?}", f.targets),
            format!("{:?}", f.counts),
            f.points
        );
    }
    let fw = &s.forward;
    println!(
        "tracking forward : {} steps, {}, added {}",
        fw.steps.len(),
        averages(fw),
        fw.steps.iter().map(|st| st.added).sum::<i32>()
    );
    if let Some(bw) = &s.backward {
        println!(
            "tracking backward: {} steps, {}, links made backward {} (liboptv's \"add\" count; the backward pass creates no particles)",
            bw.steps.len(),
            averages(bw),
            bw.steps.iter().map(|st| st.added).sum::<i32>()
        );
    }
    // Wall time from each stage's start to its end; a stage marked "(concurrent)" ran
    // at the same time as the one above it. The total is the pipeline's own wall time.
    for t in &s.timings {
        let note = if t.concurrent { "  (concurrent)" } else { "" };
        println!("{:>24}: {:8.3} s{note}", t.stage, t.seconds);
    }
    println!("{:>24}: {:8.3} s", "total (wall)", s.seconds);
    Ok(())
}
