//! `openptv stb EXP_DIR`: Shake-The-Box tracking over an image sequence (dense seeding).
//!
//! Reads every frame's images (`sequence.par` names, 8 or 16 bit grey) of `--first`..
//! `--last`, runs `openptv::stb::run_stb` with the experiment's calibrations, `ptv.par` and
//! `criteria.par`, and writes into `--out` (default `EXP_DIR/res`):
//! * `rt_is.FRAME`: the particles of the output tracks (every camera column -1);
//! * `ptv_is.FRAME`: the same rows with prev/next links (liboptv's format; -1 / -2 for
//!   no link), so `openptv score` computes link precision and recall;
//! * `trajectories.csv`: `track,frame,x,y,z` (world mm), one line per track point;
//! * `stb_frames.csv`: per frame of the forward pass what it did and its wall time;
//! * `stb_passes.csv` (with `--passes` > 1): the same per frame of each later pass;
//! * `stb_points.csv` (with `--points-csv`): per track point its intensity, width and
//!   per-camera amplitudes.

use std::path::PathBuf;

use openptv::pipeline::dense::{read_frames, write_stb, write_stb_points};
use openptv::stb::{run_stb_with, FrameStats, StbParams};

/// Arguments of `openptv stb`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (parameters/, cal/, images).
    pub exp_dir: PathBuf,
    #[command(flatten)]
    pub frames: crate::ctx::FrameRange,
    /// Output folder [default: EXP_DIR/res].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Gaussian sigma of the particle images, pixels (all cameras).
    #[arg(long, default_value_t = 1.2)]
    pub sigma: f64,
    /// 2D peak threshold of IPR, grey values above the background.
    #[arg(long, default_value_t = 15.0)]
    pub threshold: f32,
    /// Search radius of the first link of a new track, object-space pixels (must exceed
    /// the largest displacement per frame).
    #[arg(long, default_value_t = 8.0)]
    pub search_px: f64,
    /// Link radius around a track's prediction, object-space pixels.
    #[arg(long, default_value_t = 2.0)]
    pub link_px: f64,
    /// Largest distance of a shaken prediction from the prediction, object-space pixels.
    #[arg(long, default_value_t = 2.0)]
    pub max_shift_px: f64,
    /// Points from which a track is predicted and shaken (shorter ones are linked to the
    /// new IPR particles).
    #[arg(long, default_value_t = 3)]
    pub long_len: usize,
    /// Largest degree of the prediction polynomial (1 linear, 2 quadratic).
    #[arg(long, default_value_t = 2)]
    pub fit_degree: usize,
    /// Scale the shift and link tolerances to the measured reconstruction error: half
    /// axes max(tolerance, TOL_SIGMAS x the robust spread per world axis); 0 = off.
    #[arg(long, default_value_t = 0.0)]
    pub tol_sigmas: f64,
    /// Outer loops (all cameras) of the residual IPR of the tracked frames.
    #[arg(long, default_value_t = 3)]
    pub residual_loops: usize,
    /// Shortest track written, frames.
    #[arg(long, default_value_t = 4)]
    pub min_len: usize,
    /// Skip the backward pass.
    #[arg(long)]
    pub no_backward: bool,
    /// Tracking passes, alternating in direction (2: forward, then STB backward in time
    /// from the converged last frames; 3: and forward again).
    #[arg(long, default_value_t = 1)]
    pub passes: usize,
    /// Frames of the previous pass kept at the start of a later pass.
    #[arg(long, default_value_t = 5)]
    pub pass_window: usize,
    /// Also write stb_points.csv (per track point: intensity, width, per-camera
    /// amplitudes; diagnostics).
    #[arg(long)]
    pub points_csv: bool,
}

/// Runs `openptv stb`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let exp = crate::ctx::load_experiment(&args.exp_dir)?;
    let (first, last) = args
        .frames
        .resolve(&exp.sequence, &crate::ctx::params_source(&args.exp_dir))?;
    let out = args.out.clone().unwrap_or_else(|| exp.dir.join("res"));
    let mut prm = StbParams {
        search_px: args.search_px,
        link_px: args.link_px,
        max_shift_px: args.max_shift_px,
        min_len: args.min_len.max(1),
        long_len: args.long_len,
        fit_degree: args.fit_degree,
        tol_sigmas: args.tol_sigmas,
        backward: !args.no_backward,
        passes: args.passes,
        pass_window: args.pass_window,
        ..StbParams::default()
    };
    let (frames, sat) = read_frames(&exp, first, last)?;
    prm.residual_ipr.outer_loops = args.residual_loops;
    for ipr in [&mut prm.ipr, &mut prm.residual_ipr] {
        ipr.sigma_px = vec![args.sigma];
        ipr.peak_threshold = args.threshold;
        ipr.saturation = sat;
    }
    let t0 = std::time::Instant::now();
    let quiet = crate::ctx::global().quiet;
    let progress = |s: &FrameStats| {
        if quiet {
            return;
        }
        eprintln!(
            "pass frame {}: {} predicted, {} lost, {} new, {} tracked, {} in {:.2} s",
            first + s.frame as i32,
            s.predicted,
            s.lost,
            s.new_particles,
            s.tracked,
            if s.full_ipr {
                "full IPR"
            } else {
                "residual IPR"
            },
            s.wall_s
        );
    };
    let res = run_stb_with(
        &frames,
        &exp.cals,
        &exp.control,
        &exp.volume,
        &prm,
        &progress,
    )?;
    let total = t0.elapsed().as_secs_f64();
    let rows = write_stb(&out, first, frames.len(), exp.cals.len(), &res)?;
    if args.points_csv {
        write_stb_points(&out, first, exp.cals.len(), &res)?;
    }
    if !quiet {
        for s in &res.frames {
            println!(
                "frame {}: {} predicted, {} lost, {} new, {} output, {} in {:.2} s",
                first + s.frame as i32,
                s.predicted,
                s.lost,
                s.new_particles,
                rows[s.frame],
                if s.full_ipr {
                    "full IPR"
                } else {
                    "residual IPR"
                },
                s.wall_s
            );
        }
    }
    let back: f64 = res.backward.iter().map(|b| b.wall_s).sum();
    let ext: usize = res.backward.iter().map(|b| b.extended).sum();
    let merged: usize = res.backward.iter().map(|b| b.merged).sum();
    if quiet {
        return Ok(());
    }
    println!(
        "stb: {} tracks over {} frames in {:.2} s (backward pass {:.2} s: {} points added, {} merges) -> {}",
        res.tracks.len(),
        frames.len(),
        total,
        back,
        ext,
        merged,
        out.display()
    );
    Ok(())
}
