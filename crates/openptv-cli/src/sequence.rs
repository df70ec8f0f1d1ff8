//! `openptv sequence EXP_DIR [--first N] [--last N] [--out DIR]`: detection, correspondences
//! and 3D positions for every frame (PyPTV's sequence step on liboptv), writing the y-sorted
//! `_targets` files with their `tnr` and `res/rt_is.FRAME` like liboptv, under the experiment
//! folder or under `--out` (same relative paths).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use openptv::correspondences::{CorrespondenceOptions, Limits};
use openptv::pipeline::detect::DetectOptions;
use openptv::pipeline::run::sequence_stage;
use openptv::pipeline::sequence::SequenceOptions;

/// Arguments of `openptv sequence`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (holds `parameters/`, `cal/`, images).
    pub exp_dir: PathBuf,
    #[command(flatten)]
    pub frames: crate::ctx::FrameRange,
    /// Write `_targets` and `res/rt_is.*` under this folder instead of the experiment folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Lift liboptv's truncations (200 candidates per epipolar search, 4*20240 candidate
    /// cliques per stage); they only bite in very dense scenes.
    #[arg(long)]
    pub no_limits: bool,
    /// Clear every target's `tnr` before matching (liboptv keeps stale values of re-read
    /// `_targets` files for targets no particle uses).
    #[arg(long)]
    pub reset_tnr: bool,
}

/// Runs `openptv sequence`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let t0 = Instant::now();
    // --params (folder or YAML) is a global flag: see ctx.rs.
    let exp = crate::ctx::load_experiment(&args.exp_dir)
        .with_context(|| format!("loading experiment {}", args.exp_dir.display()))?;
    let (first, last) = args
        .frames
        .resolve(&exp.sequence, &crate::ctx::params_source(&args.exp_dir))?;
    let out_root = args.out.clone().unwrap_or_else(|| exp.dir.clone());
    // Held until the command returns: no other run writes into out_root meanwhile.
    let _lock = crate::ctx::lock_output(&out_root)?;
    // Detection y-sorts and renumbers the targets (PyPTV's sort_y), so no second sort here.
    let opts = SequenceOptions {
        sort_y: false,
        reset_tnr: args.reset_tnr,
        corresp: CorrespondenceOptions {
            limits: if args.no_limits {
                Limits::NONE
            } else {
                Limits::LIBOPTV
            },
            ..Default::default()
        },
    };
    let (summaries, t_detect) = sequence_stage(
        &exp,
        first,
        last,
        &out_root,
        &DetectOptions::default(),
        &opts,
        &|_, _| {},
    )?;
    if !crate::ctx::global().quiet {
        for s in &summaries {
            let trunc = if s.truncated_searches > 0 {
                format!(", {} epipolar searches truncated", s.truncated_searches)
            } else {
                String::new()
            };
            eprintln!(
                "frame {}: targets {:?}, cliques {:?}, {} points{trunc}",
                s.frame, s.targets, s.counts, s.points
            );
        }
        eprintln!(
            "sequence: {} frames, detection {:.3} s, total {:.3} s; results under {}",
            summaries.len(),
            t_detect,
            t0.elapsed().as_secs_f64(),
            out_root.display()
        );
    }
    Ok(())
}
