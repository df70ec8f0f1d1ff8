//! `openptv detect EXP_DIR [--first N] [--last N] [--out DIR]`: highpass + particle
//! detection for every camera and frame, writing liboptv `_targets` files next to the
//! images named in `sequence.par` (or at the same relative path under `--out`).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use openptv::formats::targets::{targets_path, write_targets};
use openptv::image_processing::BackgroundMode;
use openptv::pipeline::detect::{detect_frames, Depth, DetectOptions};
use rayon::prelude::*;

/// Arguments of `openptv detect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (holds `parameters/`, `cal/`, images).
    pub exp_dir: PathBuf,
    #[command(flatten)]
    pub frames: crate::ctx::FrameRange,
    /// Write the `_targets` files under this folder (same relative paths) instead of the
    /// experiment folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Invert the images first (PyPTV's "negative images").
    #[arg(long)]
    pub negative: bool,
    /// Background image pattern per camera (`%d` = 1-based camera number), relative to
    /// EXP_DIR, subtracted (clamped at 0) before the highpass (PyPTV's masking).
    #[arg(long)]
    pub background: Option<String>,
    /// Return no target for an empty image instead of liboptv's fake target at (1, 1).
    #[arg(long)]
    pub no_fake_target: bool,
    /// Keep 16-bit images at 16 bit (thresholds in 16-bit units) instead of PyPTV's `>> 8`.
    #[arg(long)]
    pub native_16bit: bool,
    /// Detect even when pft_version.par asks for existing `_targets` files.
    #[arg(long)]
    pub force_detect: bool,
}

/// Runs `openptv detect`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let t0 = Instant::now();
    // --params (folder or YAML) is a global flag: see ctx.rs.
    let exp = crate::ctx::load_experiment(&args.exp_dir)
        .with_context(|| format!("loading experiment {}", args.exp_dir.display()))?;
    let (first, last) = args
        .frames
        .resolve(&exp.sequence, &crate::ctx::params_source(&args.exp_dir))?;
    let mut opts = DetectOptions {
        negative: args.negative,
        background: args.background.clone(),
        background_mode: BackgroundMode::Clamp,
        existing_targets: args.force_detect.then_some(false),
        depth: if args.native_16bit {
            Depth::Native
        } else {
            Depth::Pyptv8
        },
        ..Default::default()
    };
    opts.targ_rec.fake_target_when_empty = !args.no_fake_target;
    let out_root = args.out.clone().unwrap_or_else(|| exp.dir.clone());
    // Held until the command returns: no other run writes into out_root meanwhile.
    let _lock = crate::ctx::lock_output(&out_root)?;
    let frames = detect_frames(&exp, first, last, &opts)?;
    let bases: Vec<String> = exp.target_bases();
    let writes: Vec<_> = frames
        .iter()
        .flat_map(|f| {
            f.cams
                .iter()
                .enumerate()
                .map(move |(cam, t)| (f.frame, cam, t))
        })
        .collect();
    writes.par_iter().try_for_each(|&(frame, cam, t)| {
        let path = targets_path(&out_root, &bases[cam], frame);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        write_targets(&path, t).map_err(anyhow::Error::from)
    })?;
    let total: usize = frames
        .iter()
        .flat_map(|f| f.cams.iter().map(Vec::len))
        .sum();
    eprintln!(
        "detect: {} frames x {} cameras, {} targets, {:.3} s; _targets under {}",
        frames.len(),
        exp.control.num_cams,
        total,
        t0.elapsed().as_secs_f64(),
        out_root.display()
    );
    Ok(())
}
