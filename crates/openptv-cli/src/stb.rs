//! `openptv stb EXP_DIR`: Shake-The-Box tracking over an image sequence (dense seeding),
//! configured from the experiment (`openptv::pipeline::dense::run_dense`, the same as
//! `openptv run --method stb`): the images through the detection's preprocessing, the
//! particle image model and peak threshold measured per camera, the search radius from
//! the motion of liboptv's particle clouds, the cameras refined by volume
//! self-calibration. Every flag below overrides one measured or default setting.
//! Writes into `--out` (default `EXP_DIR/res`):
//! * `rt_is.FRAME`: the particles of the output tracks (every camera column -1);
//! * `ptv_is.FRAME`: the same rows with prev/next links (liboptv's format; -1 / -2 for
//!   no link), so `openptv score` computes link precision and recall;
//! * `trajectories.csv`: `track,frame,x,y,z` (world mm), one line per track point;
//! * `stb_frames.csv`: per frame of the forward pass what it did and its wall time;
//! * `stb_passes.csv` (with more than one pass): the same per frame of each later pass;
//! * `stb_points.csv` (with `--points-csv`): per track point its intensity, width and
//!   per-camera amplitudes;
//! * `vsc/camN.ori`, `vsc/camN.addpar`: the self-calibrated cameras, when used.

use std::path::PathBuf;

use openptv::pipeline::dense::{
    run_dense, write_stb_points, BackgroundFilter, DenseMethod, DenseOptions, DenseProgress,
};

/// `--background highpass` or `--background minimum:R`.
pub fn parse_background(s: &str) -> Result<BackgroundFilter, String> {
    if s == "highpass" {
        return Ok(BackgroundFilter::Highpass);
    }
    match s.strip_prefix("minimum:").map(str::parse::<usize>) {
        Some(Ok(r)) if r >= 1 => Ok(BackgroundFilter::SlidingMinimum(r)),
        _ => Err(format!(
            "expected `highpass` or `minimum:R` with R >= 1 pixels, found {s:?}"
        )),
    }
}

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
    /// Gaussian sigma of the particle images, pixels (all cameras) [default: measured
    /// per camera from the isolated targets].
    #[arg(long, value_name = "PX")]
    pub sigma: Option<f64>,
    /// 2D peak threshold of IPR, grey values above the background [default per camera:
    /// targ_rec.par's grey threshold or 4 noise sigmas, the larger].
    #[arg(long, value_name = "GREY")]
    pub threshold: Option<f32>,
    /// Search radius of the first link of a new track, object-space pixels [default:
    /// from the motion of liboptv's particle clouds, within track.par's bounds].
    #[arg(long, value_name = "PX")]
    pub search_px: Option<f64>,
    /// Link radius around a track's prediction, object-space pixels [default: 2].
    #[arg(long, value_name = "PX")]
    pub link_px: Option<f64>,
    /// Largest distance of a shaken prediction from the prediction, object-space pixels
    /// [default: 2].
    #[arg(long, value_name = "PX")]
    pub max_shift_px: Option<f64>,
    /// Points from which a track is predicted and shaken (shorter ones are linked to the
    /// new IPR particles) [default: 2].
    #[arg(long, value_name = "N")]
    pub long_len: Option<usize>,
    /// Largest degree of the prediction polynomial (1 linear, 2 quadratic) [default: 1].
    #[arg(long, value_name = "N")]
    pub fit_degree: Option<usize>,
    /// Scale the shift and link tolerances to the measured reconstruction error: half
    /// axes max(tolerance, TOL_SIGMAS x the robust spread per world axis); 0 = off
    /// [default: 0].
    #[arg(long, value_name = "K")]
    pub tol_sigmas: Option<f64>,
    /// Outer loops (all cameras) of the residual IPR of the tracked frames [default: 6].
    #[arg(long, value_name = "N")]
    pub residual_loops: Option<usize>,
    /// Shortest track written, frames [default: 4].
    #[arg(long, value_name = "N")]
    pub min_len: Option<usize>,
    /// Skip the backward pass.
    #[arg(long)]
    pub no_backward: bool,
    /// Tracking passes, alternating in direction (2: forward, then STB backward in time
    /// from the converged last frames; 3: and forward again) [default: 3].
    #[arg(long, value_name = "N")]
    pub passes: Option<usize>,
    /// Frames of the previous pass kept at the start of a later pass [default: 5].
    #[arg(long, value_name = "N")]
    pub pass_window: Option<usize>,
    /// Use the experiment's calibrations as they are (no volume self-calibration).
    #[arg(long)]
    pub no_self_calibration: bool,
    /// Background removal when ptv.par's highpass flag is set: the detection's `highpass`,
    /// or `minimum:R` (the sliding minimum over 2R+1 pixels, box-smoothed).
    #[arg(long, value_name = "FILTER", value_parser = parse_background)]
    pub background: Option<BackgroundFilter>,
    /// Subtract the static background (walls, reflections, hot pixels: each pixel's
    /// minimum over the frames where the pixel is static, its neighbours' where light
    /// comes and goes) before IPR; only particles that do not move at all are removed.
    #[arg(long)]
    pub static_background: bool,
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
    // `--out`, else the experiment folder (whose `res/` `openptv run` writes too), held
    // until the command returns.
    let _lock = crate::ctx::lock_output(args.out.as_deref().unwrap_or(&exp.dir))?;
    let mut opts = DenseOptions::new(DenseMethod::Stb);
    opts.sigma_px = args.sigma;
    opts.threshold = args.threshold;
    opts.search_px = args.search_px;
    opts.self_calibrate = !args.no_self_calibration;
    opts.static_background = args.static_background;
    if let Some(b) = args.background {
        opts.background = b;
    }
    let p = &mut opts.stb;
    let set = |v: Option<f64>, d: &mut f64| {
        if let Some(v) = v {
            *d = v;
        }
    };
    set(args.link_px, &mut p.link_px);
    set(args.max_shift_px, &mut p.max_shift_px);
    set(args.tol_sigmas, &mut p.tol_sigmas);
    let seti = |v: Option<usize>, d: &mut usize| {
        if let Some(v) = v {
            *d = v;
        }
    };
    seti(args.long_len, &mut p.long_len);
    seti(args.fit_degree, &mut p.fit_degree);
    seti(args.residual_loops, &mut p.residual_ipr.outer_loops);
    seti(args.passes, &mut p.passes);
    seti(args.pass_window, &mut p.pass_window);
    if let Some(m) = args.min_len {
        p.min_len = m.max(1);
    }
    p.backward = !args.no_backward;
    let quiet = crate::ctx::global().quiet;
    let stages = crate::progress::Stages::new();
    let report = |d: DenseProgress| stages.report(d.stage, d.done, d.total);
    let s = run_dense(&exp, first, last, &out, &opts, &report);
    stages.finish();
    let s = s?;
    let res = s.stb.as_ref().expect("STB result of an STB run");
    if args.points_csv {
        write_stb_points(&out, first, exp.cals.len(), res)?;
    }
    if quiet {
        return Ok(());
    }
    crate::run::print_dense_setup(&s);
    for st in &res.frames {
        println!(
            "frame {}: {} predicted, {} lost, {} new, {} output, {} in {:.2} s",
            first + st.frame as i32,
            st.predicted,
            st.lost,
            st.new_particles,
            s.rows[st.frame],
            if st.full_ipr {
                "full IPR"
            } else {
                "residual IPR"
            },
            st.wall_s
        );
    }
    let back: f64 = res.backward.iter().map(|b| b.wall_s).sum();
    let ext: usize = res.backward.iter().map(|b| b.extended).sum();
    let merged: usize = res.backward.iter().map(|b| b.merged).sum();
    println!(
        "stb: {} tracks over {} frames in {:.2} s (backward pass {:.2} s: {} points added, {} merges) -> {}",
        res.tracks.len(),
        s.rows.len(),
        s.seconds,
        back,
        ext,
        merged,
        out.display()
    );
    Ok(())
}
