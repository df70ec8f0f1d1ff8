//! `openptv postprocess EXP_DIR [...]`: filtered trajectories (moving cubic fit, Lüthi et al.
//! 2005) with validation flags, optional velocity gradients and Eulerian grid statistics,
//! from the tracker's `ptv_is` files. The computation is the library's
//! ([`openptv::pipeline::postprocess`]); this file maps flags to its options and writes the
//! files.

use std::path::PathBuf;

use openptv::formats::postprocess::{format_filtered_csv, format_filtered_vtk, format_grid_vtk};
use openptv::formats::write_atomic;
use openptv::pipeline::postprocess::{postprocess_results, PostprocessOptions};
use openptv::postprocess::{GradientParams, GridSpec, ValidateParams};

use crate::exit::Usage;

/// Output format of the filtered trajectories.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// One table, a row per point: trajectory,frame,x,y,z,u,v,w,ax,ay,az,x_raw,y_raw,z_raw,
    /// residual,flags (+ gradient columns with --gradient-radius) [default out:
    /// RESULTS/trajectories_filtered.csv].
    Csv,
    /// Legacy VTK polydata, a polyline per trajectory with point data trajectory, frame,
    /// flags, velocity, acceleration [default out: RESULTS/trajectories_filtered.vtk].
    Vtk,
}

/// Arguments of `openptv postprocess`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (holds `res/`, and `parameters/` for the default frame range).
    pub exp_dir: PathBuf,
    #[command(flatten)]
    pub frames: crate::ctx::FrameRange,
    /// Folder with `ptv_is.FRAME` [default: EXP_DIR/res].
    #[arg(long, value_name = "DIR")]
    pub results: Option<PathBuf>,
    /// Output format of the filtered trajectories.
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    pub format: Format,
    /// Output file [default: see --format].
    #[arg(long, value_name = "PATH")]
    pub out: Option<PathBuf>,
    /// Keep trajectories of at least this many frames.
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub min_len: usize,
    /// Frames per second: velocities in mm/s, accelerations mm/s², gradients 1/s [default:
    /// per frame]. The limits stay per frame.
    #[arg(long, value_name = "HZ")]
    pub frame_rate: Option<f64>,
    /// Half window of the polynomial fit, frames (the fit spans 2N+1) [default: chosen from
    /// the measured noise, up to --max-half-window].
    #[arg(long, value_name = "N")]
    pub half_window: Option<usize>,
    /// Largest half window the automatic choice takes, frames.
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub max_half_window: usize,
    /// Order of the polynomial (1, 2 or 3).
    #[arg(long, value_name = "K", default_value_t = 3)]
    pub order: usize,
    /// Position noise, mm [default: measured from the trajectories].
    #[arg(long, value_name = "MM")]
    pub noise: Option<f64>,
    /// Outlier threshold, noise sigmas (0: no outlier test).
    #[arg(long, value_name = "SIGMAS", default_value_t = 5.0)]
    pub outliers: f64,
    /// Bridge gaps of up to N missing frames between trajectories (0: none).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub max_gap: usize,
    /// Largest distance, mm, between a trajectory's start and the earlier one's prediction
    /// for a bridge.
    #[arg(long, value_name = "MM", default_value_t = 1.0)]
    pub bridge_radius: f64,
    /// Flag points with |acceleration| above this, mm/frame².
    #[arg(long, value_name = "MM_PER_FRAME2")]
    pub max_acc: Option<f64>,
    /// Flag points with |jerk| above this, mm/frame³.
    #[arg(long, value_name = "MM_PER_FRAME3")]
    pub max_jerk: Option<f64>,
    /// Velocity gradients from the neighbours within this radius, mm (CSV columns).
    #[arg(long, value_name = "MM")]
    pub gradient_radius: Option<f64>,
    /// Fewest points in a gradient fit (the point included, at least 4).
    #[arg(long, value_name = "N", default_value_t = 8)]
    pub gradient_min_points: usize,
    /// Eulerian grid: X0,Y0,Z0,X1,Y1,Z1,NX,NY,NZ (corners in mm, bins per axis); writes
    /// count, mean and RMS velocity per bin as VTK image data.
    #[arg(long, value_name = "SPEC")]
    pub grid: Option<String>,
    /// Output of --grid [default: RESULTS/grid.vtk].
    #[arg(long, value_name = "PATH")]
    pub grid_out: Option<PathBuf>,
}

/// Parses `X0,Y0,Z0,X1,Y1,Z1,NX,NY,NZ`.
fn parse_grid(spec: &str) -> anyhow::Result<GridSpec> {
    let bad = || {
        Usage(format!(
            "--grid wants X0,Y0,Z0,X1,Y1,Z1,NX,NY,NZ (mm, then bins per axis), not {spec:?}"
        ))
    };
    let parts: Vec<&str> = spec.split(',').map(str::trim).collect();
    if parts.len() != 9 {
        return Err(bad().into());
    }
    let mut f = [0.0; 6];
    for (k, v) in f.iter_mut().enumerate() {
        *v = parts[k].parse().map_err(|_| bad())?;
    }
    let mut n = [0usize; 3];
    for (k, v) in n.iter_mut().enumerate() {
        *v = parts[6 + k].parse().map_err(|_| bad())?;
    }
    let g = GridSpec {
        lo: [f[0], f[1], f[2]],
        hi: [f[3], f[4], f[5]],
        n,
    };
    g.validate()
        .map_err(|e| Usage(format!("--grid {spec}: {e}")))?;
    Ok(g)
}

/// The library options of the flags (usage errors for bad values).
pub fn options(args: &Args) -> anyhow::Result<PostprocessOptions> {
    if args.min_len == 0 {
        return Err(Usage("--min-len must be at least 1".into()).into());
    }
    if let Some(r) = args.frame_rate {
        if !(r.is_finite() && r > 0.0) {
            return Err(Usage(format!("--frame-rate must be a positive number, not {r}")).into());
        }
    }
    if !(args.outliers >= 0.0 && args.outliers.is_finite()) {
        return Err(Usage(format!("--outliers must be >= 0, not {}", args.outliers)).into());
    }
    let opts = PostprocessOptions {
        half_window: args.half_window,
        max_half_window: args.max_half_window,
        order: args.order,
        noise: args.noise,
        outlier_sigmas: (args.outliers > 0.0).then_some(args.outliers),
        validate: ValidateParams {
            max_gap: args.max_gap,
            bridge_radius: args.bridge_radius,
            max_acc: args.max_acc,
            max_jerk: args.max_jerk,
        },
        gradient: args.gradient_radius.map(|radius| GradientParams {
            radius,
            min_points: args.gradient_min_points,
        }),
        grid: args.grid.as_deref().map(parse_grid).transpose()?,
        frame_rate: args.frame_rate,
    };
    // Parameter ranges, as usage errors before any file is read.
    openptv::postprocess::FilterParams {
        half_window: opts.half_window.unwrap_or(1),
        order: opts.order,
        noise: opts.noise.unwrap_or(0.0),
        outlier_sigmas: opts.outlier_sigmas,
    }
    .validate()
    .map_err(|e| Usage(e.to_string()))?;
    opts.validate.validate().map_err(|e| Usage(e.to_string()))?;
    Ok(opts)
}

/// Runs `openptv postprocess`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let opts = options(&args)?;
    let (first, last) = crate::export::frame_range(&args.exp_dir, &args.frames)?;
    let res = args
        .results
        .clone()
        .unwrap_or_else(|| args.exp_dir.join("res"));
    let pp = postprocess_results(&res, first, last, args.min_len, &opts)?;
    let units = match args.frame_rate {
        Some(r) => format!("mm, mm/s, mm/s^2 at {r} frames/s"),
        None => "mm, mm/frame, mm/frame^2".to_string(),
    };
    let out = match args.format {
        Format::Csv => {
            let path = args
                .out
                .clone()
                .unwrap_or_else(|| res.join("trajectories_filtered.csv"));
            let text = format_filtered_csv(&pp.filtered, pp.gradients.as_deref());
            write_atomic(&path, text.as_bytes())?;
            path
        }
        Format::Vtk => {
            let path = args
                .out
                .clone()
                .unwrap_or_else(|| res.join("trajectories_filtered.vtk"));
            let title =
                format!("openptv-rs filtered trajectories, frames {first}..{last} ({units})");
            write_atomic(&path, format_filtered_vtk(&pp.filtered, &title).as_bytes())?;
            path
        }
    };
    let points: usize = pp.filtered.iter().map(|t| t.points.len()).sum();
    let flagged: usize = pp
        .filtered
        .iter()
        .flat_map(|t| &t.points)
        .filter(|p| p.flags & !openptv::postprocess::filter::flags::REDUCED != 0)
        .count();
    crate::ctx::say(format!(
        "{} tracks ({points} points, frames {first}..{last}; {units}); noise {:.4} mm, \
         order-{} fit over {} frames; {flagged} points flagged -> {}",
        pp.filtered.len(),
        pp.noise,
        args.order,
        2 * pp.half_window + 1,
        out.display()
    ));
    if let Some(g) = &pp.grid {
        let path = args
            .grid_out
            .clone()
            .unwrap_or_else(|| res.join("grid.vtk"));
        let title = format!(
            "openptv-rs grid statistics, frames {}..{} ({units})",
            g.frames.0, g.frames.1
        );
        write_atomic(&path, format_grid_vtk(g, &title).as_bytes())?;
        let filled = g.count.iter().filter(|c| **c > 0).count();
        crate::ctx::say(format!(
            "grid {}x{}x{}: {filled} of {} bins hold points -> {}",
            g.spec.n[0],
            g.spec.n[1],
            g.spec.n[2],
            g.spec.len(),
            path.display()
        ));
    }
    Ok(())
}
