//! `openptv run EXP_DIR [--first N] [--last N] [--out DIR]`: the whole pipeline (detection,
//! correspondences, 3D positions, tracking forward and backward), writing the files liboptv's
//! pipeline writes, then a per-stage timing and count summary (wall time per stage, stages
//! that overlap the one before marked, and the pipeline's total wall time).

use std::path::PathBuf;

use anyhow::Context;
use openptv::correspondences::Limits;
use openptv::pipeline::dense::{run_dense, DenseMethod, DenseOptions, DenseProgress};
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
    /// Reconstruction method: `liboptv` (detection, correspondences, 4-frame tracking;
    /// liboptv's results), or a dense method configured from the experiment: `stb`
    /// (Shake-The-Box) or `ipr` (iterative particle reconstruction per frame).
    #[arg(long, value_enum, default_value_t = Method::Liboptv)]
    pub method: Method,
    /// Dense methods: Gaussian sigma of the particle images, pixels, all cameras
    /// [default: measured per camera from the isolated targets].
    #[arg(long, value_name = "PX")]
    pub sigma: Option<f64>,
    /// Dense methods: 2D peak threshold, grey values above the background [default per
    /// camera: targ_rec.par's grey threshold or 4 noise sigmas, the larger].
    #[arg(long, value_name = "GREY")]
    pub threshold: Option<f32>,
    /// STB: search radius of a new track's first link, object-space pixels [default:
    /// from the motion of liboptv's particle clouds, within track.par's bounds].
    #[arg(long, value_name = "PX")]
    pub search_px: Option<f64>,
    /// STB: tracking passes, alternating in direction [default: 3].
    #[arg(long, value_name = "N")]
    pub passes: Option<usize>,
}

/// `openptv run --method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// liboptv's pipeline (the default; byte-identical results).
    Liboptv,
    /// Shake-The-Box.
    Stb,
    /// Iterative particle reconstruction, per frame.
    Ipr,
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
    // Held until the command returns: no other run writes into out_root meanwhile.
    let _lock = crate::ctx::lock_output(&out_root)?;
    if args.method != Method::Liboptv {
        return run_dense_method(&args, &exp, first, last, &out_root);
    }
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

/// `openptv run --method stb|ipr`: [`run_dense`] into `OUT/res`.
fn run_dense_method(
    args: &Args,
    exp: &openptv::formats::experiment::Experiment,
    first: i32,
    last: i32,
    out_root: &std::path::Path,
) -> anyhow::Result<()> {
    let method = match args.method {
        Method::Stb => DenseMethod::Stb,
        _ => DenseMethod::Ipr,
    };
    let mut opts = DenseOptions::new(method);
    opts.sigma_px = args.sigma;
    opts.threshold = args.threshold;
    opts.search_px = args.search_px;
    if let Some(p) = args.passes {
        opts.stb.passes = p.max(1);
    }
    opts.stb.backward = !args.no_backward;
    let res = out_root.join("res");
    let quiet = crate::ctx::global().quiet;
    let stages = crate::progress::Stages::new();
    let report = |p: DenseProgress| stages.report(p.stage, p.done, p.total);
    let s = run_dense(exp, first, last, &res, &opts, &report);
    stages.finish();
    let s = s?;
    if quiet {
        return Ok(());
    }
    println!(
        "frames {}..{}, {} results under {}",
        s.frames.0,
        s.frames.1,
        match method {
            DenseMethod::Stb => "stb",
            DenseMethod::Ipr => "ipr",
        },
        res.display()
    );
    print_dense_setup(&s);
    println!("{:>6}  {:>9}", "frame", "particles");
    for (i, r) in s.rows.iter().enumerate() {
        println!("{:>6}  {:>9}", s.frames.0 + i as i32, r);
    }
    if method == DenseMethod::Stb {
        println!("tracks: {}", s.tracks);
    }
    println!("{:>24}: {:8.3} s", "total (wall)", s.seconds);
    Ok(())
}

/// Prints what a dense run measured: the self-calibration, the particle image model per
/// camera and the motion.
pub fn print_dense_setup(s: &openptv::pipeline::dense::DenseSummary) {
    if let Some(v) = &s.setup.vsc {
        println!(
            "volume self-calibration from {} particles: disparity < 1 px {} -> {}, < 0.5 px {} -> {} (median of those < 1 px {:.2} -> {:.2} px); {}",
            v.before.observations,
            v.before.below_1px,
            v.after.below_1px,
            v.before.below_half_px,
            v.after.below_half_px,
            v.before.median_below_1px,
            v.after.median_below_1px,
            if s.setup.vsc_used {
                "refined calibrations used, written to res/vsc/"
            } else {
                "kept the experiment's calibrations"
            }
        );
    }
    for (k, m) in s.setup.models.iter().enumerate() {
        match m {
            Some(m) => println!(
                "camera {}: particle images sigma {:.2} px ({:.2} x {:.2} at {:.0} deg, {} isolated spots, median peak {:.0}), noise {:.1}, threshold {:.1}",
                k + 1,
                s.setup.sigma_px[k],
                m.sigma_major,
                m.sigma_minor,
                m.angle.to_degrees(),
                m.spots,
                m.peak_median,
                m.noise,
                s.setup.thresholds[k]
            ),
            None => println!(
                "camera {}: too few isolated targets to measure the particle images; sigma {:.2} px, threshold {:.1}",
                k + 1,
                s.setup.sigma_px[k],
                s.setup.thresholds[k]
            ),
        }
    }
    if let Some(m) = &s.setup.motion {
        println!(
            "motion from {} matched particles of consecutive frames: median {:.3} mm, 95 % {:.3} mm per frame; search radius {:.1} px ({:.3} mm)",
            m.links,
            m.median_mm,
            m.p95_mm,
            s.setup.search_px,
            s.setup.search_px * s.setup.mm_per_px
        );
    } else if s.stb.is_some() {
        println!(
            "no particles matched between frames: search radius {:.1} px",
            s.setup.search_px
        );
    }
}
