//! `openptv export EXP_DIR [--first N] [--last N] [--format csv|vtk|paraview] [--out PATH]`:
//! trajectories from the tracker's `ptv_is` files (after `openptv track`, or liboptv's), with
//! velocities and accelerations, for pandas/MATLAB (CSV), ParaView/VisIt (VTK polylines) or
//! PyPTV's per-frame "Paraview files".

use std::path::PathBuf;

use anyhow::Context;
use openptv::formats::export::{format_csv, format_vtk, paraview_frames, paraview_name};
use openptv::formats::parameter_set::ParameterSet;
use openptv::formats::write_atomic;
use openptv::pipeline::export::load_trajectories;
use openptv::trajectories::{Derivatives, Trajectory};

use crate::exit::Usage;

/// Output format of `openptv export`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// One table, a row per point: trajectory,frame,x,y,z,u,v,w,ax,ay,az [default out:
    /// RESULTS/trajectories.csv].
    Csv,
    /// Legacy VTK polydata, a polyline per trajectory with point data trajectory, frame,
    /// velocity, acceleration [default out: RESULTS/trajectories.vtk].
    Vtk,
    /// PyPTV's "Save Paraview files": one CSV per frame, ptv_FRAME.txt with
    /// particle,x,y,z,dx,dy,dz [default out: the RESULTS folder].
    Paraview,
}

/// Arguments of `openptv export`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (holds `res/`, and `parameters/` for the default frame range).
    pub exp_dir: PathBuf,
    #[command(flatten)]
    pub frames: crate::ctx::FrameRange,
    /// Folder with `ptv_is.FRAME` [default: EXP_DIR/res].
    #[arg(long, value_name = "DIR")]
    pub results: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    pub format: Format,
    /// Output file (csv, vtk) or folder (paraview) [default: see --format].
    #[arg(long, value_name = "PATH")]
    pub out: Option<PathBuf>,
    /// Keep trajectories of at least this many frames (1 keeps unlinked particles too).
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub min_len: usize,
    /// Frames per second: velocities in mm/s and accelerations in mm/s² [default: per
    /// frame, mm/frame and mm/frame²]. Positions are always world mm.
    #[arg(long, value_name = "HZ")]
    pub frame_rate: Option<f64>,
}

/// The frame range of the flags, the missing ends from the experiment's `sequence.par`
/// (read only when needed).
pub fn frame_range(
    exp_dir: &std::path::Path,
    frames: &crate::ctx::FrameRange,
) -> anyhow::Result<(i32, i32)> {
    let source = crate::ctx::params_source(exp_dir);
    frames.resolve_with(&source, || {
        let ps = ParameterSet::load(&source).with_context(|| {
            format!(
                "loading the parameters of {} for the frame range (or give --first and --last)",
                exp_dir.display()
            )
        })?;
        Ok((ps.sequence.first, ps.sequence.last))
    })
}

/// Runs `openptv export`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.min_len == 0 {
        return Err(Usage("--min-len must be at least 1".into()).into());
    }
    if let Some(r) = args.frame_rate {
        if !(r.is_finite() && r > 0.0) {
            return Err(Usage(format!("--frame-rate must be a positive number, not {r}")).into());
        }
    }
    let (first, last) = frame_range(&args.exp_dir, &args.frames)?;
    let res = args
        .results
        .clone()
        .unwrap_or_else(|| args.exp_dir.join("res"));
    let trajs = load_trajectories(&res, first, last, args.min_len)?;
    let derivs: Vec<Derivatives> = trajs
        .iter()
        .map(|t| t.derivatives_at(args.frame_rate))
        .collect();
    let points: usize = trajs.iter().map(Trajectory::len).sum();
    let units = match args.frame_rate {
        Some(r) => format!("mm, mm/s, mm/s^2 at {r} frames/s"),
        None => "mm, mm/frame, mm/frame^2".to_string(),
    };
    let out = match args.format {
        Format::Csv => {
            let path = args
                .out
                .clone()
                .unwrap_or_else(|| res.join("trajectories.csv"));
            write_atomic(&path, format_csv(&trajs, &derivs).as_bytes())?;
            path
        }
        Format::Vtk => {
            let path = args
                .out
                .clone()
                .unwrap_or_else(|| res.join("trajectories.vtk"));
            let title = format!("openptv-rs trajectories, frames {first}..{last} ({units})");
            write_atomic(&path, format_vtk(&trajs, &derivs, &title).as_bytes())?;
            path
        }
        Format::Paraview => {
            let dir = args.out.clone().unwrap_or_else(|| res.clone());
            for (frame, text) in paraview_frames(&trajs, &derivs) {
                write_atomic(&dir.join(paraview_name(frame)), text.as_bytes())?;
            }
            dir
        }
    };
    crate::ctx::say(format!(
        "{} trajectories of at least {} frames ({points} points, frames {first}..{last}; {units}) -> {}",
        trajs.len(),
        args.min_len,
        out.display()
    ));
    Ok(())
}
