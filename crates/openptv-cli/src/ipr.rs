//! `openptv ipr EXP_DIR`: per-frame Iterative Particle Reconstruction (dense seeding).
//!
//! Reads each frame's images (`sequence.par` names, 8 or 16 bit grey), runs
//! `openptv::ipr::run_ipr` with the experiment's calibrations, `ptv.par` and `criteria.par`,
//! and writes `rt_is.FRAME` into `--out` (default `EXP_DIR/res`). IPR does not use
//! `_targets`, so every camera column is -1.

use std::path::PathBuf;

use openptv::formats::results::result_name;
use openptv::ipr::{run_ipr, IprParams};
use openptv::pipeline::dense::{read_frame, write_ipr_frame};

/// Arguments of `openptv ipr`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (parameters/, cal/, images).
    pub exp_dir: PathBuf,
    #[command(flatten)]
    pub frames: crate::ctx::FrameRange,
    /// Output folder of the rt_is files [default: EXP_DIR/res].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Gaussian sigma of the particle images, pixels (all cameras).
    #[arg(long, default_value_t = 1.2)]
    pub sigma: f64,
    /// 2D peak threshold, grey values above the background.
    #[arg(long, default_value_t = 15.0)]
    pub threshold: f32,
    /// Outer loops with all cameras.
    #[arg(long, default_value_t = 6)]
    pub outer_loops: usize,
}

/// Runs `openptv ipr`.
pub fn run(args: Args) -> anyhow::Result<()> {
    // --params (folder or YAML) is a global flag: see ctx.rs.
    let exp = crate::ctx::load_experiment(&args.exp_dir)?;
    let (first, last) = args
        .frames
        .resolve(&exp.sequence, &crate::ctx::params_source(&args.exp_dir))?;
    let out = args.out.clone().unwrap_or_else(|| exp.dir.join("res"));
    let mut prm = IprParams {
        sigma_px: vec![args.sigma],
        peak_threshold: args.threshold,
        outer_loops: args.outer_loops,
        ..IprParams::default()
    };
    for frame in first..=last {
        let (images, sat) = read_frame(&exp, frame)?;
        prm.saturation = sat;
        let t0 = std::time::Instant::now();
        let res = run_ipr(&images, &exp.cals, &exp.control, &exp.volume, &prm)?;
        write_ipr_frame(&out, frame, &res.particles, exp.cals.len())?;
        let path = out.join(result_name("rt_is", frame));
        println!(
            "frame {frame}: {} particles in {:.2} s -> {}",
            res.particles.len(),
            t0.elapsed().as_secs_f64(),
            path.display()
        );
    }
    Ok(())
}
