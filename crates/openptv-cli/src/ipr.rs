//! `openptv ipr EXP_DIR`: per-frame Iterative Particle Reconstruction (dense seeding),
//! configured from the experiment (`openptv::pipeline::dense::run_dense`, the same as
//! `openptv run --method ipr`): the images through the detection's preprocessing, the
//! particle image model and peak threshold measured per camera, the cameras refined by
//! volume self-calibration. Writes `rt_is.FRAME` into `--out` (default `EXP_DIR/res`);
//! IPR does not use `_targets`, so every camera column is -1.

use std::path::PathBuf;

use openptv::formats::results::result_name;
use openptv::pipeline::dense::{run_dense, DenseMethod, DenseOptions, DenseProgress};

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
    /// Gaussian sigma of the particle images, pixels (all cameras) [default: measured
    /// per camera from the isolated targets].
    #[arg(long, value_name = "PX")]
    pub sigma: Option<f64>,
    /// 2D peak threshold, grey values above the background [default per camera:
    /// targ_rec.par's grey threshold or 4 noise sigmas, the larger].
    #[arg(long, value_name = "GREY")]
    pub threshold: Option<f32>,
    /// Outer loops with all cameras.
    #[arg(long, default_value_t = 6)]
    pub outer_loops: usize,
    /// Use the experiment's calibrations as they are (no volume self-calibration).
    #[arg(long)]
    pub no_self_calibration: bool,
}

/// Runs `openptv ipr`.
pub fn run(args: Args) -> anyhow::Result<()> {
    // --params (folder or YAML) is a global flag: see ctx.rs.
    let exp = crate::ctx::load_experiment(&args.exp_dir)?;
    let (first, last) = args
        .frames
        .resolve(&exp.sequence, &crate::ctx::params_source(&args.exp_dir))?;
    let out = args.out.clone().unwrap_or_else(|| exp.dir.join("res"));
    // `--out`, else the experiment folder (whose `res/` `openptv run` writes too), held
    // until the command returns.
    let _lock = crate::ctx::lock_output(args.out.as_deref().unwrap_or(&exp.dir))?;
    let mut opts = DenseOptions::new(DenseMethod::Ipr);
    opts.sigma_px = args.sigma;
    opts.threshold = args.threshold;
    opts.ipr.outer_loops = args.outer_loops;
    opts.self_calibrate = !args.no_self_calibration;
    let quiet = crate::ctx::global().quiet;
    let stages = crate::progress::Stages::new();
    let report = |d: DenseProgress| stages.report(d.stage, d.done, d.total);
    let s = run_dense(&exp, first, last, &out, &opts, &report);
    stages.finish();
    let s = s?;
    if quiet {
        return Ok(());
    }
    crate::run::print_dense_setup(&s);
    for (i, n) in s.rows.iter().enumerate() {
        let frame = first + i as i32;
        println!(
            "frame {frame}: {n} particles -> {}",
            out.join(result_name("rt_is", frame)).display()
        );
    }
    println!("ipr: {} frames in {:.2} s", s.rows.len(), s.seconds);
    Ok(())
}
